"""Where an obstacle is, from the echoes heard on the way to it: a least-squares fit in the
line's frame.

One echo says only that the nearest surface inside a beam lies at its range: somewhere on an
arc up to a metre wide a few metres out. The middle of the arc is biased toward the beam's
axis by up to 0.4 m (measured on the chicane course), and averaging the middles keeps the bias.
Echoes heard from different places (the cart moves, the sonars sit apart) pin the obstacle
down: for a round obstacle of radius R centred at c, a sonar at m whose beam contains the
direction to c hears ``|c - m| - R``; one whose beam does not, the part inside its cone (the
distance along the cone's edge to the circle). ``Sighting.fit`` finds the c that best agrees
with every echo of one obstacle (Gauss-Newton, a few steps from the last fit), held weakly to
the mean of the arc middles where the echoes alone do not fix it (all heard from straight
behind).

An echo that no other obstacle explains starts a sighting where its arc's middle is, and on a
curve or beside a barrel the middle can be far off: a second cluster of one barrel's echoes, a
metre from the barrel (measured on `extreme` and the chicane). Later readings tell: a beam that
holds a sighting's centre well inside it and reaches past its near side (or hears nothing) has
looked through it. ``look_through`` counts those misses since the sighting's last echo; the law
forgets a sighting at a few.

The frame is the line's: s is the travel [m] at which base_link is abreast of a point, d its
offset from the line [m] (+ = left); echoes are placed in it through the line as the tracker
sees it at that step (``to_line_frame``). No ROS; the fit is one compiled loop (numba).
"""

from __future__ import annotations

import math
from itertools import chain
from typing import Any, NamedTuple

import numpy as np

from agv_common.kernels import Kernel
from agv_follower.perception import LineSample

__all__ = ['Heard', 'Sighting', 'fuse', 'look_through', 'to_line_frame']

_PRIOR = 0.15  # weight of the mean of the arc middles against one echo's range residual
_MAX_HEARD = 40  # echoes a sighting keeps (the latest): enough to fit, bounded work
_MAX_STEP_M = 0.5  # the most a fit step moves the centre [m]
_MAX_SIGHTINGS = 32  # obstacles remembered at once (the oldest go first): bounded work
# A reading looks through a sighting only with its centre in the middle half of the cone, where
# the beam cannot miss a barrel (the simulated one: 9 rays across 30 degrees, 0.33 m apart at 5 m)
_INNER_CONE = 0.5
_RANGE_NOISE = 0.05  # of the range, added to the margin: the sonar's noise and the fit's error


class Heard(NamedTuple):
    """One echo in the line frame: the sonar at (s, d), its beam direction (cos, sin) against
    the line, its range [m], and the middle of its arc (s, d)."""

    s_m: float
    d_m: float
    cos: float
    sin: float
    range_m: float
    mid_s_m: float
    mid_d_m: float


def to_line_frame(line: LineSample, travel_m: float, x: float, y: float) -> tuple[float, float]:
    """A base_link point's (s, d): its travel along the line's arc from the line's foot, and
    its offset from that arc."""
    c, s = math.cos(line.angle_rad), math.sin(line.angle_rad)
    k = line.curvature_1pm if math.isfinite(line.curvature_1pm) else 0.0
    dx, dy = x - line.x_m, y - line.y_m
    along = dx * c + dy * s
    return travel_m + along, -dx * s + dy * c - 0.5 * k * along * along


class Sighting(NamedTuple):
    """One obstacle: its centre (s, d) [m] as fitted, and the echoes it was fitted to."""

    s_m: float
    d_m: float
    heard: tuple[Heard, ...]
    misses: int = 0  # readings since its last echo that looked through its place

    @classmethod
    def first(cls, h: Heard, radius_m: float) -> Sighting:
        """From one echo: the arc's middle, one radius deeper along the beam."""
        return cls(h.mid_s_m + radius_m * h.cos, h.mid_d_m + radius_m * h.sin, (h,))

    def face(self, radius_m: float) -> tuple[float, float]:
        """(s, d) of the surface nearest the line, ahead: what a pass must clear."""
        d = self.d_m - math.copysign(min(radius_m, abs(self.d_m)), self.d_m)
        return self.s_m - radius_m, d

    def fit(self, radius_m: float, half_fov_rad: float, steps: int = 4) -> Sighting:
        """The centre that best explains every echo (see the module's docstring), from the
        last one (a new echo moves it little)."""
        rows = np.fromiter(chain.from_iterable(self.heard), float, 7 * len(self.heard))
        c = _FIT(
            rows.reshape(-1, 7), self.s_m, self.d_m, radius_m, half_fov_rad, steps,
            _PRIOR, _MAX_STEP_M,
        )  # fmt: skip
        return Sighting(c[0], c[1], self.heard)


