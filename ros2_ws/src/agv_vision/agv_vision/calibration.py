"""Image <-> ground calibration: the paper's affine least-squares model and a projective one.

The paper (section IV) models the camera as two affine equations in the ground point,

    xPI = A11 Xg + A12 Yg + A13 Zg + A14        (eq. 1)
    yPI = A21 Xg + A22 Yg + A23 Zg + A24        (eq. 2)

fits A1k, A2k to 12 control points by least squares (eq. 15-18) and maps an image point back to
the ground at a known Zg by solving Q (Xg, Yg) = B (eq. 19). We solve eq. 15-18 with
``numpy.linalg.lstsq`` on column-scaled data (SVD; never the explicit ``(C^T C)^-1`` of eq. 17-18,
which squares the condition number) and eq. 19 with ``numpy.linalg.solve``.

An affine map cannot represent perspective, so for a tilted pinhole camera its ground error is large
(docs/vision.md). The projective model, the default, is the 3x4 camera matrix P of the direct
linear transform (DLT, Hartley-normalised, then refined on the reprojection error): (u, v, 1) ~ P
(Xg, Yg, Zg, 1). On the plane Z = Zg it is the homography H = P[:, (0, 1, 3)] + Zg P[:, 2].

Both have a fixed-Zg variant for a control field on one plane (the Zg column is then
unidentifiable): ``affine_fixed_z`` (3 coefficients per row) and ``homography`` (cv2). Their Zg
column is zero, so they map at their plane whatever Zg is asked for.

Ground points are in base_link (REP-103: x forward, y left, z up) [m]; image points are (column,
row) [px] with integers at pixel centres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple, cast

import cv2
import numpy as np
import yaml
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import least_squares

from agv_vision.errors import CalibrationError, DegenerateSetError

__all__ = [
    'MODELS',
    'Calibration',
    'Correspondences',
    'distinct_points',
    'fit',
    'fit_affine',
    'fit_affine_fixed_z',
    'fit_homography',
    'fit_projective',
    'leave_one_out',
    'load_calibration',
    'load_correspondences',
    'save_calibration',
    'save_correspondences',
]

Array = NDArray[np.float64]

MODELS = ('affine', 'affine_fixed_z', 'homography', 'projective')
# Distinct control points each model needs: its minimal set (projective 6, affine and homography
# 4, affine at one Zg 3) plus two, so a fit has residuals and leave-one-out fits are determined.
MIN_POINTS = {'projective': 8, 'affine': 6, 'homography': 6, 'affine_fixed_z': 5}
MAX_COND = 1e8  # condition number beyond which Q (eq. 19) or H is refused as near-singular
MAX_DESIGN_COND = 1e7  # of the (normalised, column-scaled) design matrix of a fit
MIN_HEIGHT_SPREAD = 0.03  # 3-D models: Zg range at least this share of the field's depth
SAME_POINT_M = 1e-4  # ground points closer than this are one point
SAME_PLANE_M = 1e-3  # a fixed-Zg model maps only at its own plane, to this tolerance
_REL_TOL = 1e-6  # singular values below this fraction of the largest count as zero


class Correspondences(NamedTuple):
    """Control points: ground (N, 3) in base_link [m] and their image points (N, 2) [px]."""

    ground: Array
    image: Array


@dataclass(frozen=True)
class Calibration:
    """A fitted model with its fit statistics; ``to_ground`` is the one the tracker uses."""

    model: str
    matrix: Array  # affine*: A (2, 4) [[A11..A14], [A21..A24]]; projective/homography: P (3, 4)
    fixed_z_m: float | None = None  # plane of a fixed-Zg fit [m], else None
    residuals_px: Array = field(default_factory=lambda: np.zeros(0))
    rms_px: float = math.nan
    image_size: tuple[int, int] | None = None  # (width, height) [px]
    # plane_homography by Zg, checked once: the condition number (an SVD) cost a tenth of a
    # tracked frame when it was checked on every frame.
    _planes: dict[float, Array] = field(default_factory=dict, init=False, compare=False, repr=False)

    def __post_init__(self) -> None:
        _check_model(self.model, self.matrix)

    def to_image(self, ground: ArrayLike) -> Array:
        """Ground points (N, 3) [m] -> image points (N, 2) [px] (eq. 1-2 or the camera matrix)."""
        g = _points(ground, 3, 'ground')
        gh = np.column_stack([g, np.ones(len(g))])
        if self.model.startswith('affine'):
            return gh @ self.matrix.T
        p = gh @ self.matrix.T
        with np.errstate(divide='ignore', invalid='ignore'):
            uv = p[:, :2] / p[:, 2:3]
        uv[p[:, 2] <= 0.0] = np.nan  # behind the camera
        return uv

    def to_ground(self, image: ArrayLike, z_m: float = 0.0) -> Array:
        """Image points (N, 2) [px] -> ground (Xg, Yg) (N, 2) [m] on the plane Z = ``z_m``.

        Vectorised eq. 19 for the affine models; for the projective ones, points whose ray does
        not meet that plane in front of the camera (at or above the horizon) come back NaN.
        Raises CalibrationError for a near-singular Q or H.
        """
        uv = _points(image, 2, 'image')
        self.check_height(z_m)
        m = self.matrix
        if self.model.startswith('affine'):
            q = m[:, :2]
            _check_cond(q, 'Q = [[A11, A12], [A21, A22]] (eq. 19)')
            b = uv - m[:, 3] - m[:, 2] * z_m
            return cast(Array, np.linalg.solve(q, b.T).T)  # float64 in, float64 out
        h = self.plane_homography(z_m)
        rhs = np.column_stack([uv, np.ones(len(uv))])
        x = np.linalg.solve(h, rhs.T).T
        with np.errstate(divide='ignore', invalid='ignore'):
            xy = x[:, :2] / x[:, 2:3]
        xy[~(x[:, 2] > 1e-12)] = np.nan  # behind the camera or at the horizon
        return xy

    def check_height(self, z_m: float) -> None:
        """Refuse a ground height this model cannot map at: a fixed-Zg model knows one plane."""
        if not math.isfinite(z_m):
            msg = f'ground height must be finite, got {z_m!r}'
            raise CalibrationError(msg)
        if self.fixed_z_m is not None and abs(z_m - self.fixed_z_m) > SAME_PLANE_M:
            msg = (
                f'the {self.model} model was fitted at Zg = {self.fixed_z_m:.4g} m and cannot map '
                f'at Zg = {z_m:.4g} m; fit a 3-D model (projective or affine) from points at '
                'several heights, or set the ground height to its plane'
            )
            raise CalibrationError(msg)

    def plane_matrix(self, z_m: float) -> Array:
        """H (3, 3) with (u, v, 1) ~ H (Xg, Yg, 1) on the plane Z = z_m, for every model (an
        affine one at a fixed Zg is a homography with last row (0, 0, 1)); the tracker maps its
        few points a frame with it directly."""
        self.check_height(z_m)
        if not self.model.startswith('affine'):
            return self.plane_homography(z_m)
        m = self.matrix
        _check_cond(m[:, :2], 'Q = [[A11, A12], [A21, A22]] (eq. 19)')
        h = np.eye(3)
        h[:2, :2] = m[:, :2]
        h[:2, 2] = m[:, 3] + m[:, 2] * z_m
        return h

    def plane_homography(self, z_m: float) -> Array:
        """H with (u, v, 1) ~ H (Xg, Yg, 1) on Z = z_m, for the projective models."""
        h = self._planes.get(z_m)
        if h is None:
            h = self.matrix[:, [0, 1, 3]].copy()
            h[:, 2] += z_m * self.matrix[:, 2]
            _check_cond(h / np.linalg.norm(h), f'the plane homography at Zg = {z_m} m')
            h.setflags(write=False)
            if len(self._planes) < 64:  # Zg from terrain varies: keep the cache bounded
                self._planes[z_m] = h
        return h

    def summary(self) -> str:
        return f'{self.model}: {len(self.residuals_px)} points, RMS residual {self.rms_px:.3f} px'


def fit(ground: ArrayLike, image: ArrayLike, model: str = 'projective') -> Calibration:
    """Fit the named model (one of ``MODELS``)."""
    fitters = {
        'affine': fit_affine,
        'affine_fixed_z': fit_affine_fixed_z,
        'homography': fit_homography,
        'projective': fit_projective,
    }
    if model not in fitters:
        msg = f'unknown calibration model {model!r}; choose one of {", ".join(MODELS)}'
        raise CalibrationError(msg)
    return fitters[model](ground, image)


def fit_affine(ground: ArrayLike, image: ArrayLike) -> Calibration:
    """The paper's model, eq. 15-18: A1k, A2k by least squares over a 3-D control field."""
    g, uv = _pair(ground, image, 'affine')
    _require_3d(g, 'affine_fixed_z')
    c = np.column_stack([g, np.ones(len(g))])
    a = _lstsq(c, uv)
    return _finish('affine', a.T, g, uv, None)


