"""The fuzzy steering law: three engines blended by the supervisor's situation memberships.

As in the paper, a line-following engine works on the line's error (and here its curvature, which
the tracker's three windows give, or the rate of change of its angle where they do not), and an
obstacle engine on the sonars; a sharp-curve engine takes over where the line angle is large. The
supervisor (agv_follower) grades the classes instead of switching between them, and this law
weighs the engines by those grades:

- path curvature and speed = (1 - curve) x line_following + curve x sharp_curve;
- each fresh echo within ``obstacle_corridor_m`` of the body's sides (one farther out is beside
  the way the cart heads, whatever the line does beyond a corner), at the middle of the part of
  its beam's arc that no other sonar rules out, measured from the line (its ``side``) and from
  the body front (``ahead``), asks the obstacle engine for a ``shift`` of the followed line and
  a speed (weighed in by the obstacle membership). The largest shift asked that is feasible
  (within ``max_shift_m``) wins. The sonars do not see beside the body, so a shift holds until
  the cart has gone ``shift_hold_m`` past where its obstacle was last seen, then is let go within
  ``shift_release_m``; a shift the other way (the next barrel of a chicane) takes over at once.

The engines answer a path curvature, so the yaw rate is speed x curvature and the path does not
change when the shared speed law (agv_follower.speed) slows the cart. Nothing raises at run
time: an engine error or a rule base with no firing rule is counted and gives its fallback.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from agv_common.config import param
from agv_common.share import share_path
from agv_follower import FollowerConfig, LineSample, Memberships, Percept, Steer, goal_point
from agv_fuzzy.engine import Engine
from agv_fuzzy.errors import FuzzyError
from agv_fuzzy.rulebase import load_rulebase

__all__ = ['ControllerConfig', 'FuzzyLaw', 'default_rules_dir', 'load_engines', 'lookahead_offset']


@dataclasses.dataclass(frozen=True)
class ControllerConfig(FollowerConfig):
    """Parameters of the ``fuzzy_controller`` node (see config/fuzzy_controller.yaml)."""

    lookahead_m: float = param(
        1.5,
        'error = the lateral offset of the line this far ahead of base_link [m]',
        0.1,
        10.0,
        live=True,
    )
    max_shift_m: float = param(
        0.7,
        'the followed line is shifted at most this far for an obstacle [m]',
        0.0,
        3.0,
        live=True,
    )
    obstacle_corridor_m: float = param(
        0.6,
        'echoes farther than this beside the body (in base_link) ask for no shift: the cart is '
        'heading past them [m]',
        0.0,
        5.0,
    )
    shift_hold_m: float = param(
        2.9,
        'a shift holds until the cart has gone this far past where its obstacle was last seen '
        "ahead of the body front: the body's length and a margin [m]",
        0.0,
        20.0,
    )
    shift_release_m: float = param(
        1.0, 'then it is let go within this travel (max_shift_m per this) [m]', 0.01, 20.0
    )
    rules_dir: str = param('', 'directory of rule files; empty = this package config dir')
    line_rules: str = param('line_following.rules.yaml', 'line-following rule base (.yaml/.fis)')
    curve_rules: str = param('sharp_curve.rules.yaml', 'sharp-curve rule base (.yaml/.fis)')
    obstacle_rules: str = param('obstacle_avoidance.rules.yaml', 'obstacle rule base (.yaml/.fis)')


def default_rules_dir() -> Path:
    """The installed share/agv_fuzzy/config if available, else the source tree's config."""
    return share_path('agv_fuzzy', 'config')


_IO = {
    'line_rules': (('error', 'curvature'), ('path_curvature', 'speed')),
    'curve_rules': (('error', 'angle'), ('path_curvature', 'speed')),
    'obstacle_rules': (('side', 'ahead'), ('shift', 'speed')),
}


