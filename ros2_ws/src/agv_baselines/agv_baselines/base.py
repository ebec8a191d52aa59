"""What every baseline shares: inputs, the safety supervisor and the speed law.

The baselines are drop-in replacements for ``fuzzy_controller``: the same inputs (``line/pose``,
``sonar/<name>``), the same ``cmd_vel``, the same vision-loss contract (slow down and hold the
heading, stop once the line has been lost for ``lost_timeout_s``) and the same sonar safety (an echo
nearer than ``stop_distance_m`` stops the cart). That safety logic is agv_fuzzy's own supervisor
(``agv_fuzzy.supervisor.classify``) with its obstacle-avoidance and sharp-curve classes switched
off: a baseline follows the line and stops for obstacles; it does not steer round them.

Only the steering law differs. A subclass implements ``steer`` and returns either a path curvature
(pure pursuit, Stanley: the yaw rate is then speed times curvature, so the path does not change when
the speed is limited) or a yaw rate (PID, like the fuzzy engines). The speed law is common: top
speed divided by ``1 + |error| / error_speed_scale_m``, then capped so the lateral acceleration,
the yaw rate and the outer wheel stay within their limits, raised no faster than
``max_accel_mps2`` (slowing is immediate).

Time is passed in (node clock seconds), so the core is deterministic and tested without ROS.
Nothing here raises at run time: NaN inputs are counted and ignored, stale ones are counted and
treated as missing. Signs (REP-103): line distance > 0 means the line is to the left; yaw rate > 0
turns left.
"""

from __future__ import annotations

import abc
import dataclasses
import math
from typing import NamedTuple

from agv_baselines.errors import BaselineConfigError
from agv_common.config import param
from agv_fuzzy.supervisor import (
    FollowerConfig,
    Perception,
    Situation,
    SupervisorConfig,
    classify,
)

__all__ = ['BaselineController', 'Command', 'CommonConfig', 'LinePose', 'Steer']


@dataclasses.dataclass(frozen=True)
class CommonConfig(FollowerConfig):
    """Parameters every baseline node has; names and meanings as in ``fuzzy_controller``."""

    top_speed_mps: float = param(2.2, 'forward speed limit, the cart top speed [m/s]', 0.1, 2.2)
    max_lateral_accel_mps2: float = param(
        1.0, 'speed * yaw rate limit: slows the cart in curves [m/s^2]', 0.05, 20.0
    )
    error_speed_scale_m: float = param(
        1.0, 'speed = top / (1 + |error| / this): slows the cart when off the line [m]', 0.01, 100.0
    )
    brake_decel_mps2: float = param(
        0.9,
        'braking the drive can do (galil_servo DC 4 rad/s^2 x 0.23 m): the speed is capped so the '
        'cart can stop before it is stop_distance_m from the nearest echo [m/s^2]',
        0.05,
        10.0,
    )


class LinePose(NamedTuple):
    """The line in base_link: foot of the perpendicular (x, y) [m], direction [rad], stamp [s]."""

    x_m: float
    y_m: float
    angle_rad: float
    stamp_s: float


class Steer(NamedTuple):
    """A steering law's answer: a curvature [1/m] or a yaw rate [rad/s], and its error [m]."""

    value: float
    is_curvature: bool
    error_m: float  # the law's own tracking error; slows the cart


class Command(NamedTuple):
    speed_mps: float
    yaw_rate_rps: float
    situation: Situation


