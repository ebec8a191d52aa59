"""MATLAB Fuzzy Logic Toolbox ``.fis`` import and export (the paper built its controller there).

The text format has ``[System]``, ``[InputN]``, ``[OutputN]`` and ``[Rules]`` sections of
``Key=value`` lines; rules are rows of set indices (0 = don't care, negative = NOT), then
``(weight) : connective`` (1 = AND, 2 = OR). A ``.fis`` file carries no sampling resolution, so
the writer adds a ``NumPoints=`` key per variable (and ``Unit=``, ``Fallback=`` where set; keys the
toolbox does not define) and the reader falls back to ``default_points`` without it. Only Mamdani
systems are read.
"""

from __future__ import annotations

import re

from agv_fuzzy.errors import FisError, RuleBaseError
from agv_fuzzy.rulebase import (
    Clause,
    MembershipFunction,
    Options,
    Rule,
    RuleBase,
    Variable,
    check_rulebase,
)

__all__ = ['dumps_fis', 'loads_fis']

_MF_LINE = re.compile(r"^'([^']*)'\s*:\s*'([^']*)'\s*,\s*\[([^\]]*)\]$")
_RULE_LINE = re.compile(r'^([-\d\s.]+),([-\d\s.]+)\(\s*([\d.eE+-]+)\s*\)\s*:\s*([12])$')


def _fmt(v: float) -> str:
    return repr(float(v)) if v != int(v) else str(int(v))


def dumps_fis(rb: RuleBase) -> str:
    """The rule base as ``.fis`` text (Mamdani, version 2.0)."""
    o = rb.options
    out = [
        '[System]',
        f"Name='{rb.name}'",
        "Type='mamdani'",
        'Version=2.0',
        f'NumInputs={len(rb.inputs)}',
        f'NumOutputs={len(rb.outputs)}',
        f'NumRules={len(rb.rules)}',
        f"AndMethod='{o.and_method}'",
        f"OrMethod='{o.or_method}'",
        f"ImpMethod='{o.implication}'",
        f"AggMethod='{o.aggregation}'",
        f"DefuzzMethod='{o.defuzzification}'",
    ]
    for section, variables in (('Input', rb.inputs), ('Output', rb.outputs)):
        for n, v in enumerate(variables, 1):
            out += ['', f'[{section}{n}]', f"Name='{v.name}'", f'Range=[{_fmt(v.lo)} {_fmt(v.hi)}]']
            out += [f'NumMFs={len(v.sets)}', f'NumPoints={v.points}']
            if v.unit:
                out.append(f"Unit='{v.unit}'")
            if v.fallback is not None:
                out.append(f'Fallback={_fmt(v.fallback)}')
            for k, (term, mf) in enumerate(v.sets.items(), 1):
                params = ' '.join(_fmt(p) for p in mf.params)
                out.append(f"MF{k}='{term}':'{mf.kind}',[{params}]")
    out += ['', '[Rules]']
    for r in rb.rules:
        ins = []
        for v in rb.inputs:
            idx = 0
            for c in r.antecedent:
                if c.variable == v.name:
                    idx = (list(v.sets).index(c.term) + 1) * (-1 if c.negated else 1)
            ins.append(str(idx))
        outs = []
        for v in rb.outputs:
            idx = 0
            for var, term in r.consequent:
                if var == v.name:
                    idx = list(v.sets).index(term) + 1
            outs.append(str(idx))
        conn = 1 if r.connective == 'and' else 2
        out.append(f'{" ".join(ins)}, {" ".join(outs)} ({_fmt(r.weight)}) : {conn}')
    return '\n'.join(out) + '\n'


def _unquote(value: str, where: str) -> str:
    v = value.strip()
    if len(v) < 2 or v[0] != "'" or v[-1] != "'":
        msg = f'{where}: expected a quoted string, got {value!r}'
        raise FisError(msg)
    return v[1:-1]


def _int(value: str, where: str) -> int:
    try:
        return int(value.strip())
    except ValueError:
        msg = f'{where}: expected an integer, got {value!r}'
        raise FisError(msg) from None


def _floats(text: str, where: str) -> list[float]:
    try:
        return [float(t) for t in text.replace(',', ' ').split()]
    except ValueError:
        msg = f'{where}: expected numbers, got {text!r}'
        raise FisError(msg) from None


