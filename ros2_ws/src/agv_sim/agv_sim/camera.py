"""The simulated CCD camera: a pinhole model on the cart and a renderer of the ground and its line.

Frames: base_link is REP-103 (x forward, y left, z up); the camera's optical frame
(``camera_optical_link``) has z along the optical axis, x to the image's right and y down. The mount
is a translation (``mount_*_m``) then a yaw (``yaw_deg``, counter-clockwise positive) and a downward
tilt (``tilt_deg``). Pixel (u, v) = (column, row) with integer values at pixel centres.

Rendering is vectorised per pixel: each pixel's ray is intersected with the terrain (exact for flat
or inclined ground), so a line on a hill runs in 3-D. Over hills the rays of every 8th pixel meet
the terrain by secant steps and the ground points between them are interpolated bilinearly: hills
are smooth at that scale, and the secant steps at every pixel cost 95 % of a frame. The line is
drawn once per frame into a top-down ground raster (anti-aliased polygons, dashes honoured) and
looked up at every pixel's ground point with ``cv2.remap``: a per-pixel ``Line.project`` would cost
pixels x segments memory. Ground without hills is a plane, which maps to the image by a homography:
there one ``cv2.warpPerspective`` of the raster replaces the per-pixel rays. Then uneven
brightness, glare, blur and sensor noise, from a seeded RNG.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import NamedTuple, cast

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from agv_common.config import param, validate
from agv_common.errors import ConfigError
from agv_description.cart import default_description
from agv_sim.coverage import Coverage
from agv_sim.image_noise import GaussianNoise
from agv_sim.world import Line, Terrain, World

_CART = default_description()
_CAM = _CART.camera_xyz_m
_TILT_DEG = round(math.degrees(_CART.camera_tilt_rad), 6)
_YAW_DEG = round(math.degrees(_CART.camera_yaw_rad), 6)

__all__ = [
    'CameraConfig',
    'CameraRenderer',
    'LossEvent',
    'PinholeCamera',
    'Pose3D',
    'parse_loss_script',
]

Array = NDArray[np.float64]

# Optical axes expressed in an untilted camera body frame (x forward, y left, z up).
_OPTICAL_IN_BODY = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
_LOSS_KINDS = ('blank', 'occlude', 'glare')
_MAX_RANGE_M = 30.0  # rays reaching the ground farther than this are drawn as haze
_MAX_RASTER_CELLS = 8_000_000
_HILL_GRID_PX = 8  # pixel spacing of the exact rays over hills


@dataclass(frozen=True)
class CameraConfig:
    """Intrinsics, mounting and image effects of the simulated camera (defaults: the cart's)."""

    world: str = param('', 'path to the world YAML file the camera looks at')
    rate_hz: float = param(30.0, 'frame rate on sim time [Hz]', 0.1, 240.0)
    width_px: int = param(640, 'image width [px]', 16, 4096)
    height_px: int = param(480, 'image height [px]', 16, 4096)
    focal_px: float = param(500.0, 'focal length fx = fy [px]', 10.0, 100000.0)
    cx_px: float = param(319.5, 'principal point column [px]', 0.0, 4096.0)
    cy_px: float = param(239.5, 'principal point row [px]', 0.0, 4096.0)
    # The mount's defaults are the URDF's camera_joint (agv_description), what /tf_static says.
    mount_x_m: float = param(
        _CAM[0], 'camera position forward of base_link [m]', -5.0, 5.0, urdf=True
    )
    mount_y_m: float = param(_CAM[1], 'camera position left of base_link [m]', -5.0, 5.0, urdf=True)
    mount_z_m: float = param(_CAM[2], 'camera height above base_link [m]', 0.1, 10.0, urdf=True)
    tilt_deg: float = param(_TILT_DEG, 'optical axis below horizontal [deg]', 1.0, 89.0, urdf=True)
    yaw_deg: float = param(
        _YAW_DEG, 'camera yaw, counter-clockwise from base_link x [deg]', -180, 180, urdf=True
    )
    encoding: str = param('mono8', "'mono8' or 'bgr8'")
    bright_level: float = param(200.0, 'grey level of the brighter surface [0-255]', 0.0, 255.0)
    dark_level: float = param(60.0, 'grey level of the darker surface [0-255]', 0.0, 255.0)
    noise_std: float = param(3.0, 'sensor noise standard deviation [grey levels]', 0.0, 100.0)
    blur_sigma_px: float = param(0.8, 'Gaussian optical blur sigma, 0 for none [px]', 0.0, 20.0)
    vignetting: float = param(0.25, 'brightness lost in the image corners [fraction]', 0.0, 0.9)
    brightness_gradient: float = param(
        0.15, 'left-to-right brightness ramp, uneven lighting [fraction]', -0.9, 0.9
    )
    raster_m: float = param(0.002, 'ground raster cell the line is drawn in [m]', 0.0005, 0.1)
    seed: int = param(0, 'noise RNG seed', 0, 2**31 - 1)
    loss_script: str = param(
        '', "scripted vision loss, e.g. 'blank@5-6; occlude@8-9; glare@12-13' [s of sim time]"
    )


class LossEvent(NamedTuple):
    kind: str  # blank, occlude, glare
    start_s: float
    end_s: float


def parse_loss_script(text: str) -> tuple[LossEvent, ...]:
    """'blank@5-6; glare@8.5-9' -> events; ConfigError names the malformed item."""
    events = []
    for item in filter(None, (s.strip() for s in text.split(';'))):
        m = re.fullmatch(r'(\w+)\s*@\s*([0-9.eE+]+)\s*-\s*([0-9.eE+]+)', item)
        if m is None or m.group(1) not in _LOSS_KINDS:
            msg = f"loss_script item {item!r}: expected '<{'|'.join(_LOSS_KINDS)}>@<start>-<end>'"
            raise ConfigError(msg)
        try:
            start, end = float(m.group(2)), float(m.group(3))
        except ValueError:
            msg = f'loss_script item {item!r}: start and end must be numbers [s]'
            raise ConfigError(msg) from None
        if not (math.isfinite(start) and math.isfinite(end)) or end <= start:
            msg = f'loss_script item {item!r}: need finite start < end [s]'
            raise ConfigError(msg)
        events.append(LossEvent(m.group(1), start, end))
    return tuple(events)


class Pose3D(NamedTuple):
    """base_link in the world: position [m] and rotation (world <- base_link)."""

    position: Array  # (3,)
    rotation: Array  # (3, 3)

    @classmethod
    def planar(cls, x: float, y: float, yaw: float, z: float = 0.0) -> Pose3D:
        c, s = math.cos(yaw), math.sin(yaw)
        return cls(np.array([x, y, z]), np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]))