class BaselineController(abc.ABC):
    """One instance per node; ``on_pose``/``on_range`` store inputs, ``step`` decides."""

    def __init__(self, cfg: CommonConfig) -> None:
        if cfg.lost_timeout_s < cfg.pose_timeout_s:
            msg = (
                f'lost_timeout_s ({cfg.lost_timeout_s} s) is shorter than pose_timeout_s '
                f'({cfg.pose_timeout_s} s): the cart would stop before it knew vision was lost'
            )
            raise BaselineConfigError(msg)
        self.cfg = cfg
        # Only the safety classes can fire: obstacle classes at 0 m, the curve class never.
        self._sup = SupervisorConfig(
            stop_distance_m=cfg.stop_distance_m,
            ahead_distance_m=0.0,
            side_distance_m=0.0,
            hysteresis_m=0.0,
            sharp_curve_angle_rad=math.inf,
            curve_hysteresis_rad=0.0,
            lost_timeout_s=cfg.lost_timeout_s,
        )
        self._names = frozenset(cfg.sonar_names)
        self._ranges: dict[str, tuple[float, float]] = {}  # name -> (range m, stamp s)
        self._pose: LinePose | None = None
        self._last_seen_s: float | None = None
        self._last_step_s: float | None = None
        self._speed = 0.0
        self.situation: Situation | None = None
        self.last_steer: Steer | None = None
        self.transitions = 0
        self.blind = True  # some sonar is stale or silent (no range yet counts)
        self.counters = {
            'nan_pose': 0,
            'nan_range': 0,
            'unknown_sonar': 0,
            'stale_pose_steps': 0,
            'stale_sonar_steps': 0,
            'steps': 0,
        }

    # ------------------------------------------------------------------ inputs

    def on_pose(
        self, distance_m: float, angle_rad: float, stamp_s: float, x_m: float = 0.0
    ) -> bool:
        """Store a line pose (``line/pose``: y = distance, yaw = angle); NaN is counted, ignored."""
        if not all(math.isfinite(v) for v in (distance_m, angle_rad, stamp_s, x_m)):
            self.counters['nan_pose'] += 1
            return False
        self._pose = LinePose(x_m, distance_m, angle_rad, stamp_s)
        return True

    def on_range(self, name: str, range_m: float, stamp_s: float) -> bool:
        """Store a sonar range (+inf = no echo, -inf = too close, REP-117); NaN is ignored."""
        if name not in self._names:
            self.counters['unknown_sonar'] += 1
            return False
        if math.isnan(range_m) or not math.isfinite(stamp_s):
            self.counters['nan_range'] += 1
            return False
        self._ranges[name] = (max(range_m, 0.0), stamp_s)
        return True

    # ------------------------------------------------------------------ the law

    @abc.abstractmethod
    def steer(self, line: LinePose, speed_mps: float) -> Steer:
        """The steering law for a fresh line pose at the current speed command [m/s]."""

    # ------------------------------------------------------------------ decision

    def _sonar(self, now_s: float) -> tuple[float, bool]:
        """Nearest fresh echo [m] and whether any sonar is stale or silent."""
        nearest, blind = math.inf, False
        for name in self.cfg.sonar_names:
            r = self._ranges.get(name)
            if r is None or now_s - r[1] > self.cfg.sonar_timeout_s:
                blind = True
                continue
            nearest = min(nearest, r[0])
        return nearest, blind

    def _shape(self, steer: Steer, target_mps: float, dt_s: float) -> tuple[float, float]:
        """Apply the speed, yaw-rate, wheel and acceleration limits: (speed, yaw rate)."""
        cfg = self.cfg
        v = min(target_mps, self._speed + cfg.max_accel_mps2 * dt_s)
        if steer.is_curvature:
            k = abs(steer.value)
            if k > 0.0:
                v = min(v, math.sqrt(cfg.max_lateral_accel_mps2 / k), cfg.max_yaw_rate_rps / k)
            v = max(0.0, min(v, cfg.top_speed_mps / (1.0 + k * cfg.track_m / 2.0)))
            return v, v * steer.value
        w = max(-cfg.max_yaw_rate_rps, min(cfg.max_yaw_rate_rps, steer.value))
        if w != 0.0:
            v = min(v, cfg.max_lateral_accel_mps2 / abs(w))
        v = max(0.0, min(v, cfg.top_speed_mps - abs(w) * cfg.track_m / 2.0))
        return v, w

    def step(self, now_s: float) -> Command:
        """One control cycle at time ``now_s`` (node clock seconds)."""
        cfg = self.cfg
        self.counters['steps'] += 1
        pose = self._pose
        visible = pose is not None and now_s - pose.stamp_s <= cfg.pose_timeout_s
        if visible:
            self._last_seen_s = now_s
        elif pose is not None:
            self.counters['stale_pose_steps'] += 1
        # Never seen a line since start: lost for ever, so the cart does not creep off blind.
        lost_for = math.inf if self._last_seen_s is None else now_s - self._last_seen_s
        nearest, blind = self._sonar(now_s)
        if blind:
            self.counters['stale_sonar_steps'] += 1
        angle = pose.angle_rad if visible and pose is not None else 0.0
        p = Perception(visible, angle, 0.0 if visible else lost_for, nearest_m=nearest)
        situation = classify(p, self._sup, self.situation)
        if situation is not self.situation:
            self.transitions += 1
        self.situation = situation
        dt = 1.0 / cfg.rate_hz if self._last_step_s is None else max(0.0, now_s - self._last_step_s)
        self._last_step_s = now_s
        S = Situation  # noqa: N806
        steer, target = Steer(0.0, True, 0.0), 0.0
        if situation is S.LINE_CLEAR and pose is not None:
            steer = self.steer(pose, self._speed)
            self.last_steer = steer
            target = cfg.top_speed_mps / (1.0 + abs(steer.error_m) / cfg.error_speed_scale_m)
        elif situation is S.VISION_LOST:
            target = cfg.lost_speed_fraction * cfg.top_speed_mps  # hold the heading, creep
        self.blind = blind
        if blind:
            target = min(target, cfg.blind_speed_mps)
        if math.isfinite(nearest):  # a stop at stop_distance_m must be possible from this speed
            room = max(0.0, nearest - cfg.stop_distance_m)
            target = min(target, math.sqrt(2.0 * cfg.brake_decel_mps2 * room))
        speed, yaw = self._shape(steer, target, dt)
        if situation in (S.EMERGENCY_STOP, S.STOPPED):
            speed, yaw = 0.0, 0.0  # the safety classes win whatever the law said
        self._speed = speed
        return Command(speed, yaw, situation)
