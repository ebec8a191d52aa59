"""The URDF as the packages read it, and what refuses a broken one."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from agv_common.errors import ConfigError
from agv_description.cart import default_description, load_description, parse_description


def test_the_shipped_cart_is_the_geometry_the_docs_give() -> None:
    cart = default_description()
    assert (cart.track_m, cart.wheel_radius_m) == pytest.approx((0.9, 0.23))
    assert cart.camera_xyz_m == pytest.approx((0.5, 0.0, 1.5))
    assert math.degrees(cart.camera_tilt_rad) == pytest.approx(45.0)
    assert (cart.body_length_m, cart.body_width_m) == pytest.approx((2.4, 1.2))
    names = [s.name for s in cart.sonars]
    assert names == [
        'left_corner', 'left_front', 'center_left', 'center_right', 'right_front', 'right_corner'
    ]  # fmt: skip
    ys = [s.y_m for s in cart.sonars]
    assert ys == sorted(ys, reverse=True)  # left to right
    assert {j.child for j in cart.fixed_joints} >= {'camera_link', 'camera_optical_link'}
    assert {j.name for j in cart.wheel_joints} == {'left_wheel_joint', 'right_wheel_joint'}


def test_every_package_takes_its_geometry_defaults_from_the_description() -> None:
    from agv_follower.config import FollowerConfig
    from agv_motion.kinematics import DiffDriveKinematics
    from agv_sim.camera import CameraConfig
    from agv_sim.cart import CartParams
    from agv_sim.sonar_mcu import SonarSimConfig
    from agv_sonar.driver import SonarDriverConfig

    cart = default_description()
    names = [s.name for s in cart.sonars]
    assert SonarDriverConfig().names == names
    sim = SonarSimConfig()
    assert sim.mount_x_m == [s.x_m for s in cart.sonars]
    assert sim.mount_yaw_rad == [s.yaw_rad for s in cart.sonars]
    ctl = FollowerConfig()
    assert ctl.sonar_names == names and ctl.sonar_y_m == [s.y_m for s in cart.sonars]
    assert ctl.track_m == cart.track_m
    kin = DiffDriveKinematics()
    assert (kin.wheel_separation_m, kin.wheel_radius_m) == (cart.track_m, cart.wheel_radius_m)
    params = CartParams()
    assert (params.track_m, params.wheel_radius_m) == (cart.track_m, cart.wheel_radius_m)
    cam = CameraConfig()
    assert (cam.mount_x_m, cam.mount_y_m, cam.mount_z_m) == cart.camera_xyz_m
    assert cam.tilt_deg == pytest.approx(math.degrees(cart.camera_tilt_rad))


@pytest.mark.parametrize(
    ('edit', 'message'),
    [
        (
            lambda t: t.replace('<robot name', '<robt name').replace('</robot>', '</robt>'),
            'not <robot>',
        ),
        (lambda t: t[: len(t) // 2], 'not XML'),
        (lambda t: t.replace('"0 0.45 0.23"', '"0 nan 0.23"'), 'finite'),
        (lambda t: t.replace('name="camera_joint"', 'name="cam_joint"'), "'camera_joint'"),
        (lambda t: t.replace('"0 -0.45 0.23"', '"0 0.9 0.23"'), 'left of the right'),
    ],
)
def test_a_broken_description_is_one_clear_error(edit, message) -> None:
    text = default_description().urdf
    with pytest.raises(ConfigError, match=message):
        parse_description(edit(text), 'cart.urdf')


def test_a_missing_file_is_a_config_error(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match='cannot read'):
        load_description(tmp_path / 'nope.urdf')
