"""Lockstep: the simulator takes its next step only when the graph has answered the last one.

Like CARLA's synchronous mode or PX4's lockstep SITL: each participant is named by an output topic
and its period. At sim time t a participant is due if a multiple of its period has passed, and the
gate stays shut until a message on its topic arrived at or after that instant (receipt time in sim
time, so any message type works). A participant that stays silent for ``timeout_s`` of wall time
(it stopped, or lost its input and publishes nothing) is counted and left out until it is heard
again, so a run never hangs and a dead node costs one timeout, not one per step.
Without lockstep, results depend on how fast the host happens to run each node.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from agv_common.errors import ConfigError

__all__ = ['LockstepGate', 'LockstepTopic', 'parse_lockstep', 'parse_start_inputs']


@dataclass(frozen=True)
class LockstepTopic:
    topic: str
    type_name: str
    period_s: float


def _fields(entries: list[str], name: str, form: str) -> list[list[str]]:
    """Each entry split on spaces into as many fields as ``form`` names; ConfigError otherwise."""
    out = []
    for i, entry in enumerate(entries):
        parts = entry.split()
        if len(parts) != len(form.split()):
            msg = f"{name}[{i}] = {entry!r}: expected '{form}'"
            raise ConfigError(msg)
        out.append(parts)
    return out


def parse_start_inputs(entries: list[str]) -> list[tuple[str, str]]:
    """``['odom line_tracker', ...]`` -> (topic, node) pairs; ConfigError names a bad entry."""
    return [(t, n) for t, n in _fields(entries, 'lockstep_start_inputs', 'TOPIC NODE')]


def parse_lockstep(entries: list[str]) -> list[LockstepTopic]:
    """``['odom nav_msgs/msg/Odometry 0.02', ...]`` -> topics; ConfigError names a bad entry."""
    out = []
    for i, parts in enumerate(_fields(entries, 'lockstep.topics', 'TOPIC TYPE PERIOD_S')):
        try:
            period = float(parts[2])
        except ValueError:
            period = math.nan
        if not (math.isfinite(period) and period > 0.0):
            msg = f'lockstep.topics[{i}]: period must be a positive number of seconds'
            raise ConfigError(msg)
        out.append(LockstepTopic(parts[0], parts[1], period))
    return out


class LockstepGate:
    def __init__(self, topics: list[LockstepTopic], timeout_s: float) -> None:
        self.topics = topics
        self.timeout_s = timeout_s
        self._heard = {t.topic: -math.inf for t in topics}
        self._waiting_since: float | None = None
        self.timeouts = {t.topic: 0 for t in topics}
        self.waits = 0
        self.absent: set[str] = set()
        self.timed_out: list[str] = []  # the topics the last ready() gave up on

    def heard(self, topic: str, sim_s: float) -> None:
        self._heard[topic] = sim_s
        self.absent.discard(topic)

    def _due(self, t: LockstepTopic, sim_s: float) -> float:
        return math.floor(sim_s / t.period_s + 1e-9) * t.period_s

    def ready(self, sim_s: float, wall_s: float) -> bool:
        """Whether the sim may advance from ``sim_s``; ``wall_s`` only bounds the wait."""
        self.timed_out = []
        late = [
            t
            for t in self.topics
            if t.topic not in self.absent and self._heard[t.topic] < self._due(t, sim_s) - 1e-9
        ]
        if not late:
            self._waiting_since = None
            return True
        if self._waiting_since is None:
            self._waiting_since = wall_s
            self.waits += 1
        if wall_s - self._waiting_since < self.timeout_s:
            return False
        for t in late:
            self.timeouts[t.topic] += 1
            self.absent.add(t.topic)
            self.timed_out.append(t.topic)
        self._waiting_since = None
        return True
