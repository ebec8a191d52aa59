"""The record of one run: the topics the metrics need, as arrays in sim time, plus metadata.

A ``Recorder`` collects samples as they arrive (time passed in, NaN samples counted and dropped) and
freezes them into a ``RunLog``, which is written and read as one JSON file so a run can be scored
again later without re-running it.
"""

from __future__ import annotations

import json
import math
from array import array
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from agv_eval.errors import RunLogError
from agv_eval.jsonio import dumps_json, write_atomic

__all__ = ['CHANNELS', 'Recorder', 'RunLog', 'load_runlog']

Array = NDArray[np.float64]

# Columns of each channel; time [s] of sim time first.
CHANNELS: dict[str, tuple[str, ...]] = {
    'truth': ('t_s', 'x_m', 'y_m', 'yaw_rad', 'v_mps', 'w_rps'),  # sim/ground_truth
    'cmd': ('t_s', 'v_mps', 'w_rps'),  # cmd_vel
    'wheels': ('t_s', 'left_rps', 'right_rps'),  # joint_states velocities [rad/s]
    'line': ('t_s', 'distance_m', 'angle_rad'),  # line/pose as seen by the tracker
}


@dataclass
class RunLog:
    truth: Array
    cmd: Array
    wheels: Array
    line: Array
    meta: dict[str, Any] = field(default_factory=dict)
    dropped: dict[str, int] = field(default_factory=dict)  # non-finite samples per channel

    def to_dict(self) -> dict[str, Any]:
        return {
            'meta': self.meta,
            'dropped': self.dropped,
            'channels': {k: list(v) for k, v in CHANNELS.items()},
            **{k: getattr(self, k).tolist() for k in CHANNELS},
        }

    def save(self, path: str | Path) -> None:
        p = Path(path)
        try:
            p.parent.mkdir(parents=True, exist_ok=True)
            write_atomic(p, dumps_json(self.to_dict()).encode())
        except OSError as err:
            msg = f'cannot write run log {p}: {err}'
            raise RunLogError(msg) from None

    @classmethod
    def from_dict(cls, doc: Any) -> RunLog:
        if not isinstance(doc, dict):
            msg = 'a run log must be a JSON object'
            raise RunLogError(msg)
        arrays = {}
        for name, cols in CHANNELS.items():
            try:
                a = np.asarray(doc.get(name, []), dtype=float).reshape(-1, len(cols))
            except (TypeError, ValueError) as err:
                msg = f'channel {name!r}: expected rows of {len(cols)} numbers ({err})'
                raise RunLogError(msg) from None
            arrays[name] = a
        return cls(
            **arrays, meta=dict(doc.get('meta') or {}), dropped=dict(doc.get('dropped') or {})
        )


def load_runlog(path: str | Path) -> RunLog:
    try:
        doc = json.loads(Path(path).read_text(encoding='utf-8'))
    except (OSError, json.JSONDecodeError) as err:
        msg = f'cannot read run log {path}: {err}'
        raise RunLogError(msg) from None
    try:
        return RunLog.from_dict(doc)
    except RunLogError as err:
        msg = f'{path}: {err}'
        raise RunLogError(msg) from None


class Recorder:
    """Appends samples per channel; a sample with a non-finite value, or stamped before the
    channel's last sample, is counted (``dropped``), not kept.

    Rows are packed into one flat ``array('d')`` per channel, 8 bytes a value: an hour of sim time
    is about 17 MB, where tuples of Python floats took about five times that."""

    def __init__(self) -> None:
        self._rows: dict[str, array[float]] = {k: array('d') for k in CHANNELS}
        self.dropped: Counter[str] = Counter()

    def add(self, channel: str, *values: float) -> bool:
        """Append one row (time first); False when it was dropped as non-finite."""
        if len(values) != len(CHANNELS[channel]):
            msg = f'channel {channel!r} takes {len(CHANNELS[channel])} values, got {len(values)}'
            raise RunLogError(msg)
        if not all(math.isfinite(v) for v in values):
            self.dropped[channel] += 1
            return False
        last = self.last(channel)
        if last is not None and values[0] < last[0]:
            # Time going backwards: a second graph on the same ROS_DOMAIN_ID, or a restarted sim.
            self.dropped[f'{channel}_backwards'] += 1
            return False
        self._rows[channel].extend(float(v) for v in values)
        return True

    def count(self, channel: str) -> int:
        return len(self._rows[channel]) // len(CHANNELS[channel])

    def last(self, channel: str) -> tuple[float, ...] | None:
        rows, n = self._rows[channel], len(CHANNELS[channel])
        return tuple(rows[-n:]) if rows else None

    def nbytes(self) -> int:
        """Bytes held by the samples so far."""
        return sum(rows.itemsize * len(rows) for rows in self._rows.values())

    def freeze(self, meta: dict[str, Any] | None = None) -> RunLog:
        arrays = {
            k: np.array(rows, dtype=float).reshape(-1, len(CHANNELS[k]))
            for k, rows in self._rows.items()
        }
        return RunLog(**arrays, meta=dict(meta or {}), dropped=dict(self.dropped))
