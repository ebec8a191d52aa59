"""The sonar driver's state, free of ROS and of the clock: time is passed in.

Frames from ``protocol.FrameParser`` become range measurements per named transducer: the
sequence counter drops repeated and out-of-order frames, the distance (or the time of flight,
with a temperature-compensated speed of sound) is checked against the ranger's limits, and the
REP-117 values stand for "no echo" (``+inf``) and "too close" (``-inf``). ``Link`` is the
connection's state machine: stall detection and an exponential reconnect backoff.
"""

from __future__ import annotations

import enum
import math
import re
from collections import Counter
from dataclasses import dataclass
from typing import Any, NamedTuple

from agv_common.backoff import Backoff
from agv_common.config import param
from agv_common.errors import ConfigError
from agv_sonar.layout import NAMES
from agv_sonar.protocol import N_TRANSDUCERS, Frame, FrameParser, Kind

__all__ = [
    'Level',
    'Link',
    'Measurement',
    'SequenceTracker',
    'SonarDriver',
    'SonarDriverConfig',
    'speed_of_sound',
]

_NAME = re.compile(r'[a-z][a-z0-9_]*')
_EPS_M = 1e-9  # a limit given in mm is inside the range despite binary rounding


def speed_of_sound(temperature_c: float) -> float:
    """c = 331.3 + 0.606 T [m/s], T in [degC] (the linearised dry-air law)."""
    return 331.3 + 0.606 * temperature_c


@dataclass(frozen=True)
class SonarDriverConfig:
    """Parameters of the ``sonar_driver`` node (defaults: config/sonar_driver.yaml)."""

    port_url: str = param(
        'socket://127.0.0.1:5760',
        'pyserial URL of the microcontroller: /dev/ttyUSB0, socket://host:port or loop://',
    )
    baud: int = param(
        9600, 'serial line rate [bit/s] (8N1); ignored by socket:// and loop://', 300, 921600
    )
    names: list[str] = param(
        NAMES,
        'transducer names, left to right; topics sonar/<name>, frames sonar_<name>_link',
    )
    ids: list[int] = param(
        [0, 1, 2, 3, 4, 5], 'microcontroller channel id of each name [0-5]', 0, N_TRANSDUCERS - 1
    )
    field_of_view_rad: float = param(0.5236, 'full beam cone angle [rad]', 0.01, 3.0)
    min_range_m: float = param(0.15, 'closest measurable distance [m]', 0.0, 5.0)
    max_range_m: float = param(10.7, 'farthest measurable distance [m]', 0.1, 50.0)
    temperature_c: float = param(
        20.0, 'air temperature for time-of-flight readings [degC]', -40.0, 60.0
    )
    poll_period_s: float = param(0.01, 'period of the non-blocking port read [s]', 0.001, 1.0)
    stale_after_s: float = param(1.0, 'a transducer older than this is stale [s]', 0.01, 60.0)
    stall_timeout_s: float = param(
        1.0, 'no byte for this long closes and reopens the port [s]', 0.05, 60.0
    )
    backoff_initial_s: float = param(0.1, 'first reconnect delay [s]', 0.001, 60.0)
    backoff_max_s: float = param(5.0, 'longest reconnect delay [s]', 0.001, 600.0)
    backoff_factor: float = param(2.0, 'reconnect delay growth per failure [1]', 1.0, 10.0)
    resync_after: int = param(
        4, 'consecutive out-of-order frames taken as a device restart [1]', 1, 255
    )
    diagnostics_period_s: float = param(1.0, 'period of /diagnostics [s]', 0.05, 60.0)

    def __post_init__(self) -> None:
        n = len(self.names)
        lists: dict[str, list[int]] = {'ids': self.ids}
        for key, values in lists.items():
            if len(values) != n:
                msg = f'SonarDriverConfig.{key} has {len(values)} entries, names has {n}'
                raise ConfigError(msg)
        if not 1 <= n <= N_TRANSDUCERS:
            msg = f'SonarDriverConfig.names: 1 to {N_TRANSDUCERS} transducers, got {n}'
            raise ConfigError(msg)
        if len(set(self.names)) != n or len(set(self.ids)) != n:
            msg = f'SonarDriverConfig: names {self.names} and ids {self.ids} must be unique'
            raise ConfigError(msg)
        for name in self.names:
            if not _NAME.fullmatch(name):
                msg = f'SonarDriverConfig.names: {name!r} is not a lower-case ROS name'
                raise ConfigError(msg)
        if self.min_range_m >= self.max_range_m:
            msg = 'SonarDriverConfig: min_range_m must be below max_range_m'
            raise ConfigError(msg)
        if self.backoff_initial_s > self.backoff_max_s:
            msg = 'SonarDriverConfig: backoff_initial_s must not exceed backoff_max_s'
            raise ConfigError(msg)


