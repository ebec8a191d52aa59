"""The perspective-warp path of the renderer draws what the per-pixel ray path draws."""

from __future__ import annotations

import numpy as np
import pytest

from agv_sim.camera import CameraConfig, CameraRenderer, Pose3D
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
def test_planar_warp_matches_per_pixel_rays(terrain: dict, pose: Pose3D) -> None:
    r = CameraRenderer(CameraConfig(), world_from_dict({**WORLD, 'terrain': terrain}))
    fast = r._coverage_planar(pose)
    assert fast is not None
    xy, hit = r.ground_points(pose)
    slow = r._coverage(xy, hit).reshape(fast.shape)
    assert slow.sum() > 100.0  # the line is in view
    assert np.abs(fast - slow).max() <= 2.0 / 255.0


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