class PinholeCamera:
    """Intrinsics K and the mount (base_link <- optical); projects base_link points to pixels."""

    def __init__(self, cfg: CameraConfig) -> None:
        self.cfg = validate(cfg)
        f = cfg.focal_px
        self.K = np.array([[f, 0.0, cfg.cx_px], [0.0, f, cfg.cy_px], [0.0, 0.0, 1.0]])
        t, p = math.radians(cfg.tilt_deg), math.radians(cfg.yaw_deg)
        pitch = np.array(
            [[math.cos(t), 0.0, math.sin(t)], [0.0, 1.0, 0.0], [-math.sin(t), 0.0, math.cos(t)]]
        )
        yaw = np.array(
            [[math.cos(p), -math.sin(p), 0.0], [math.sin(p), math.cos(p), 0.0], [0.0, 0.0, 1.0]]
        )
        self.R_base_opt = yaw @ pitch @ _OPTICAL_IN_BODY  # columns: optical axes in base_link
        self.t_base_opt = np.array([cfg.mount_x_m, cfg.mount_y_m, cfg.mount_z_m])
        u, v = np.meshgrid(np.arange(cfg.width_px), np.arange(cfg.height_px))
        rays = np.stack(
            [(u - cfg.cx_px) / f, (v - cfg.cy_px) / f, np.ones(u.shape)], axis=-1
        ).reshape(-1, 3)
        # (3, H*W) float32, unnormalised: one contiguous row per axis for fast per-frame rotation.
        self.rays_base = np.ascontiguousarray((rays @ self.R_base_opt.T).T, dtype=np.float32)
        # Pixels whose ground points bound the footprint: every 8th row and column plus the border.
        keep = np.zeros((cfg.height_px, cfg.width_px), bool)
        keep[::8, ::8] = True
        keep[[0, -1], :] = True
        keep[:, [0, -1]] = True
        self.sparse_index = np.flatnonzero(keep)
        # Rays of a coarse grid whose nodes are every _HILL_GRID_PX pixels, the last row and
        # column at or just past the image edge, and each pixel's position in that grid.
        step = _HILL_GRID_PX
        gu = np.arange(0, cfg.width_px - 1 + step, step, dtype=float)
        gv = np.arange(0, cfg.height_px - 1 + step, step, dtype=float)
        uu, vv = np.meshgrid(gu, gv)
        grid = np.stack([(uu - cfg.cx_px) / f, (vv - cfg.cy_px) / f, np.ones(uu.shape)], axis=-1)
        self.grid_rays = np.ascontiguousarray(
            (grid.reshape(-1, 3) @ self.R_base_opt.T).T, dtype=np.float32
        )
        self.grid_shape = uu.shape
        mu, mv = np.meshgrid(np.arange(cfg.width_px), np.arange(cfg.height_px))
        self.grid_map = ((mu / step).astype(np.float32), (mv / step).astype(np.float32))

    @property
    def shape(self) -> tuple[int, int]:
        return self.cfg.height_px, self.cfg.width_px

    def project(self, points_base: ArrayLike) -> tuple[Array, Array]:
        """base_link points (N, 3) -> pixels (N, 2) and depth along the optical axis (N,) [m];
        points at or behind the camera get NaN pixels."""
        p = np.atleast_2d(np.asarray(points_base, dtype=float))
        cam = (p - self.t_base_opt) @ self.R_base_opt  # optical frame
        depth = cam[:, 2]
        with np.errstate(divide='ignore', invalid='ignore'):
            uv = (cam[:, :2] / depth[:, None]) * self.cfg.focal_px + [
                self.cfg.cx_px,
                self.cfg.cy_px,
            ]
        uv[depth <= 1e-6] = np.nan
        return uv, depth


