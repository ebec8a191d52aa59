"""A simulated two-axis Galil DMC controller: the command interpreter and each axis's servo loop.

It answers the subset of the DMC language the driver uses (docs/architecture.md) with Galil's reply
framing and error codes, downloads and runs programs in threads (``dmc_program``: the driver's
watchdog is one), and runs, every servo sample (TM, 1 ms), the program threads, the jog profiler
(JG at AC/DC) and the DMC-2x00 digital filter on the encoder error e = reference - position
[counts]:

    u = (4 KP e + 4 KD (e - e_prev) + KI/2 sum(e)) * 10/32768 [V],   |u| <= TL,  |KI term| <= IL

Axis A is the left wheel, B the right. Time is only what ``servo()`` calls add up to, so the
controller is deterministic and runs as fast as its caller.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

from agv_sim.dmc_program import (
    THREADS,
    VARIABLE,
    DmcError,
    Program,
    Thread,
    evaluate,
    parse_program,
    split_jump,
)

__all__ = ['AXES', 'Axis', 'GalilController']

AXES = 'AB'
DAC_V_PER_COUNT = 10.0 / 32768.0
_ERRORS = {
    1: 'Unrecognized command',
    2: 'Command only valid from program',
    4: 'Operand error',
    6: 'Number out of range',
    9: 'Variable error',
    10: 'Empty program line or undefined label',
    11: 'Invalid label or line number',
    17: 'ED, BN and DL not valid while program running',
    20: 'Begin not valid with motor off',
    22: 'Begin not valid while running',
    101: 'Axis letter not valid',
}
_ASSIGN = {
    'KP': ('kp', 0.0, 1023.875),
    'KI': ('ki', 0.0, 255.999),
    'KD': ('kd', 0.0, 4095.875),
    'AC': ('ac', 1024.0, 1.07e9),
    'DC': ('dc', 1024.0, 1.07e9),
    'TL': ('tl', 0.0, 9.998),
    'IL': ('il', 0.0, 9.998),
    'JG': ('jg', -2.2e7, 2.2e7),
}
_CMD = re.compile(r'^\s*([A-Z]{2})(?:([A-H])=)?\s*(.*?)\s*$')
_ASSIGN_VAR = re.compile(r'^\s*([a-z][A-Za-z0-9]{0,7})\s*=(.*)$')
_OPERAND = re.compile(r'_(BG|TP|TV|TE|JG|SC)([A-H])')
_PROGRAM_ONLY = ('IF', 'EL', 'EN', 'JP', 'WT')
_LINES_PER_SAMPLE = 16  # a thread runs at most this many lines per servo sample


@dataclass
class Axis:
    kp: float = 6.0
    ki: float = 0.0
    kd: float = 64.0
    ac: float = 256_000.0  # [counts/s^2]
    dc: float = 256_000.0
    tl: float = 9.998  # [V]
    il: float = 9.998  # [V]
    jg: float = 0.0  # commanded jog speed [counts/s]
    servo_on: bool = False
    moving: bool = False
    stopping: bool = False
    ref: float = 0.0  # profiled reference position [counts]
    ref_v: float = 0.0  # profiled reference velocity [counts/s]
    position: int = 0  # encoder [counts]
    integral: float = 0.0
    prev_error: float = 0.0
    output_v: float = 0.0
    velocity: float = 0.0  # filtered measured velocity [counts/s]

    def servo(self, position: int, dt: float) -> float:
        """One servo sample: advance the profile, run the filter, return the output voltage."""
        self.velocity += ((position - self.position) / dt - self.velocity) * min(1.0, dt / 0.016)
        self.position = position
        if self.moving:
            target = 0.0 if self.stopping else self.jg
            speeding_up = abs(target) > abs(self.ref_v) and target * self.ref_v >= 0.0
            rate = (self.ac if speeding_up else self.dc) * dt
            self.ref_v += max(-rate, min(rate, target - self.ref_v))
            self.ref += self.ref_v * dt
            if self.stopping and self.ref_v == 0.0:
                self.moving = self.stopping = False
        if not self.servo_on:
            self.ref, self.integral, self.prev_error, self.output_v = float(position), 0.0, 0.0, 0.0
            return 0.0
        e = self.ref - position
        ilim = self.il / DAC_V_PER_COUNT
        if self.ki > 0.0:
            self.integral = max(-ilim, min(ilim, self.integral + 0.5 * self.ki * e))
        u = 4.0 * self.kp * e + 4.0 * self.kd * (e - self.prev_error) + self.integral
        self.prev_error = e
        self.output_v = max(-self.tl, min(self.tl, u * DAC_V_PER_COUNT))
        return self.output_v


class GalilController:
    """The command interpreter over two Axis objects; ``execute`` takes one line, returns bytes."""

    def __init__(self) -> None:
        self.axes = {a: Axis() for a in AXES}
        self.last_error = 0
        self.commands = 0
        self.time_ms = 0.0  # TIME: servo samples since power-on, in ms
        self.variables: dict[str, float] = {}
        self.program = Program((), {})
        self.threads: dict[int, Thread] = {}
        self.program_errors = 0
        self._download: list[str] | None = None  # program lines while a DL is open

    # -- servo ------------------------------------------------------------------------------
    def servo(self, positions: tuple[int, int], dt: float) -> tuple[float, float]:
        """One servo sample: the program threads, then each axis's profiler and filter."""
        self.time_ms += dt * 1000.0
        if self.threads:
            self._run_threads()
        a, b = self.axes['A'], self.axes['B']
        return a.servo(positions[0], dt), b.servo(positions[1], dt)

    # -- language ---------------------------------------------------------------------------
    def execute(self, line: str) -> bytes:
        """Run one line (commands separated by ';'); the reply bytes for each, in order.

        While a download (``DL``) is open, lines are program text and get no reply until the
        ``\\`` that ends it, which is answered ``:`` (or ``?`` for a program that does not parse).
        """
        if self._download is not None:
            return self._download_line(line)
        out = bytearray()
        for cmd in line.split(';'):
            if not cmd.strip():
                continue
            self.commands += 1
            try:
                data = self._run(cmd)
            except DmcError as rej:
                self.last_error = rej.code
                out += b'?'
                continue
            if self._download is not None:
                break  # DL: what follows is program text, answered once at its end
            out += (data.encode() + b'\r\n:') if data is not None else b':'
        return bytes(out)

    def _axes(self, arg: str) -> str:
        arg = arg.replace(' ', '')
        if not arg:
            return AXES
        if not set(arg) <= set(AXES):
            raise DmcError(101)
        return arg

    def _download_line(self, line: str) -> bytes:
        assert self._download is not None
        text, end, _ = line.partition('\\')
        if text.strip():
            self._download.append(text)
        if not end:
            return b''
        lines, self._download = self._download, None
        try:
            self.program = parse_program(lines)
        except DmcError as err:
            self.program = Program((), {})
            self.last_error = err.code
            return b'?'
        return b':'

    def _run(self, cmd: str, in_program: bool = False) -> str | None:
        var = _ASSIGN_VAR.match(cmd)
        if var is not None:
            self.variables[var.group(1)] = self._eval(var.group(2))
            return None
        m = _CMD.match(cmd)
        if m is None:
            raise DmcError(1)
        op, axis, arg = m.groups()
        if op in _ASSIGN:
            return self._assign(op, axis, arg)
        if axis is not None:
            raise DmcError(1)
        if op == 'DL':
            if self.threads:
                raise DmcError(17)
            self._download = []
            return None
        if op == 'XQ':
            label, _, thread = arg.partition(',')
            name = label.strip().lstrip('#')
            n = int(self._eval(thread)) if thread.strip() else 0
            if not 0 <= n < THREADS:
                raise DmcError(6)
            if name not in self.program.labels:
                raise DmcError(10)
            self.threads[n] = Thread(self.program.labels[name])
            return None
        if op == 'HX':
            if arg.strip():
                self.threads.pop(int(self._eval(arg)), None)
            else:
                self.threads.clear()
            return None
        if op in _PROGRAM_ONLY and not in_program:
            raise DmcError(2)
        if op == 'TC':
            code = self.last_error
            if arg == '1':
                return f'{code} {_ERRORS.get(code, "")}'.rstrip() if code else '0'
            return str(code)
        if op in ('SH', 'MO'):
            for a in self._axes(arg):
                ax = self.axes[a]
                ax.servo_on = op == 'SH'
                ax.ref, ax.integral, ax.prev_error = float(ax.position), 0.0, 0.0
                if op == 'MO':
                    ax.moving = ax.stopping = False
                    ax.ref_v = 0.0
            return None
        if op == 'BG':
            sel = self._axes(arg)
            if any(not self.axes[a].servo_on for a in sel):
                raise DmcError(20)
            if any(self.axes[a].moving for a in sel):
                raise DmcError(22)
            for a in sel:
                self.axes[a].moving, self.axes[a].stopping = True, False
            return None
        if op == 'ST':
            for a in self._axes(arg):
                if self.axes[a].moving:
                    self.axes[a].stopping = True
            return None
        if op in ('TP', 'TV', 'TE', 'TT'):
            sel = self._axes(arg)
            vals = {
                'TP': lambda ax: ax.position,
                'TV': lambda ax: round(ax.velocity),
                'TE': lambda ax: round(ax.ref - ax.position),
                'TT': lambda ax: round(ax.output_v, 4),
            }[op]
            return ', '.join(f'{vals(self.axes[a])}' for a in sel)
        if op == 'MG':
            return self._message(arg)
        raise DmcError(1)

    def _assign(self, op: str, axis: str | None, arg: str) -> str | None:
        attr, lo, hi = _ASSIGN[op]
        if axis is not None:
            if axis not in AXES:
                raise DmcError(101)
            fields = {axis: arg}
        else:
            parts = [p.strip() for p in arg.split(',')] if arg else []
            if len(parts) > len(AXES):
                raise DmcError(6)
            fields = dict(zip(AXES, parts, strict=False))
        answers = []
        for a, text in fields.items():
            if text == '':
                continue
            if text == '?':
                answers.append(f'{getattr(self.axes[a], attr):.4f}'.rstrip('0').rstrip('.'))
                continue
            value = self._eval(text)  # a number, or an expression such as a variable
            if not (math.isfinite(value) and lo <= value <= hi):
                raise DmcError(6)
            setattr(self.axes[a], attr, value)
        return ', '.join(answers) if answers else None

    def _message(self, arg: str) -> str:
        value = self._eval(arg)
        return f' {int(value)}' if value.is_integer() else f' {value:.4f}'

    def _eval(self, text: str) -> float:
        return evaluate(text, self._operand)

    def _operand(self, name: str) -> float:
        """A variable, ``TIME`` or an axis operand (``_BGA`` ...) as an expression reads it."""
        if name == 'TIME':
            return float(math.floor(self.time_ms))
        m = _OPERAND.fullmatch(name)
        if m is not None:
            if m.group(2) not in self.axes:
                raise DmcError(101)
            ax = self.axes[m.group(2)]
            return float(
                {
                    'BG': int(ax.moving),
                    'TP': ax.position,
                    'TV': round(ax.velocity),
                    'TE': round(ax.ref - ax.position),
                    'JG': ax.jg,
                    'SC': 0 if ax.moving else 1,
                }[m.group(1)]
            )
        if VARIABLE.fullmatch(name) and name in self.variables:
            return self.variables[name]
        raise DmcError(9)

    # -- programs ---------------------------------------------------------------------------
    def _run_threads(self) -> None:
        for n in sorted(self.threads):
            thread = self.threads[n]
            if thread.wake_ms > self.time_ms:
                continue
            try:
                self._step_thread(n, thread)
            except DmcError as err:  # Galil stops the thread at an error line
                self.last_error = err.code
                self.program_errors += 1
                self.threads.pop(n, None)

    def _step_thread(self, n: int, thread: Thread) -> None:
        lines = self.program.lines
        for _ in range(_LINES_PER_SAMPLE):
            if thread.pc >= len(lines):
                self.threads.pop(n, None)
                return
            line = lines[thread.pc]
            thread.pc += 1
            kind = line.kind
            if kind == 'cmd':
                for cmd in line.arg.split(';'):
                    if cmd.strip():
                        self.commands += 1
                        self._run(cmd, in_program=True)
            elif kind == 'if':
                if not self._eval(line.arg):
                    thread.pc = line.target  # past the matching ELSE or ENDIF
            elif kind == 'else':
                thread.pc = line.target  # the IF branch ran: skip the ELSE branch
            elif kind == 'jp':
                _, cond = split_jump(line.arg)
                if not cond or self._eval(cond):
                    thread.pc = line.target
            elif kind == 'wt':
                thread.wake_ms = self.time_ms + self._eval(line.arg)
                return
            elif kind == 'en':
                self.threads.pop(n, None)
                return