def fit_affine_fixed_z(ground: ArrayLike, image: ArrayLike) -> Calibration:
    """The paper's model for a flat control field: xPI = A11 Xg + A12 Yg + A14' at one Zg."""
    g, uv = _pair(ground, image, 'affine_fixed_z')
    z0 = _require_plane(g, 'affine')
    c = np.column_stack([g[:, :2], np.ones(len(g))])
    a3 = _lstsq(c, uv).T  # (2, 3)
    a = np.column_stack([a3[:, :2], np.zeros(2), a3[:, 2]])
    return _finish('affine_fixed_z', a, g, uv, z0)


def fit_projective(ground: ArrayLike, image: ArrayLike) -> Calibration:
    """Camera matrix P by the normalised DLT, refined on the reprojection error."""
    g, uv = _pair(ground, image, 'projective')
    _require_3d(g, 'homography')
    tg, gn = _normalise(g)
    ti, un = _normalise(uv)
    rows = []
    for (x, y, z), (u, v) in zip(gn, un, strict=True):
        rows.append([x, y, z, 1, 0, 0, 0, 0, -u * x, -u * y, -u * z, -u])
        rows.append([0, 0, 0, 0, x, y, z, 1, -v * x, -v * y, -v * z, -v])
    _, sv, vt = np.linalg.svd(np.asarray(rows))
    _check_design(sv, 11, 'projective (DLT)')
    pn = vt[-1].reshape(3, 4)
    p = np.linalg.solve(ti, pn @ tg)
    p = _refine(p, g, uv)
    return _finish('projective', _orient(p, g), g, uv, None)


