"""The world the simulated cart drives in: terrain, the painted line and obstacles.

A world is a plain YAML mapping (see docs/architecture.md, "World files")::

    start: {x: 0.0, y: 0.0, yaw_deg: 0.0}
    terrain: {type: flat}           # or plane {slope_x, slope_y}, or hills [{x, y, h, sigma}]
    line:
      width_m: 0.076
      style: bright                           # bright line on dark ground, or dark on light
      dash: {on_m: 1.0, off_m: 0.5}           # optional
      points: [[0, 0], [10, 0]]               # a polyline [m], or instead:
      segments: [{straight: 5.0}, {arc: {radius: 6.0, angle_deg: 90}}]   # from `start`
    obstacles:
      - {type: cylinder, x: 8.0, y: 0.5, radius: 0.3, height: 1.0}
      - {type: box, x: 4.0, y: -2.0, yaw_deg: 0, length: 1.0, width: 0.5, height: 0.8}

The line lies on the terrain, so it runs in 3-D where the ground has elevation. Everything here is
numpy and imports no rclpy; the camera, sonar and cart simulators all read the same World.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import ArrayLike, NDArray

from agv_common.config import check_keys
from agv_common.errors import ConfigError

__all__ = ['Line', 'Obstacle', 'Terrain', 'World', 'load_world']

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Terrain:
    """Ground elevation z(x, y) [m]: flat, an inclined plane, or a sum of Gaussian hills."""

    slope_x: float = 0.0
    slope_y: float = 0.0
    hills: tuple[tuple[float, float, float, float], ...] = ()  # (x, y, height, sigma) [m]

    def height(self, x: ArrayLike, y: ArrayLike) -> Array:
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        z = self.slope_x * x + self.slope_y * y
        for hx, hy, h, s in self.hills:
            z = z + h * np.exp(-((x - hx) ** 2 + (y - hy) ** 2) / (2.0 * s * s))
        return np.asarray(z, dtype=float)

    def gradient(self, x: float, y: float) -> tuple[float, float]:
        """(dz/dx, dz/dy) at one point."""
        gx, gy = self.slope_x, self.slope_y
        for hx, hy, h, s in self.hills:
            e = h * math.exp(-((x - hx) ** 2 + (y - hy) ** 2) / (2.0 * s * s))
            gx -= e * (x - hx) / (s * s)
            gy -= e * (y - hy) / (s * s)
        return gx, gy


_NEAR_CHUNK = 2048  # points per batch in Line.project_near


@dataclass(frozen=True)
class Line:
    """The painted line as a dense polyline in the world's x-y plane; z comes from the terrain."""

    points: Array  # (N, 2) [m]
    width_m: float = 0.076
    bright: bool = True
    dash_on_m: float = 0.0  # 0: solid
    dash_off_m: float = 0.0

    @cached_property
    def arclength(self) -> Array:
        """Cumulative length at each vertex [m]."""
        d = np.hypot(*np.diff(self.points, axis=0).T)
        return np.concatenate([[0.0], np.cumsum(d)])

    @cached_property
    def _segments(self) -> tuple[Any, Array, Array, Array, float]:
        """A k-d tree of the vertices, segment starts, vectors, squared lengths, half the
        longest segment: built once, so projecting costs log(N), not N, per point."""
        from scipy.spatial import cKDTree

        seg = np.diff(self.points, axis=0)
        len2 = np.maximum((seg**2).sum(axis=1), 1e-12)
        half = 0.5 * float(np.sqrt(len2.max()))
        return cKDTree(self.points), self.points[:-1], seg, len2, half

    def project(self, xy: ArrayLike) -> tuple[Array, Array, Array]:
        """For points (M, 2): signed lateral distance [m] (positive: point left of the line's
        direction), the line's heading there [rad], and the arclength of the foot [m].

        The nearest segment (the first of equals) has an end within d + L/2 of the point, d the
        distance to the nearest vertex and L the longest segment: only those are measured.
        """
        p = np.asarray(xy, dtype=float).reshape(-1, 2)
        if len(p) == 0:
            empty = np.zeros(0)
            return empty, empty.copy(), empty.copy()
        tree, start, seg, len2, half = self._segments
        d0, _ = tree.query(p)
        near = tree.query_ball_point(p, d0 * (1.0 + 1e-9) + half + 1e-9)
        owner = np.repeat(np.arange(len(p)), [len(v) for v in near])
        verts = np.concatenate([np.asarray(v, dtype=np.intp) for v in near])
        cand = np.concatenate([verts - 1, verts])
        owner = np.concatenate([owner, owner])
        ok = (cand >= 0) & (cand < len(seg))
        cand, owner = cand[ok], owner[ok]
        q = p[owner]
        a, s = start[cand], seg[cand]
        rel = q - a
        t = np.clip((rel * s).sum(axis=1) / len2[cand], 0.0, 1.0)
        d2 = ((q - (a + t[:, None] * s)) ** 2).sum(axis=1)
        order = np.lexsort((cand, d2, owner))
        first = order[np.r_[True, owner[order][1:] != owner[order][:-1]]]
        k, t, rel, s = cand[first], t[first], rel[first], s[first]
        cross = s[:, 0] * rel[:, 1] - s[:, 1] * rel[:, 0]
        dist = np.sqrt(d2[first]) * np.where(cross >= 0.0, 1.0, -1.0)
        heading = np.arctan2(s[:, 1], s[:, 0])
        arc = self.arclength[k] + t * np.sqrt(len2[k])
        return dist, heading, arc

    def project_near(
        self, xy: ArrayLike, around_arc: ArrayLike, window_m: float
    ) -> tuple[Array, Array, Array]:
        """``project``, but each point only onto the part of the line whose arclength lies within
        ``window_m`` of its ``around_arc``: where the line passes near itself (a figure eight's
        crossing, a hairpin's two legs), the branch the cart is on, not the nearest one."""
        p = np.asarray(xy, dtype=float).reshape(-1, 2)
        c = np.broadcast_to(np.asarray(around_arc, dtype=float), (len(p),))
        if len(p) == 0:
            empty = np.zeros(0)
            return empty, empty.copy(), empty.copy()
        if len(p) > _NEAR_CHUNK:  # bound the (points x window) temporaries
            parts = [
                self.project_near(p[i : i + _NEAR_CHUNK], c[i : i + _NEAR_CHUNK], window_m)
                for i in range(0, len(p), _NEAR_CHUNK)
            ]
            dist, heading, arc = (np.concatenate(x) for x in zip(*parts, strict=True))
            return dist, heading, arc
        _, start, seg, len2, _ = self._segments
        arc = self.arclength
        n = len(seg)
        lo = np.clip(np.searchsorted(arc, c - window_m, side='right') - 1, 0, n - 1)
        hi = np.clip(np.searchsorted(arc, c + window_m, side='left'), lo + 1, n)
        width = int((hi - lo).max())
        idx = lo[:, None] + np.arange(width)[None, :]  # (M, W) segment indices
        valid = idx < hi[:, None]
        idx = np.minimum(idx, n - 1)
        a, s = start[idx], seg[idx]
        rel = p[:, None, :] - a
        t = np.clip((rel * s).sum(axis=2) / len2[idx], 0.0, 1.0)
        d2 = ((rel - t[..., None] * s) ** 2).sum(axis=2)
        d2 = np.where(valid, d2, np.inf)
        j = np.argmin(d2, axis=1)  # the first of equals, as project
        rows = np.arange(len(p))
        k, tk, relk, sk = idx[rows, j], t[rows, j], rel[rows, j], s[rows, j]
        cross = sk[:, 0] * relk[:, 1] - sk[:, 1] * relk[:, 0]
        dist = np.sqrt(d2[rows, j]) * np.where(cross >= 0.0, 1.0, -1.0)
        heading = np.arctan2(sk[:, 1], sk[:, 0])
        return dist, heading, arc[k] + tk * np.sqrt(len2[k])

    def project_track(self, xy: ArrayLike, window_m: float = 1.0) -> tuple[Array, Array, Array]:
        """``project`` for a trajectory, sample after sample, keeping the arclength continuous: a
        sample whose nearest foot is more than ``window_m`` along the line from the last one is
        projected near the last one instead (metrics score the branch the cart drives)."""
        p = np.asarray(xy, dtype=float).reshape(-1, 2)
        dist, heading, arc = self.project(p)
        prev = float(arc[0]) if len(arc) else 0.0
        for i in range(len(p)):
            if abs(arc[i] - prev) > window_m:
                d, h, a = self.project_near(p[i : i + 1], prev, window_m)
                dist[i], heading[i], arc[i] = d[0], h[0], a[0]
            prev = float(arc[i])
        return dist, heading, arc

    def painted(self, arc: ArrayLike) -> NDArray[np.bool_]:
        """Whether paint is present at these arclengths (dashes)."""
        arc = np.asarray(arc, dtype=float)
        if self.dash_on_m <= 0.0 or self.dash_off_m <= 0.0:
            return np.ones(arc.shape, dtype=bool)
        return np.mod(arc, self.dash_on_m + self.dash_off_m) < self.dash_on_m


