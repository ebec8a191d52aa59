"""The controller core: line pose and sonar ranges in, forward speed and yaw rate out.

Two levels as in the paper (a line-following engine on error and change of error, an obstacle
engine on sonar sectors) plus a sharp-curve engine, chosen each cycle by the supervisor
(``agv_fuzzy.supervisor``). Time is passed in (node clock seconds, sim time or not), so the core is
deterministic and tested without ROS. Nothing here raises at run time: NaN inputs are counted and
ignored, stale inputs are counted and treated as missing, an engine with no firing rule gives its
declared fallback (speed 0) and is counted.

Signs (REP-103): line distance > 0 means the line is to the left; yaw rate > 0 turns left.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import NamedTuple

from agv_common.config import param
from agv_fuzzy.engine import Engine
from agv_fuzzy.errors import FuzzyError
from agv_fuzzy.rulebase import load_rulebase
from agv_fuzzy.supervisor import (
    FollowerConfig,
    Perception,
    Situation,
    SupervisorConfig,
    classify,
)
from agv_sonar.layout import MOUNT_YAW_RAD

__all__ = ['Command', 'Controller', 'ControllerConfig', 'default_rules_dir', 'load_engines']


@dataclasses.dataclass(frozen=True)
class ControllerConfig(FollowerConfig):
    """Parameters of the ``fuzzy_controller`` node (see config/fuzzy_controller.yaml)."""

    top_speed_mps: float = param(2.2, 'forward speed at speed fraction 1 [m/s]', 0.1, 5.0)
    lookahead_m: float = param(1.5, 'error = distance + lookahead * angle [m]', 0.0, 10.0)
    rate_filter_tau_s: float = param(0.2, 'low-pass time constant of d(error)/dt [s]', 0.0, 5.0)
    ahead_distance_m: float = param(3.0, 'centre echo nearer: obstacle-ahead class [m]', 0.0, 10.0)
    side_distance_m: float = param(1.5, 'side echo nearer: obstacle-side class [m]', 0.0, 10.0)
    hysteresis_m: float = param(0.3, 'margin to leave an obstacle class [m]', 0.0, 5.0)
    sharp_curve_angle_rad: float = param(
        0.45, '|line angle| above: sharp-curve class [rad]', 0.0, 3.2
    )
    curve_hysteresis_rad: float = param(
        0.1, 'margin to leave the sharp-curve class [rad]', 0.0, 1.0
    )
    center_half_angle_rad: float = param(
        0.25, 'sonars with |mount yaw| up to this form the centre sector [rad]', 0.0, 1.6
    )
    sonar_yaws_rad: list[float] = param(
        MOUNT_YAW_RAD, 'mounting yaw of each sonar, CCW + [rad]', -3.2, 3.2
    )
    rules_dir: str = param('', 'directory of rule files; empty = this package config dir')
    line_rules: str = param('line_following.rules.yaml', 'line-following rule base (.yaml/.fis)')
    curve_rules: str = param('sharp_curve.rules.yaml', 'sharp-curve rule base (.yaml/.fis)')
    obstacle_rules: str = param('obstacle_avoidance.rules.yaml', 'obstacle rule base (.yaml/.fis)')


class Command(NamedTuple):
    speed_mps: float
    yaw_rate_rps: float
    situation: Situation
    fired: bool  # every engine consulted had a firing rule


def default_rules_dir() -> Path:
    """The installed share/agv_fuzzy/config if available, else the source tree's config."""
    try:
        from ament_index_python.packages import get_package_share_directory

        return Path(get_package_share_directory('agv_fuzzy')) / 'config'
    except Exception:  # not installed (tests from source): fall back to the source tree
        return Path(__file__).resolve().parent.parent / 'config'


def load_engines(cfg: ControllerConfig) -> tuple[Engine, Engine, Engine]:
    """Compile the line, curve and obstacle engines named by ``cfg`` (RuleBaseError if bad),
    evaluated once each so that the first control step does not load the compiled kernel."""
    base = Path(cfg.rules_dir) if cfg.rules_dir else default_rules_dir()
    engines = tuple(
        Engine(load_rulebase(p if Path(p).is_absolute() else base / p))
        for p in (cfg.line_rules, cfg.curve_rules, cfg.obstacle_rules)
    )
    for e in engines:
        e.evaluate({v.name: v.lo for v in e.rulebase.inputs})
    return engines  # type: ignore[return-value]