def _fit_py(
    heard: Any,
    s0: float,
    d0: float,
    radius: float,
    half: float,
    steps: int,
    prior_w: float,
    max_step: float,
) -> tuple[float, float]:
    """Gauss-Newton on the echoes' residuals (``Heard`` rows: sonar s, d, beam cos, sin,
    range, arc middle s, d), held with weight ``prior_w`` to the arc middles' mean one radius
    deeper; each step at most ``max_step`` long. Heard minus expected range, per echo: to the
    circle's near side where the beam holds the centre's direction, else along the cone's
    edge nearest it (where that edge misses the circle, that range plus the miss)."""
    n = heard.shape[0]
    ps = pd = 0.0
    for k in range(n):
        ps += heard[k, 5] + radius * heard[k, 2]
        pd += heard[k, 6] + radius * heard[k, 3]
    ps, pd = ps / n, pd / n
    cs, cd = s0, d0
    w2 = prior_w * prior_w
    for _ in range(steps):
        a11 = a22 = w2  # the normal equations of [jac; prior I] step = [-res; prior (p - c)]
        a12 = 0.0
        b1, b2 = w2 * (ps - cs), w2 * (pd - cd)
        for k in range(n):
            ms, md, us, ud, r = heard[k, 0], heard[k, 1], heard[k, 2], heard[k, 3], heard[k, 4]
            vs, vd = cs - ms, cd - md
            off = math.atan2(us * vd - ud * vs, us * vs + ud * vd)
            if abs(off) <= half:
                dist = max(math.hypot(vs, vd), 1e-9)
                res, js, jd = dist - radius - r, vs / dist, vd / dist
            else:
                edge = math.atan2(ud, us) + math.copysign(half, off)
                es, ed = math.cos(edge), math.sin(edge)
                along = vs * es + vd * ed
                cross = vs * ed - vd * es
                perp = abs(cross)
                sg = 1.0 if cross > 0.0 else (-1.0 if cross < 0.0 else 0.0)
                ps_, pd_ = sg * ed, -sg * es  # d|cross| / dc
                if perp < radius:
                    # Floored near tangency, where the chord's slope grows without bound.
                    chord = math.sqrt(max(radius * radius - perp * perp, (0.1 * radius) ** 2))
                    res = along - chord - r
                    js, jd = es + perp / chord * ps_, ed + perp / chord * pd_
                else:  # meets the hit branch where the edge grazes the circle
                    res = along - r + (perp - radius)
                    js, jd = es + ps_, ed + pd_
            a11 += js * js
            a12 += js * jd
            a22 += jd * jd
            b1 -= js * res
            b2 -= jd * res
        det = a11 * a22 - a12 * a12  # > 0: the prior keeps it positive definite
        ss, sd = (a22 * b1 - a12 * b2) / det, (a11 * b2 - a12 * b1) / det
        size = math.hypot(ss, sd)
        if size > max_step:  # Gauss-Newton far from the fit: no leaps
            ss, sd = ss * max_step / size, sd * max_step / size
        cs, cd = cs + ss, cd + sd
        if math.hypot(ss, sd) < 1e-3:
            break
    return cs, cd


# A fit to 23 echoes takes about 16 us with the echoes' conversion to an array, where the same
# arithmetic on NumPy arrays took about 520 us.
_FIT = Kernel(_fit_py, np.ones((1, 7)), 0.0, 0.0, 0.3, 0.26, 1, 0.15, 0.5)


def compile_fit_kernel() -> None:
    """Compile (or load from numba's cache) the fit, so no control step waits for it."""
    _FIT.compile()


def fuse(
    seen: list[Sighting], heard: list[Heard], gate_m: float, radius_m: float, half_fov_rad: float
) -> list[Sighting]:
    """``seen`` with each of ``heard``: added to the sighting whose face is nearest its arc's
    middle within ``gate_m``, else a new sighting (at most ``_MAX_SIGHTINGS``: the oldest go);
    then each sighting that gained echoes is refitted once."""
    seen = list(seen)
    touched: set[int] = set()
    for h in heard:
        best, best_i = math.inf, -1
        for i, q in enumerate(seen):
            fs, fd = q.face(radius_m)
            dist = math.hypot(fs - h.mid_s_m, fd - h.mid_d_m)
            if dist <= gate_m and dist < best:
                best, best_i = dist, i
        if best_i < 0:
            seen.append(Sighting.first(h, radius_m))
        else:
            q = seen[best_i]
            seen[best_i] = q._replace(heard=(*q.heard[-_MAX_HEARD + 1 :], h))
            touched.add(best_i)
    seen = [q.fit(radius_m, half_fov_rad) if i in touched else q for i, q in enumerate(seen)]
    return seen[-_MAX_SIGHTINGS:]


def look_through(
    seen: list[Sighting],
    sonar: tuple[float, float, float, float],
    range_m: float,
    radius_m: float,
    half_fov_rad: float,
    reach_m: float,
    margin_m: float,
) -> list[Sighting]:
    """``seen`` with a miss counted on each sighting that one reading looked through: the sonar
    at (s, d) with its beam's (cos, sin) against the line, ``sonar``; its range (inf: no echo).
    Only a centre in the middle of the beam, with its near side within ``reach_m``, counts, and
    only a range beyond that near side by ``margin_m`` and 5 % more."""
    ms, md, us, ud = sonar
    cos_inner = math.cos(_INNER_CONE * half_fov_rad)
    out = []
    for q in seen:
        vs, vd = q.s_m - ms, q.d_m - md
        dist = math.hypot(vs, vd)
        near = dist - radius_m
        if (
            0.0 < near <= reach_m
            and us * vs + ud * vd >= cos_inner * dist
            and range_m > near * (1.0 + _RANGE_NOISE) + margin_m
        ):
            q = q._replace(misses=q.misses + 1)
        out.append(q)
    return out
