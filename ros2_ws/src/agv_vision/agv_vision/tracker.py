"""The ISCAN-style line tracker: computer-controlled windows, region centroids, line geometry.

As in the paper (section IV), the computer places windows on the image (three by default, near
first); in each, the tracker returns the centroid of the brightest (or darkest) region. Outdoors
the ground's own brightness changes across a window (shade, glare, exposure), so a pixel is line
by its contrast to the **local** ground: a morphological top-hat (black-hat for a dark line) with a
horizontal element longer than the widest blob taken removes everything wider, shadow edges and
soft glare included; what is left is thresholded at ``contrast_fraction`` of the window's peak
contrast, never below ``min_contrast`` grey levels. Row by row (``agv_vision.runs``), only runs as
wide as the line at their column count, so glare or a streak touching the line says nothing.

**Gating.** The last fit, moved by the cart's motion since that frame (odometry), predicts where
the line crosses each window; a window takes the blob nearest the prediction within ``gate_m``,
or without a prediction only a blob it has alone. A fit that curves more than
``max_curvature_1pm`` or disagrees with the prediction (``gate_m``, ``gate_angle_deg``) is tried
again without each window in turn (``dropped``: it follows its own blob next frame); windows that
all agree on a line other than the predicted one (a corner) are taken as a fresh search would.

**Curve and memory.** The windows' ground points and those seen over the last ``memory_m`` of
travel (moved by odometry, counting less as they age) are fitted with a circle or line
``A |p|^2 + B x + C y + D = 0`` (weighted algebraic fit, exact through three points); points that
span less than ``CURVE_SPAN_M`` take the predicted curvature. The pose is taken at base_link: the
foot of the perpendicular, the curve's direction there and its curvature (REP-103: distance
positive with the line to the left, angle counter-clockwise, curvature positive turning left),
with the covariance of the three from the centroids' noise (``centroid_sigma_px``) through the fit.

**Gaps.** With no window measured, the memory's fit stands in ("bridged") while the cart has moved
at most ``bridge_m`` since the last measured window; past that it is loss. A first pose needs its
curvature: three windows, or (with odometry) sightings of earlier frames kept until they span
``ACQUIRE_SPAN_M`` on one curve; without odometry two windows give the chord.

Only window crops are processed, never the full frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from itertools import combinations
from typing import NamedTuple, cast

import cv2
import numpy as np
from numpy.typing import NDArray

from agv_common.config import param
from agv_common.transforms import Pose2D
from agv_vision import runs
from agv_vision.calibration import Calibration
from agv_vision.errors import ImageError

__all__ = [
    'LineEstimate',
    'LineTracker',
    'Motion',
    'TrackResult',
    'TrackerConfig',
    'WindowResult',
    'decode_image',
    'line_from_points',
]

Array = NDArray[np.float64]

CURVE_SPAN_M = 0.9  # points spanning less leave the curvature to the prediction [m]
ACQUIRE_SPAN_M = 0.9  # searching: the points that give a first pose span at least this [m]
ACQUIRE_RMS_M = 0.01  # and lie on one curve to this [m]
_EMPTY = (np.zeros((0, 2)), np.zeros(0), np.zeros(0))
_MAX_MEMORY = 240  # ground points kept (a cart standing still sees the same ones again)
_MEMORY_AGE_M = 0.3  # a remembered point's sigma grows by its own each this much travel [m]
_MEMORY_MISFIT_M = 0.03  # a window this far off the fit through the memory: the line changed
_SEARCH_SIGMA_KAPPA = 0.1  # prior on the curvature of a two-point arc with no prediction [1/m]
_PROCESS_SIGMA = (0.01, 0.01, 0.02)  # growth of (d, angle, curvature) sigma per metre moved


@dataclass(frozen=True)
class TrackerConfig:
    """Window layout, detection and gating (parameters of the ``line_tracker`` node)."""

    calibration_file: str = param(
        '', 'calibration YAML; empty: the package default for the simulated camera'
    )
    window_rows_px: list[int] = param(
        [400, 290, 180], 'centre row of each window, near first; two or more [px]', 0, 8192
    )
    window_width_px: int = param(160, 'window width while tracking [px]', 8, 8192)
    window_height_px: int = param(40, 'window height [px]', 4, 8192)
    style: str = param('bright', "'bright' line on dark ground or 'dark' on light")
    line_width_m: float = param(0.076, 'painted line width [m]', 0.005, 1.0)
    min_contrast: float = param(
        12.0, 'line vs local ground, at least (below: no line) [grey]', 1.0, 255.0, live=True
    )
    contrast_fraction: float = param(
        0.25, "threshold, as a share of the window's peak contrast [1]", 0.05, 0.95, live=True
    )
    min_area_px: int = param(20, 'smallest blob taken for the line [px]', 1, 1000000, live=True)
    min_height_fraction: float = param(
        0.75,
        'share of the window height a blob spans to be the line, searching [1]',
        0.0,
        1.0,
        live=True,
    )
    gated_height_fraction: float = param(
        0.2, 'the same where a prediction places the line (ends of dashes) [1]', 0.0, 1.0, live=True
    )
    min_width_ratio: float = param(
        0.5, "narrowest blob, as a share of the line's width at its row [1]", 0.05, 1.0, live=True
    )
    max_width_ratio: float = param(
        1.8, "widest blob, as a multiple of the line's width at its row [1]", 1.0, 20.0
    )
    gate_m: float = param(
        0.12, 'largest distance of a measurement from the prediction [m]', 0.005, 5.0
    )
    gate_angle_deg: float = param(
        10.0, 'largest angle between a fit and the prediction [deg]', 0.1, 90.0
    )
    max_curvature_1pm: float = param(
        0.6, 'largest curvature taken for the line [1/m]', 0.001, 100.0
    )
    bridge_m: float = param(
        0.8, 'travel over which the memory stands in for an unseen line [m]', 0.0, 100.0
    )
    memory_m: float = param(
        1.5, 'travel over which ground points seen earlier stay in the fit [m]', 0.0, 100.0
    )
    centroid_sigma_px: float = param(
        0.5, 'standard deviation of a window centroid [px]', 0.01, 100.0
    )
    ground_z_m: float = param(0.0, 'ground height in base_link the line lies at [m]', -5.0, 5.0)
    publish_debug_image: bool = param(False, 'publish line/debug_image with the windows drawn')


class Motion(NamedTuple):
    """The cart's displacement since the previous frame, in that frame's base_link [m, rad]."""

    dx: float
    dy: float
    dyaw: float


class WindowResult(NamedTuple):
    """One window on one frame: its box (x0, y0, x1, y1) [px], the centroid or None, and why."""

    box: tuple[int, int, int, int]
    centroid_px: tuple[float, float] | None
    area_px: int
    status: str = 'found'  # found, none, ambiguous, gated, dropped (refused by the fit)
    ground_m: tuple[float, float] | None = None  # the centroid on the ground, base_link [m]


class LineEstimate(NamedTuple):
    """The line relative to base_link, at base_link."""

    distance_m: float  # signed perpendicular distance, positive: line to the left
    angle_rad: float  # line direction at the foot, counter-clockwise positive
    curvature_1pm: float  # positive: the line turns left
    foot_m: tuple[float, float]  # foot of the perpendicular from base_link (x, y)
    points_m: tuple[tuple[float, float], ...]  # the windows' ground points used, near first
    covariance: tuple[float, ...]  # 3x3 row-major, of (distance, angle, curvature)
    bridged: bool  # True: predicted from an earlier fit and the motion, no window measured

    def sample(self, s_m: Array) -> Array:
        """Points (N, 2) of the fitted curve at arclengths ``s_m`` from the foot."""
        return _arc_points(
            np.asarray(self.foot_m), self.angle_rad, self.curvature_1pm, np.asarray(s_m, float)
        )


class TrackResult(NamedTuple):
    windows: tuple[WindowResult, ...]
    line: LineEstimate | None  # None: loss (nothing usable and nothing left to bridge)


class _Blob(NamedTuple):
    u: float
    v: float
    area: int
    clipped: bool  # touches a side of the window that is not the image's edge
    full: bool  # spans min_height_fraction of the window


# --- curves: generalised circles F(p) = A |p|^2 + B x + C y + D, B^2 + C^2 - 4 A D = 1 ---------
# Sign convention: F grows to the right of the direction of travel, so grad F = -n (left normal)
# on the curve and F(0) > 0 when the line passes to the left of base_link.


def _from_points(p: Array, weight: Array) -> Array | None:
    """The circle or line through (N >= 3) ground points, weighted, oriented from the nearest
    to the farthest (x forward)."""
    m = np.column_stack([(p * p).sum(1), p, np.ones(len(p))]) * weight[:, None]
    # The right singular vector of the smallest singular value: the eigenvector of M^T M with the
    # smallest eigenvalue (a 4 x 4 problem, however many points the memory holds).
    v = np.linalg.eigh(m.T @ m)[1][:, 0]
    order = np.argsort(p[:, 0])
    return _normalised(v, p[order[0]], p[order[-1]])


def _through_two(p1: Array, p2: Array, kappa: float) -> Array | None:
    """The arc of curvature ``kappa`` from p1 to p2 (a line for 0)."""
    c = p2 - p1
    length = math.hypot(c[0], c[1])
    if length < 1e-6 or abs(kappa) * length / 2.0 >= 1.0:
        return None
    u = c / length
    w = np.array([-u[1], u[0]])
    mid = (p1 + p2) / 2.0
    a = kappa / 2.0
    g = -math.sqrt(1.0 - (kappa * length / 2.0) ** 2) * w
    e = -kappa * length * length / 8.0
    # F(p) = a |p - mid|^2 + g . (p - mid) + e, expanded.
    v = np.array([a, *(g - 2.0 * a * mid), a * (mid @ mid) - g @ mid + e])
    return _normalised(v, p1, p2)


def _normalised(v: Array, first: Array, last: Array) -> Array | None:
    q = v[1] ** 2 + v[2] ** 2 - 4.0 * v[0] * v[3]
    if not (q > 1e-18) or not np.isfinite(v).all():
        return None
    v = v / math.sqrt(q)
    grad = 2.0 * v[0] * first + v[1:3]
    tangent = np.array([-grad[1], grad[0]])  # n = -grad, t = (n_y, -n_x)
    return -v if tangent @ (last - first) < 0.0 else v


def _moved(v: Array, m: Motion) -> Array:
    """The curve in the frame reached after motion ``m``: p_old = R(dyaw) p_new + t."""
    a, b = v[0], v[1:3]
    t = np.array([m.dx, m.dy])
    c, s = math.cos(m.dyaw), math.sin(m.dyaw)
    rot = np.array([[c, -s], [s, c]])
    lin = rot.T @ (2.0 * a * t + b)
    return np.array([a, lin[0], lin[1], a * (t @ t) + b @ t + v[3]])


def _pose(v: Array) -> tuple[float, float, float, Array] | None:
    """(distance, angle, curvature, foot) of a curve at base_link (scalar maths: it runs several
    times a frame on four numbers)."""
    a, b, c, d = (float(x) for x in v)
    q = math.hypot(b, c)
    if q < 1e-9:  # base_link at the centre of the circle: no foot
        return None
    g = 2.0 * d / (1.0 + q)
    fx, fy = -g * b / q, -g * c / q
    nx, ny = -(2.0 * a * fx + b), -(2.0 * a * fy + c)
    return fx * nx + fy * ny, math.atan2(-nx, ny), 2.0 * a, np.array([fx, fy])


def _arc_points(foot: Array, angle: float, kappa: float, s: Array) -> Array:
    t = np.array([math.cos(angle), math.sin(angle)])
    n = np.array([-t[1], t[0]])
    k = kappa * s
    along = s * np.sinc(k / math.pi)  # sin(k s) / k
    side = s * (k / 2.0) * np.sinc(k / (2.0 * math.pi)) ** 2  # (1 - cos(k s)) / k
    return foot + along[:, None] * t + side[:, None] * n


def _apply(h: Array, p: Array) -> Array:
    """Points (N, 2) through a homography; NaN where they land behind the camera or at infinity."""
    q = p @ h[:, :2].T + h[:, 2]
    with np.errstate(divide='ignore', invalid='ignore'):
        out = q[:, :2] / q[:, 2:3]
    out[~(q[:, 2] > 1e-12)] = np.nan
    return out


def line_from_points(near: Array, far: Array) -> LineEstimate | None:
    """Distance, angle and foot of the straight line through two ground points (None if equal)."""
    p1, p2 = np.asarray(near, float), np.asarray(far, float)
    v = _through_two(p1, p2, 0.0)
    pose = None if v is None else _pose(v)
    if pose is None:
        return None
    d, angle, kappa, foot = pose
    pts = ((float(p1[0]), float(p1[1])), (float(p2[0]), float(p2[1])))
    return LineEstimate(d, angle, kappa, (float(foot[0]), float(foot[1])), pts, (0.0,) * 9, False)


class _State(NamedTuple):
    curve: Array  # generalised circle in the current base_link
    cov: Array  # 3x3 covariance of (d, angle, curvature)
    bridged_m: float  # travel since the last frame with a measured window [m]
    memory: Array  # (M, 2) ground points of earlier frames, in the current base_link [m]
    sigma: Array  # (M,) their lateral standard deviation when seen [m]
    age: Array  # (M,) travel since each was seen [m]


class LineTracker:
    """Stateful windows over a stream of mono8 frames of one size."""

    def __init__(self, cfg: TrackerConfig, calibration: Calibration, size: tuple[int, int]) -> None:
        """``size`` = (width, height) [px] of the frames to come."""
        if cfg.style not in ('bright', 'dark'):
            msg = f"TrackerConfig.style: 'bright' or 'dark', got {cfg.style!r}"
            raise ValueError(msg)
        if len(cfg.window_rows_px) < 2:
            msg = 'TrackerConfig.window_rows_px: need two windows or more for a line'
            raise ValueError(msg)
        w, h = size
        if any(not 0 <= r < h for r in cfg.window_rows_px):
            rows = cfg.window_rows_px
            msg = f'TrackerConfig.window_rows_px {rows} outside the image rows 0..{h - 1}'
            raise ValueError(msg)
        self.cfg = cfg
        self.calibration = calibration
        self.size = size
        self._op = cv2.MORPH_TOPHAT if cfg.style == 'bright' else cv2.MORPH_BLACKHAT
        # Ground scale along each window's row: metres per pixel at columns `_cols`.
        self._cols = np.linspace(0.0, w - 1.0, 9)
        self._m_per_px = []
        self._expected: list[Array] = []  # the line's width [px] at each column of each row
        self._kernels = []
        for row in cfg.window_rows_px:
            uv = np.column_stack([self._cols, np.full(9, float(row))])
            a = calibration.to_ground(uv, cfg.ground_z_m)
            b = calibration.to_ground(uv + np.array([1.0, 0.0]), cfg.ground_z_m)
            scale = np.linalg.norm(b - a, axis=1)
            if not (np.isfinite(scale).all() and (scale > 0.0).all()):
                msg = f'window row {row} does not see the ground at Zg = {cfg.ground_z_m} m'
                raise ValueError(msg)
            self._m_per_px.append(scale)
            self._expected.append(cfg.line_width_m / np.interp(np.arange(w), self._cols, scale))
            widest = cfg.line_width_m / float(scale.min())
            k = max(3, 2 * math.ceil(0.6 * cfg.max_width_ratio * widest) + 1)  # > widest blob
            self._kernels.append(cv2.getStructuringElement(cv2.MORPH_RECT, (k, 1)))
        self._h = calibration.plane_matrix(cfg.ground_z_m)  # ground plane -> image
        self._h_inv = cast(Array, np.linalg.inv(self._h))  # float64 in, float64 out
        # Each window's centre row is a straight line on the ground plane (a homography maps lines
        # to lines): where a predicted curve crosses it is a quadratic, no sampling needed.
        ends = np.array([[[0.0, r], [w - 1.0, r]] for r in cfg.window_rows_px]).reshape(-1, 2)
        g = calibration.to_ground(ends, cfg.ground_z_m).reshape(-1, 2, 2)
        self._row_p0 = g[:, 0]
        self._row_dir = g[:, 1] - g[:, 0]
        runs.compile_kernel()  # now, not on the first frame (a second or two; then from cache)
        self._state: _State | None = None
        self._pending = _EMPTY  # searching: (points, sigma, age) seen one window at a time
        self._follow: list[float | None] = [None] * len(cfg.window_rows_px)
        self._centres: list[float | None] = [None] * len(cfg.window_rows_px)

    def reset(self) -> None:
        """Forget the line: every window searches the full width next frame."""
        self._state = None
        self._pending = _EMPTY
        self._follow = [None] * len(self._centres)
        self._centres = [None] * len(self._centres)

    def _acquire(
        self, points: list[Array | None], sigmas: list[float], motion: Motion | None
    ) -> _State | None:
        """Searching, with odometry: windows that each saw the line alone on earlier frames (a
        dashed line rarely shows two at once) are kept, moved with the cart, and the line is
        taken once they and this frame's span ``ACQUIRE_SPAN_M`` on one curve within
        ``ACQUIRE_RMS_M``."""
        if motion is None or not all(math.isfinite(x) for x in motion):
            self._pending = _EMPTY
            return None
        mem, sig, age = self._pending
        mem = Pose2D(*motion).to_body(mem)
        age = age + math.hypot(motion.dx, motion.dy)
        keep = age <= self.cfg.memory_m
        new = [k for k, p in enumerate(points) if p is not None]
        p = np.concatenate([mem[keep], np.array([points[k] for k in new]).reshape(-1, 2)])
        sig = np.concatenate([sig[keep], np.array([sigmas[k] for k in new])])
        age = np.concatenate([age[keep], np.zeros(len(new))])
        self._pending = (p[-_MAX_MEMORY:], sig[-_MAX_MEMORY:], age[-_MAX_MEMORY:])
        if len(p) < 3 or float(np.ptp(p, axis=0).sum()) < ACQUIRE_SPAN_M or not new:
            return None
        curve = _from_points(p, 1.0 / sig)
        pose = None if curve is None else _pose(curve)
        if curve is None or pose is None or abs(pose[2]) > self.cfg.max_curvature_1pm:
            return None
        off = curve[0] * (p * p).sum(1) + p @ curve[1:3] + curve[3]  # about the distance
        if float(np.sqrt(np.mean(off * off))) > ACQUIRE_RMS_M:
            return None
        self._pending = _EMPTY
        return _State(curve, self._covariance(pose, p, sig, None), 0.0, p, sig, age)

    def boxes(self) -> list[tuple[int, int, int, int]]:
        """Where the windows are for the next frame: (x0, y0, x1, y1), x1 and y1 exclusive."""
        return [self._box(k, c) for k, c in enumerate(self._centres)]

    def _box(self, k: int, cx: float | None) -> tuple[int, int, int, int]:
        w, h = self.size
        row = self.cfg.window_rows_px[k]
        half_h = self.cfg.window_height_px // 2
        y0, y1 = max(row - half_h, 0), min(row + half_h, h)
        if cx is None:
            return 0, y0, w, y1
        ww = min(self.cfg.window_width_px, w)
        x0 = round(min(max(cx - ww / 2, 0), w - ww))
        return x0, y0, x0 + ww, y1

    def _scale(self, k: int, u: float) -> float:
        return float(np.interp(u, self._cols, self._m_per_px[k]))

    def process(self, gray: NDArray[np.uint8], motion: Motion | None = None) -> TrackResult:
        """Track one frame (H, W) uint8. ``motion`` since the last frame (odometry) moves the
        line's memory; without it only this frame's windows are fitted and nothing is bridged."""
        if gray.dtype != np.uint8 or gray.ndim != 2 or gray.shape[::-1] != self.size:
            w, h = self.size
            msg = f'expected a {w}x{h} mono8 frame, got {gray.dtype} {gray.shape}'
            raise ImageError(msg)
        cfg = self.cfg
        pred = self._predict(motion)
        pred_u = self._predicted_columns(pred.curve) if pred is not None else None
        windows: list[WindowResult] = []
        for k in range(len(cfg.window_rows_px)):
            pu = None if pred_u is None or not math.isfinite(pred_u[k]) else float(pred_u[k])
            if pred is not None and self._follow[k] is not None:
                pu = self._follow[k]  # it saw the line off the fit last frame: it follows that
            windows.append(self._measure(gray, k, pu))
        found = [k for k, win in enumerate(windows) if win.centroid_px is not None]
        points: list[Array | None] = [None] * len(windows)
        sigmas = [math.nan] * len(windows)
        if found:
            uv = np.array([windows[k].centroid_px for k in found])
            xy = _apply(self._h_inv, uv)
            for k, p, (u, _v) in zip(found, xy, uv, strict=True):
                if np.isfinite(p).all():
                    points[k] = p
                    sigmas[k] = cfg.centroid_sigma_px * self._scale(k, u)
                    windows[k] = windows[k]._replace(ground_m=(float(p[0]), float(p[1])))
                else:
                    windows[k] = windows[k]._replace(centroid_px=None, status='none')
        est = self._fit(points, sigmas, windows, pred, motion is not None)
        self._follow = [
            w.centroid_px[0] if w.status == 'dropped' and w.centroid_px else None for w in windows
        ]
        if est is None and pred is None:
            est = self._acquire(points, sigmas, motion)
        elif est is not None:
            self._pending = _EMPTY  # sightings kept while searching are not moved while tracking
        self._state = est
        if est is None:
            self._centres = [None] * len(windows)  # search the full width next frame
            return TrackResult(tuple(windows), None)
        for k, win in enumerate(windows):
            if win.centroid_px is not None:
                self._centres[k] = win.centroid_px[0]
        used = tuple(
            (float(p[0]), float(p[1]))
            for p, win in zip(points, windows, strict=True)
            if p is not None and win.status == 'found'
        )
        return TrackResult(tuple(windows), self._estimate(est, used))

    # --- prediction -----------------------------------------------------------------------

    def _predict(self, motion: Motion | None) -> _State | None:
        """The last state carried into this frame's base_link by the motion since then."""
        st = self._state
        if st is None:
            return None
        if motion is None:
            empty = np.zeros((0, 2))
            return st._replace(memory=empty, sigma=np.zeros(0), age=np.zeros(0))
        if not all(math.isfinite(x) for x in motion):
            return None
        step = math.hypot(motion.dx, motion.dy)
        mem = Pose2D(*motion).to_body(st.memory)
        age = st.age + step
        keep = (age <= self.cfg.memory_m) & (mem[:, 0] > -0.5)
        grow = np.diag(np.square(_PROCESS_SIGMA)) * max(step, 1e-3)
        return _State(
            _moved(st.curve, motion),
            st.cov + grow,
            st.bridged_m + step,
            mem[keep],
            st.sigma[keep],
            age[keep],
        )

    def _predicted_columns(self, curve: Array) -> Array:
        """Image column where the curve crosses each window's centre row (NaN: not in view)."""
        n = len(self.cfg.window_rows_px)
        pose = _pose(curve)
        if pose is None:
            return np.full(n, np.nan)
        _, angle, _, foot = pose
        tx, ty = math.cos(angle), math.sin(angle)
        a, b, c, d = (float(x) for x in curve)
        ground = np.full((n, 2), np.nan)
        for k in range(n):
            (px, py), (dx, dy) = self._row_p0[k], self._row_dir[k]
            # F(p0 + l dir) = qa l^2 + qb l + qc = 0
            qa = a * (dx * dx + dy * dy)
            qb = 2.0 * a * (px * dx + py * dy) + b * dx + c * dy
            qc = a * (px * px + py * py) + b * px + c * py + d
            if abs(qa) < 1e-12:
                roots = [-qc / qb] if qb else []
            else:
                disc = qb * qb - 4.0 * qa * qc
                if disc < 0.0:
                    continue
                big = -0.5 * (qb + math.copysign(math.sqrt(disc), qb))
                roots = [big / qa, qc / big] if big else [big / qa]
            best = math.inf
            for lam in roots:  # the crossing nearest ahead of the foot
                x, y = px + lam * dx, py + lam * dy
                s = (x - foot[0]) * tx + (y - foot[1]) * ty
                if -0.5 <= s < best:
                    best = s
                    ground[k] = x, y
        u = _apply(self._h, ground[:, :2])[:, 0]
        u[~((u > -self.size[0]) & (u < 2 * self.size[0]))] = np.nan
        return u

    # --- windows ---------------------------------------------------------------------------

    def _measure(self, gray: NDArray[np.uint8], k: int, pred_u: float | None) -> WindowResult:
        centre = pred_u if pred_u is not None else self._centres[k]
        box = self._box(k, centre)
        blobs = self._blobs(gray, k, box, pred_u)
        pick = self._choose(k, blobs, pred_u)
        if isinstance(pick, _Blob) and pick.clipped:
            # The blob runs off the window's side: its centroid is biased. Look again once in a
            # window centred on it, so a line moving fast across the image is measured whole.
            box = self._box(k, pick.u)
            pick = self._choose(k, self._blobs(gray, k, box, pred_u), pred_u)
        if isinstance(pick, str):
            return WindowResult(box, None, 0, pick)
        return WindowResult(box, (pick.u, pick.v), pick.area, 'found')

    def _choose(self, k: int, blobs: list[_Blob], pred_u: float | None) -> _Blob | str:
        if pred_u is None:
            full = [b for b in blobs if b.full]
            if not full:
                return 'none'
            return full[0] if len(full) == 1 else 'ambiguous'
        if not blobs:
            return 'none'
        best = min(blobs, key=lambda b: abs(b.u - pred_u))
        if abs(best.u - pred_u) * self._scale(k, pred_u) > self.cfg.gate_m:
            return 'gated'
        return best

    def _blobs(
        self,
        gray: NDArray[np.uint8],
        k: int,
        box: tuple[int, int, int, int],
        pred_u: float | None = None,
    ) -> list[_Blob]:
        """Line-like blobs of one window: contrast to the local ground, then row by row
        (``agv_vision.runs``)."""
        cfg = self.cfg
        x0, y0, x1, y1 = box
        crop = cv2.blur(gray[y0:y1, x0:x1], (3, 3))
        # uint8 in, uint8 out: cv2's stubs drop the dtype
        hat = cast('NDArray[np.uint8]', cv2.morphologyEx(crop, self._op, self._kernels[k]))
        peak = cv2.minMaxLoc(hat)[1]
        if peak < cfg.min_contrast:
            return []
        height = y1 - y0
        found = runs.blobs(
            hat,
            max(cfg.min_contrast, cfg.contrast_fraction * peak),
            self._expected[k][x0:x1],
            cfg.min_width_ratio,
            cfg.max_width_ratio,
            None if pred_u is None else pred_u - x0,
        )
        out = []
        for u, v, area, rows, left, right in found:
            if area < cfg.min_area_px or rows < max(cfg.gated_height_fraction * height, 2):
                continue
            clipped = (left > 0 and x0 > 0) or (right > 0 and x1 < self.size[0])
            full = rows >= cfg.min_height_fraction * height
            out.append(_Blob(float(u) + x0, float(v) + y0, int(area), clipped, bool(full)))
        return out

    # --- the fit ---------------------------------------------------------------------------

    def _fit(
        self,
        points: list[Array | None],
        sigmas: list[float],
        windows: list[WindowResult],
        pred: _State | None,
        moving: bool,
    ) -> _State | None:
        """The curve through this frame's windows and the memory that the gates accept.

        With a prediction, this frame's windows are tried all together, then without each in
        turn, so one window on glare is dropped; with none of them left the memory alone bridges
        (for ``bridge_m``). Without a prediction every window measured must agree (two at least).
        """
        have = [k for k, p in enumerate(points) if p is not None]
        if pred is None:
            # A first pose needs its curvature: three windows; with odometry two go to _acquire
            # (with earlier sightings), without it two give the chord (its covariance says so).
            subsets = [tuple(have)] if len(have) >= (3 if moving else 2) else []
        else:
            subsets = [c for n in range(len(have), -1, -1) for c in combinations(have, n)]
        pred_pose = None if pred is None else _pose(pred.curve)
        for keep in subsets:
            if not keep:
                break
            st = self._fit_subset(points, sigmas, list(keep), pred, pred_pose, True)
            if st is None and len(keep) >= 2 and pred is not None and len(pred.memory):
                # The line has changed (a corner, a new curve) where the memory saw it: this
                # frame's windows alone, and the memory starts again from them.
                st = self._fit_subset(points, sigmas, list(keep), pred, pred_pose, False)
            if st is not None:
                for k in set(have) - set(keep):
                    windows[k] = windows[k]._replace(status='dropped')
                return st
        if pred is not None and len(have) == len(points) >= 3:
            # Every window sees one line, but not the predicted one (the cart is on a corner):
            # as good as a fresh search, so it is taken.
            st = self._fit_subset(points, sigmas, have, None, None, False)
            if st is not None:
                return st
        if moving and pred is not None and pred.bridged_m <= self.cfg.bridge_m:
            return self._fit_subset(points, sigmas, [], pred, pred_pose, True)
        return None

    def _fit_subset(
        self,
        points: list[Array | None],
        sigmas: list[float],
        keep: list[int],
        pred: _State | None,
        pred_pose: tuple[float, float, float, Array] | None,
        use_memory: bool,
    ) -> _State | None:
        cfg = self.cfg
        new = np.array([points[k] for k in keep]).reshape(-1, 2)
        new_sigma = np.array([sigmas[k] for k in keep])
        use_memory = use_memory and pred is not None and len(pred.memory) > 0
        if use_memory:
            assert pred is not None
            # Older points count less: odometry drifts, and the line ahead may turn.
            mem_sigma = pred.sigma * (1.0 + pred.age / _MEMORY_AGE_M)
            p = np.concatenate([pred.memory, new])
            sigma = np.concatenate([mem_sigma, new_sigma])
        else:
            p, sigma = new, new_sigma
        span = float(np.hypot(*np.ptp(p, axis=0))) if len(p) else 0.0
        kappa = 0.0 if pred_pose is None else pred_pose[2]
        if len(p) >= 3 and span >= CURVE_SPAN_M:
            curve = _from_points(p, 1.0 / sigma)
        elif len(p) >= 2 and span > 0.05:
            # Too short a stretch to tell its curvature: the arc of the predicted one (a line
            # without) through its two ends.
            order = np.argsort(p[:, 0])
            curve = _through_two(p[order[0]], p[order[-1]], kappa)
        else:
            return None
        pose = None if curve is None else _pose(curve)
        if pose is None or abs(pose[2]) > cfg.max_curvature_1pm:
            return None
        if use_memory and len(new):
            assert curve is not None
            off = curve[0] * (new * new).sum(1) + new @ curve[1:3] + curve[3]
            if float(np.abs(off).max()) > _MEMORY_MISFIT_M:
                return None  # this frame disagrees with the memory
        if pred_pose is not None:
            dd = abs(pose[0] - pred_pose[0])
            da = abs(math.remainder(pose[1] - pred_pose[1], math.tau))
            if dd > cfg.gate_m or da > math.radians(cfg.gate_angle_deg):
                return None
        assert curve is not None
        cov = self._covariance(pose, p, sigma, pred if len(p) < 3 else None)
        if not keep:  # bridged: the memory as it was, moved
            assert pred is not None
            return pred._replace(curve=curve, cov=cov)
        if use_memory:
            assert pred is not None
            age = np.concatenate([pred.age, np.zeros(len(new))])[-_MAX_MEMORY:]
            seen = np.concatenate([pred.sigma, new_sigma])[-_MAX_MEMORY:]
            return _State(curve, cov, 0.0, p[-_MAX_MEMORY:], seen, age)
        return _State(curve, cov, 0.0, new, new_sigma, np.zeros(len(new)))

    def _covariance(
        self, pose: tuple[float, float, float, Array], p: Array, sigma: Array, prior: _State | None
    ) -> Array:
        """Cov(d, angle, curvature): the points' lateral noise through y = d + a s + k s^2 / 2,
        with the prediction's curvature as a prior where two points leave it free."""
        _, angle, _, foot = pose
        s = (p[:, 0] - foot[0]) * math.cos(angle) + (p[:, 1] - foot[1]) * math.sin(angle)
        m = (1.0 / (sigma * sigma)) @ np.vander(s, 5, increasing=True)  # weighted moments of s
        info = np.array(
            [
                [m[0], m[1], m[2] / 2.0],
                [m[1], m[2], m[3] / 2.0],
                [m[2] / 2.0, m[3] / 2.0, m[4] / 4.0],
            ]
        )
        if len(p) < 3:
            var = prior.cov[2, 2] if prior is not None else _SEARCH_SIGMA_KAPPA**2
            info[2, 2] += 1.0 / max(var, 1e-12)
        info.flat[::4] += 1e-12
        return np.linalg.inv(info)

    def _estimate(self, st: _State, used: tuple[tuple[float, float], ...]) -> LineEstimate:
        pose = _pose(st.curve)
        assert pose is not None  # a state is only kept when its pose exists
        d, angle, kappa, foot = pose
        cov = tuple(float(c) for c in st.cov.ravel())
        foot_t = (float(foot[0]), float(foot[1]))
        return LineEstimate(d, angle, kappa, foot_t, used, cov, not used)


