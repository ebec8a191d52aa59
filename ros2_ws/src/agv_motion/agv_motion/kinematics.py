"""Differential-drive kinematics and encoder odometry for the cart (REP-103 signs).

A forward speed ``v`` [m/s] and a yaw rate ``w`` [rad/s, counter-clockwise positive] give wheel
rates ``(v - w b/2)/r`` (left) and ``(v + w b/2)/r`` (right) for track ``b`` and wheel radius ``r``;
wheel rates become motor encoder counts through the gear ratio and the quadrature count per motor
revolution. Odometry integrates encoder deltas along the exact arc.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from agv_common.config import param
from agv_common.transforms import Pose2D, wrap_angle
from agv_description.cart import default_description

_CART = default_description()  # the wheel geometry's defaults

__all__ = ['DiffDriveKinematics', 'Limits', 'Odometry', 'limit_twist']


@dataclass(frozen=True)
class DiffDriveKinematics:
    wheel_separation_m: float = param(
        _CART.track_m,
        'Track: distance between wheel contact points [m]; default: the URDF',
        0.1,
        5.0,
        urdf=True,
    )
    wheel_radius_m: float = param(
        _CART.wheel_radius_m, 'Drive wheel radius [m]; default: the URDF', 0.01, 2.0, urdf=True
    )
    encoder_counts_per_rev: int = param(
        4000, 'Quadrature encoder counts per motor revolution [counts]', 1, 10_000_000
    )
    gear_ratio: float = param(20.0, 'Motor revolutions per wheel revolution [-]', 0.01, 1000.0)

    @property
    def counts_per_rad(self) -> float:
        """Encoder counts per radian of wheel rotation."""
        return self.encoder_counts_per_rev * self.gear_ratio / (2.0 * math.pi)

    def wheel_rates(self, v: float, w: float) -> tuple[float, float]:
        """(left, right) wheel angular rates [rad/s] for body twist (v [m/s], w [rad/s])."""
        half = 0.5 * self.wheel_separation_m
        return (v - w * half) / self.wheel_radius_m, (v + w * half) / self.wheel_radius_m

    def twist(self, left_rad_s: float, right_rad_s: float) -> tuple[float, float]:
        """Body twist (v, w) from wheel rates; the inverse of ``wheel_rates``."""
        r = self.wheel_radius_m
        return 0.5 * r * (left_rad_s + right_rad_s), r * (right_rad_s - left_rad_s) / (
            self.wheel_separation_m
        )

    def to_counts(self, rad_s: float) -> float:
        return rad_s * self.counts_per_rad

    def to_rad(self, counts: float) -> float:
        return counts / self.counts_per_rad


@dataclass(frozen=True)
class Limits:
    max_linear_mps: float = param(2.2, 'Forward speed limit [m/s]', 0.0, 20.0)
    max_reverse_mps: float = param(
        0.3,
        'Reverse speed limit: the cart has no rear sensors, so it backs up slowly [m/s]',
        0.0,
        20.0,
    )
    max_angular_rps: float = param(2.0, 'Yaw rate limit [rad/s]', 0.0, 20.0)
    max_wheel_rps: float = param(10.0, 'Wheel angular rate limit [rad/s]', 0.0, 1000.0)
    max_accel_rps2: float = param(
        4.0, 'Wheel angular acceleration and deceleration (AC/DC) [rad/s^2]', 0.01, 1000.0
    )
    estop_decel_rps2: float = param(
        12.0,
        'Wheel deceleration of an emergency stop (cmd_vel timeout, watchdog); the amplifiers '
        'allow about 14 on the flat with both wheels braking [rad/s^2]',
        0.01,
        1000.0,
    )


def limit_twist(kin: DiffDriveKinematics, lim: Limits, v: float, w: float) -> tuple[float, float]:
    """Clamp v and w, then scale both wheels together so neither exceeds its rate limit.

    Scaling both wheels by one factor keeps the commanded curvature, which is what a line follower
    means; clipping wheels separately would turn a curve into a different curve.
    """
    v = max(-lim.max_reverse_mps, min(lim.max_linear_mps, v))
    w = max(-lim.max_angular_rps, min(lim.max_angular_rps, w))
    left, right = kin.wheel_rates(v, w)
    peak = max(abs(left), abs(right))
    if peak > lim.max_wheel_rps > 0.0:
        k = lim.max_wheel_rps / peak
        left, right = left * k, right * k
    return left, right


class Odometry:
    """Dead reckoning from absolute encoder counts (TP) of the two wheels.

    Counts are absolute in the controller, so after a lost link the first reading integrates the
    whole gap (as one arc) instead of losing it; a jump no wheel could have made in that time (the
    controller was reset) re-anchors instead and is counted in ``jumps``.
    """

    def __init__(self, kin: DiffDriveKinematics, max_wheel_rps: float = 20.0) -> None:
        self.kin = kin
        self.max_counts_per_s = kin.to_counts(max_wheel_rps)
        self.pose = Pose2D(0.0, 0.0, 0.0)
        self.jumps = 0
        self._last: tuple[int, int, float] | None = None

    def update(self, left_counts: int, right_counts: int, stamp_s: float = 0.0) -> Pose2D:
        if self._last is None:
            self._last = (left_counts, right_counts, stamp_s)
            return self.pose
        l0, r0, t0 = self._last
        self._last = (left_counts, right_counts, stamp_s)
        bound = self.max_counts_per_s * max(stamp_s - t0, 0.0) + 1000.0
        if max(abs(left_counts - l0), abs(right_counts - r0)) > bound:
            self.jumps += 1
            return self.pose
        dl = self.kin.to_rad(left_counts - l0) * self.kin.wheel_radius_m
        dr = self.kin.to_rad(right_counts - r0) * self.kin.wheel_radius_m
        ds = 0.5 * (dl + dr)
        dth = (dr - dl) / self.kin.wheel_separation_m
        x, y, th = self.pose
        if abs(dth) < 1e-9:
            x += ds * math.cos(th + 0.5 * dth)
            y += ds * math.sin(th + 0.5 * dth)
        else:
            rad = ds / dth
            x += rad * (math.sin(th + dth) - math.sin(th))
            y -= rad * (math.cos(th + dth) - math.cos(th))
        self.pose = Pose2D(x, y, wrap_angle(th + dth))
        return self.pose
