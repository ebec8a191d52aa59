from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pytest
from rclpy.parameter import Parameter

from agv_common.config import param, validate
from agv_common.errors import ConfigError
from agv_common.ros import declare_config
from agv_common.testing import ros_graph
from agv_common.transforms import Pose2D, apply, rotation, scaling, shear_x, translation


@dataclass(frozen=True)
class Inner:
    radius_m: float = param(0.2, 'Radius [m]', 0.01, 1.0)


@dataclass(frozen=True)
class Outer:
    speed_mps: float = param(1.0, 'Speed [m/s]', 0.0, 5.0)
    count: int = param(3, 'Count', 1, 10)
    name: str = param('cart', 'Name')
    gains: list[float] = param([1.0, 2.0], 'Gains')
    names: list[str] = param([], 'Names, none by default')
    inner: Inner = field(default_factory=Inner)


def test_validate_rejects_out_of_range_and_non_finite_values() -> None:
    with pytest.raises(ConfigError, match=r'speed_mps = 9.0 is outside \[0.0, 5.0\]'):
        validate(Outer(speed_mps=9.0))
    with pytest.raises(ConfigError, match='must be finite'):
        validate(Outer(gains=[1.0, math.nan]))


def test_declare_config_reads_overrides_including_nested_and_integer_for_float() -> None:
    with ros_graph() as g:
        node = g.node(
            'cfg',
            parameter_overrides=[
                Parameter('speed_mps', value=2),
                Parameter('inner.radius_m', value=0.5),
                Parameter('gains', value=[3, 4]),
            ],
        )
        cfg = declare_config(node, Outer)
        assert cfg == Outer(speed_mps=2.0, gains=[3.0, 4.0], inner=Inner(radius_m=0.5))
        assert cfg.names == []
        other = g.node('cfg2', parameter_overrides=[Parameter('names', value=['a', 'b'])])
        assert declare_config(other, Outer).names == ['a', 'b']
        desc = node.describe_parameter('speed_mps')
        assert desc.floating_point_range[0].to_value == 5.0
        assert 'm/s' in desc.description


def test_declare_config_refuses_a_value_outside_its_range_naming_it() -> None:
    with ros_graph() as g:
        node = g.node('cfg', parameter_overrides=[Parameter('count', value=99)])
        with pytest.raises(ConfigError, match="parameter 'count'"):
            declare_config(node, Outer)


def test_homogeneous_transforms_compose_like_the_paper() -> None:
    p = np.array([[1.0, 0.0]])
    assert apply(rotation(math.pi / 2), p) == pytest.approx(np.array([[0.0, 1.0]]))
    assert apply(translation(2.0, 3.0) @ scaling(2.0, 1.0), p) == pytest.approx(
        np.array([[4.0, 3.0]])
    )
    assert apply(shear_x(0.5), [[1.0, 2.0]]) == pytest.approx(np.array([[2.0, 2.0]]))
    pose = Pose2D(1.0, 1.0, math.pi / 2)
    body = pose.to_body([[1.0, 2.0]])
    assert body == pytest.approx(np.array([[1.0, 0.0]]))
    assert pose.to_world(body) == pytest.approx(np.array([[1.0, 2.0]]))


def test_quaternion_helpers_agree_with_scipy_rotation() -> None:
    from types import SimpleNamespace

    from scipy.spatial.transform import Rotation

    from agv_common.transforms import quaternion_from_rpy, rotation_matrix, yaw_of, yaw_quaternion

    rng = np.random.default_rng(1)
    for roll, pitch, yaw in rng.uniform(-1.5, 1.5, (50, 3)):
        want = Rotation.from_euler('ZYX', [yaw, pitch, roll])
        q = quaternion_from_rpy(roll, pitch, yaw)
        np.testing.assert_allclose(q, want.as_quat(), atol=1e-12)
        msg = SimpleNamespace(x=q[0], y=q[1], z=q[2], w=q[3])
        assert math.isclose(yaw_of(msg), yaw, abs_tol=1e-9)
        np.testing.assert_allclose(rotation_matrix(*(2.0 * v for v in q)), want.as_matrix())
        np.testing.assert_allclose(yaw_quaternion(yaw), quaternion_from_rpy(0.0, 0.0, yaw))
    assert (rotation_matrix(0.0, 0.0, 0.0, 0.0) == np.eye(3)).all()
    assert (rotation_matrix(math.nan, 0.0, 0.0, 1.0) == np.eye(3)).all()
    assert yaw_of(SimpleNamespace(x=0.0, y=0.0, z=0.0, w=0.0)) == 0.0
    from agv_common.transforms import quaternion_multiply

    a, b = (
        Rotation.from_euler('ZYX', [0.3, -0.2, 0.1]),
        Rotation.from_euler('ZYX', [-1.0, 0.4, 2.0]),
    )
    np.testing.assert_allclose(quaternion_multiply(a.as_quat(), b.as_quat()), (a * b).as_quat())
