"""Rule bases as data: the model, its checks, and the YAML schema (loader and writer).

A rule base is what the paper built in the MATLAB toolbox's editors: input and output variables
(universe of discourse plus named fuzzy sets), linguistic rules, and the inference options. Kept
as a data file, the expert tunes sets and rules without touching code; the loader names the line
of every mistake. The schema is documented in docs/fuzzy.md.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import skfuzzy as fuzz
import yaml

from agv_fuzzy.errors import RuleBaseError

__all__ = [
    'AND_METHODS',
    'DEFUZZ_METHODS',
    'MF_KINDS',
    'Clause',
    'MembershipFunction',
    'Options',
    'Rule',
    'RuleBase',
    'Variable',
    'check_rulebase',
    'dump_rulebase',
    'format_rule',
    'load_rulebase',
    'loads_rulebase',
    'parse_rule',
    'save_rulebase',
]

AND_METHODS = ('min', 'prod')
OR_METHODS = ('max', 'probor')
IMP_METHODS = ('min', 'prod')
AGG_METHODS = ('max', 'sum')
DEFUZZ_METHODS = ('centroid', 'bisector', 'mom', 'som', 'lom')

# Parameter counts in MATLAB order; sampling maps them onto scikit-fuzzy's functions.
MF_KINDS: dict[str, int] = {
    'trimf': 3,
    'trapmf': 4,
    'gaussmf': 2,  # [sigma, c]
    'gbellmf': 3,  # [a, b, c]
    'sigmf': 2,  # [a, c]
    'smf': 2,
    'zmf': 2,
    'pimf': 4,
}


@dataclasses.dataclass(frozen=True)
class MembershipFunction:
    """One fuzzy set's shape; ``params`` in MATLAB order so .fis files map one to one."""

    kind: str
    params: tuple[float, ...]

    def problem(self) -> str | None:
        """Why these parameters are unusable, or None."""
        if self.kind not in MF_KINDS:
            return f'unknown membership function {self.kind!r} (known: {", ".join(MF_KINDS)})'
        if len(self.params) != MF_KINDS[self.kind]:
            return f'{self.kind} takes {MF_KINDS[self.kind]} parameters, got {len(self.params)}'
        if not all(math.isfinite(p) for p in self.params):
            return f'{self.kind} parameters must be finite, got {list(self.params)}'
        p = self.params
        if self.kind in ('trimf', 'trapmf', 'pimf') and list(p) != sorted(p):
            return f'{self.kind} parameters must be non-decreasing, got {list(p)}'
        if self.kind in ('smf', 'zmf') and p[0] > p[1]:
            return f'{self.kind} needs a <= b, got {list(p)}'
        if self.kind == 'gaussmf' and p[0] <= 0.0:
            return f'gaussmf sigma must be positive, got {p[0]}'
        if self.kind == 'gbellmf' and p[0] == 0.0:
            return 'gbellmf width a must be non-zero'
        return None

    def sample(self, x: np.ndarray) -> np.ndarray:
        """Membership grades on the points ``x`` (scikit-fuzzy's functions, MATLAB's order)."""
        p = self.params
        k = self.kind
        if k == 'trimf':
            return fuzz.trimf(x, list(p))
        if k == 'trapmf':
            return fuzz.trapmf(x, list(p))
        if k == 'gaussmf':
            return fuzz.gaussmf(x, p[1], p[0])
        if k == 'gbellmf':
            return fuzz.gbellmf(x, p[0], p[1], p[2])
        if k == 'sigmf':
            return fuzz.sigmf(x, p[1], p[0])
        if k == 'smf':
            return fuzz.smf(x, p[0], p[1])
        if k == 'zmf':
            return fuzz.zmf(x, p[0], p[1])
        return fuzz.pimf(x, p[0], p[1], p[2], p[3])