def fit_homography(ground: ArrayLike, image: ArrayLike) -> Calibration:
    """Plane-to-image homography for a control field at one Zg (cv2, least squares)."""
    g, uv = _pair(ground, image, 'homography')
    z0 = _require_plane(g, 'projective')
    h, _ = cv2.findHomography(g[:, :2], uv, 0)
    if h is None or not np.isfinite(h).all():
        msg = 'cv2.findHomography found no homography for these points'
        raise DegenerateSetError(msg)
    p = np.column_stack([h[:, :2], np.zeros(3), h[:, 2]])
    return _finish('homography', _orient(p / np.linalg.norm(p), g), g, uv, z0)


def _finish(model: str, m: Array, g: Array, uv: Array, z0: float | None) -> Calibration:
    cal = Calibration(model, m, z0)
    res = np.linalg.norm(cal.to_image(g) - uv, axis=1)
    if not np.isfinite(res).all():
        msg = f'{model}: some control points project behind the camera; check the correspondences'
        raise DegenerateSetError(msg)
    rms = float(math.sqrt(np.mean(res**2)))
    return Calibration(model, m, z0, res, rms)


def _lstsq(c: Array, rhs: Array) -> Array:
    """Least squares with unit-norm columns (conditioning), via SVD; refuses rank deficiency."""
    scale = np.linalg.norm(c, axis=0)
    scale[scale == 0.0] = 1.0
    sol, _, rank, sv = np.linalg.lstsq(c / scale, rhs, rcond=None)
    if rank < c.shape[1] or sv[-1] < _REL_TOL * sv[0]:
        msg = f'the control points leave the least-squares problem rank deficient ({rank} < ' + (
            f'{c.shape[1]}); spread them over the field of view'
        )
        raise DegenerateSetError(msg)
    _check_design(sv, c.shape[1], 'least-squares')
    return sol / scale[:, None]