def loads_fis(text: str, where: str = '<fis>', default_points: int = 201) -> RuleBase:
    """Parse ``.fis`` text; every error names ``where`` and the line number."""
    sections: list[tuple[str, int, list[tuple[int, str]]]] = []
    for n, raw in enumerate(text.splitlines(), 1):
        line = raw.strip()
        if not line or line.startswith(('%', '#')):
            continue
        if line.startswith('[') and line.endswith(']'):
            sections.append((line[1:-1], n, []))
        elif not sections:
            msg = f'{where}:{n}: text before the first [section]'
            raise FisError(msg)
        else:
            sections[-1][2].append((n, line))
    by_name = {s[0]: s for s in sections}
    if 'System' not in by_name:
        msg = f'{where}: no [System] section'
        raise FisError(msg)

    def keys(sec: tuple[str, int, list[tuple[int, str]]]) -> dict[str, tuple[int, str]]:
        out: dict[str, tuple[int, str]] = {}
        for n, line in sec[2]:
            if '=' not in line:
                msg = f'{where}:{n}: expected Key=value, got {line!r}'
                raise FisError(msg)
            k, v = line.split('=', 1)
            out[k.strip()] = (n, v.strip())
        return out

    system = keys(by_name['System'])
    sline = by_name['System'][1]

    def get(d: dict[str, tuple[int, str]], key: str, line: int) -> tuple[int, str]:
        if key not in d:
            msg = f'{where}:{line}: missing {key}='
            raise FisError(msg)
        return d[key]

    n_, kind = get(system, 'Type', sline)
    if _unquote(kind, f'{where}:{n_}').lower() != 'mamdani':
        msg = f'{where}:{n_}: only Mamdani systems are supported, got {kind}'
        raise FisError(msg)
    name = _unquote(get(system, 'Name', sline)[1], f'{where}:{sline}')
    counts = {}
    for key in ('NumInputs', 'NumOutputs', 'NumRules'):
        n_, v = get(system, key, sline)
        counts[key] = _int(v, f'{where}:{n_}')
    opts = {}
    for key, field in (
        ('AndMethod', 'and_method'),
        ('OrMethod', 'or_method'),
        ('ImpMethod', 'implication'),
        ('AggMethod', 'aggregation'),
        ('DefuzzMethod', 'defuzzification'),
    ):
        if key in system:
            n_, v = system[key]
            opts[field] = _unquote(v, f'{where}:{n_}')
    options = Options(**opts)

    def variable(section: str, output: bool) -> Variable:
        if section not in by_name:
            msg = f'{where}: missing [{section}] section'
            raise FisError(msg)
        sec = by_name[section]
        d = keys(sec)
        vname = _unquote(get(d, 'Name', sec[1])[1], f'{where}:{sec[1]}')
        n_, rng = get(d, 'Range', sec[1])
        bounds = _floats(rng.strip('[]'), f'{where}:{n_}')
        if len(bounds) != 2:
            msg = f'{where}:{n_}: Range needs two numbers, got {rng}'
            raise FisError(msg)
        n_, nm = get(d, 'NumMFs', sec[1])
        num = _int(nm, f'{where}:{n_}')
        points = default_points
        if 'NumPoints' in d:
            points = _int(d['NumPoints'][1], f'{where}:{d["NumPoints"][0]}')
        sets: dict[str, MembershipFunction] = {}
        for k in range(1, num + 1):
            n_, mline = get(d, f'MF{k}', sec[1])
            m = _MF_LINE.match(mline)
            if m is None:
                msg = f"{where}:{n_}: expected MF{k}='name':'kind',[params], got {mline!r}"
                raise FisError(msg)
            mf = MembershipFunction(m.group(2), tuple(_floats(m.group(3), f'{where}:{n_}')))
            why = mf.problem()
            if why is not None:
                msg = f'{where}:{n_}: {why}'
                raise FisError(msg)
            if m.group(1) in sets:
                msg = f'{where}:{n_}: duplicate set name {m.group(1)!r}'
                raise FisError(msg)
            sets[m.group(1)] = mf
        unit = _unquote(d['Unit'][1], f'{where}:{d["Unit"][0]}') if 'Unit' in d else ''
        fallback = None
        if output and 'Fallback' in d:
            fb = _floats(d['Fallback'][1], f'{where}:{d["Fallback"][0]}')
            if len(fb) != 1:
                msg = f'{where}:{d["Fallback"][0]}: Fallback needs one number'
                raise FisError(msg)
            fallback = fb[0]
        return Variable(vname, bounds[0], bounds[1], points, sets, unit, fallback)

    inputs = tuple(variable(f'Input{i}', False) for i in range(1, counts['NumInputs'] + 1))
    outputs = tuple(variable(f'Output{i}', True) for i in range(1, counts['NumOutputs'] + 1))
    rules: list[Rule] = []
    rsec = by_name.get('Rules', ('Rules', 0, []))
    for n_, line in rsec[2]:
        m = _RULE_LINE.match(line)
        if m is None:
            msg = f'{where}:{n_}: expected "in.. , out.. (weight) : 1|2", got {line!r}'
            raise FisError(msg)
        ins = [round(v) for v in _floats(m.group(1), f'{where}:{n_}')]
        outs = [round(v) for v in _floats(m.group(2), f'{where}:{n_}')]
        if len(ins) != len(inputs) or len(outs) != len(outputs):
            msg = f'{where}:{n_}: rule needs {len(inputs)} input and {len(outputs)} output indices'
            raise FisError(msg)
        clauses = []
        for var, idx in zip(inputs, ins, strict=True):
            if idx == 0:
                continue
            if abs(idx) > len(var.sets):
                msg = f'{where}:{n_}: input {var.name!r} has no set number {abs(idx)}'
                raise FisError(msg)
            clauses.append(Clause(var.name, list(var.sets)[abs(idx) - 1], idx < 0))
        cons = []
        for var, idx in zip(outputs, outs, strict=True):
            if idx == 0:
                continue
            if not 0 < idx <= len(var.sets):
                msg = f'{where}:{n_}: output {var.name!r} has no set number {idx}'
                raise FisError(msg)
            cons.append((var.name, list(var.sets)[idx - 1]))
        conn = 'and' if m.group(4) == '1' else 'or'
        rules.append(Rule(tuple(clauses), tuple(cons), conn, float(m.group(3))))
    if len(rules) != counts['NumRules']:
        msg = f'{where}: NumRules={counts["NumRules"]} but {len(rules)} rule lines'
        raise FisError(msg)
    try:
        return check_rulebase(RuleBase(name, inputs, outputs, tuple(rules), options))
    except RuleBaseError as err:
        msg = f'{where}: {err}'
        raise FisError(msg) from None