_CHANNELS = {'mono8': 1, 'bgr8': 3, 'rgb8': 3, 'bgra8': 4, 'rgba8': 4}
_TO_GRAY = {
    'bgr8': cv2.COLOR_BGR2GRAY,
    'rgb8': cv2.COLOR_RGB2GRAY,
    'bgra8': cv2.COLOR_BGRA2GRAY,
    'rgba8': cv2.COLOR_RGBA2GRAY,
}


def decode_image(
    encoding: str, width: int, height: int, step: int, data: bytes | memoryview
) -> NDArray[np.uint8]:
    """A sensor_msgs/Image's fields -> (H, W) uint8 grey view or copy; ImageError says why not."""
    ch = _CHANNELS.get(encoding)
    if ch is None:
        msg = f'unsupported encoding {encoding!r} (supported: {", ".join(_CHANNELS)})'
        raise ImageError(msg)
    if width <= 0 or height <= 0:
        msg = f'empty image {width}x{height}'
        raise ImageError(msg)
    if step < width * ch:
        msg = f'step {step} B is shorter than a row of {width} {encoding} pixels ({width * ch} B)'
        raise ImageError(msg)
    buf = np.frombuffer(data, dtype=np.uint8)
    if buf.size != step * height:
        msg = (
            f'data holds {buf.size} B, expected step x height = {step} x {height} = {step * height}'
        )
        raise ImageError(msg)
    rows = buf.reshape(height, step)[:, : width * ch]
    if ch == 1:
        return rows
    gray = cv2.cvtColor(rows.reshape(height, width, ch), _TO_GRAY[encoding])
    return cast('NDArray[np.uint8]', gray)  # cv2's stubs drop the dtype
