"""The fuzzy steering law: three engines blended by the supervisor's situation memberships.

As in the paper, a line-following engine works on the line's error (and here its curvature, which
the tracker's three windows give, or the rate of change of its angle where they do not), and an
obstacle engine on the sonars; a sharp-curve engine takes over where the line angle is large. The
supervisor (agv_follower) grades the classes instead of switching between them, and this law
weighs the engines by those grades:

- path curvature and speed = (1 - curve) x line_following + curve x sharp_curve;
- the error is the line's offset at a look-ahead that may change with the line's curvature
  (``scheduled_lookahead``; shipped as one look-ahead), on the circle the three windows measure
  where its curvature is that of a curve, not of a corner's kink (``arc_kappa_low_1pm``,
  ``arc_kappa_high_1pm``), else on the chord;
- obstacles are placed in the line's frame (travel along it, offset from it) from the sonar
  echoes (agv_follower.sightings), each from where its sonar was when it heard it (its stamp):
  an echo within ``shift_latch_m`` of the body front joins, once, the obstacle it gates to
  (``sighting_gate_m``), whose centre is refitted to all its echoes and remembered until the
  body is past it (the sonars do not see beside the body); one heard once counts only while
  that echo is fresh, until a second confirms it, and one whose place later readings look
  through (``forget_misses`` of them since its last echo) is forgotten. A farther echo, whose
  side the sonars and the first frames of a curve still misjudge, counts only while heard.
  Echoes farther than ``obstacle_corridor_m`` beside the body are beside the way the cart heads
  (a barrel beyond a corner) and place nothing;
- each obstacle's face, measured from the line (its ``side``) and from the body front
  (``ahead``), asks the obstacle engine for a ``shift`` of the followed line and a speed
  (weighed in by the obstacle membership). A feasible shift (within ``max_shift_m``, and away
  from the side the face is on) is held while the body is abreast of the obstacle (and
  ``shift_margin_m`` either side); the plan ramps into and out of it over ``shift_ramp_m`` and
  goes straight from one obstacle's shift to the next (a chicane), and the followed line is
  shifted by the plan at the look-ahead point.

The engines answer a path curvature, so the yaw rate is speed x curvature and the path does not
change when the shared speed law (agv_follower.speed) slows the cart. Nothing raises at run
time: an engine error or a rule base with no firing rule is counted and gives its fallback.
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from pathlib import Path
from typing import NamedTuple

import numpy as np

from agv_common.config import param
from agv_common.share import share_path
from agv_follower import (
    FollowerConfig,
    LineSample,
    Memberships,
    Percept,
    Steer,
    arc_offset,
    goal_point,
    ramp,
)
from agv_follower.perception import compile_arc_kernel
from agv_follower.sightings import (
    Heard,
    Sighting,
    compile_fit_kernel,
    fuse,
    look_through,
    to_line_frame,
)
from agv_fuzzy.engine import Engine
from agv_fuzzy.errors import FuzzyError
from agv_fuzzy.rulebase import load_rulebase

__all__ = [
    'ControllerConfig',
    'FuzzyLaw',
    'Pass',
    'default_rules_dir',
    'load_engines',
    'lookahead_offset',
    'planned_shift',
    'scheduled_lookahead',
]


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
    lookahead_tight_m: float = param(
        1.5,
        'the look-ahead where the line is as curved as lookahead_kappa_high_1pm or more; '
        'between lookahead_kappa_low_1pm and it, the look-ahead goes linearly from lookahead_m '
        'to this [m]',
        0.1,
        10.0,
        live=True,
    )
    lookahead_kappa_low_1pm: float = param(
        0.15,
        'up to this |curvature| of the line the look-ahead is lookahead_m [1/m]',
        0.0,
        2.0,
        live=True,
    )
    lookahead_kappa_high_1pm: float = param(
        0.3,
        'from this |curvature| of the line on the look-ahead is lookahead_tight_m [1/m]',
        0.0,
        2.0,
        live=True,
    )
    arc_kappa_low_1pm: float = param(
        0.3,
        'up to this |curvature| the error is taken on the arc the three windows measure; '
        'between it and arc_kappa_high_1pm, less and less; the chord alone from there (the '
        "chords read a corner's kink as a tight curve) [1/m]",
        0.0,
        5.0,
        live=True,
    )
    arc_kappa_high_1pm: float = param(
        0.45,
        'from this |curvature| of the line on, the error is taken on its chord alone [1/m]',
        0.0,
        5.0,
        live=True,
    )
    max_shift_m: float = param(
        0.6,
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
    shift_latch_m: float = param(
        3.5,
        'an echo this near the body front is remembered until the body is past it (the sonars '
        'do not see beside the body), once a second confirms it; a farther one, whose side the '
        'sonars and the first frames of a curve still misjudge, counts only while it is heard [m]',
        0.0,
        20.0,
    )
    sighting_gate_m: float = param(
        0.6,
        'an echo within this of a remembered obstacle (along and across the line) is that '
        'obstacle heard again [m]',
        0.05,
        5.0,
    )
    shift_ramp_m: float = param(
        3.0,
        "the planned offset from the line ramps to an obstacle's shift over this travel, and "
        "straight from one obstacle's shift to the next where they are closer than twice it [m]",
        0.1,
        20.0,
    )
    obstacle_radius_m: float = param(
        0.3,
        'obstacles are taken to be round, of this radius: the echoes of one fix its centre [m]',
        0.0,
        5.0,
    )
    shift_margin_m: float = param(
        0.2,
        "an obstacle's shift is held from this far before the body front reaches it until "
        'this far after the body rear has passed it [m]',
        0.0,
        5.0,
    )
    forget_misses: int = param(
        2,
        'a remembered obstacle is forgotten after this many sonar readings since its last echo '
        'looked through its place (the beam held it and reached past it, or heard nothing); '
        '0 = never [1]',
        0,
        100,
    )
    forget_margin_m: float = param(
        0.3,
        'a reading looks through an obstacle when it reaches past its near side by this, and '
        '5 % of the range more [m]',
        0.0,
        5.0,
    )
    forget_reach_m: float = param(
        5.0,
        'only obstacles whose near side is this near a sonar are looked through by it [m]',
        0.0,
        20.0,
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


def lookahead_offset(
    line: LineSample, shift_m: float, lookahead_m: float, arc_weight: float = 1.0
) -> float:
    """The error: the lateral offset [m] (> 0 = left) of the point of the line, moved
    ``shift_m`` to its left, that lies ``lookahead_m`` from base_link ahead along it (pure
    pursuit's goal point), taken on the line's arc where the tracker measures its curvature
    (``arc_offset``; measured on `s_curve`: the chord alone reads 0.015 m too far in on its
    7 m arcs, and the cart held 0.022 m inside them), weighed by ``arc_weight`` (0: the
    chord's); the paper's ``distance + lookahead x angle`` is its first-order form. Where the
    line is farther than the look-ahead, its nearest point."""
    ux, uy = math.cos(line.angle_rad), math.sin(line.angle_rad)
    moved = line._replace(x_m=line.x_m - shift_m * uy, y_m=line.y_m + shift_m * ux)
    gx, gy = goal_point(moved, lookahead_m)
    along = (gx - moved.x_m) * ux + (gy - moved.y_m) * uy
    return gy + arc_weight * arc_offset(line, along) * ux


def scheduled_lookahead(cfg: ControllerConfig, curvature_1pm: float) -> float:
    """The look-ahead [m] for a line of this curvature: ``lookahead_m`` on gentle curves,
    ``lookahead_tight_m`` on tight ones, linear between. Measured: the dashed course's gaps want
    1.5 m or more and the hairpin less, but the angular course's corners, where the chords read
    a high curvature, overshoot with less (docs/fuzzy.md)."""
    t = ramp(abs(curvature_1pm), cfg.lookahead_kappa_low_1pm, cfg.lookahead_kappa_high_1pm)
    return cfg.lookahead_m + t * (cfg.lookahead_tight_m - cfg.lookahead_m)


_SHIFT_SLACK_M = 0.05  # a shift this much beyond max_shift_m is still taken (clipped)


class Pass(NamedTuple):
    """One obstacle to pass: base_link's offset from the line must be ``shift_m`` (+ = left)
    while its travel is within [start_m, end_m]."""

    start_m: float
    end_m: float
    shift_m: float


def planned_shift(passes: list[Pass], at_m: float, ramp_m: float) -> float:
    """The planned offset from the line at travel ``at_m``: each pass's shift over its
    stretch, a ramp of ``ramp_m`` into and out of it, and a straight line from one pass to
    the next where the gap between them is shorter than two ramps. Passes the same way that
    overlap hold the larger shift over both; of passes the opposite way, the first holds to
    its end (the braking law stops the cart where no way is left)."""
    stretches: list[Pass] = []
    for q in sorted(passes):
        last = stretches[-1] if stretches else None
        if last is None or q.start_m > last.end_m:
            stretches.append(q)
        elif q.shift_m * last.shift_m > 0.0:
            big = max(q.shift_m, last.shift_m, key=abs)
            stretches[-1] = last._replace(end_m=max(q.end_m, last.end_m), shift_m=big)
        elif q.end_m > last.end_m + 1e-6:
            stretches.append(q._replace(start_m=last.end_m + 1e-6))
    if not stretches:
        return 0.0
    knots: list[tuple[float, float]] = []
    for q in stretches:
        if not knots or q.start_m - knots[-1][0] >= 2.0 * ramp_m:
            if knots:
                knots.append((knots[-1][0] + ramp_m, 0.0))
            knots.append((q.start_m - ramp_m, 0.0))
        knots += [(q.start_m, q.shift_m), (q.end_m, q.shift_m)]
    knots.append((knots[-1][0] + ramp_m, 0.0))
    xs, ys = zip(*knots, strict=True)
    return float(np.interp(at_m, xs, ys))


# Steps kept at most: sonar_timeout_s decides (20 steps at 20 Hz); this bounds a stalled clock.
# An echo older than every step kept is placed from the oldest.
_MAX_POSES = 256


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
        self.shift_m = 0.0  # this step's shift of the followed line (+ = keep left of it) [m]
        self._travel_m = 0.0  # travel so far, from the speed commands [m]
        self._seen: list[Sighting] = []  # obstacles heard near, until the body is past
        # (instant, travel, line) of recent steps: where the sonars were when an echo was heard
        self._poses: deque[tuple[float, float, LineSample]] = deque()
        self._fused: dict[str, tuple[float, Heard]] = {}  # per sonar: its last echo fused
        self._looked: dict[str, float] = {}  # per sonar: the stamp of its last reading looked at
        compile_arc_kernel()  # while the node starts, not at the first echo
        compile_fit_kernel()
        mounts = zip(cfg.sonar_x_m, cfg.sonar_y_m, cfg.sonar_yaws_rad, strict=False)
        self._mounts = dict(zip(cfg.sonar_names, mounts, strict=False))  # Perception checks
        self._half_fov = 0.5 * cfg.sonar_fov_rad
        self._yaw = 0.0  # the last yaw rate this law asked for (curvature from the angle rate)
        self.counters = {'no_fire': 0, 'engine_errors': 0}

    def reconfigure(self, cfg: ControllerConfig) -> None:
        """The look-ahead, its schedule and the shift limit from the next step on (the rule bases
        are read once)."""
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
        frame at v k - w) where the tracker gives fewer than three windows. Not clipped: the
        look-ahead schedule reads curvatures beyond the line engine's universe."""
        if math.isfinite(line.curvature_1pm):
            return line.curvature_1pm
        if speed_mps > 0.3:
            return (p.angle_rate_rps + self._yaw) / speed_mps
        return 0.0

    def _pose_at(self, stamp_s: float) -> tuple[float, LineSample]:
        """(travel, line) when base_link was where it heard an echo stamped ``stamp_s``: the
        travel interpolated between the steps either side, the line of the nearer one (the
        current step's for an echo stamped now or not at all)."""
        t1, travel1, line1 = self._poses[-1]
        if not stamp_s < t1:
            return travel1, line1
        for t0, travel0, line0 in reversed(self._poses):
            if t0 <= stamp_s:
                w = (stamp_s - t0) / (t1 - t0)
                return travel0 + w * (travel1 - travel0), line0 if w < 0.5 else line1
            t1, travel1, line1 = t0, travel0, line0
        return travel1, line1  # older than every step kept

    def _sonar_at(
        self, name: str, stamp_s: float
    ) -> tuple[float, LineSample, tuple[float, float, float, float]]:
        """(travel, line, sonar) when sonar ``name`` heard at ``stamp_s``: the sonar's (s, d) in
        the line frame and its beam's (cos, sin) against the line (``Heard``'s first four)."""
        at_travel, at_line = self._pose_at(stamp_s)
        mx, my, yaw = self._mounts[name]
        beam = yaw - at_line.angle_rad
        at = to_line_frame(at_line, at_travel, mx, my)
        return at_travel, at_line, (at[0], at[1], math.cos(beam), math.sin(beam))

    def _look_through(self, p: Percept, radius: float) -> None:
        """Count, once per reading, the remembered obstacles each fresh reading looked through
        (from where its sonar was at its stamp), and forget those at ``forget_misses``."""
        cfg = self.cfg
        seen = self._seen
        if not seen:
            return  # a reading is kept for the obstacles heard while it is fresh
        for name, range_m, stamp in p.readings:
            if not stamp > self._looked.get(name, -math.inf):
                continue
            self._looked[name] = stamp
            sonar = self._sonar_at(name, stamp)[2]
            seen = look_through(
                seen, sonar, range_m, radius, self._half_fov, cfg.forget_reach_m,
                cfg.forget_margin_m,
            )  # fmt: skip
        self._seen = [q for q in seen if q.misses < cfg.forget_misses]

    def _obstacle_shift(
        self, line: LineSample, p: Percept, speed_mps: float, dt_s: float, lookahead_m: float
    ) -> tuple[float, float, bool]:
        """(the planned shift at the look-ahead [m], obstacle speed fraction, fired)."""
        cfg = self.cfg
        self._travel_m += speed_mps * dt_s
        travel = self._travel_m
        poses = self._poses
        if not math.isfinite(p.now_s) or (poses and p.now_s < poses[-1][0]):
            poses.clear()  # no instant, or the clock went back (a bag looped): start over
            self._fused.clear()
        poses.append((p.now_s, travel, line))
        while len(poses) > _MAX_POSES or (
            len(poses) > 1 and poses[1][0] <= p.now_s - cfg.sonar_timeout_s
        ):
            poses.popleft()  # older than any fresh echo
        radius = cfg.obstacle_radius_m
        reach = cfg.body_half_width_m + cfg.obstacle_corridor_m
        half = cfg.body_front_m + cfg.shift_margin_m  # base_link to a body end, and a margin
        # An obstacle the body is past (and the margin) is let go, though the plan at the
        # look-ahead point may still be ramping out of it: the cart is then free to head for
        # the next one (measured: a chicane's barrels 6.3 m apart leave no time to ramp out).
        self._seen = [q for q in self._seen if q.s_m + radius + half > travel]
        near: list[Heard] = []
        far: list[Sighting] = []  # this step's only
        current: set[Heard] = set()  # what each sonar's fresh echo, latched, was placed as
        for e in p.echoes:
            # Where along its arc the obstacle is, one echo cannot tell: the middle of the
            # part of the arc no other sonar rules out stands for it until others are heard.
            ex, ey = p.arc_middle(e)
            if abs(ey) > reach:
                continue  # beside the way the cart heads: it passes whatever the line does
            latched = ex - cfg.body_front_m <= cfg.shift_latch_m
            last = self._fused.get(e.name)
            if latched and last is not None and e.stamp_s <= last[0]:
                current.add(last[1])  # fused at an earlier step: a sonar fires a few times a
                continue  # second, so one echo stays fresh for several steps
            # Once, and from where the sonar was when it heard it: joined again at every step
            # it stays fresh, it was placed up to 0.5 m further on (1.2 m/s, 0.4 s between a
            # sonar's firings); its stamp also takes off the step and the serial line's delay.
            at_travel, at_line, sonar = self._sonar_at(e.name, e.stamp_s)
            h = Heard(*sonar, e.range_m, *to_line_frame(at_line, at_travel, ex, ey))
            if latched:
                near.append(h)
                current.add(h)
                self._fused[e.name] = (e.stamp_s, h)
            else:
                far.append(Sighting.first(h, radius))
        if near:
            self._seen = fuse(self._seen, near, cfg.sighting_gate_m, radius, self._half_fov)
        if cfg.forget_misses > 0:
            self._look_through(p, radius)
        # An obstacle heard once counts only while that echo is its sonar's fresh one: one
        # echo's place (its arc's middle) can be far off, beyond a corner most (measured on
        # `angular`: a single echo placed a barrel 1.7 m beside the line on it, and the held
        # pass put the cart 0.61 m off the line); a second echo confirms it.
        heard = [q for q in self._seen if len(q.heard) > 1 or q.heard[0] in current]
        faces = [q.face(radius) for q in (*heard, *far)]
        if not faces:
            self.shift_m = 0.0
            return 0.0, 1.0, True
        rows = np.array([(d, max(0.0, s - travel - cfg.body_front_m)) for s, d in faces])
        try:
            res = self._obstacle.evaluate_batch(rows[:, self._obstacle_cols])
        except FuzzyError:
            self.counters['engine_errors'] += 1
            self.shift_m = 0.0
            return 0.0, 1.0, True
        fired = bool(res.fired.all())
        if not fired:
            self.counters['no_fire'] += 1
        i_shift, i_speed = self._obstacle_outs
        passes = [
            Pass(s - half, s + 2.0 * radius + half, float(shift))
            for (s, d), shift in zip(faces, res.outputs[:, i_shift], strict=True)
            # A shift beyond max_shift_m cannot pass this way (the braking law stops the cart
            # if no way is left); nor does a shift of (almost) nothing, nor one toward the side
            # the face is on: it would drive into the obstacle. The engine blends passing left
            # of a face on the line with passing right of one just left of it, and between
            # them asks for a small shift to the left (+0.34 m for a face 0.1 m left of the
            # line, 1 m ahead); a fit that drifts there, a barrel inside a curve placed near
            # the line first, would steer the cart at the barrel (measured on the chicane).
            if 0.01 < abs(shift) <= cfg.max_shift_m + _SHIFT_SLACK_M and shift * d <= 0.0
        ]
        shift = planned_shift(passes, travel + lookahead_m, cfg.shift_ramp_m)
        self.shift_m = max(-cfg.max_shift_m, min(cfg.max_shift_m, shift))
        return self.shift_m, float(res.outputs[:, i_speed].min()), fired

    def steer(
        self, line: LineSample, p: Percept, m: Memberships, speed_mps: float, dt_s: float
    ) -> Steer:
        cfg = self.cfg
        kappa = self._curvature(line, p, speed_mps)
        lookahead = scheduled_lookahead(cfg, kappa)
        shift, f_obs, ok_o = self._obstacle_shift(line, p, speed_mps, dt_s, lookahead)
        trust = 1.0 - ramp(abs(kappa), cfg.arc_kappa_low_1pm, cfg.arc_kappa_high_1pm)
        error = lookahead_offset(line, shift, lookahead, trust)
        out = ('path_curvature', 'speed')
        lo, hi = self._kappa_bounds
        kappa_in = min(hi, max(lo, kappa))  # the engine's universe
        k1, f1, ok1 = self._run(self._line, {'error': error, 'curvature': kappa_in}, out)
        w = m.curve
        k2, f2, ok2 = (0.0, 0.0, True)
        if w > 0.0:
            k2, f2, ok2 = self._run(self._curve, {'error': error, 'angle': line.angle_rad}, out)
        path_k = (1.0 - w) * k1 + w * k2
        frac = (1.0 - w) * f1 + w * f2
        frac = (1.0 - m.obstacle) * frac + m.obstacle * min(frac, f_obs)
        self._yaw = path_k * speed_mps
        return Steer(path_k, True, error, frac, ok1 and ok2 and ok_o)
