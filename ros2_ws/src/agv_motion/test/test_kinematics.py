from __future__ import annotations

import math

import pytest

from agv_motion.kinematics import DiffDriveKinematics, Limits, Odometry, limit_twist

KIN = DiffDriveKinematics()


def test_wheel_rates_and_twist_are_inverse() -> None:
    left, right = KIN.wheel_rates(1.2, -0.4)
    assert KIN.twist(left, right) == pytest.approx((1.2, -0.4))


def test_positive_yaw_rate_turns_the_right_wheel_faster() -> None:
    left, right = KIN.wheel_rates(0.0, 1.0)
    assert right > 0 > left
    assert right == pytest.approx(0.45 / 0.23)


def test_counts_per_wheel_radian_include_gear_and_quadrature() -> None:
    assert KIN.to_counts(2 * math.pi) == pytest.approx(4000 * 20)
    assert KIN.to_rad(KIN.to_counts(1.5)) == pytest.approx(1.5)


def test_limit_twist_keeps_curvature_when_a_wheel_saturates() -> None:
    lim = Limits(max_linear_mps=10.0, max_angular_rps=10.0, max_wheel_rps=5.0)
    left, right = limit_twist(KIN, lim, 2.0, 1.0)
    assert max(abs(left), abs(right)) == pytest.approx(5.0)
    v, w = KIN.twist(left, right)
    assert w / v == pytest.approx(0.5)


def test_limit_twist_clamps_speed_and_yaw_rate() -> None:
    lim = Limits(max_linear_mps=1.0, max_angular_rps=0.5, max_wheel_rps=100.0)
    assert KIN.twist(*limit_twist(KIN, lim, 3.0, -2.0)) == pytest.approx((1.0, -0.5))


def test_odometry_integrates_a_straight_line_and_an_arc() -> None:
    odo = Odometry(KIN)
    odo.update(0, 0)
    per_m = KIN.to_counts(1.0 / KIN.wheel_radius_m)
    pose = odo.update(round(2 * per_m), round(2 * per_m), 1.0)
    assert (pose.x, pose.y, pose.yaw) == pytest.approx((2.0, 0.0, 0.0), abs=1e-4)
    # Quarter circle of radius 1 m to the left, in 100 steps.
    odo = Odometry(KIN)
    odo.update(0, 0)
    r, b = 1.0, KIN.wheel_separation_m
    for k in range(1, 101):
        s = math.pi / 2 * r * k / 100
        odo.update(round(per_m * s * (r - b / 2) / r), round(per_m * s * (r + b / 2) / r), k)
    assert (odo.pose.x, odo.pose.y, odo.pose.yaw) == pytest.approx(
        (1.0, 1.0, math.pi / 2), abs=1e-3
    )


def test_odometry_re_anchors_on_a_jump_no_wheel_could_make() -> None:
    odo = Odometry(KIN, max_wheel_rps=10.0)
    odo.update(100, 100, 0.0)
    assert odo.update(10_000_000, 10_000_000, 0.02) == odo.pose
    assert odo.pose.x == 0.0 and odo.jumps == 1
    per_m = KIN.to_counts(1.0 / KIN.wheel_radius_m)
    pose = odo.update(10_000_000 + round(per_m), 10_000_000 + round(per_m), 1.0)
    assert pose.x == pytest.approx(1.0, abs=1e-4)