def load_engines(cfg: ControllerConfig) -> tuple[Engine, Engine, Engine]:
    """Compile the line, curve and obstacle engines named by ``cfg`` (RuleBaseError if bad or
    without the inputs and outputs this law gives and reads), evaluated once each so that the
    first control step does not load the compiled kernel."""
    from agv_fuzzy.errors import RuleBaseError

    base = Path(cfg.rules_dir) if cfg.rules_dir else default_rules_dir()
    engines = []
    for key, (ins, outs) in _IO.items():
        p = Path(getattr(cfg, key))
        e = Engine(load_rulebase(p if p.is_absolute() else base / p))
        if set(e.input_names) != set(ins) or not set(outs) <= set(e.output_names):
            msg = (
                f'{key} {p}: the fuzzy controller gives the inputs {list(ins)} and reads the '
                f'outputs {list(outs)}; the rule base has inputs {list(e.input_names)} and '
                f'outputs {list(e.output_names)}'
            )
            raise RuleBaseError(msg)
        e.evaluate({v.name: v.lo for v in e.rulebase.inputs})
        engines.append(e)
    return engines[0], engines[1], engines[2]


def lookahead_offset(line: LineSample, shift_m: float, lookahead_m: float) -> float:
    """The error: the lateral offset [m] (> 0 = left) of the point of the line, moved
    ``shift_m`` to its left, that lies ``lookahead_m`` from base_link ahead along it (pure
    pursuit's goal point); the paper's ``distance + lookahead x angle`` is its first-order form.
    Where the line is farther than the look-ahead, its nearest point."""
    ux, uy = math.cos(line.angle_rad), math.sin(line.angle_rad)
    moved = line._replace(x_m=line.x_m - shift_m * uy, y_m=line.y_m + shift_m * ux)
    return goal_point(moved, lookahead_m)[1]


_SHIFT_SLACK_M = 0.05  # a shift this much beyond max_shift_m is still taken (clipped)