def _check_design(sv: Array, rank: int, what: str) -> None:
    """Refuse a design matrix whose singular values leave the fit ill-determined."""
    if len(sv) < rank:
        msg = f'the {what} design matrix has rank {len(sv)} < {rank}; add control points'
        raise DegenerateSetError(msg)
    cond = float(sv[0] / sv[rank - 1]) if sv[rank - 1] > 0 else math.inf
    if cond > MAX_DESIGN_COND:
        msg = (
            f'the {what} design matrix is ill-conditioned (condition number {cond:.3g} > '
            f'{MAX_DESIGN_COND:.0e}): the control points nearly fail to determine the model; '
            'spread them over the field of view and in height'
        )
        raise DegenerateSetError(msg)


def _pair(ground: ArrayLike, image: ArrayLike, model: str) -> tuple[Array, Array]:
    g = _points(ground, 3, 'ground')
    uv = _points(image, 2, 'image')
    if len(g) != len(uv):
        msg = f'{len(g)} ground points but {len(uv)} image points'
        raise CalibrationError(msg)
    distinct = distinct_points(g)
    need = MIN_POINTS[model]
    if distinct < need:
        dup = len(g) - distinct
        given = f'{len(g)} given, {dup} of them repeated' if dup else f'{len(g)} given'
        msg = (
            f'{distinct} distinct control points ({given}); the {model} model needs at least '
            f'{need} (the paper uses 12)'
        )
        raise DegenerateSetError(msg)
    return g, uv


def distinct_points(ground: ArrayLike) -> int:
    """How many ground points differ by more than SAME_POINT_M."""
    g = _points(ground, 3, 'ground')
    return len(np.unique(np.round(g / SAME_POINT_M).astype(np.int64), axis=0))


def _points(a: ArrayLike, dim: int, what: str) -> Array:
    try:
        p = np.atleast_2d(np.asarray(a, dtype=float))
    except (TypeError, ValueError):
        msg = f'{what} points must be numbers'
        raise CalibrationError(msg) from None
    if p.ndim != 2 or p.shape[1] != dim:
        msg = f'{what} points must be an (N, {dim}) array, got shape {p.shape}'
        raise CalibrationError(msg)
    if not np.isfinite(p).all():
        bad = np.flatnonzero(~np.isfinite(p).all(axis=1)).tolist()
        msg = f'{what} points contain NaN or infinity (rows {bad})'
        raise CalibrationError(msg)
    return p


def _spread(g: Array) -> Array:
    """Singular values of the centred control field with unit-variance columns (scale-free);
    the smallest near 0 means one column is (nearly) a linear function of the others."""
    c = g - g.mean(axis=0)
    std = c.std(axis=0)
    if (std <= 1e-12 * max(float(std.max()), 1e-300)).any():
        return np.zeros(g.shape[1])
    return np.linalg.svd(c / std, compute_uv=False) / math.sqrt(len(g))


def _require_3d(g: Array, plane_model: str) -> None:
    z = g[:, 2]
    if np.ptp(z) <= _REL_TOL * max(np.ptp(g[:, :2]), 1e-12):
        msg = (
            f'all {len(g)} control points are at one Zg = {z.mean():.4g} m, which leaves the Zg '
            f'column (A13, A23) unidentifiable; use the fixed-Zg model {plane_model!r} instead, '
            'or raise some points'
        )
        raise DegenerateSetError(msg)
    depth = float(max(np.ptp(g[:, 0]), np.ptp(g[:, 1])))  # the field's extent on the ground
    if np.ptp(z) < MIN_HEIGHT_SPREAD * depth:
        msg = (
            f'the control points span {np.ptp(z) * 1000:.0f} mm in Zg over a field '
            f'{depth:.2f} m across: too little height to determine Zg (and the camera centre); '
            f'spread them over at least {MIN_HEIGHT_SPREAD * depth * 1000:.0f} mm '
            f'({MIN_HEIGHT_SPREAD:.0%} of the depth), or use {plane_model!r}'
        )
        raise DegenerateSetError(msg)
    s = _spread(g[:, :2])
    if s[-1] < 1e-3:
        msg = 'the control points are collinear in Xg-Yg; spread them across the field of view'
        raise DegenerateSetError(msg)
    s = _spread(g)
    if s[-1] < 1e-3:
        msg = (
            'the control points lie on one (tilted) plane, so Zg is a linear function of Xg and '
            f'Yg and its column is unidentifiable; use {plane_model!r} or vary the heights'
        )
        raise DegenerateSetError(msg)


