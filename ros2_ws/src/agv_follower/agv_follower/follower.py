"""The follower core: perception, the supervisor and the speed law around one steering law.

A controller is a ``SteeringLaw``: given a fresh line, what the follower perceives, the
situation memberships and the current speed, it answers a ``Steer`` (a curvature or a yaw rate,
its error, a speed fraction). Everything else (stale inputs, vision loss, the emergency stop and
its recovery, the speed and braking law) is here, the same for every controller, so a law is
swapped for another without changing what the cart does when the line or the path fails.

Time is passed in (node clock seconds), so the core is deterministic and tested without ROS.
Signs (REP-103): line distance > 0 means the line is to the left; yaw rate > 0 turns left.
"""

from __future__ import annotations

import math
from typing import Generic, NamedTuple, Protocol, TypeVar

from agv_follower.config import FollowerConfig
from agv_follower.perception import LineSample, Percept, Perception
from agv_follower.speed import Steer, shape, target_speed
from agv_follower.supervisor import Memberships, Recovery, Situation, dominant, memberships

__all__ = ['Command', 'Follower', 'SteeringLaw']

# A law's own record: a FollowerConfig subclass with the law's parameters (StanleyConfig, ...).
Cfg = TypeVar('Cfg', bound=FollowerConfig)
Cfg_contra = TypeVar('Cfg_contra', bound=FollowerConfig, contravariant=True)


class SteeringLaw(Protocol[Cfg_contra]):
    """What a controller provides, for its own config record (``SteeringLaw[StanleyConfig]``).
    ``counters`` joins the node's diagnostics; a nonzero count named in ``warn_counters`` makes
    them a warning."""

    counters: dict[str, int]
    warn_counters: tuple[str, ...]

    def steer(
        self, line: LineSample, p: Percept, m: Memberships, speed_mps: float, dt_s: float
    ) -> Steer: ...

    def reconfigure(self, cfg: Cfg_contra) -> None:
        """Take a record whose live parameters changed (the node validated it)."""
        ...


class Command(NamedTuple):
    speed_mps: float
    yaw_rate_rps: float
    situation: Situation
    fired: bool = True  # every engine the law consulted had a firing rule


class Follower(Generic[Cfg]):
    """One instance per node; ``on_line``/``on_range`` store inputs, ``step`` decides."""

    def __init__(self, cfg: Cfg, law: SteeringLaw[Cfg]) -> None:
        self.cfg = cfg
        self.law = law
        self.perception = Perception(cfg)
        self.recovery = Recovery(cfg)
        self._speed = 0.0
        self._last_step_s: float | None = None
        self.situation: Situation | None = None
        self.memberships = Memberships(0.0, 0.0)
        self.last_steer: Steer | None = None
        self.transitions = 0
        self.steps = 0
        self.blind = True  # some sonar is stale or silent (no range yet counts)

    def reconfigure(self, cfg: Cfg) -> None:
        """Live parameters (speed limits, the law's gains) from the next step on; state is kept,
        so a change made while driving neither stops the cart nor forgets the line."""
        self.cfg = self.recovery.cfg = cfg
        self.law.reconfigure(cfg)

    def on_line(self, sample: LineSample) -> bool:
        return self.perception.on_line(sample)

    def on_pose(
        self,
        distance_m: float,
        angle_rad: float,
        stamp_s: float,
        x_m: float = 0.0,
        curvature_1pm: float = math.nan,
    ) -> bool:
        """``on_line`` as line/pose gives it: distance (y), angle, stamp, foot x."""
        return self.on_line(LineSample(x_m, distance_m, angle_rad, curvature_1pm, stamp_s))

    def on_range(self, name: str, range_m: float, stamp_s: float) -> bool:
        return self.perception.on_range(name, range_m, stamp_s)

    @property
    def counters(self) -> dict[str, int]:
        return {
            **self.perception.counters,
            **self.law.counters,
            'back_offs': self.recovery.back_offs,
            'steps': self.steps,
        }

    def step(self, now_s: float) -> Command:
        """One control cycle at time ``now_s`` (node clock seconds)."""
        cfg = self.cfg
        self.steps += 1
        dt = 1.0 / cfg.rate_hz if self._last_step_s is None else max(0.0, now_s - self._last_step_s)
        self._last_step_s = now_s
        p = self.perception.observe(now_s)
        self.blind = p.blind
        m = self.memberships = memberships(p, cfg)
        safety = self.recovery.update(p.path_gap_m, now_s, dt)
        speed, yaw, fired = 0.0, 0.0, True
        if safety is not None:
            situation = safety
            if safety is Situation.BACKING_OFF:
                speed = -cfg.back_off_mps
        elif p.line is None and p.lost_for_s >= cfg.lost_timeout_s:
            situation = Situation.STOPPED
        else:
            if p.line is None:
                situation = Situation.VISION_LOST  # hold the heading, creep
                steer = Steer(0.0, False, 0.0, cfg.lost_speed_fraction)
            else:
                situation = dominant(m)
                steer = self.law.steer(p.line, p, m, self._speed, dt)
                self.last_steer = steer
            fired = steer.fired
            target = target_speed(cfg, steer, blind=p.blind, path_gap_m=p.path_gap_m)
            speed, yaw = shape(cfg, steer, target, self._speed, dt)
        if situation is not self.situation:
            self.transitions += 1
        self.situation = situation
        self._speed = max(0.0, speed)
        return Command(speed, yaw, situation, fired)