@dataclasses.dataclass(frozen=True)
class Variable:
    """A linguistic variable: universe [lo, hi] sampled at ``points``, and its named sets."""

    name: str
    lo: float
    hi: float
    points: int
    sets: Mapping[str, MembershipFunction]
    unit: str = ''
    fallback: float | None = None  # output only: the value when no rule fires

    @property
    def universe(self) -> np.ndarray:
        return np.linspace(self.lo, self.hi, self.points)

    @property
    def fallback_value(self) -> float:
        """The no-fire output: the declared fallback, else 0 if inside the universe, else lo."""
        if self.fallback is not None:
            return self.fallback
        return 0.0 if self.lo <= 0.0 <= self.hi else self.lo


@dataclasses.dataclass(frozen=True)
class Clause:
    """``variable is [not] term``."""

    variable: str
    term: str
    negated: bool = False


@dataclasses.dataclass(frozen=True)
class Rule:
    """IF the clauses, joined by one connective, THEN each (output, term); firing times weight."""

    antecedent: tuple[Clause, ...]
    consequent: tuple[tuple[str, str], ...]
    connective: str = 'and'
    weight: float = 1.0


@dataclasses.dataclass(frozen=True)
class Options:
    """Inference operators; the defaults are scikit-fuzzy's (and MATLAB's Mamdani defaults)."""

    and_method: str = 'min'
    or_method: str = 'max'
    implication: str = 'min'
    aggregation: str = 'max'
    defuzzification: str = 'centroid'


@dataclasses.dataclass(frozen=True)
class RuleBase:
    """A complete Mamdani system: what one inference engine evaluates."""

    name: str
    inputs: tuple[Variable, ...]
    outputs: tuple[Variable, ...]
    rules: tuple[Rule, ...]
    options: Options = Options()
    description: str = ''

    def variable(self, name: str) -> Variable:
        for v in (*self.inputs, *self.outputs):
            if v.name == name:
                return v
        msg = f'rule base {self.name!r} has no variable {name!r}'
        raise RuleBaseError(msg)


# ----------------------------------------------------------------------------- checks


def _variable_problem(v: Variable) -> str | None:
    if not v.name.isidentifier():
        return f'variable name {v.name!r} must be an identifier'
    if not (math.isfinite(v.lo) and math.isfinite(v.hi)):
        return f'variable {v.name!r}: universe bounds must be finite'
    if not v.lo < v.hi:
        return f'variable {v.name!r}: universe [{v.lo}, {v.hi}] is empty or inverted'
    if v.points < 3:
        return f'variable {v.name!r}: universe needs at least 3 points, got {v.points}'
    if not v.sets:
        return f'variable {v.name!r} has no fuzzy sets'
    if v.fallback is not None and not v.lo <= v.fallback <= v.hi:
        return f'variable {v.name!r}: fallback {v.fallback} is outside [{v.lo}, {v.hi}]'
    x = v.universe
    for term, mf in v.sets.items():
        why = mf.problem()
        if why is not None:
            return f'set {term!r} of {v.name!r}: {why}'
        if not np.any(mf.sample(x) > 0.0):
            return f'set {term!r} of {v.name!r} is zero everywhere on its universe'
    return None


def _rule_problem(rb: RuleBase, rule: Rule) -> str | None:
    ins = {v.name: v for v in rb.inputs}
    outs = {v.name: v for v in rb.outputs}
    if rule.connective not in ('and', 'or'):
        return f'connective must be and/or, got {rule.connective!r}'
    if not rule.antecedent or not rule.consequent:
        return 'a rule needs at least one condition and one conclusion'
    if not (math.isfinite(rule.weight) and 0.0 <= rule.weight <= 1.0):
        return f'rule weight must be in [0, 1], got {rule.weight}'
    for c in rule.antecedent:
        if c.variable not in ins:
            return f'unknown input variable {c.variable!r} (inputs: {", ".join(ins)})'
        if c.term not in ins[c.variable].sets:
            known = ', '.join(ins[c.variable].sets)
            return f'input {c.variable!r} has no set {c.term!r} (sets: {known})'
    seen: set[str] = set()
    for var, term in rule.consequent:
        if var not in outs:
            return f'unknown output variable {var!r} (outputs: {", ".join(outs)})'
        if term not in outs[var].sets:
            return f'output {var!r} has no set {term!r} (sets: {", ".join(outs[var].sets)})'
        if var in seen:
            return f'output {var!r} appears twice in one rule'
        seen.add(var)
    return None