@dataclass(frozen=True)
class Obstacle:
    """A cylinder (radius) or a box (length along its yaw, width), standing on the ground."""

    kind: str
    x: float
    y: float
    height: float = 1.0
    radius: float = 0.3
    length: float = 1.0
    width: float = 1.0
    yaw: float = 0.0

    def raycast(self, origin: ArrayLike, directions: ArrayLike) -> Array:
        """Distance [m] along unit 2-D ``directions`` (K, 2) from ``origin`` to the first hit,
        ``inf`` where the ray misses (rays that start inside hit at 0)."""
        o = np.asarray(origin, dtype=float)
        d = np.atleast_2d(np.asarray(directions, dtype=float))
        if self.kind == 'cylinder':
            oc = o - np.array([self.x, self.y])
            b = d @ oc
            c = oc @ oc - self.radius**2
            disc = b * b - c
            with np.errstate(invalid='ignore'):
                t = -b - np.sqrt(disc)
            t = np.where(c <= 0.0, 0.0, t)
            return np.where((disc >= 0.0) & (t >= 0.0), t, np.inf)
        # Box: slab test in the box frame.
        cy, sy = math.cos(self.yaw), math.sin(self.yaw)
        rot = np.array([[cy, sy], [-sy, cy]])
        ol = rot @ (o - np.array([self.x, self.y]))
        dl = d @ rot.T
        half = np.array([self.length / 2.0, self.width / 2.0])
        with np.errstate(divide='ignore', invalid='ignore'):
            t1 = (-half - ol) / dl
            t2 = (half - ol) / dl
        tmin = np.nanmax(np.minimum(t1, t2), axis=1)
        tmax = np.nanmin(np.maximum(t1, t2), axis=1)
        hit = tmax >= np.maximum(tmin, 0.0)
        return np.where(hit, np.maximum(tmin, 0.0), np.inf)