def _require_plane(g: Array, general_model: str) -> float:
    z = g[:, 2]
    if np.ptp(z) > 1e-3:
        msg = (
            f'the fixed-Zg model needs every control point at one Zg, but they span '
            f'{z.min():.3f}..{z.max():.3f} m; use {general_model!r}'
        )
        raise DegenerateSetError(msg)
    if _spread(g[:, :2])[-1] < 1e-3:
        msg = 'the control points are collinear in Xg-Yg; spread them across the field of view'
        raise DegenerateSetError(msg)
    return float(z.mean())


def leave_one_out(ground: ArrayLike, image: ArrayLike, model: str = 'projective') -> Array:
    """Ground error [m] of each control point mapped by a fit of all the others (at its Zg):
    what the calibration does with a point it has not seen. NaN where the reduced set is refused.
    """
    g, uv = _pair(ground, image, model)
    out = np.full(len(g), np.nan)
    for k in range(len(g)):
        rest = np.arange(len(g)) != k
        try:
            cal = fit(g[rest], uv[rest], model)
            xy = cal.to_ground(
                uv[k : k + 1], float(g[k, 2]) if cal.fixed_z_m is None else cal.fixed_z_m
            )
        except CalibrationError:
            continue
        out[k] = float(np.hypot(*(xy[0] - g[k, :2])))
    return out


def _normalise(p: Array) -> tuple[Array, Array]:
    """Hartley normalisation: centroid at 0, mean distance sqrt(dim); returns (T, T p)."""
    d = p.shape[1]
    c = p.mean(axis=0)
    s = math.sqrt(d) / max(float(np.mean(np.linalg.norm(p - c, axis=1))), 1e-12)
    t = np.eye(d + 1)
    t[:d, :d] *= s
    t[:d, d] = -s * c
    return t, (p - c) * s


def _refine(p: Array, g: Array, uv: Array) -> Array:
    """Minimise the reprojection error over P's 12 entries (Levenberg-Marquardt)."""
    gh = np.column_stack([g, np.ones(len(g))])
    p0 = p / np.linalg.norm(p)

    def residual(x: Array) -> Array:
        q = gh @ x.reshape(3, 4).T
        return (q[:, :2] / q[:, 2:3] - uv).ravel()

    if len(g) * 2 < 12:
        return p0
    sol = least_squares(residual, p0.ravel(), method='lm', x_scale='jac')
    out = sol.x.reshape(3, 4)
    return out / np.linalg.norm(out) if np.isfinite(out).all() else p0


def _orient(p: Array, g: Array) -> Array:
    """Fix P's sign so control points have positive depth (P X)[2]."""
    depth = np.column_stack([g, np.ones(len(g))]) @ p[2]
    return -p if np.median(depth) < 0 else p


def _check_cond(m: Array, what: str) -> None:
    cond = np.linalg.cond(m)
    if not math.isfinite(cond) or cond > MAX_COND:
        msg = (
            f'{what} is near-singular (condition number {cond:.3g}); image points cannot be mapped'
        )
        raise CalibrationError(msg)


def _check_model(model: str, m: Any) -> None:
    if model not in MODELS:
        msg = f'unknown calibration model {model!r}; choose one of {", ".join(MODELS)}'
        raise CalibrationError(msg)
    shape = (2, 4) if model.startswith('affine') else (3, 4)
    if not isinstance(m, np.ndarray) or m.shape != shape:
        msg = f'{model} needs a {shape[0]}x{shape[1]} matrix, got {np.shape(m)}'
        raise CalibrationError(msg)
    if not np.isfinite(m).all():
        msg = f'{model} matrix contains NaN or infinity'
        raise CalibrationError(msg)
    if model.startswith('affine'):
        _check_cond(m[:, :2], 'Q = [[A11, A12], [A21, A22]] (eq. 19)')