def _options_problem(o: Options) -> str | None:
    for name, value, allowed in (
        ('and', o.and_method, AND_METHODS),
        ('or', o.or_method, OR_METHODS),
        ('implication', o.implication, IMP_METHODS),
        ('aggregation', o.aggregation, AGG_METHODS),
        ('defuzzification', o.defuzzification, DEFUZZ_METHODS),
    ):
        if value not in allowed:
            return f'option {name}: {value!r} is not one of {", ".join(allowed)}'
    return None


def check_rulebase(rb: RuleBase) -> RuleBase:
    """Raise RuleBaseError if anything in ``rb`` is inconsistent; return it unchanged."""
    problems = [_options_problem(rb.options)]
    names = [v.name for v in (*rb.inputs, *rb.outputs)]
    if len(set(names)) != len(names):
        problems.append(f'variable names must be unique, got {names}')
    if not rb.inputs or not rb.outputs:
        problems.append('a rule base needs at least one input and one output')
    problems += [_variable_problem(v) for v in (*rb.inputs, *rb.outputs)]
    problems += [
        None if (p := _rule_problem(rb, r)) is None else f'rule {i + 1}: {p}'
        for i, r in enumerate(rb.rules)
    ]
    if not rb.rules:
        problems.append('a rule base needs at least one rule')
    for p in problems:
        if p is not None:
            msg = f'rule base {rb.name!r}: {p}'
            raise RuleBaseError(msg)
    return rb


# ----------------------------------------------------------------------------- rule text


def parse_rule(text: str) -> Rule:
    """Parse ``if a is X and b is not Y then out is Z, out2 is W [with 0.5]``."""
    words = text.replace(',', ' , ').split()
    low = [w.lower() for w in words]
    if not low or low[0] != 'if' or 'then' not in low:
        msg = f'expected "if ... then ...", got {text!r}'
        raise RuleBaseError(msg)
    then = low.index('then')
    weight = 1.0
    tail = words[then + 1 :]
    if 'with' in [w.lower() for w in tail]:
        k = [w.lower() for w in tail].index('with')
        if k != len(tail) - 2:
            msg = f'"with <weight>" must end the rule: {text!r}'
            raise RuleBaseError(msg)
        try:
            weight = float(tail[-1])
        except ValueError:
            msg = f'rule weight {tail[-1]!r} is not a number'
            raise RuleBaseError(msg) from None
        tail = tail[:k]
    clauses: list[Clause] = []
    connectives: set[str] = set()
    head = words[1:then]
    i = 0
    while i < len(head):
        if i > 0:
            conn = head[i].lower()
            if conn not in ('and', 'or'):
                msg = f'expected "and" or "or" before {head[i]!r} in {text!r}'
                raise RuleBaseError(msg)
            connectives.add(conn)
            i += 1
        part = head[i : i + 4]
        negated = len(part) >= 4 and part[2].lower() == 'not'
        n = 4 if negated else 3
        part = head[i : i + n]
        if len(part) < n or part[1].lower() != 'is':
            msg = f'expected "<input> is [not] <set>" in {text!r}'
            raise RuleBaseError(msg)
        clauses.append(Clause(part[0], part[-1], negated))
        i += n
    if len(connectives) > 1:
        msg = f'mixing "and" and "or" in one rule is not supported: {text!r}'
        raise RuleBaseError(msg)
    consequent: list[tuple[str, str]] = []
    parts = ' '.join(tail).split(',')
    for conclusion in parts:
        p = conclusion.split()
        if len(p) != 3 or p[1].lower() != 'is':
            msg = f'expected "<output> is <set>" after "then" in {text!r}'
            raise RuleBaseError(msg)
        consequent.append((p[0], p[2]))
    return Rule(
        tuple(clauses), tuple(consequent), connectives.pop() if connectives else 'and', weight
    )


def format_rule(rule: Rule) -> str:
    """The inverse of ``parse_rule``."""
    conds = f' {rule.connective} '.join(
        f'{c.variable} is {"not " if c.negated else ""}{c.term}' for c in rule.antecedent
    )
    concl = ', '.join(f'{v} is {t}' for v, t in rule.consequent)
    tail = '' if rule.weight == 1.0 else f' with {rule.weight!r}'
    return f'if {conds} then {concl}{tail}'


