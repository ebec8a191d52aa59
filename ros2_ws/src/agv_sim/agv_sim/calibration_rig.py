"""The virtual calibration rig: a 3-D control field of 12 points seen by the simulated camera.

Like the paper's calibration device (section IV), 12 targets at several heights stand in front of
the cart; their base_link positions are known, their image points are measured. ``project`` mode
takes the pinhole projection plus Gaussian pixel noise (the issue's measurement setup); ``render``
mode draws each target as a bright disc in a rendered frame and measures its centroid, as the ISCAN
would. One command writes the correspondences and the fitted calibration file, and with ``--plot``
the held-out ground error of the affine and the projective model across the field of view.

    calibration_rig --calibration agv_vision/config/sim_camera.calibration.yaml --plot err.png
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path
from typing import NamedTuple

import cv2
import numpy as np
import yaml
from numpy.typing import NDArray

from agv_common.config import validate
from agv_common.errors import ConfigError
from agv_sim.camera import CameraConfig, PinholeCamera
from agv_vision.calibration import (
    Calibration,
    Correspondences,
    fit,
    save_calibration,
    save_correspondences,
)
from agv_vision.errors import CalibrationError

__all__ = [
    'CONTROL_FIELD',
    'HeldOut',
    'camera_config_from_params',
    'evaluate',
    'main',
    'measure',
]

Array = NDArray[np.float64]

# 12 targets in base_link [m]: four rows 1.2-3.5 m ahead, three columns, heights 0-0.6 m (the far
# rows lower so every target stays inside the 45-degree camera's view).
CONTROL_FIELD = np.array(
    [
        [1.2, -0.6, 0.6], [1.2, 0.0, 0.0], [1.2, 0.6, 0.3],
        [1.9, -0.7, 0.15], [1.9, 0.0, 0.45], [1.9, 0.7, 0.0],
        [2.7, -0.9, 0.0], [2.7, 0.0, 0.3], [2.7, 0.9, 0.45],
        [3.5, -1.0, 0.2], [3.5, 0.0, 0.0], [3.5, 1.0, 0.3],
    ]
)  # fmt: skip
TARGET_RADIUS_M = 0.03


def camera_config_from_params(path: str | Path | None) -> CameraConfig:
    """The camera_sim params file's intrinsics and mount (``<node>: ros__parameters: ...``)."""
    if path is None:
        return CameraConfig()
    try:
        doc = yaml.safe_load(Path(path).read_text())
        (params,) = [v['ros__parameters'] for v in doc.values() if 'ros__parameters' in v]
    except (OSError, yaml.YAMLError, AttributeError, TypeError, ValueError) as err:
        msg = f'cannot read camera params file {path}: {err}'
        raise ConfigError(msg) from None
    names = {f.name for f in dataclasses.fields(CameraConfig)}
    return validate(CameraConfig(**{k: v for k, v in params.items() if k in names}))


def measure(
    camera: PinholeCamera,
    ground: Array,
    noise_px: float,
    rng: np.random.Generator,
    mode: str = 'project',
) -> Array:
    """Image points of the targets: projected plus noise, or centroids in a rendered frame."""
    uv, depth = camera.project(ground)
    if not np.isfinite(uv).all():
        msg = 'a rig target is behind the camera'
        raise ConfigError(msg)
    h, w = camera.shape
    inside = (uv[:, 0] >= 0) & (uv[:, 0] <= w - 1) & (uv[:, 1] >= 0) & (uv[:, 1] <= h - 1)
    if not inside.all():
        msg = f'rig targets {np.flatnonzero(~inside).tolist()} fall outside the image'
        raise ConfigError(msg)
    if mode == 'project':
        return uv + rng.normal(0.0, noise_px, uv.shape)
    if mode != 'render':
        msg = f"mode: 'project' or 'render', got {mode!r}"
        raise ConfigError(msg)
    img: np.ndarray = np.full((h, w), 40.0, np.float32)
    for (u, v), z in zip(uv, depth, strict=True):
        r = camera.cfg.focal_px * TARGET_RADIUS_M / z
        centre = (round(u * 16), round(v * 16))
        cv2.circle(img, centre, round(r * 16), 220.0, -1, cv2.LINE_AA, 4)
    img = cv2.GaussianBlur(img, (0, 0), 0.8) + rng.normal(0.0, 3.0, img.shape).astype(np.float32)
    out = np.empty_like(uv)
    for k, (u, v) in enumerate(uv):
        x0, y0 = max(int(u) - 20, 0), max(int(v) - 20, 0)
        crop = img[y0 : int(v) + 21, x0 : int(u) + 21]
        weight = np.clip(crop - 130.0, 0.0, None)  # above the mid grey: the target
        yy, xx = np.mgrid[y0 : y0 + crop.shape[0], x0 : x0 + crop.shape[1]]
        d2 = (xx[..., None] - uv[:, 0]) ** 2 + (yy[..., None] - uv[:, 1]) ** 2
        weight[np.argmin(d2, axis=-1) != k] = 0.0  # pixels nearer another target are not ours
        m = cv2.moments(weight)
        if m['m00'] <= 0.0:
            msg = f'rig target {k} not found in the rendered frame'
            raise ConfigError(msg)
        out[k] = (x0 + m['m10'] / m['m00'], y0 + m['m01'] / m['m00'])
    return out