@dataclass(frozen=True)
class World:
    line: Line
    terrain: Terrain = field(default_factory=Terrain)
    obstacles: tuple[Obstacle, ...] = ()
    start: tuple[float, float, float] = (0.0, 0.0, 0.0)  # x [m], y [m], yaw [rad]

    def raycast(self, origin: ArrayLike, directions: ArrayLike) -> Array:
        """Nearest obstacle distance [m] along each direction, ``inf`` for none."""
        d = np.atleast_2d(np.asarray(directions, dtype=float))
        out = np.full(len(d), np.inf)
        for ob in self.obstacles:
            out = np.minimum(out, ob.raycast(origin, d))
        return out


def _segments_to_points(start: tuple[float, float, float], segs: list[Any], step: float) -> Array:
    x, y, yaw = start
    pts = [(x, y)]
    for i, seg in enumerate(segs):
        if not isinstance(seg, dict) or len(seg) != 1:
            msg = f'line.segments[{i}]: expected one of {{straight: L}} or {{arc: {{...}}}}'
            raise ConfigError(msg)
        ((kind, val),) = seg.items()
        if kind == 'straight':
            length = float(val)
            n = max(1, math.ceil(length / step))
            for k in range(1, n + 1):
                pts.append((x + math.cos(yaw) * length * k / n, y + math.sin(yaw) * length * k / n))
            x, y = pts[-1]
        elif kind == 'arc':
            check_keys(val, {'radius', 'angle_deg'}, f'line.segments[{i}].arc')
            r = float(val['radius'])
            ang = math.radians(float(val['angle_deg']))  # positive: turn left
            if r <= 0.0:
                msg = f'line.segments[{i}].arc.radius must be positive, got {r}'
                raise ConfigError(msg)
            sign = 1.0 if ang >= 0 else -1.0
            cx, cy = x - sign * r * math.sin(yaw), y + sign * r * math.cos(yaw)
            n = max(2, math.ceil(abs(ang) * r / step))
            phi0 = yaw - sign * math.pi / 2.0
            for k in range(1, n + 1):
                phi = phi0 + ang * k / n
                pts.append((cx + r * math.cos(phi), cy + r * math.sin(phi)))
            x, y = pts[-1]
            yaw += ang
        else:
            msg = f'line.segments[{i}]: unknown segment kind {kind!r} (straight, arc)'
            raise ConfigError(msg)
    return np.array(pts, dtype=float)


def _f(d: dict[str, Any], key: str, default: float) -> float:
    v = d.get(key, default)
    try:
        out = float(v)
    except (TypeError, ValueError):
        msg = f'{key}: expected a number, got {v!r}'
        raise ConfigError(msg) from None
    if not math.isfinite(out):
        msg = f'{key}: must be finite, got {v!r}'
        raise ConfigError(msg)
    return out