# ----------------------------------------------------------------------------- YAML


# libyaml's loader where PyYAML was built with it (a shipped rule base loads in 6 ms instead of
# 12 ms); both keep node positions for the error messages.
_LOADER = getattr(yaml, 'CSafeLoader', yaml.SafeLoader)


def _err(node: yaml.Node, where: str, what: str) -> RuleBaseError:
    return RuleBaseError(f'{where}:{node.start_mark.line + 1}: {what}')


def _value(node: yaml.Node) -> Any:
    return yaml.SafeLoader('').construct_object(node, deep=True)


def _mapping(node: yaml.Node, where: str, what: str) -> list[tuple[str, yaml.Node]]:
    if not isinstance(node, yaml.MappingNode):
        raise _err(node, where, f'{what} must be a mapping')
    out = []
    seen = set()
    for k, v in node.value:
        key = str(_value(k))
        if key in seen:
            raise _err(k, where, f'duplicate key {key!r} in {what}')
        seen.add(key)
        out.append((key, v))
    return out


def _number(node: yaml.Node, where: str, what: str) -> float:
    v = _value(node)
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise _err(node, where, f'{what} must be a finite number, got {v!r}')
    return float(v)


def _variable(name: str, node: yaml.Node, where: str, output: bool) -> Variable:
    fields = dict(_mapping(node, where, f'variable {name!r}'))
    allowed = {'universe', 'sets', 'unit', 'fallback'} if output else {'universe', 'sets', 'unit'}
    for key in fields:
        if key not in allowed:
            raise _err(node, where, f'variable {name!r}: unknown key {key!r}')
    if 'universe' not in fields or 'sets' not in fields:
        raise _err(node, where, f'variable {name!r} needs "universe" and "sets"')
    u = fields['universe']
    if not isinstance(u, yaml.SequenceNode) or len(u.value) != 3:
        raise _err(u, where, f'variable {name!r}: universe must be [lo, hi, points]')
    lo = _number(u.value[0], where, 'universe lo')
    hi = _number(u.value[1], where, 'universe hi')
    pts = _value(u.value[2])
    if not isinstance(pts, int) or isinstance(pts, bool):
        raise _err(u, where, f'variable {name!r}: universe points must be an integer')
    sets: dict[str, MembershipFunction] = {}
    for term, snode in _mapping(fields['sets'], where, f'sets of {name!r}'):
        if not isinstance(snode, yaml.SequenceNode) or not snode.value:
            raise _err(snode, where, f'set {term!r}: expected [kind, p1, p2, ...]')
        kind = str(_value(snode.value[0]))
        params = tuple(_number(p, where, f'parameter of set {term!r}') for p in snode.value[1:])
        mf = MembershipFunction(kind, params)
        why = mf.problem()
        if why is not None:
            raise _err(snode, where, f'set {term!r} of {name!r}: {why}')
        sets[term] = mf
    fallback = _number(fields['fallback'], where, 'fallback') if 'fallback' in fields else None
    unit = str(_value(fields['unit'])) if 'unit' in fields else ''
    var = Variable(name, lo, hi, pts, sets, unit, fallback)
    why = _variable_problem(var)
    if why is not None:
        raise _err(node, where, why)
    return var