class HeldOut(NamedTuple):
    """Ground error of a model on held-out ground points (z = 0) seen by the true camera."""

    ground: Array  # (M, 3) [m]
    image: Array  # (M, 2) [px], noisy
    error_m: Array  # (M,) |mapped - true| [m]


def evaluate(
    camera: PinholeCamera, cal: Calibration, noise_px: float, rng: np.random.Generator
) -> HeldOut:
    """Map a grid of ground points across the view back to the ground with ``cal``."""
    xs, ys = np.meshgrid(np.arange(1.1, 4.55, 0.1), np.arange(-2.5, 2.51, 0.1))
    g = np.column_stack([xs.ravel(), ys.ravel(), np.zeros(xs.size)])
    uv, _ = camera.project(g)
    h, w = camera.shape
    ok = np.isfinite(uv).all(1) & (uv[:, 0] >= 0) & (uv[:, 0] <= w - 1)
    ok &= (uv[:, 1] >= 0) & (uv[:, 1] <= h - 1)
    g, uv = g[ok], uv[ok] + rng.normal(0.0, noise_px, (int(ok.sum()), 2))
    xy = cal.to_ground(uv, 0.0)
    return HeldOut(g, uv, np.linalg.norm(xy - g[:, :2], axis=1))


def plot(camera: PinholeCamera, results: dict[str, HeldOut], path: str | Path) -> None:
    """Ground error vs image row and over the ground, one panel per model."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(results) + 1, figsize=(5 * (len(results) + 1), 4.2))
    for name, r in results.items():
        axes[0].semilogy(r.image[:, 1], r.error_m * 100.0, '.', ms=3, label=name)
    axes[0].set_xlabel('image row v [px] (0 = top, far)')
    axes[0].set_ylabel('ground error [cm]')
    axes[0].set_title('held-out points, z = 0, 0.5 px noise')
    axes[0].grid(True, which='both', alpha=0.3)
    axes[0].legend()
    for ax, (name, r) in zip(axes[1:], results.items(), strict=True):
        sc = ax.scatter(
            -r.ground[:, 1], r.ground[:, 0], c=np.log10(np.maximum(r.error_m * 100, 1e-3)), s=8
        )
        fig.colorbar(sc, ax=ax, label='log10 ground error [cm]')
        ax.set_xlabel('-y (right) [m]')
        ax.set_ylabel('x ahead of base_link [m]')
        ax.set_title(f'{name}: median {np.median(r.error_m) * 100:.2f} cm')
        ax.set_aspect('equal')
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog='calibration_rig', description=__doc__.split('\n')[0])
    ap.add_argument('--camera-params', help='camera_sim params YAML (default: built-in defaults)')
    ap.add_argument('--correspondences', default='rig.correspondences.yaml')
    ap.add_argument('--calibration', default='sim_camera.calibration.yaml')
    ap.add_argument('--model', default='projective', help='model to fit and write')
    ap.add_argument('--mode', default='project', choices=['project', 'render'])
    ap.add_argument('--noise-px', type=float, default=0.5, help='pixel noise, project mode [px]')
    ap.add_argument('--seed', type=int, default=0)
    ap.add_argument('--plot', help='write the affine vs projective ground-error plot (PNG)')
    ap.add_argument(
        '--window-rows', type=int, nargs='+', default=[380, 200], help='tracker window rows [px]'
    )
    a = ap.parse_args(argv)
    try:
        camera = PinholeCamera(camera_config_from_params(a.camera_params))
        rng = np.random.default_rng(a.seed)
        uv = measure(camera, CONTROL_FIELD, a.noise_px, rng, a.mode)
        corr = Correspondences(CONTROL_FIELD.copy(), uv)
        save_correspondences(corr, a.correspondences, 'calibration_rig: 12 targets, base_link')
        size = (camera.cfg.width_px, camera.cfg.height_px)
        cals = {m: fit(corr.ground, corr.image, m) for m in ('affine', 'projective')}
        if a.model not in cals:
            cals[a.model] = fit(corr.ground, corr.image, a.model)
        chosen = dataclasses.replace(cals[a.model], image_size=size)
        save_calibration(chosen, a.calibration, f'calibration_rig --mode {a.mode}, {a.model}')
        results = {}
        for name in ('affine', 'projective'):
            r = evaluate(camera, cals[name], a.noise_px, np.random.default_rng(a.seed + 1))
            results[name] = r
            e = r.error_m * 100.0
            near = np.zeros(len(e), bool)
            for row in a.window_rows:
                near |= np.abs(r.image[:, 1] - row) <= 20.0
            near &= np.abs(r.ground[:, 1]) <= 1.0  # within 1 m of the cart's centre line
            print(
                f'{cals[name].summary()}; held-out ground error median {np.median(e):.2f} cm, '
                f'p95 {np.percentile(e, 95):.2f} cm, max {e.max():.2f} cm ({len(e)} points); '
                f'near the windows median {np.median(e[near]):.2f} cm, '
                f'max {e[near].max():.2f} cm ({int(near.sum())} points)'
            )
        print(f'wrote {a.correspondences} and {a.calibration} ({a.model})')
        if a.plot:
            plot(camera, results, a.plot)
            print(f'wrote {a.plot}')
    except (ConfigError, CalibrationError) as err:
        print(f'calibration_rig: {err}', file=sys.stderr)
        return 2
    return 0


if __name__ == '__main__':
    sys.exit(main())
