"""The simulated camera: pinhole geometry, ray-ground intersection, rendering effects."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from agv_common.errors import ConfigError
from agv_common.transforms import rotation_matrix
from agv_sim.camera import (
    CameraConfig,
    CameraRenderer,
    PinholeCamera,
    Pose3D,
    parse_loss_script,
)
from agv_sim.world import world_from_dict

STRAIGHT = {'line': {'points': [[-5.0, 0.0], [40.0, 0.0]], 'width_m': 0.076}}


def test_optical_axis_meets_the_ground_1_5_m_ahead_of_the_camera() -> None:
    cam = PinholeCamera(CameraConfig())
    uv, depth = cam.project([[2.0, 0.0, 0.0], [2.0, 0.5, 0.0], [2.0, 0.0, 0.3]])
    assert_allclose(uv[0], [319.5, 239.5], atol=1e-9)
    assert depth[0] == pytest.approx(1.5 * math.sqrt(2.0))
    assert uv[1, 0] < 319.5  # left in base_link (+y) is left in the image
    assert uv[2, 1] < 239.5  # higher is up in the image


def test_points_behind_the_camera_do_not_project() -> None:
    uv, _ = PinholeCamera(CameraConfig()).project([[-3.0, 0.0, 0.0]])
    assert np.isnan(uv).all()


def test_ray_ground_intersection_lands_on_the_hill_it_hits() -> None:
    world = world_from_dict({**STRAIGHT, 'terrain': {'type': 'hills', 'hills': [
        {'x': 3.0, 'y': 0.0, 'h': 0.4, 'sigma': 1.0}]}})  # fmt: skip
    r = CameraRenderer(CameraConfig(noise_std=0.0), world)
    xy, hit = r.ground_points(Pose3D.planar(0.0, 0.0, 0.0))
    assert hit.mean() > 0.99
    idx = np.arange(0, len(xy), 997)
    idx = idx[hit[idx]]
    z = world.terrain.height(xy[idx, 0], xy[idx, 1])
    uv, _ = r.camera.project(np.column_stack([xy[idx], z]))
    w = r.camera.cfg.width_px
    assert_allclose(uv, np.column_stack([idx % w, idx // w]), atol=0.05)


def test_inclined_plane_is_intersected_exactly() -> None:
    world = world_from_dict({**STRAIGHT, 'terrain': {'type': 'plane', 'slope_x': 0.1}})
    r = CameraRenderer(CameraConfig(), world)
    xy, _hit = r.ground_points(Pose3D.planar(1.0, 0.0, 0.0, z=0.1))
    uv, _ = r.camera.project(np.column_stack([xy[:5] - [1.0, 0.0], 0.1 * xy[:5, 0] - 0.1]))
    assert_allclose(uv, np.column_stack([np.arange(5), np.zeros(5)]), atol=1e-3)


def test_bright_line_renders_where_the_camera_projects_it() -> None:
    cfg = CameraConfig(noise_std=0.0, vignetting=0.0, brightness_gradient=0.0)
    r = CameraRenderer(cfg, world_from_dict(STRAIGHT))
    img = r.render(Pose3D.planar(0.0, -0.3, 0.0))  # the line 0.3 m to the left
    uv, _ = r.camera.project([[1.1, 0.3, 0.0], [1.8, 0.3, 0.0]])  # the line's centre
    v = 380
    u = np.interp(v, uv[::-1, 1], uv[::-1, 0])  # the line is straight in the image too
    row = img[v].astype(float)
    weight = np.clip(row - 60.0, 0.0, None)  # paint above the ground level
    centre = (weight * np.arange(len(row))).sum() / weight.sum()
    assert abs(centre - u) < 0.1  # [px]
    assert row.max() > 150
    assert np.median(row) < 80


def test_dark_style_paints_a_dark_line_on_light_ground() -> None:
    doc = {'line': {**STRAIGHT['line'], 'style': 'dark'}}
    r = CameraRenderer(CameraConfig(noise_std=0.0), world_from_dict(doc))
    row = r.render(Pose3D.planar(0.0, 0.0, 0.0))[380].astype(float)
    assert row.min() < 90
    assert np.median(row) > 140


def test_dashes_leave_gaps() -> None:
    doc = {'line': {**STRAIGHT['line'], 'dash': {'on_m': 0.5, 'off_m': 0.5}}}
    r = CameraRenderer(CameraConfig(noise_std=0.0, blur_sigma_px=0.0), world_from_dict(doc))
    img = r.render(Pose3D.planar(5.0, 0.0, 0.0))
    col = img[:, 318:322].max(axis=1)
    assert (col > 150).any()
    assert (col < 90).any()


def test_rendering_is_deterministic_per_seed_and_bgr_has_three_channels() -> None:
    world = world_from_dict(STRAIGHT)
    pose = Pose3D.planar(0.0, 0.0, 0.1)
    a = CameraRenderer(CameraConfig(seed=3), world).render(pose)
    b = CameraRenderer(CameraConfig(seed=3), world).render(pose)
    assert np.array_equal(a, b)
    c = CameraRenderer(CameraConfig(encoding='bgr8'), world).render(pose)
    assert c.shape == (480, 640, 3)


def test_scripted_loss_blanks_and_occludes_frames() -> None:
    cfg = CameraConfig(loss_script='blank@1-2; occlude@3-4; glare@5-6')
    r = CameraRenderer(cfg, world_from_dict(STRAIGHT))
    pose = Pose3D.planar(0.0, 0.0, 0.0)
    assert r.render(pose, 1.5).max() < 40
    assert r.render(pose, 3.5)[300:].mean() < 30
    assert (r.render(pose, 5.5) > 240).mean() > 0.05
    assert r.active_event(2.5) is None


@pytest.mark.parametrize('text', ['snow@1-2', 'blank@2-1', 'blank 1-2'])
def test_bad_loss_scripts_are_refused(text: str) -> None:
    with pytest.raises(ConfigError, match='loss_script'):
        parse_loss_script(text)


def test_quaternion_yaw_matches_the_planar_pose() -> None:
    yaw = 0.7
    m = rotation_matrix(0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))
    assert_allclose(m, Pose3D.planar(0.0, 0.0, yaw).rotation, atol=1e-12)


def test_ground_truth_is_extrapolated_along_its_twist_and_clamped() -> None:
    from nav_msgs.msg import Odometry

    from agv_sim.camera_sim_node import MAX_EXTRAPOLATION_S, extrapolate

    m = Odometry()
    m.pose.pose.position.x, m.pose.pose.position.y = 1.0, 2.0
    m.pose.pose.orientation.z, m.pose.pose.orientation.w = (
        math.sin(math.pi / 4),
        math.cos(math.pi / 4),
    )  # facing +y
    m.twist.twist.linear.x = 2.0  # [m/s] in base_link
    pose = extrapolate(m, 0.1)
    assert_allclose(pose.position, [1.0, 2.2, 0.0], atol=1e-12)
    far = extrapolate(m, 10.0)
    assert far.position[1] == pytest.approx(2.0 + 2.0 * MAX_EXTRAPOLATION_S)
    m.twist.twist.angular.z = 1.0  # [rad/s]: the heading turns too
    turned = extrapolate(m, 0.1)
    assert math.atan2(turned.rotation[1, 0], turned.rotation[0, 0]) == pytest.approx(
        math.pi / 2 + 0.1
    )