class Level(enum.IntEnum):
    """diagnostic_msgs/DiagnosticStatus levels."""

    OK = 0
    WARN = 1
    ERROR = 2
    STALE = 3


class Measurement(NamedTuple):
    """One range ready to publish."""

    name: str
    transducer_id: int
    range_m: float  # +inf no echo, -inf too close (REP-117)
    stamp_s: float  # receive time [s] on the caller's clock
    seq: int


class SequenceTracker:
    """Accepts a frame whose 8-bit counter moved forward by 1..127 steps.

    A repeat (step 0) or a step back (128..255) is rejected, unless ``resync_after`` rejects in a
    row say the device restarted its counter.
    """

    def __init__(self, resync_after: int) -> None:
        self._resync_after = resync_after
        self._last: int | None = None
        self._rejects = 0
        self.counters: Counter[str] = Counter()

    def accept(self, seq: int) -> bool:
        if self._last is None:
            self._last = seq
            return True
        step = (seq - self._last) % 256
        if 1 <= step <= 127:
            self.counters['seq_gaps'] += step - 1
            self._last = seq
            self._rejects = 0
            return True
        self.counters['repeated' if step == 0 else 'out_of_order'] += 1
        self._rejects += 1
        if self._rejects >= self._resync_after:
            self.counters['resyncs'] += 1
            self._last = seq
            self._rejects = 0
            return True
        return False

    def reset(self) -> None:
        self._last = None
        self._rejects = 0


class Link:
    """The port's connection state on the link clock (steady, or sim time for a simulated device):
    open, stalled, closed with backoff."""

    def __init__(self, cfg: SonarDriverConfig) -> None:
        self._stall_timeout = cfg.stall_timeout_s
        self.backoff = Backoff(cfg.backoff_initial_s, cfg.backoff_max_s, cfg.backoff_factor)
        self.is_open = False
        self.streaming = False  # a valid frame arrived since the port opened
        self.next_attempt_s = -math.inf
        self.last_rx_s = -math.inf
        self.last_error = ''
        self.counters: Counter[str] = Counter()

    def due(self, now_s: float) -> bool:
        """Whether to try opening the port now."""
        return not self.is_open and now_s >= self.next_attempt_s

    def opened(self, now_s: float) -> None:
        self.is_open = True
        self.streaming = False
        self.last_rx_s = now_s
        self.counters['connects'] += 1

    def received(self, now_s: float, n_bytes: int, frames_ok: bool) -> None:
        self.last_rx_s = now_s
        self.counters['bytes'] += n_bytes
        if frames_ok:  # only a working stream earns a fresh backoff
            self.streaming = True
            self.backoff.reset()

    def stalled(self, now_s: float) -> bool:
        """True once an open port has been silent for longer than the stall timeout."""
        return self.is_open and now_s - self.last_rx_s > self._stall_timeout

    def failed(self, now_s: float, reason: str) -> float:
        """Record a failed open, a closed port or a stall; return the delay before retrying."""
        self.is_open = False
        self.streaming = False
        self.last_error = reason
        self.counters['failures'] += 1
        delay = self.backoff.next_delay()
        self.next_attempt_s = now_s + delay
        return delay