class Controller:
    """One instance per node; ``on_pose``/``on_range`` store inputs, ``step`` decides."""

    def __init__(
        self, cfg: ControllerConfig, line: Engine, curve: Engine, obstacle: Engine
    ) -> None:
        if len(cfg.sonar_names) != len(cfg.sonar_yaws_rad):
            from agv_common.errors import ConfigError

            msg = (
                f'sonar_names has {len(cfg.sonar_names)} entries but sonar_yaws_rad has '
                f'{len(cfg.sonar_yaws_rad)}'
            )
            raise ConfigError(msg)
        self.cfg = cfg
        self._line, self._curve, self._obstacle = line, curve, obstacle
        # No echo (+inf, REP-117) is "nothing within range": the far edge of the universe, as the
        # engine refuses an infinite input.
        self._sonar_far = {k: obstacle.bounds(k)[1] for k in obstacle.input_names}
        self._sup = SupervisorConfig(
            cfg.stop_distance_m,
            cfg.ahead_distance_m,
            cfg.side_distance_m,
            cfg.hysteresis_m,
            cfg.sharp_curve_angle_rad,
            cfg.curve_hysteresis_rad,
            cfg.lost_timeout_s,
        )
        h = cfg.center_half_angle_rad
        self._sector = {
            n: ('center' if abs(y) <= h else 'left' if y > 0 else 'right')
            for n, y in zip(cfg.sonar_names, cfg.sonar_yaws_rad, strict=True)
        }
        self._ranges: dict[str, tuple[float, float]] = {}  # name -> (range m, stamp s)
        self._pose: tuple[float, float, float] | None = None  # distance, angle, stamp
        self._error_rate = 0.0
        self._last_seen_s: float | None = None
        self._speed = 0.0
        self._last_step_s: float | None = None
        self.situation: Situation | None = None
        self.counters = {
            'nan_pose': 0,
            'nan_range': 0,
            'unknown_sonar': 0,
            'stale_pose_steps': 0,
            'stale_sonar_steps': 0,
            'no_fire': 0,
            'engine_errors': 0,
            'steps': 0,
        }
        self.transitions = 0
        self.blind = True  # some sonar is stale or silent (no range yet counts)

    # ------------------------------------------------------------------ inputs

    def on_pose(self, distance_m: float, angle_rad: float, stamp_s: float) -> bool:
        """Store a line pose; NaN is counted and ignored (returns False)."""
        if not (math.isfinite(distance_m) and math.isfinite(angle_rad) and math.isfinite(stamp_s)):
            self.counters['nan_pose'] += 1
            return False
        error = distance_m + self.cfg.lookahead_m * angle_rad
        if self._pose is not None:
            d0, a0, t0 = self._pose
            dt = stamp_s - t0
            if 0.0 < dt <= self.cfg.pose_timeout_s:
                raw = (error - (d0 + self.cfg.lookahead_m * a0)) / dt
                alpha = dt / (self.cfg.rate_filter_tau_s + dt)
                self._error_rate += alpha * (raw - self._error_rate)
            elif dt > self.cfg.pose_timeout_s:
                self._error_rate = 0.0  # a gap: the old pose says nothing about the rate
        self._pose = (distance_m, angle_rad, stamp_s)
        return True

    def on_range(self, name: str, range_m: float, stamp_s: float) -> bool:
        """Store a sonar range (+inf = no echo, -inf = too close, REP-117); NaN is ignored."""
        if name not in self._sector:
            self.counters['unknown_sonar'] += 1
            return False
        if math.isnan(range_m) or not math.isfinite(stamp_s):
            self.counters['nan_range'] += 1
            return False
        self._ranges[name] = (max(range_m, 0.0), stamp_s)
        return True

    # ------------------------------------------------------------------ decision

    def _perceive(self, now_s: float) -> tuple[Perception, bool]:
        cfg = self.cfg
        visible = self._pose is not None and now_s - self._pose[2] <= cfg.pose_timeout_s
        if visible:
            self._last_seen_s = now_s
        # Never seen a line since start: lost for ever, so the cart does not creep off blind.
        lost_for = math.inf if self._last_seen_s is None else now_s - self._last_seen_s
        sectors = {'left': math.inf, 'center': math.inf, 'right': math.inf}
        nearest = math.inf
        blind = False
        for name, sector in self._sector.items():
            r = self._ranges.get(name)
            if r is None or now_s - r[1] > cfg.sonar_timeout_s:
                blind = True
                continue
            sectors[sector] = min(sectors[sector], r[0])
            nearest = min(nearest, r[0])
        angle = self._pose[1] if visible and self._pose is not None else 0.0
        p = Perception(
            visible,
            angle,
            0.0 if visible else lost_for,
            sectors['left'],
            sectors['center'],
            sectors['right'],
            nearest,
        )
        return p, blind

    def _run(self, engine: Engine, inputs: dict[str, float]) -> tuple[float, float, bool]:
        """(yaw rate, speed fraction, fired) from one engine; never raises."""
        try:
            ev = engine.evaluate(inputs)
        except FuzzyError:
            self.counters['engine_errors'] += 1
            return 0.0, 0.0, False
        if not ev.all_fired:
            self.counters['no_fire'] += 1
        return ev.outputs['yaw_rate'], ev.outputs['speed'], ev.all_fired

    def step(self, now_s: float) -> Command:
        """One control cycle at time ``now_s`` (node clock seconds)."""
        cfg = self.cfg
        self.counters['steps'] += 1
        p, blind = self._perceive(now_s)
        if not p.line_visible and self._pose is not None:
            self.counters['stale_pose_steps'] += 1
        if blind:
            self.counters['stale_sonar_steps'] += 1
        situation = classify(p, self._sup, self.situation)
        if situation is not self.situation:
            self.transitions += 1
        self.situation = situation
        S = Situation  # noqa: N806
        yaw, frac, fired = 0.0, 0.0, True
        error = 0.0
        if self._pose is not None and p.line_visible:
            error = self._pose[0] + cfg.lookahead_m * self._pose[1]
        far = self._sonar_far
        sonar = {
            k: min(v, far[k])
            for k, v in (('left', p.left_m), ('center', p.center_m), ('right', p.right_m))
        }
        if situation is S.LINE_CLEAR:
            yaw, frac, fired = self._run(
                self._line, {'error': error, 'error_rate': self._error_rate}
            )
        elif situation is S.SHARP_CURVE:
            yaw, frac, fired = self._run(self._curve, {'error': error, 'angle': p.angle_rad})
        elif situation is S.OBSTACLE_SIDE:
            y1, f1, ok1 = self._run(self._line, {'error': error, 'error_rate': self._error_rate})
            y2, f2, ok2 = self._run(self._obstacle, sonar)
            yaw, frac, fired = y1 + y2, min(f1, f2), ok1 and ok2
        elif situation is S.OBSTACLE_AHEAD:
            yaw, frac, fired = self._run(self._obstacle, sonar)
        elif situation is S.VISION_LOST:
            yaw, frac = 0.0, cfg.lost_speed_fraction  # hold the heading, creep
        self.blind = blind
        yaw = max(-cfg.max_yaw_rate_rps, min(cfg.max_yaw_rate_rps, yaw))
        speed = max(0.0, frac) * cfg.top_speed_mps
        if blind:
            speed = min(speed, cfg.blind_speed_mps)
        speed = min(speed, max(0.0, cfg.top_speed_mps - abs(yaw) * cfg.track_m / 2.0))
        last = self._last_step_s
        dt = 1.0 / cfg.rate_hz if last is None else max(0.0, now_s - last)
        speed = min(speed, self._speed + cfg.max_accel_mps2 * dt)
        if situation in (S.EMERGENCY_STOP, S.STOPPED):
            speed, yaw = 0.0, 0.0  # the safety classes win whatever the engines said
        self._speed = speed
        self._last_step_s = now_s
        return Command(speed, yaw, situation, fired)
