"""What a follower knows at an instant: the line (if fresh), how long it has been lost, the
sonar echoes as points in base_link, and whether any sonar is stale.

Inputs are stored as they arrive (``on_line``, ``on_range``) and judged at the control step
(``observe``), with the time passed in, so this is deterministic and tested without ROS. Nothing
raises at run time: NaN or infinite values are counted and ignored.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np

from agv_common.errors import ConfigError
from agv_common.kernels import Kernel
from agv_follower.config import FollowerConfig

__all__ = [
    'Echo',
    'LineSample',
    'Percept',
    'Perception',
    'arc_offset',
    'chord_sample',
    'goal_point',
]

_ARC_TOLERANCE_M = 0.15  # range noise and the beam's own spread


def _arc_middles_py(
    mounts: Any,
    ranges: Any,
    neighbours: Any,
    dirs: Any,
    cos_half: float,
    tolerance_m: float,
    out: Any,
) -> None:
    """For each beam i with a finite range (mount row x, y, cos, sin): the mean of the points
    of its arc (the axis turned by each of ``dirs``) that no neighbouring beam rules out, into
    ``out[i]`` (left as it was where all are). A neighbour that heard farther, or nothing (inf),
    rules out the points inside its cone: it would have heard them."""
    for i in range(ranges.size):
        if not math.isfinite(ranges[i]):
            continue
        mx, my, c, s = mounts[i, 0], mounts[i, 1], mounts[i, 2], mounts[i, 3]
        sx, sy, n = 0.0, 0.0, 0
        for a in range(dirs.shape[0]):
            dc, ds = dirs[a, 0], dirs[a, 1]
            ux, uy = c * dc - s * ds, s * dc + c * ds  # the beam axis turned by the step
            px, py = mx + ranges[i] * ux, my + ranges[i] * uy
            kept = True
            for j in range(ranges.size):
                r = ranges[j]
                if not neighbours[i, j] or math.isnan(r):
                    continue
                dx, dy = px - mounts[j, 0], py - mounts[j, 1]
                dist = math.hypot(dx, dy)
                if (
                    r > dist + tolerance_m
                    and dx * mounts[j, 2] + dy * mounts[j, 3] >= cos_half * dist
                ):
                    kept = False
                    break
            if kept:
                sx, sy, n = sx + px, sy + py, n + 1
        if n:
            out[i, 0], out[i, 1] = sx / n, sy / n


_ARC_MIDDLES = Kernel(  # no fastmath: the same numbers as the Python loop; warmed on one sonar
    _arc_middles_py, *(np.zeros((1, 4)), np.ones(1), np.zeros((1, 1), np.bool_)),
    *(np.zeros((1, 2)), 1.0, 0.1, np.zeros((1, 2))),
)  # fmt: skip


def compile_arc_kernel() -> None:
    """Compile (or load from numba's cache) the arc kernel, so no control step waits for it: a
    law that asks for arcs calls this while it starts (the baselines never load numba)."""
    _ARC_MIDDLES.compile()


class LineSample(NamedTuple):
    """The line in base_link: the foot of the perpendicular from base_link (x, y; y is the
    distance, > 0 = line to the left), its direction [rad], its curvature [1/m] (> 0 = bending
    left; NaN = not measured) and the image's stamp [s]. A chord (``chord_sample``) also gives
    where along it, from the foot, its first and last window points lie [m]: the arc of that
    curvature passes through both (NaN: a line with no chord, such as line/pose)."""

    x_m: float
    y_m: float
    angle_rad: float
    curvature_1pm: float
    stamp_s: float
    chord_from_m: float = math.nan
    chord_to_m: float = math.nan


def arc_offset(line: LineSample, along_m: float) -> float:
    """The line's offset [m] (> 0 = left) from its straight ray at ``along_m`` from the foot:
    on the circle of its curvature through the chord's two ends, or tangent to the ray at the
    foot where no chord is known (0 where no curvature is). Beyond the circle's half-turn the
    offset stays the half-turn's. On a curve the difference matters: on a 12 m arc, with the
    windows 1.3-2.4 m ahead, a circle tangent at the foot lies 0.5 m beside the line 4 m
    ahead."""
    k = line.curvature_1pm
    if not math.isfinite(k) or k == 0.0:
        return 0.0
    r = 1.0 / abs(k)
    s1, s2 = line.chord_from_m, line.chord_to_m
    if math.isfinite(s1) and math.isfinite(s2) and abs(s2 - s1) < 2.0 * r:
        mid, base = 0.5 * (s1 + s2), math.sqrt(r * r - 0.25 * (s2 - s1) ** 2)
    else:
        mid, base = 0.0, r
    u = min(abs(along_m - mid), r)
    return (base - math.sqrt(r * r - u * u)) * (1.0 if k > 0.0 else -1.0)


class Echo(NamedTuple):
    """One fresh echo: the sonar, its range [m], the echo's point on the beam axis in base_link
    [m] (base_link where the sonar heard it), and its stamp [s]. A sonar fires a few times a
    second, so the same echo stays fresh for several control steps."""

    name: str
    range_m: float
    x_m: float
    y_m: float
    stamp_s: float = math.nan


def _on_axis(e: Echo) -> tuple[float, float]:
    return e.x_m, e.y_m


class Percept(NamedTuple):
    line: LineSample | None  # None unless fresh
    lost_for_s: float  # since the last fresh line (0 while fresh; inf if never seen)
    angle_rate_rps: float  # low-pass rate of change of the line angle [rad/s]
    echoes: tuple[Echo, ...]
    nearest_m: float  # nearest fresh echo of any sonar [m], inf for none
    path_gap_m: float  # gap from the body front to the nearest echo in the path [m], inf
    # (any echo nearer than contact_stop_m counts as in the path)
    blind: bool  # some sonar is stale or silent (none heard yet counts)
    # Where along its beam's arc an echo's obstacle is likeliest: the middle (base_link, m) of
    # the part of the arc no other sonar contradicts (inside another beam, nearer than its
    # echo, it would have been heard there). Computed on demand: only a law that places
    # obstacles asks.
    arc_middle: Callable[[Echo], tuple[float, float]] = _on_axis
    now_s: float = math.nan  # the step's instant (node clock) [s]
    # Every fresh reading (sonar, range [m], stamp [s]), inf = nothing in the cone
    readings: tuple[tuple[str, float, float], ...] = ()


def chord_sample(points: list[tuple[float, float]], stamp_s: float) -> LineSample | None:
    """The line through the first and last window point (the paper's two-window ISCAN line),
    with the curvature of the circle through first, middle and last where there are three.
    None for fewer than two distinct points."""
    if len(points) < 2:
        return None
    (x0, y0), (x1, y1) = points[0], points[-1]
    length = math.hypot(x1 - x0, y1 - y0)
    if not length > 1e-6:
        return None
    dx, dy = (x1 - x0) / length, (y1 - y0) / length
    dist = -x0 * dy + y0 * dx  # first point . n, n = (-dy, dx)
    kappa = math.nan
    if len(points) >= 3:
        xm, ym = points[len(points) // 2]
        a = math.hypot(xm - x0, ym - y0)
        b = math.hypot(x1 - xm, y1 - ym)
        if a > 1e-6 and b > 1e-6:
            cross = (xm - x0) * (y1 - y0) - (ym - y0) * (x1 - x0)
            kappa = 2.0 * cross / (a * b * length)  # > 0: the middle lies right of the chord
    return LineSample(
        -dist * dy,
        dist * dx,
        math.atan2(dy, dx),
        kappa,
        stamp_s,
        x0 * dx + y0 * dy,  # along the chord from its foot (foot . direction = 0)
        x1 * dx + y1 * dy,
    )


def goal_point(line: LineSample, lookahead_m: float) -> tuple[float, float]:
    """The point on the line ray at distance ``lookahead_m`` from base_link, ahead along the line.

    If the line is farther away than the lookahead, the ray never reaches the circle: the goal is
    then the line's nearest point, which turns the cart straight toward it.
    """
    ux, uy = math.cos(line.angle_rad), math.sin(line.angle_rad)
    b = line.x_m * ux + line.y_m * uy  # along-line coordinate of base_link's projection, negated
    disc = b * b - (line.x_m**2 + line.y_m**2 - lookahead_m**2)
    s = -b + math.sqrt(disc) if disc >= 0.0 else -b
    return line.x_m + s * ux, line.y_m + s * uy


class Perception:
    """Stores inputs; ``observe(now)`` judges their freshness."""

    def __init__(self, cfg: FollowerConfig) -> None:
        n = len(cfg.sonar_names)
        if n and not len(cfg.sonar_x_m) == len(cfg.sonar_y_m) == len(cfg.sonar_yaws_rad) == n:
            msg = (
                f'sonar_names has {n} entries but sonar_x_m, sonar_y_m and sonar_yaws_rad have '
                f'{len(cfg.sonar_x_m)}, {len(cfg.sonar_y_m)} and {len(cfg.sonar_yaws_rad)}'
            )
            raise ConfigError(msg)
        if cfg.lost_timeout_s < cfg.pose_timeout_s:
            msg = (
                f'lost_timeout_s ({cfg.lost_timeout_s} s) is shorter than pose_timeout_s '
                f'({cfg.pose_timeout_s} s): the cart would stop before it knew vision was lost'
            )
            raise ConfigError(msg)
        self.cfg = cfg
        mounts = zip(cfg.sonar_x_m, cfg.sonar_y_m, cfg.sonar_yaws_rad, strict=True) if n else ()
        self._mounts = {
            name: (x, y, math.cos(yaw), math.sin(yaw))
            for name, (x, y, yaw) in zip(cfg.sonar_names, mounts, strict=False)
        }
        half = 0.5 * cfg.sonar_fov_rad
        self._cos_half = math.cos(half)
        self._arc_dirs = np.array(
            [(math.cos(half * k / 3), math.sin(half * k / 3)) for k in range(-3, 4)]
        )
        self._index = {name: i for i, name in enumerate(self._mounts)}
        self._mount_rows = np.array(list(self._mounts.values()), dtype=float).reshape(-1, 4)
        # Only beams pointing within two cone widths of each other can rule out each other's
        # arcs at the ranges that matter.
        yaw = dict(zip(cfg.sonar_names, cfg.sonar_yaws_rad, strict=False))
        yaws = np.array([yaw[n] for n in self._index], dtype=float)
        self._neighbours = np.abs(yaws[:, None] - yaws[None, :]) <= 4.0 * half
        np.fill_diagonal(self._neighbours, False)
        self._ranges: dict[str, tuple[float, float]] = {}  # name -> (range m, stamp s)
        self._line: LineSample | None = None
        self._angle_rate = 0.0
        self._last_seen_s: float | None = None
        self.counters = {
            'nan_pose': 0,
            'nan_range': 0,
            'unknown_sonar': 0,
            'stale_pose_steps': 0,
            'stale_sonar_steps': 0,
        }

    def on_line(self, sample: LineSample) -> bool:
        """Store a line; NaN or inf (a NaN curvature is "not measured") is counted, ignored."""
        finite = (sample.x_m, sample.y_m, sample.angle_rad, sample.stamp_s)
        if not all(math.isfinite(v) for v in finite) or math.isinf(sample.curvature_1pm):
            self.counters['nan_pose'] += 1
            return False
        last = self._line
        if last is not None:
            dt = sample.stamp_s - last.stamp_s
            if 0.0 < dt <= self.cfg.pose_timeout_s:
                raw = (sample.angle_rad - last.angle_rad) / dt
                alpha = dt / (self.cfg.rate_filter_tau_s + dt)
                self._angle_rate += alpha * (raw - self._angle_rate)
            elif dt > self.cfg.pose_timeout_s:
                self._angle_rate = 0.0  # a gap: the old pose says nothing about the rate
        self._line = sample
        return True

    def on_range(self, name: str, range_m: float, stamp_s: float) -> bool:
        """Store a sonar range (+inf = no echo, -inf = too close, REP-117); NaN is ignored."""
        if name not in self._mounts:
            self.counters['unknown_sonar'] += 1
            return False
        if math.isnan(range_m) or not math.isfinite(stamp_s):
            self.counters['nan_range'] += 1
            return False
        self._ranges[name] = (max(range_m, 0.0), stamp_s)
        return True

    def _arc_middles(self, ranges: list[float]) -> Callable[[Echo], tuple[float, float]]:
        """Each echo's arc middle for these ranges (NaN = not fresh), for every beam at the
        first ask: one compiled pass of about 3 us, where the same loops in Python took 11 us
        an echo. Nothing is computed for a law that never asks."""

        @functools.cache
        def middles() -> list[list[float]]:
            out = np.full((len(self._index), 2), math.nan)
            _ARC_MIDDLES(
                self._mount_rows, np.array(ranges), self._neighbours, self._arc_dirs,
                self._cos_half, _ARC_TOLERANCE_M, out,
            )  # fmt: skip
            return out.tolist()

        def arc_middle(e: Echo) -> tuple[float, float]:
            x, y = middles()[self._index[e.name]]
            # The whole arc ruled out, or an echo of another step: its own axis point.
            return (x, y) if math.isfinite(x) and math.isfinite(y) else _on_axis(e)

        return arc_middle

    def observe(self, now_s: float) -> Percept:
        cfg = self.cfg
        line = self._line
        fresh = line is not None and now_s - line.stamp_s <= cfg.pose_timeout_s
        if fresh:
            self._last_seen_s = now_s
        elif line is not None:
            self.counters['stale_pose_steps'] += 1
        # Never seen a line since start: lost for ever, so the cart does not creep off blind.
        lost_for = math.inf if self._last_seen_s is None else now_s - self._last_seen_s
        echoes: list[Echo] = []
        blind = False
        nearest = gap = math.inf
        half = cfg.body_half_width_m + cfg.path_margin_m
        for name, (mx, my, c, s) in self._mounts.items():
            r = self._ranges.get(name)
            if r is None or now_s - r[1] > cfg.sonar_timeout_s:
                blind = True
                continue
            if math.isinf(r[0]):
                continue
            e = Echo(name, r[0], mx + r[0] * c, my + r[0] * s, r[1])
            echoes.append(e)
            nearest = min(nearest, e.range_m)
            if e.x_m > 0.0 and abs(e.y_m) <= half:
                gap = min(gap, max(0.0, e.x_m - cfg.body_front_m))
            if e.range_m < cfg.contact_stop_m:  # about to touch, wherever it is
                gap = min(gap, e.range_m)
        if blind:
            self.counters['stale_sonar_steps'] += 1
        heard = [math.nan] * len(self._index)  # fresh ranges (inf: nothing in the cone)
        readings = []
        for name, (range_m, stamp_s) in self._ranges.items():
            if now_s - stamp_s <= cfg.sonar_timeout_s:
                heard[self._index[name]] = range_m
                readings.append((name, range_m, stamp_s))
        return Percept(
            line if fresh else None,
            0.0 if fresh else lost_for,
            self._angle_rate if fresh else 0.0,
            tuple(echoes),
            nearest,
            gap,
            blind,
            self._arc_middles(heard),
            now_s,
            tuple(readings),
        )
