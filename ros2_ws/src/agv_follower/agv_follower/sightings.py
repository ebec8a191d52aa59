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

The frame is the line's: s is the travel [m] at which base_link is abreast of a point, d its
offset from the line [m] (+ = left); echoes are placed in it through the line as the tracker
sees it at that step (``to_line_frame``). Pure numpy, no ROS.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from agv_follower.perception import LineSample

__all__ = ['Heard', 'Sighting', 'fuse', 'to_line_frame']

_PRIOR = 0.15  # weight of the mean of the arc middles against one echo's range residual
_MAX_HEARD = 40  # echoes a sighting keeps (the latest): enough to fit, bounded work
_MAX_STEP_M = 0.5  # the most a fit step moves the centre [m]
_MAX_SIGHTINGS = 32  # obstacles remembered at once (the oldest go first): bounded work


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
        h = np.array(self.heard)
        m, u, r = h[:, 0:2], h[:, 2:4], h[:, 4]
        prior = h[:, 5:7].mean(axis=0) + radius_m * u.mean(axis=0)
        c = np.array([self.s_m, self.d_m])
        for _ in range(steps):
            res, jac = _residuals(c, m, u, r, radius_m, half_fov_rad)
            # The normal equations of [jac; prior I] step = [-res; prior (prior_c - c)].
            jtj = jac.T @ jac + _PRIOR**2 * np.eye(2)
            step = np.linalg.solve(jtj, -jac.T @ res + _PRIOR**2 * (prior - c))
            size = float(np.hypot(*step))
            if size > _MAX_STEP_M:  # Gauss-Newton far from the fit: no leaps
                step *= _MAX_STEP_M / size
            c = c + step
            if float(np.hypot(*step)) < 1e-3:
                break
        return Sighting(float(c[0]), float(c[1]), self.heard)


def _residuals(
    c: NDArray[np.float64],
    m: NDArray[np.float64],
    u: NDArray[np.float64],
    r: NDArray[np.float64],
    radius_m: float,
    half_rad: float,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Heard minus expected range of a circle at ``c`` for each echo, and its gradient in c:
    to the circle's near side where the beam holds its centre's direction, else along the
    cone's edge nearest it (where that edge misses the circle, that range plus the miss)."""
    v = c - m
    dist = np.maximum(np.hypot(v[:, 0], v[:, 1]), 1e-9)
    off = np.arctan2(u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0], (u * v).sum(axis=1))
    inside = np.abs(off) <= half_rad
    edge = np.arctan2(u[:, 1], u[:, 0]) + np.sign(off) * half_rad
    e = np.column_stack([np.cos(edge), np.sin(edge)])
    along = (v * e).sum(axis=1)
    cross = v[:, 0] * e[:, 1] - v[:, 1] * e[:, 0]
    perp = np.abs(cross)
    d_perp = np.sign(cross)[:, None] * np.column_stack([e[:, 1], -e[:, 0]])
    hits = perp < radius_m
    # Floored near tangency, where the chord's slope grows without bound.
    chord = np.sqrt(np.maximum(radius_m**2 - perp**2, (0.1 * radius_m) ** 2))
    miss = along - r + (perp - radius_m)  # meets the hit branch where the edge grazes it
    res = np.where(inside, dist - radius_m - r, np.where(hits, along - chord - r, miss))
    d_hit = e + (perp / chord)[:, None] * d_perp
    jac = np.where(inside[:, None], v / dist[:, None], np.where(hits[:, None], d_hit, e + d_perp))
    return res, jac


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
