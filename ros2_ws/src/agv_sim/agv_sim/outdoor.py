"""Outdoor scenes for the line tracker: exposure, shade, glare, streaks, dashes and tight curves.

Each case is a short drive (a cart weaving about the line at 1.2 m/s, 30 frames/s) rendered by
``CameraRenderer`` and then changed the way a field changes a camera's view: the whole frame
darker (exposure), a shadow with a soft edge over the near window, a soft glare patch drifting
across the windows, a bright streak as wide as the line or wider running beside it. Dashes and
curves come from the world itself. ``evaluate`` runs a tracker core over a case, with the cart's
motion between frames as odometry would give it, and scores every frame against the ground truth.

These are the held-out renders of the vision issue (docs/vision.md, "Outdoors"); ``scripts/bench
vision`` prints their scores and tests/agv_vision holds the tracker to them.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple, cast

import cv2
import numpy as np
from numpy.typing import NDArray

from agv_common.transforms import wrap_angle
from agv_sim.camera import CameraConfig, CameraRenderer, PinholeCamera, Pose3D
from agv_sim.world import World, world_from_dict

if TYPE_CHECKING:
    from agv_vision.tracker import LineTracker

__all__ = ['CASES', 'Case', 'Frame', 'Score', 'evaluate', 'frames']

Image = NDArray[np.uint8]
Effect = Callable[[Image, int, 'Frame'], Image]

WRONG_DISTANCE_M = 0.05  # a tracked pose further off than this, or
WRONG_ANGLE_DEG = 3.0  # turned more than this, is a wrong pose


class Frame(NamedTuple):
    pose: tuple[float, float, float]  # base_link in the world (x, y, yaw)
    distance_m: float  # the truth at base_link: line to the left positive
    angle_rad: float
    curvature_1pm: float
    motion: tuple[float, float, float]  # since the previous frame, in its base_link


@dataclass(frozen=True)
class Case:
    name: str
    world: dict  # world_from_dict document
    n_frames: int = 66
    weave_m: float = 0.12  # lateral amplitude of the cart about the line [m]
    effect: Effect | None = None
    camera: dict | None = None  # CameraConfig overrides
    curvature_1pm: float = 0.0  # of the line where the cart drives (arcs only)


class Score(NamedTuple):
    frames: int
    tracked: int
    wrong: int  # tracked, but off by more than WRONG_DISTANCE_M or WRONG_ANGLE_DEG
    max_distance_err_m: float  # over tracked frames
    max_angle_err_deg: float
    max_curvature_err: float  # |error| / |truth| where the truth is curved, else [1/m]

    @property
    def tracked_fraction(self) -> float:
        return self.tracked / max(self.frames, 1)


def _straight(**line: object) -> dict:
    return {'line': {'points': [[-5.0, 0.0], [200.0, 0.0]], 'width_m': 0.076, **line}}


def _arc(radius: float) -> dict:
    return {'line': {'segments': [{'arc': {'radius': radius, 'angle_deg': 300}}]}}


def _exposure(gain: float) -> Effect:
    def apply(img: Image, _k: int, _f: Frame) -> Image:
        return cast(Image, cv2.convertScaleAbs(img, alpha=gain))  # cv2's stubs drop the dtype

    return apply


def _shadow(img: Image, k: int, _f: Frame) -> Image:
    """Half the light over the lower image: a soft-edged shadow whose edge turns through the near
    window as the drive goes on (the cart's own shadow, a tree's)."""
    h, w = img.shape
    angle = math.radians(-60.0 + 120.0 * (k % 33) / 32.0)
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    # signed distance from an edge through (w/2 + 60 sin, 400), turning with k
    cx, cy = w / 2 + 60.0 * math.sin(0.7 * k), 400.0
    side = (xx - cx) * math.cos(angle) + (yy - cy) * math.sin(angle)
    lit = np.clip(0.5 + side / 12.0, 0.0, 1.0)  # a 12 px penumbra
    lit = np.where(yy < 330.0, 1.0, lit) if k % 2 else lit
    gain = 0.5 + 0.5 * lit
    return np.clip(img * gain, 0, 255).astype(np.uint8)


def _glare(img: Image, k: int, _f: Frame) -> Image:
    """+120 grey at the centre of a soft patch (sigma 50-90 px) drifting over the windows."""
    h, w = img.shape
    sigma = 50.0 + 40.0 * (k % 5) / 4.0
    cx = w * (0.15 + 0.7 * (k % 21) / 20.0)
    cy = 180.0 + 220.0 * (k % 7) / 6.0
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    patch = 120.0 * np.exp(-((xx - cx) ** 2 + (yy - cy) ** 2) / (2.0 * sigma * sigma))
    return np.clip(img + patch, 0, 255).astype(np.uint8)


def _streak(camera: PinholeCamera) -> Effect:
    """A bright streak 24-48 px wide, as bright as the line, 0-60 px beside it on either side."""

    def apply(img: Image, k: int, f: Frame) -> Image:
        h, w = img.shape
        width = (24, 32, 48)[k % 3]
        gap = (0, 8, 20, 40, 60)[(k // 3) % 5]
        side = 1 if k % 2 else -1
        # the line's edges in the image, row by row, from the truth
        d, a = f.distance_m, f.angle_rad
        t = np.array([math.cos(a), math.sin(a)])
        n = np.array([-t[1], t[0]])
        s = np.linspace(0.5, 8.0, 60)
        rows = np.arange(h, dtype=float)
        edge = []
        for half in (-0.038, 0.038):
            pts = d * n + s[:, None] * t + half * n
            uv, _ = camera.project(np.column_stack([pts, np.zeros(len(s))]))
            order = np.argsort(uv[:, 1])
            edge.append(np.interp(rows, uv[order, 1], uv[order, 0]))
        # image u grows to the right, the line's left edge (+n) is the smaller u
        outer = np.maximum(*edge) if side > 0 else np.minimum(*edge)
        inner = outer + side * gap
        lo = np.minimum(inner, inner + side * width)
        hi = np.maximum(inner, inner + side * width)
        cols = np.arange(w, dtype=float)
        band = (cols[None, :] >= lo[:, None]) & (cols[None, :] < hi[:, None])
        level = int(np.percentile(img, 99.5))
        out = img.copy()
        out[band] = np.maximum(out[band], level)
        return cast(Image, cv2.GaussianBlur(out, (0, 0), 0.8))  # cv2's stubs drop the dtype

    return apply


_CAM = PinholeCamera(CameraConfig())

CASES: dict[str, Case] = {
    c.name: c
    for c in (
        Case('plain', _straight()),
        Case('exposure_0.5', _straight(), effect=_exposure(0.5)),
        Case('shadow_50', _straight(), effect=_shadow),
        Case('low_contrast_170_200', _straight(), camera={'dark_level': 170.0}),
        Case('soft_glare_120', _straight(), effect=_glare),
        Case('streak_24_48', _straight(), effect=_streak(_CAM)),
        Case('dashes_0.3_0.3', _straight(dash={'on_m': 0.3, 'off_m': 0.3})),
        Case('dashes_1.0_0.5', _straight(dash={'on_m': 1.0, 'off_m': 0.5})),
        Case('curve_r8', _arc(8.0), weave_m=0.0, curvature_1pm=1 / 8.0),
        Case('curve_r5', _arc(5.0), weave_m=0.0, curvature_1pm=1 / 5.0),
        Case('curve_r5_weave', _arc(5.0), weave_m=0.1, curvature_1pm=1 / 5.0),
    )
}


def frames(case: Case, seed: int = 0) -> Iterator[tuple[Image, Frame]]:
    """The case's frames and their truth, in order."""
    world: World = world_from_dict(case.world)
    cam_cfg = CameraConfig(seed=seed, **(case.camera or {}))
    renderer = CameraRenderer(cam_cfg, world)
    line = world.line
    speed, rate = 1.2, 30.0
    start = 2.0 + 0.37 * seed
    prev: tuple[float, float, float] | None = None
    for k in range(case.n_frames):
        s = start + speed * k / rate
        px = float(np.interp(s, line.arclength, line.points[:, 0]))
        py = float(np.interp(s, line.arclength, line.points[:, 1]))
        _, heading, _ = line.project([[px, py]])
        th = float(heading[0])
        phase = 2.0 * math.pi * s / 3.0 + seed
        off = case.weave_m * math.sin(phase)
        yaw = th + math.atan(case.weave_m * 2.0 * math.pi / 3.0 * math.cos(phase))
        x, y = px - off * math.sin(th), py + off * math.cos(th)
        dist, hd, _ = line.project([[x, y]])
        if prev is None:
            motion = (0.0, 0.0, 0.0)
        else:
            c, sn = math.cos(prev[2]), math.sin(prev[2])
            ddx, ddy = x - prev[0], y - prev[1]
            motion = (c * ddx + sn * ddy, -sn * ddx + c * ddy, wrap_angle(yaw - prev[2]))
        prev = (x, y, yaw)
        truth = Frame(
            (x, y, yaw),
            -float(dist[0]),
            wrap_angle(float(hd[0]) - yaw),
            case.curvature_1pm,
            motion,
        )
        img = renderer.render(Pose3D.planar(x, y, yaw))
        if case.effect is not None:
            img = case.effect(img, k, truth)
        yield img, truth


def evaluate(case: Case, make_tracker: Callable[[], LineTracker], seed: int = 0) -> Score:
    """Run a fresh tracker (``make_tracker()``, an ``agv_vision`` LineTracker) over the case."""
    from agv_vision.tracker import Motion

    tracker = make_tracker()
    n = tracked = wrong = 0
    worst_d = worst_a = worst_k = 0.0
    for img, f in frames(case, seed):
        res = tracker.process(img, Motion(*f.motion))
        n += 1
        if res.line is None:
            continue
        tracked += 1
        de = abs(res.line.distance_m - f.distance_m)
        ae = math.degrees(abs(wrap_angle(res.line.angle_rad - f.angle_rad)))
        ke = abs(res.line.curvature_1pm - f.curvature_1pm)
        if f.curvature_1pm:
            ke /= abs(f.curvature_1pm)
        worst_d, worst_a, worst_k = max(worst_d, de), max(worst_a, ae), max(worst_k, ke)
        wrong += de > WRONG_DISTANCE_M or ae > WRONG_ANGLE_DEG
    return Score(n, tracked, wrong, worst_d, worst_a, worst_k)