class FuzzyLaw:
    """The fuzzy controller's steering law (agv_follower.SteeringLaw)."""

    warn_counters: tuple[str, ...] = ('no_fire', 'engine_errors')

    def __init__(
        self, cfg: ControllerConfig, line: Engine, curve: Engine, obstacle: Engine
    ) -> None:
        self.cfg = cfg
        self._line, self._curve, self._obstacle = line, curve, obstacle
        self._kappa_bounds = line.bounds('curvature')
        self._obstacle_cols = [('side', 'ahead').index(n) for n in obstacle.input_names]
        self._obstacle_outs = (
            obstacle.output_names.index('shift'),
            obstacle.output_names.index('speed'),
        )
        self.shift_m = 0.0  # the held shift of the followed line (+ = keep left of it) [m]
        self._travel_m = 0.0  # travel so far, from the speed commands [m]
        self._release_at_m = 0.0  # travel at which the held shift's obstacle is behind the body
        self._yaw = 0.0  # the last yaw rate this law asked for (curvature from the angle rate)
        self.counters = {'no_fire': 0, 'engine_errors': 0}

    def reconfigure(self, cfg: ControllerConfig) -> None:
        """The look-ahead and shift limit from the next step on (the rule bases are read once)."""
        self.cfg = cfg

    def _run(self, engine: Engine, inputs: dict[str, float], outs: tuple[str, str]) -> tuple:
        try:
            ev = engine.evaluate(inputs)
        except FuzzyError:
            self.counters['engine_errors'] += 1
            return 0.0, 0.0, False
        if not ev.all_fired:
            self.counters['no_fire'] += 1
        return ev.outputs[outs[0]], ev.outputs[outs[1]], ev.all_fired

    def _curvature(self, line: LineSample, p: Percept, speed_mps: float) -> float:
        """The line's curvature: measured, or from the angle's rate (the line turns in the body
        frame at v k - w) where the tracker gives fewer than three windows."""
        if math.isfinite(line.curvature_1pm):
            k = line.curvature_1pm
        elif speed_mps > 0.3:
            k = (p.angle_rate_rps + self._yaw) / speed_mps
        else:
            k = 0.0
        lo, hi = self._kappa_bounds
        return min(hi, max(lo, k))

    def _obstacle_shift(
        self, line: LineSample, p: Percept, speed_mps: float, dt_s: float
    ) -> tuple[float, float, bool]:
        """(held shift [m], obstacle speed fraction, fired)."""
        cfg = self.cfg
        c, s = math.cos(line.angle_rad), math.sin(line.angle_rad)
        k = line.curvature_1pm if math.isfinite(line.curvature_1pm) else 0.0
        best, best_ahead, frac, fired = 0.0, 0.0, 1.0, True
        reach = cfg.body_half_width_m + cfg.obstacle_corridor_m
        rows = []
        for e in p.echoes:
            # Where along its arc the obstacle is, the sonars cannot tell: the middle of the
            # part of the arc no other sonar rules out stands for it.
            arc = p.arc(e)
            ex = sum(q[0] for q in arc) / len(arc)
            ey = sum(q[1] for q in arc) / len(arc)
            if abs(ey) > reach:
                continue  # beside the way the cart heads: it passes whatever the line does
            dx, dy = ex - line.x_m, ey - line.y_m
            along = dx * c + dy * s
            side = -dx * s + dy * c - 0.5 * k * along * along  # from the arc, + = left of it
            rows.append((side, max(0.0, ex - cfg.body_front_m)))
        if rows:
            try:
                res = self._obstacle.evaluate_batch(np.array(rows)[:, self._obstacle_cols])
            except FuzzyError:
                self.counters['engine_errors'] += 1
                res = None
            if res is not None:
                fired = bool(res.fired.all())
                if not fired:
                    self.counters['no_fire'] += 1
                i_shift, i_speed = self._obstacle_outs
                frac = float(res.outputs[:, i_speed].min())
                # A shift beyond max_shift_m cannot pass this way (the braking law stops the
                # cart if no way is left); of the rest, the largest keeps every body clear.
                for (_, ahead), shift in zip(rows, res.outputs[:, i_shift], strict=True):
                    if abs(best) < abs(shift) <= cfg.max_shift_m + _SHIFT_SLACK_M:
                        best, best_ahead = float(shift), ahead
        travel = max(0.0, speed_mps) * dt_s
        self._travel_m += travel
        held = self.shift_m
        passed = self._travel_m >= self._release_at_m  # the held obstacle is behind the body
        if best != 0.0 and (abs(best) >= abs(held) or best * held < 0.0):
            # A larger shift the same way, or any the other way (the next barrel of a chicane):
            # held until the body is past this obstacle.
            held = best
            self._release_at_m = self._travel_m + best_ahead + cfg.shift_hold_m
        elif passed:
            step = cfg.max_shift_m * travel / cfg.shift_release_m  # 0 within shift_release_m
            held = math.copysign(max(abs(best), abs(held) - step), held)
        self.shift_m = max(-cfg.max_shift_m, min(cfg.max_shift_m, held))
        return self.shift_m, frac, fired

    def steer(
        self, line: LineSample, p: Percept, m: Memberships, speed_mps: float, dt_s: float
    ) -> Steer:
        shift, f_obs, ok_o = self._obstacle_shift(line, p, speed_mps, dt_s)
        error = lookahead_offset(line, shift, self.cfg.lookahead_m)
        kappa = self._curvature(line, p, speed_mps)
        out = ('path_curvature', 'speed')
        k1, f1, ok1 = self._run(self._line, {'error': error, 'curvature': kappa}, out)
        w = m.curve
        k2, f2, ok2 = (0.0, 0.0, True)
        if w > 0.0:
            k2, f2, ok2 = self._run(self._curve, {'error': error, 'angle': line.angle_rad}, out)
        path_k = (1.0 - w) * k1 + w * k2
        frac = (1.0 - w) * f1 + w * f2
        frac = (1.0 - m.obstacle) * frac + m.obstacle * min(frac, f_obs)
        self._yaw = path_k * speed_mps
        return Steer(path_k, True, error, frac, ok1 and ok2 and ok_o)
