"""The planar path of the renderer (outlines projected by a homography, exact area coverage)
draws what the per-pixel ray path draws; the coverage rasteriser is exact."""

from __future__ import annotations

import numpy as np
import pytest

from agv_sim.camera import CameraConfig, CameraRenderer, Pose3D
from agv_sim.coverage import Coverage
from agv_sim.image_noise import GaussianNoise
from agv_sim.world import world_from_dict

WORLD = {
    'line': {
        'segments': [{'straight': 5.0}, {'arc': {'radius': 6.0, 'angle_deg': 90}}],
        'dash': {'on_m': 1.0, 'off_m': 0.3},
    }
}


@pytest.mark.parametrize(
    ('terrain', 'pose'),
    [
        ({'type': 'flat'}, Pose3D.planar(0.0, 0.2, 0.1)),
        ({'type': 'flat'}, Pose3D.planar(4.0, 0.3, 0.4)),
        ({'type': 'plane', 'slope_x': 0.05}, Pose3D.planar(1.0, -0.3, -0.2, z=0.05)),
    ],
)
def test_planar_outlines_match_per_pixel_rays(terrain: dict, pose: Pose3D) -> None:
    r = CameraRenderer(CameraConfig(), world_from_dict({**WORLD, 'terrain': terrain}))
    fast = r._coverage_planar(pose)
    assert fast is not None
    xy, hit = r.ground_points(pose)
    slow = r._coverage(xy, hit).reshape(fast.shape)
    assert slow.sum() > 100.0  # the line is in view
    # The ray path samples a 2 mm top-down raster whose anti-aliased fill is half a cell wider
    # on each side; the planar path is exact area coverage: the same line, 3-5 % narrower.
    assert 0.93 < fast.sum() / slow.sum() < 1.0
    rows = (fast.sum(axis=1) > 1.0) & (slow.sum(axis=1) > 1.0)
    cols = np.arange(fast.shape[1])
    centre_fast = (fast[rows] * cols).sum(axis=1) / fast[rows].sum(axis=1)
    centre_slow = (slow[rows] * cols).sum(axis=1) / slow[rows].sum(axis=1)
    assert np.abs(centre_fast - centre_slow).mean() < 0.1  # [px]
    assert np.abs(fast - slow).mean() < 0.002


def test_coverage_is_the_exact_area_inside_polygons() -> None:
    cov = Coverage((40, 60))
    out = np.zeros((40, 60), np.float32)
    ones = np.ones((40, 60), np.float32)
    square = np.array([[10.25, 10.25], [20.25, 10.25], [20.25, 20.25], [10.25, 20.25]])
    triangle = np.array([[30.0, 5.0], [50.0, 5.0], [30.0, 25.0]])  # area 200
    cov.fill([square, triangle], ones, out)
    assert out.sum() == pytest.approx(300.0, abs=1e-3)
    v, u = np.mgrid[0:40, 0:60]
    sq = out[:, :26]
    assert (sq * u[:, :26]).sum() / sq.sum() == pytest.approx(15.25, abs=1e-6)
    assert (sq * v[:, :26]).sum() / sq.sum() == pytest.approx(15.25, abs=1e-6)
    assert out.max() <= 1.0
    # Reaching past the image: only the part inside counts; the buffers are left reset.
    out[:] = 0.0
    rows, cols = cov.fill(
        [np.array([[-10.5, -5.5], [9.5, -5.5], [9.5, 4.5], [-10.5, 4.5]])], ones, out
    )
    assert out.sum() == pytest.approx(50.0, abs=1e-3)
    assert out[rows, cols].sum() == pytest.approx(out.sum())
    assert not cov._acc.any()


def test_noise_is_gaussian_with_the_configured_sigma() -> None:
    noise = GaussianNoise(10.0, seed=3)
    img = noise.compose(np.full((480, 640), 100.0, np.float32)).astype(float)
    assert img.mean() == pytest.approx(100.0, abs=0.1)
    assert img.std() == pytest.approx(10.0, abs=0.1)
    again = GaussianNoise(10.0, seed=3).compose(np.full((480, 640), 100.0, np.float32))
    assert np.array_equal(img, again)


def test_noise_is_the_seeded_pcg64_stream_four_pixels_a_word() -> None:
    """The kernel draws its words itself: the same words random_raw gives, frame after frame
    (so results do not depend on how the words are drawn), the last partial word included."""
    shape = (7, 5)  # 35 pixels: 9 words, the last one used for 3
    a = np.linspace(0.0, 255.0, 35, dtype=np.float32).reshape(shape)
    b = np.full(shape, 2.0, np.float32)
    noise = GaussianNoise(6.0, seed=11)
    raw = np.random.PCG64(11).random_raw(2 * 9)
    for frame in range(2):
        words = raw[9 * frame : 9 * (frame + 1)]
        draws = (words[:, None] >> (16 * np.arange(4, dtype=np.uint64))) & np.uint64(0xFFFF)
        levels = noise._table[draws.reshape(-1)[:35].astype(np.intp)].reshape(shape)
        expected = np.clip(np.floor(a + b + levels + np.float32(0.5)), 0, 255).astype(np.uint8)
        assert np.array_equal(noise.compose(a, b), expected)


def test_a_view_with_sky_falls_back_to_per_pixel_rays() -> None:
    r = CameraRenderer(CameraConfig(tilt_deg=10.0), world_from_dict(WORLD))
    assert r._coverage_planar(Pose3D.planar(0.0, 0.0, 0.0)) is None
    assert r.render(Pose3D.planar(0.0, 0.0, 0.0)).shape == (480, 640)


@pytest.mark.parametrize('pose', [Pose3D.planar(0.5, 0.1, 0.0), Pose3D.planar(3.0, -0.2, 0.5)])
def test_hill_ground_points_interpolated_from_the_coarse_grid_match_exact_rays(
    pose: Pose3D,
) -> None:
    hills = {'type': 'hills', 'hills': [{'x': 4.0, 'y': 0.5, 'h': 0.8, 'sigma': 2.0}]}
    r = CameraRenderer(CameraConfig(), world_from_dict({**WORLD, 'terrain': hills}))
    z = float(r.world.terrain.height(pose.position[0], pose.position[1]))
    pose = Pose3D(pose.position + np.array([0.0, 0.0, z]), pose.rotation)
    exact, hit = r.ground_points(pose)
    fast, fast_hit = r._ground_interpolated(pose)
    assert hit.all()
    assert np.array_equal(hit, fast_hit)
    assert np.abs(exact - fast).max() < 0.01  # [m]: under a pixel (1-2 cm of ground far up)
    slow_cover, fast_cover = r._coverage(exact, hit), r._coverage(fast, fast_hit)
    assert slow_cover.sum() > 100.0
    assert abs(fast_cover.sum() - slow_cover.sum()) < 0.01 * slow_cover.sum()
