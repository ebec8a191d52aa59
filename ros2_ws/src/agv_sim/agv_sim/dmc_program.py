"""The part of the Galil DMC language that programs are written in: expressions, variables,
labels and the control flow of a downloaded program, without the motion commands themselves.

The simulated controller (``galil_sim``) runs the driver's watchdog with it, so the subset is what
that program needs, with Galil's semantics:

- a program is downloaded with ``DL``, one line per command line, and ends at a ``\\``; labels are
  ``#NAME`` (a letter then up to six letters or digits) at the start of a line;
- ``XQ #LABEL,n`` starts thread n (0-7) at a label, ``HX`` / ``HX n`` halts threads;
- in a program: ``IF (cond)`` ... ``ELSE`` ... ``ENDIF`` (nested), ``JP #LABEL`` and
  ``JP #LABEL,cond``, ``WT ms``, ``EN``; any other line runs as a command, ``;`` separating several;
- variables (a lowercase letter then up to seven letters or digits) are assigned ``name=expr`` from
  a program or from the host, and read by ``MG name``;
- an expression holds numbers, variables, the operands ``TIME`` (servo samples since power-on,
  1 ms each at TM 1000) and ``_BGx _TPx _TVx _TEx _JGx _SCx`` (x an axis), the operators
  ``+ - * / & | < > = <= >= <>`` and parentheses. As in Galil, operators have no precedence: they
  apply left to right, and only parentheses group. Comparisons give 1 or 0; ``&`` and ``|`` are
  bitwise on the integer parts.

An error inside a program stops its thread, as Galil's does; the code is kept for ``TC1``.
"""

from __future__ import annotations

import functools
import math
import re
from collections.abc import Callable
from dataclasses import dataclass

__all__ = ['DmcError', 'Program', 'Thread', 'evaluate', 'parse_program']

THREADS = 8
LABEL = re.compile(r'#([A-Za-z][A-Za-z0-9]{0,6})')
VARIABLE = re.compile(r'[a-z][A-Za-z0-9]{0,7}')
_TOKEN = re.compile(r'\s*(?:(\d+\.?\d*|\.\d+)|(_?[A-Za-z][A-Za-z0-9]*)|(<=|>=|<>|[-+*/&|<>=()]))')


class DmcError(Exception):
    """A command or program line the controller rejects; ``code`` is what TC1 reports."""

    def __init__(self, code: int) -> None:
        super().__init__(code)
        self.code = code


@functools.lru_cache(maxsize=256)
def _tokens(text: str) -> tuple[tuple[str, str], ...]:
    out: list[tuple[str, str]] = []
    pos, text = 0, text.rstrip()
    while pos < len(text):
        m = _TOKEN.match(text, pos)
        if m is None or m.end() == pos:
            raise DmcError(4)  # operand error
        number, name, op = m.groups()
        out.append(('n', number) if number else ('v', name) if name else ('o', op))
        pos = m.end()
    return tuple(out)


_BINARY: dict[str, Callable[[float, float], float]] = {
    '+': lambda a, b: a + b,
    '-': lambda a, b: a - b,
    '*': lambda a, b: a * b,
    '/': lambda a, b: a / b if b else math.copysign(2147483647.0, a),
    '&': lambda a, b: float(int(a) & int(b)),
    '|': lambda a, b: float(int(a) | int(b)),
    '<': lambda a, b: float(a < b),
    '>': lambda a, b: float(a > b),
    '=': lambda a, b: float(a == b),
    '<=': lambda a, b: float(a <= b),
    '>=': lambda a, b: float(a >= b),
    '<>': lambda a, b: float(a != b),
}


def evaluate(text: str, operand: Callable[[str], float]) -> float:
    """The value of a DMC expression; ``operand(name)`` reads a variable or an operand."""
    tokens = _tokens(text)
    value, pos = _expression(tokens, 0, operand)
    if pos != len(tokens):
        raise DmcError(4)
    return value