class SonarDriver:
    """Turns the microcontroller's bytes into per-transducer measurements and keeps counters."""

    def __init__(self, cfg: SonarDriverConfig) -> None:
        self.cfg = cfg
        self.parser = FrameParser()
        self.sequence = SequenceTracker(cfg.resync_after)
        self.counters: Counter[str] = Counter()
        self._by_id = dict(zip(cfg.ids, cfg.names, strict=True))
        self.last: dict[str, Measurement] = {}
        self.received: Counter[str] = Counter()
        self._c = speed_of_sound(cfg.temperature_c)

    def on_bytes(self, data: bytes, now_s: float) -> list[Measurement]:
        """Parse a chunk read at ``now_s``; return the measurements it completed."""
        out: list[Measurement] = []
        for frame in self.parser.feed(data):
            out.extend(self._frame(frame, now_s))
        return out

    def reset_stream(self) -> None:
        """After a reconnect: drop the partial frame and restart sequence tracking."""
        self.parser.reset()
        self.sequence.reset()

    def _frame(self, frame: Frame, now_s: float) -> list[Measurement]:
        if not self.sequence.accept(frame.seq):
            return []
        out = []
        for r in frame.readings:
            name = self._by_id.get(r.transducer_id)
            if name is None:
                self.counters['unknown_id'] += 1
                continue
            if r.kind is Kind.NO_ECHO:
                range_m = math.inf
            elif r.kind is Kind.TOO_CLOSE:
                range_m = -math.inf
            else:
                if r.kind is Kind.DISTANCE:
                    range_m = r.value / 1000.0
                else:  # round-trip time of flight [us]
                    range_m = 0.5 * self._c * r.value * 1e-6
                if not self.cfg.min_range_m - _EPS_M <= range_m <= self.cfg.max_range_m + _EPS_M:
                    self.counters['out_of_range'] += 1
                    continue
            m = Measurement(name, r.transducer_id, range_m, now_s, frame.seq)
            self.last[name] = m
            self.received[name] += 1
            out.append(m)
        return out

    def age_s(self, name: str, now_s: float) -> float:
        """Seconds since the transducer's last measurement, ``inf`` if none yet."""
        m = self.last.get(name)
        return math.inf if m is None else now_s - m.stamp_s

    def errors(self) -> dict[str, int]:
        """Every dropped-input counter, zeros included, for diagnostics."""
        keys = ('garbage_bytes', 'truncated', 'malformed', 'bad_checksum')
        out = {k: self.parser.counters[k] for k in keys}
        for k in ('repeated', 'out_of_order', 'seq_gaps', 'resyncs'):
            out[k] = self.sequence.counters[k]
        for k in ('unknown_id', 'out_of_range'):
            out[k] = self.counters[k]
        return out

    def diagnostics(
        self, now_s: float, link: Link, link_s: float
    ) -> list[tuple[str, int, str, dict[str, Any]]]:
        """(name, level, message, values) entries: connection, frame counters, each transducer."""
        url = self.cfg.port_url
        conn: dict[str, Any] = {'url': url, **dict(link.counters)}
        if link.is_open:
            silent = link_s - link.last_rx_s
            level = Level.OK if link.streaming else Level.WARN
            state = 'streaming' if link.streaming else 'open, no frame yet'
            entry = ('connection', level, f'{state}, last byte {silent:.2f} s ago', conn)
        else:
            wait = max(0.0, link.next_attempt_s - link_s)
            conn['last_error'] = link.last_error
            entry = ('connection', Level.ERROR, f'closed, retry in {wait:.2f} s', conn)
        out: list[tuple[str, int, str, dict[str, Any]]] = [entry]
        errs = self.errors()
        dropped = sum(v for k, v in errs.items() if k != 'seq_gaps')
        level = Level.WARN if dropped else Level.OK
        frames = {'frames': self.parser.counters['frames'], **errs}
        out.append(('frames', level, f'{dropped} inputs dropped', frames))
        for name in self.cfg.names:
            age = self.age_s(name, now_s)
            last = self.last.get(name)
            values = {
                'age_s': f'{age:.3f}',
                'range_m': 'none' if last is None else f'{last.range_m:.3f}',
                'count': self.received[name],
            }
            if age > self.cfg.stale_after_s:
                out.append((f'sonar {name}', Level.STALE, 'stale', values))
            else:
                out.append((f'sonar {name}', Level.OK, 'fresh', values))
        return out