class CameraRenderer:
    """Renders the world as the camera on a cart at a given pose sees it."""

    def __init__(self, cfg: CameraConfig, world: World) -> None:
        self.camera = PinholeCamera(cfg)
        self.cfg = cfg
        self.world = world
        if cfg.encoding not in ('mono8', 'bgr8'):
            msg = f"CameraConfig.encoding: 'mono8' or 'bgr8', got {cfg.encoding!r}"
            raise ConfigError(msg)
        self.events = parse_loss_script(cfg.loss_script)
        h, w = self.camera.shape
        self._line_pts, self._line_arc = _densify(world.line, 0.02)
        self._normals = _normals(self._line_pts)
        self._line_painted = world.line.painted(self._line_arc)
        # Uneven brightness: radial vignetting times a left-right ramp, fixed per camera.
        yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
        r2 = ((xx - w / 2) / (w / 2)) ** 2 + ((yy - h / 2) / (h / 2)) ** 2
        ramp = 1.0 + cfg.brightness_gradient * (xx / max(w - 1, 1) - 0.5) * 2.0
        self._gain = ((1.0 - cfg.vignetting * r2 / 2.0) * ramp).astype(np.float32)
        self._noise = GaussianNoise(cfg.noise_std, cfg.seed)
        line_level, ground_level = self._levels()
        ground = self._gain * np.float32(ground_level)
        if cfg.blur_sigma_px > 0.0:
            ground = cv2.GaussianBlur(ground, (0, 0), cfg.blur_sigma_px)
        self._ground_blurred = ground
        self._paint_gain = self._gain * np.float32(line_level - ground_level)
        self._corner_index = np.array([0, w - 1, (h - 1) * w, h * w - 1])
        self._cover = Coverage((h, w))
        self._unit_gain = np.ones((h, w), np.float32)
        self._paint = np.zeros((h, w), np.float32)
        self._paint_box: tuple[slice, slice] = (slice(0, 0), slice(0, 0))  # non-zero in _paint

    def ground_points(
        self, pose: Pose3D, pixels: NDArray[np.intp] | None = None
    ) -> tuple[Array, NDArray[np.bool_]]:
        """World (x, y) where each pixel's ray meets the terrain, (H*W, 2) or (len(pixels), 2)
        for flat pixel indices, and a hit mask."""
        r = self.camera.rays_base if pixels is None else self.camera.rays_base[:, pixels]
        return self._ground_of_rays(pose, r)

    def _ground_of_rays(
        self, pose: Pose3D, r: NDArray[np.float32]
    ) -> tuple[Array, NDArray[np.bool_]]:
        origin = pose.position + pose.rotation @ self.camera.t_base_opt
        rot = pose.rotation.astype(np.float32)
        # Row by row instead of a BLAS matmul: no thread pool fighting for shared cores.
        dx, dy, dz = (rot[i, 0] * r[0] + rot[i, 1] * r[1] + rot[i, 2] * r[2] for i in range(3))
        terrain = self.world.terrain
        ox, oy, oz = origin
        # Exact for the plane part z = sx x + sy y.
        denom = dz - terrain.slope_x * dx - terrain.slope_y * dy
        with np.errstate(divide='ignore', invalid='ignore'):
            t = (terrain.slope_x * ox + terrain.slope_y * oy - oz) / denom
        if terrain.hills:
            t = _secant_hills(terrain, origin, np.stack([dx, dy, dz], axis=1), t)
        xy = np.empty((len(dx), 2), np.float64)
        xy[:, 0] = ox + t * dx
        xy[:, 1] = oy + t * dy
        reach2 = (xy[:, 0] - ox) ** 2 + (xy[:, 1] - oy) ** 2
        hit = (t > 0.0) & (reach2 < _MAX_RANGE_M**2)  # NaN compares False
        return xy, hit

    def _ground_interpolated(self, pose: Pose3D) -> tuple[Array, NDArray[np.bool_]]:
        """``ground_points`` of every pixel, interpolated from the exact ones of the coarse grid;
        a pixel next to a grid ray that misses the ground (sky, haze) misses too."""
        cam = self.camera
        xy, hit = self._ground_of_rays(pose, cam.grid_rays)
        xy[~hit] = np.nan
        mu, mv = cam.grid_map
        out = np.empty((mu.size, 2), np.float64)
        for k in range(2):
            node = xy[:, k].astype(np.float32).reshape(cam.grid_shape)
            out[:, k] = cv2.remap(node, mu, mv, cv2.INTER_LINEAR).reshape(-1)
        return out, np.isfinite(out[:, 0])

    def active_event(self, t_s: float) -> str | None:
        for ev in self.events:
            if ev.start_s <= t_s < ev.end_s:
                return ev.kind
        return None

    def render(self, pose: Pose3D, t_s: float = 0.0) -> NDArray[np.uint8]:
        """One frame, (H, W) uint8 for mono8 or (H, W, 3) for bgr8; ``t_s`` drives the script."""
        cfg = self.cfg
        event = self.active_event(t_s)
        polys = None if event or self.world.terrain.hills else self._outlines_planar(pose)
        if polys is not None:
            # Blur is linear: blur(gain (g + (l - g) c)) = blur(gain g) + blur(gain (l - g) c),
            # and the first term is the same every frame.
            out = self._noise.compose(self._ground_blurred, self._paint_planar(polys))
        else:
            out = self._noise.compose(self._render_general(pose, t_s, event))
        if cfg.encoding == 'bgr8':
            return cast('NDArray[np.uint8]', cv2.cvtColor(out, cv2.COLOR_GRAY2BGR))  # cv2: no dtype
        return out

    def _levels(self) -> tuple[float, float]:
        """Grey levels (line, ground)."""
        cfg = self.cfg
        if self.world.line.bright:
            return cfg.bright_level, cfg.dark_level
        return cfg.dark_level, cfg.bright_level

    def _render_general(self, pose: Pose3D, t_s: float, event: str | None) -> NDArray[np.float32]:
        """The noiseless frame by per-pixel rays (hills, sky, haze) or with a scripted event."""
        h, w = self.camera.shape
        cfg = self.cfg
        line_level, ground_level = self._levels()
        if event == 'blank':
            img = np.full((h, w), 5.0, np.float32)
        else:
            planar = None if self.world.terrain.hills else self._coverage_planar(pose)
            if planar is not None:
                img = ground_level + (line_level - ground_level) * planar
            else:
                xy, hit = (
                    self._ground_interpolated(pose)
                    if self.world.terrain.hills
                    else self.ground_points(pose)
                )
                cover = self._coverage(xy, hit).reshape(h, w)
                img = ground_level + (line_level - ground_level) * cover
                img[~hit.reshape(h, w)] = 0.5 * (cfg.bright_level + cfg.dark_level)  # haze, sky
            img = img.astype(np.float32) * self._gain
            if event == 'occlude':  # something in front of the lens: the lower 60 % goes dark
                img[int(0.4 * h) :, :] = 15.0
            elif event == 'glare':  # a saturated blob drifting over the image
                cx = int(w * (0.3 + 0.4 * math.sin(t_s)))
                cv2.ellipse(img, (cx, int(0.6 * h)), (w // 4, h // 5), 0, 0, 360, 255.0, -1)
        if cfg.blur_sigma_px > 0.0:
            img = cast('NDArray[np.float32]', cv2.GaussianBlur(img, (0, 0), cfg.blur_sigma_px))
        return img

    def _paint_polygons(self, bound: Array) -> list[Array]:
        """World (x, y) outlines of the painted line near the ground points ``bound`` (M, 2)
        that bound the view, one closed polygon per painted run (dashes honoured)."""
        if len(bound) == 0:
            return []
        half = self.world.line.width_m / 2.0
        lo = bound.min(axis=0) - 0.05
        hi = bound.max(axis=0) + 0.05
        near = np.all((self._line_pts >= lo - half) & (self._line_pts <= hi + half), axis=1)
        painted = near & self._line_painted
        polys = []
        for run in _runs(painted):
            p = self._line_pts[run]
            n = self._normals[run]
            polys.append(np.concatenate([p + half * n, (p - half * n)[::-1]]))
        return polys

    def _raster(self, bound: Array) -> tuple[NDArray[np.uint8], Array, float] | None:
        """The painted line in view drawn top-down: (raster, world xy of cell (0, 0), cell [m]),
        or None when no paint is near the ground points ``bound`` (M, 2) that bound the view."""
        polys = self._paint_polygons(bound)
        if not polys:
            return None
        # The raster only spans the painted part in view: fine cells at little cost.
        pts = np.concatenate(polys)
        lo = np.maximum(bound.min(axis=0), pts.min(axis=0)) - 0.05
        hi = np.minimum(bound.max(axis=0), pts.max(axis=0)) + 0.05
        span = np.maximum(hi - lo, 0.01)
        res = self.cfg.raster_m
        if span[0] * span[1] / (res * res) > _MAX_RASTER_CELLS:  # keep memory bounded
            res = math.sqrt(span[0] * span[1] / _MAX_RASTER_CELLS)
        nx, ny = math.ceil(span[0] / res) + 1, math.ceil(span[1] / res) + 1
        raster = np.zeros((ny, nx), np.uint8)
        fixed = [np.round((p - lo) / res * 16.0).astype(np.int32) for p in polys]
        cv2.fillPoly(raster, fixed, 255, lineType=cv2.LINE_AA, shift=4)
        return raster, lo, res

    def _coverage(self, xy: Array, hit: NDArray[np.bool_]) -> NDArray[np.float32]:
        """Fraction of paint at each pixel's ground point, from a top-down raster of the line."""
        idx = self.camera.sparse_index
        drawn = self._raster(xy[idx][hit[idx]])
        if drawn is None:
            return np.zeros(len(xy), np.float32)
        raster, lo, res = drawn
        mx = ((xy[:, 0] - lo[0]) / res).astype(np.float32)
        my = ((xy[:, 1] - lo[1]) / res).astype(np.float32)
        mx[~hit] = -10.0
        my[~hit] = -10.0
        h, w = self.camera.shape
        cover = cv2.remap(
            raster,
            mx.reshape(h, w),
            my.reshape(h, w),
            cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=0,
        )
        return cover.reshape(-1).astype(np.float32) / 255.0

    def _outlines_planar(self, pose: Pose3D) -> list[Array] | None:
        """The painted line's outlines in pixel coordinates, for ground without hills.

        A plane maps to the image by a homography H = K R^T [e1 e2 -C] (the plane's
        z = sx x + sy y folded into its columns), so the outlines are projected instead of
        intersecting every pixel's ray. None where the view is not entirely ground within range
        (the horizon or the haze is in the image; for a plane exactly when an image corner
        misses) or an outline reaches behind the camera: the per-pixel path handles those.
        """
        xy, hit = self.ground_points(pose, self._corner_index)
        if not hit.all():
            return None
        cam = self.camera
        rot = pose.rotation @ cam.R_base_opt  # world <- optical
        origin = pose.position + pose.rotation @ cam.t_base_opt
        ter = self.world.terrain
        plane = np.array([[1.0, 0.0, -origin[0]], [0.0, 1.0, -origin[1]], [0.0, 0.0, -origin[2]]])
        plane[2, :2] = ter.slope_x, ter.slope_y
        hom = cam.K @ rot.T @ plane
        out = []
        for p in self._paint_polygons(xy):
            q = p @ hom[:, :2].T + hom[:, 2]
            if not (q[:, 2] > 1e-3).all():
                return None
            out.append(q[:, :2] / q[:, 2:])
        return out

    def _coverage_planar(self, pose: Pose3D) -> NDArray[np.float32] | None:
        """Fraction of paint in every pixel (exact area coverage), or None as above."""
        polys = self._outlines_planar(pose)
        if polys is None:
            return None
        cover = np.zeros(self.camera.shape, np.float32)
        self._cover.fill(polys, self._unit_gain, cover)
        return cover

    def _paint_planar(self, polys: list[Array]) -> NDArray[np.float32]:
        """gain x (line - ground) x coverage, blurred, in the reused buffer (zero elsewhere)."""
        buf = self._paint
        buf[self._paint_box] = 0.0
        rows, cols = self._cover.fill(polys, self._paint_gain, buf)
        self._paint_box = (rows, cols)
        sigma = self.cfg.blur_sigma_px
        if sigma > 0.0 and rows.stop > rows.start and cols.stop > cols.start:
            # The blur spreads paint a kernel radius beyond it; reflected borders there are
            # zero or the image's own border, so the box blurs as the whole image does.
            m = math.ceil(4.0 * sigma) + 1
            h, w = buf.shape
            box = (
                slice(max(rows.start - m, 0), min(rows.stop + m, h)),
                slice(max(cols.start - m, 0), min(cols.stop + m, w)),
            )
            buf[box] = cv2.GaussianBlur(buf[box], (0, 0), sigma)
            self._paint_box = box
        return buf


def _densify(line: Line, step_m: float) -> tuple[Array, Array]:
    """The line resampled every ``step_m`` along its arclength (dashes then land within a step)."""
    arc = line.arclength
    n = max(2, math.ceil(arc[-1] / step_m) + 1)
    s = np.linspace(0.0, arc[-1], n)
    pts = np.stack([np.interp(s, arc, line.points[:, 0]), np.interp(s, arc, line.points[:, 1])], 1)
    return pts, s


def _normals(pts: Array) -> Array:
    """Unit left normals of a polyline at its vertices (central differences)."""
    tangent = np.gradient(pts, axis=0)
    tangent /= np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-12)
    return np.stack([-tangent[:, 1], tangent[:, 0]], axis=1)


def _runs(mask: NDArray[np.bool_]) -> list[slice]:
    """Contiguous True runs of at least two vertices, as slices."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(np.int8), [0]])))
    return [slice(a, b) for a, b in zip(edges[::2], edges[1::2], strict=True) if b - a >= 2]


def _secant_hills(terrain: Terrain, origin: Array, d: Array, t0: Array) -> Array:
    """Refine ray parameters t where o + t d meets z = terrain(x, y), by secant steps."""
    height = terrain.height

    def g(t: Array) -> Array:
        p = origin + t[:, None] * d
        return p[:, 2] - height(p[:, 0], p[:, 1])

    t0 = np.where(np.isfinite(t0) & (t0 > 0), t0, 1.0)
    t1 = t0 * 1.05 + 0.01
    g0, g1 = g(t0), g(t1)
    for _ in range(8):
        with np.errstate(divide='ignore', invalid='ignore'):
            t2 = t1 - g1 * (t1 - t0) / (g1 - g0)
        t2 = np.where(np.isfinite(t2), t2, t1)
        t0, g0, t1 = t1, g1, t2
        g1 = g(t1)
    return np.where(np.abs(g1) < 1e-3, t1, np.nan)