def save_calibration(cal: Calibration, path: str | Path, note: str = '') -> None:
    """Write a calibration YAML file (human-readable; the matrix row by row)."""
    doc = {
        'model': cal.model,
        'frame': 'base_link',
        'matrix': [[float(v) for v in row] for row in cal.matrix],
        'fixed_z_m': None if cal.fixed_z_m is None else float(cal.fixed_z_m),
        'image_size': None if cal.image_size is None else [int(v) for v in cal.image_size],
        'rms_px': float(cal.rms_px),
        'residuals_px': [round(float(v), 4) for v in cal.residuals_px],
    }
    head = f'# agv_vision calibration. {note}\n' if note else '# agv_vision calibration\n'
    try:
        Path(path).write_text(head + yaml.safe_dump(doc, sort_keys=False))
    except OSError as err:
        msg = f'cannot write calibration file {path}: {err}'
        raise CalibrationError(msg) from None


def load_calibration(path: str | Path) -> Calibration:
    """Read a calibration YAML file; a missing, malformed or NaN-bearing one raises, naming it."""
    doc = _read_yaml(path, 'calibration')
    try:
        model = doc['model']
        m = np.asarray(doc['matrix'], dtype=float)
        z0 = doc.get('fixed_z_m')
        size = doc.get('image_size')
        cal = Calibration(
            model=model,
            matrix=m,
            fixed_z_m=None if z0 is None else float(z0),
            residuals_px=np.asarray(doc.get('residuals_px') or [], dtype=float),
            rms_px=float(doc.get('rms_px', math.nan)),
            image_size=None if size is None else (int(size[0]), int(size[1])),
        )
    except KeyError as err:
        msg = f'calibration file {path}: missing key {err}'
        raise CalibrationError(msg) from None
    except CalibrationError as err:
        msg = f'calibration file {path}: {err}'
        raise CalibrationError(msg) from None
    except (TypeError, ValueError, IndexError) as err:
        msg = f'calibration file {path}: malformed: {err}'
        raise CalibrationError(msg) from None
    return cal


def save_correspondences(c: Correspondences, path: str | Path, note: str = '') -> None:
    """Write control points as YAML: ``points: [{ground: [x, y, z], image: [u, v]}, ...]``."""
    pts = [
        {'ground': [round(float(v), 6) for v in g], 'image': [round(float(v), 4) for v in i]}
        for g, i in zip(c.ground, c.image, strict=True)
    ]
    head = f'# {note}\n' if note else ''
    try:
        Path(path).write_text(head + yaml.safe_dump({'points': pts}, sort_keys=False))
    except OSError as err:
        msg = f'cannot write correspondences file {path}: {err}'
        raise CalibrationError(msg) from None


def load_correspondences(path: str | Path) -> Correspondences:
    """Read a correspondences YAML file (see ``save_correspondences``)."""
    doc = _read_yaml(path, 'correspondences')
    try:
        pts = doc['points']
        g = _points([p['ground'] for p in pts], 3, 'ground')
        uv = _points([p['image'] for p in pts], 2, 'image')
    except KeyError as err:
        msg = f'correspondences file {path}: missing key {err}'
        raise CalibrationError(msg) from None
    except CalibrationError as err:
        msg = f'correspondences file {path}: {err}'
        raise CalibrationError(msg) from None
    except TypeError as err:
        msg = f'correspondences file {path}: malformed: {err}'
        raise CalibrationError(msg) from None
    return Correspondences(g, uv)


def _read_yaml(path: str | Path, what: str) -> dict[str, Any]:
    try:
        doc = yaml.safe_load(Path(path).read_text())
    except (OSError, yaml.YAMLError) as err:
        msg = f'cannot read {what} file {path}: {err}'
        raise CalibrationError(msg) from None
    if not isinstance(doc, dict):
        msg = f'{what} file {path}: expected a YAML mapping'
        raise CalibrationError(msg)
    return doc