def _expression(
    tokens: tuple[tuple[str, str], ...], pos: int, operand: Callable[[str], float]
) -> tuple[float, int]:
    value, pos = _term(tokens, pos, operand)
    while pos < len(tokens) and tokens[pos][0] == 'o' and tokens[pos][1] in _BINARY:
        op = tokens[pos][1]
        rhs, pos = _term(tokens, pos + 1, operand)
        value = _BINARY[op](value, rhs)
    return value, pos


def _term(
    tokens: tuple[tuple[str, str], ...], pos: int, operand: Callable[[str], float]
) -> tuple[float, int]:
    if pos >= len(tokens):
        raise DmcError(4)
    kind, text = tokens[pos]
    if kind == 'n':
        return float(text), pos + 1
    if kind == 'v':
        return operand(text), pos + 1
    if text == '-':
        value, pos = _term(tokens, pos + 1, operand)
        return -value, pos
    if text == '(':
        value, pos = _expression(tokens, pos + 1, operand)
        if pos >= len(tokens) or tokens[pos] != ('o', ')'):
            raise DmcError(4)
        return value, pos + 1
    raise DmcError(4)


@dataclass(frozen=True)
class Line:
    kind: str  # 'label', 'if', 'else', 'endif', 'jp', 'wt', 'en' or 'cmd'
    arg: str = ''  # the condition, the wait, the command text
    target: int = -1  # where control goes: past the matching ELSE/ENDIF, or a label's line


@dataclass(frozen=True)
class Program:
    lines: tuple[Line, ...]
    labels: dict[str, int]


def parse_program(text_lines: list[str]) -> Program:
    """Check a downloaded program and resolve its labels and IF/ELSE/ENDIF nesting."""
    raw: list[tuple[str, str]] = []
    labels: dict[str, int] = {}
    for text in text_lines:
        text = text.strip()
        label = LABEL.match(text)
        if text.startswith('#'):
            if label is None or label.group(1) in labels:
                raise DmcError(11)  # invalid label
            labels[label.group(1)] = len(raw)
            raw.append(('label', label.group(1)))
            rest = text[label.end() :].lstrip(';').strip()
            if rest:
                raw.append(_classify(rest))
            continue
        raw.append(_classify(text))
    lines: list[Line] = []
    stack: list[int] = []
    targets: dict[int, int] = {}
    for i, (kind, _arg) in enumerate(raw):
        if kind == 'if':
            stack.append(i)
        elif kind == 'else':
            if not stack or raw[stack[-1]][0] != 'if':
                raise DmcError(1)
            targets[stack.pop()] = i + 1
            stack.append(i)
        elif kind == 'endif':
            if not stack:
                raise DmcError(1)
            targets[stack.pop()] = i + 1
    if stack:
        raise DmcError(1)
    for i, (kind, arg) in enumerate(raw):
        target = targets.get(i, -1)
        if kind == 'jp':
            name = LABEL.match(arg)
            if name is None or name.group(1) not in labels:
                raise DmcError(10)  # undefined label
            target = labels[name.group(1)]
        lines.append(Line(kind, arg, target))
    return Program(tuple(lines), labels)


def _classify(text: str) -> tuple[str, str]:
    if text.startswith('ENDIF'):
        return 'endif', ''
    if text.startswith('ELSE'):
        return 'else', ''
    if text.startswith('IF') and (len(text) == 2 or not text[2].isalnum()):
        return 'if', text[2:].strip()
    op = text[:2]
    if op in ('JP', 'WT', 'EN') and (len(text) == 2 or not text[2].isalnum()):
        return op.lower(), text[2:].strip()
    return 'cmd', text


@dataclass
class Thread:
    pc: int  # index of the next line
    wake_ms: float = -math.inf  # a WT holds the thread until TIME reaches this


def split_jump(arg: str) -> tuple[str, str]:
    """``'#A,(x>1)'`` -> ``('#A', '(x>1)')``; the condition is '' when there is none."""
    label, _, cond = arg.partition(',')
    return label.strip(), cond.strip()