def loads_rulebase(text: str, where: str = '<string>') -> RuleBase:
    """Parse a rule base from YAML text; every error names ``where`` and the line."""
    try:
        root = yaml.compose(text, Loader=_LOADER)
    except yaml.YAMLError as err:
        msg = f'{where}: not valid YAML: {err}'
        raise RuleBaseError(msg) from None
    if root is None:
        msg = f'{where}: empty rule base file'
        raise RuleBaseError(msg)
    top = dict(_mapping(root, where, 'the rule base'))
    for key in top:
        if key not in ('name', 'description', 'options', 'inputs', 'outputs', 'rules'):
            raise _err(root, where, f'unknown top-level key {key!r}')
    for key in ('name', 'inputs', 'outputs', 'rules'):
        if key not in top:
            raise _err(root, where, f'missing top-level key {key!r}')
    opts: dict[str, str] = {}
    names = {'and': 'and_method', 'or': 'or_method'}
    if 'options' in top:
        for key, vnode in _mapping(top['options'], where, 'options'):
            field = names.get(key, key)
            if field not in {f.name for f in dataclasses.fields(Options)}:
                raise _err(vnode, where, f'unknown option {key!r}')
            opts[field] = str(_value(vnode))
    options = Options(**opts)
    why = _options_problem(options)
    if why is not None:
        raise _err(top['options'], where, why)
    inputs = tuple(
        _variable(n, v, where, False) for n, v in _mapping(top['inputs'], where, 'inputs')
    )
    outputs = tuple(
        _variable(n, v, where, True) for n, v in _mapping(top['outputs'], where, 'outputs')
    )
    rnode = top['rules']
    if not isinstance(rnode, yaml.SequenceNode):
        raise _err(rnode, where, 'rules must be a list of "if ... then ..." strings')
    partial = RuleBase(str(_value(top['name'])), inputs, outputs, (), options)
    rules = []
    for item in rnode.value:
        text_rule = _value(item)
        if not isinstance(text_rule, str):
            raise _err(item, where, f'a rule must be a string, got {text_rule!r}')
        try:
            rule = parse_rule(text_rule)
        except RuleBaseError as err:
            raise _err(item, where, str(err)) from None
        why = _rule_problem(partial, rule)
        if why is not None:
            raise _err(item, where, why)
        rules.append(rule)
    desc = str(_value(top['description'])) if 'description' in top else ''
    rb = dataclasses.replace(partial, rules=tuple(rules), description=desc)
    try:
        return check_rulebase(rb)
    except RuleBaseError as err:
        msg = f'{where}: {err}'
        raise RuleBaseError(msg) from None


def load_rulebase(path: str | Path) -> RuleBase:
    """Load a YAML rule base, or a ``.fis`` file by its suffix."""
    p = Path(path)
    try:
        text = p.read_text(encoding='utf-8')
    except OSError as err:
        msg = f'cannot read rule base {p}: {err.strerror}'
        raise RuleBaseError(msg) from None
    except UnicodeDecodeError:
        msg = f'cannot read rule base {p}: not a UTF-8 text file'
        raise RuleBaseError(msg) from None
    if p.suffix.lower() == '.fis':
        from agv_fuzzy.fis import loads_fis

        return loads_fis(text, str(p))
    return loads_rulebase(text, str(p))


def _var_dict(v: Variable) -> dict[str, Any]:
    d: dict[str, Any] = {'universe': [v.lo, v.hi, v.points]}
    if v.unit:
        d['unit'] = v.unit
    if v.fallback is not None:
        d['fallback'] = v.fallback
    d['sets'] = {t: [mf.kind, *mf.params] for t, mf in v.sets.items()}
    return d


def dump_rulebase(rb: RuleBase) -> str:
    """YAML text that ``loads_rulebase`` reads back to an equal rule base."""
    o = rb.options
    data: dict[str, Any] = {'name': rb.name}
    if rb.description:
        data['description'] = rb.description
    data['options'] = {
        'and': o.and_method,
        'or': o.or_method,
        'implication': o.implication,
        'aggregation': o.aggregation,
        'defuzzification': o.defuzzification,
    }
    data['inputs'] = {v.name: _var_dict(v) for v in rb.inputs}
    data['outputs'] = {v.name: _var_dict(v) for v in rb.outputs}
    data['rules'] = [format_rule(r) for r in rb.rules]
    return yaml.safe_dump(data, sort_keys=False, default_flow_style=None, width=100)


def save_rulebase(rb: RuleBase, path: str | Path) -> None:
    """Write YAML, or ``.fis`` by the suffix."""
    p = Path(path)
    if p.suffix.lower() == '.fis':
        from agv_fuzzy.fis import dumps_fis

        text = dumps_fis(rb)
    else:
        text = dump_rulebase(rb)
    try:
        p.write_text(text, encoding='utf-8')
    except OSError as err:
        msg = f'cannot write {p}: {err.strerror}'
        raise RuleBaseError(msg) from None