_OBSTACLE_KEYS = {'type', 'x', 'y', 'height', 'radius', 'length', 'width', 'yaw_deg'}


def world_from_dict(doc: dict[str, Any], step_m: float = 0.05) -> World:
    """Build a World from a parsed YAML mapping; ConfigError names the offending key, and an
    unknown key inside a section (``obstacles[0].raduis``) by its path. Top-level keys other
    than the world's are left to the caller (a course file adds its own sections)."""
    if not isinstance(doc, dict):
        msg = 'a world file must be a YAML mapping'
        raise ConfigError(msg)
    st = check_keys(doc.get('start', {}) or {}, {'x', 'y', 'yaw_deg'}, 'start')
    start = (_f(st, 'x', 0.0), _f(st, 'y', 0.0), math.radians(_f(st, 'yaw_deg', 0.0)))
    ln = check_keys(
        doc.get('line') or {}, {'points', 'segments', 'width_m', 'style', 'dash'}, 'line'
    )
    if 'points' in ln:
        pts = np.asarray(ln['points'], dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 2 or not np.isfinite(pts).all():
            msg = 'line.points: need at least two finite [x, y] points'
            raise ConfigError(msg)
    elif 'segments' in ln:
        pts = _segments_to_points(start, list(ln['segments']), step_m)
    else:
        msg = 'line: give either points or segments'
        raise ConfigError(msg)
    dash = check_keys(ln.get('dash') or {}, {'on_m', 'off_m'}, 'line.dash')
    style = ln.get('style', 'bright')
    if style not in ('bright', 'dark'):
        msg = f"line.style: 'bright' or 'dark', got {style!r}"
        raise ConfigError(msg)
    line = Line(
        points=pts,
        width_m=_f(ln, 'width_m', 0.076),
        bright=style == 'bright',
        dash_on_m=_f(dash, 'on_m', 0.0),
        dash_off_m=_f(dash, 'off_m', 0.0),
    )
    tr = check_keys(
        doc.get('terrain') or {'type': 'flat'}, {'type', 'slope_x', 'slope_y', 'hills'}, 'terrain'
    )
    kind = tr.get('type', 'flat')
    if kind == 'flat':
        terrain = Terrain()
    elif kind == 'plane':
        terrain = Terrain(slope_x=_f(tr, 'slope_x', 0.0), slope_y=_f(tr, 'slope_y', 0.0))
    elif kind == 'hills':
        hills = tuple(
            (_f(h, 'x', 0.0), _f(h, 'y', 0.0), _f(h, 'h', 0.0), _f(h, 'sigma', 1.0))
            for j, h in enumerate(tr.get('hills', []))
            if check_keys(h, {'x', 'y', 'h', 'sigma'}, f'terrain.hills[{j}]')
        )
        terrain = Terrain(hills=hills)
    else:
        msg = f'terrain.type: flat, plane or hills, got {kind!r}'
        raise ConfigError(msg)
    obstacles = []
    for i, ob in enumerate(doc.get('obstacles') or []):
        check_keys(ob, _OBSTACLE_KEYS, f'obstacles[{i}]')
        kind = ob.get('type')
        if kind not in ('cylinder', 'box'):
            msg = f'obstacles[{i}].type: cylinder or box, got {kind!r}'
            raise ConfigError(msg)
        obstacles.append(
            Obstacle(
                kind=kind,
                x=_f(ob, 'x', 0.0),
                y=_f(ob, 'y', 0.0),
                height=_f(ob, 'height', 1.0),
                radius=_f(ob, 'radius', 0.3),
                length=_f(ob, 'length', 1.0),
                width=_f(ob, 'width', 1.0),
                yaw=math.radians(_f(ob, 'yaw_deg', 0.0)),
            )
        )
    return World(line=line, terrain=terrain, obstacles=tuple(obstacles), start=start)


def load_world(path: str | Path) -> World:
    """Read a world YAML file; a missing or malformed file raises ConfigError naming it."""
    try:
        doc = yaml.safe_load(Path(path).read_text())
    except (OSError, yaml.YAMLError) as err:
        msg = f'cannot read world file {path}: {err}'
        raise ConfigError(msg) from None
    try:
        return world_from_dict(doc)
    except ConfigError as err:
        msg = f'{path}: {err}'
        raise ConfigError(msg) from None
    except (TypeError, ValueError, KeyError, AttributeError) as err:
        msg = f'{path}: malformed world description: {err!r}'
        raise ConfigError(msg) from None
