"""The 2-D homogeneous transforms of the paper's section IV.II, as 3x3 matrices.

Translation (eq. 3-5), scaling (eq. 6), rotation (eq. 7-13, counter-clockwise positive) and shear
(eq. 14) compose by matrix product, so a chain such as "rotate by the robot's yaw, then translate to
its position" is one matrix. Points are rows of an ``(N, 2)`` array. Also the planar pose helpers
(``Pose2D``) that turn world points into base_link points (REP-103: x forward, y left).
"""

from __future__ import annotations

import math
from typing import NamedTuple, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

__all__ = [
    'Pose2D',
    'apply',
    'quaternion_from_matrix',
    'quaternion_from_rpy',
    'quaternion_multiply',
    'rotation',
    'rotation_matrix',
    'scaling',
    'shear_x',
    'shear_y',
    'translation',
    'wrap_angle',
    'yaw_of',
    'yaw_quaternion',
]


def translation(dx: float, dy: float) -> NDArray[np.float64]:
    """T(dx, dy): x' = x + dx, y' = y + dy (eq. 3-5)."""
    return np.array([[1.0, 0.0, dx], [0.0, 1.0, dy], [0.0, 0.0, 1.0]])


def scaling(sx: float, sy: float) -> NDArray[np.float64]:
    """S(sx, sy) (eq. 6)."""
    return np.array([[sx, 0.0, 0.0], [0.0, sy, 0.0], [0.0, 0.0, 1.0]])


def rotation(theta: float) -> NDArray[np.float64]:
    """R(theta), counter-clockwise positive (eq. 7)."""
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def shear_x(a: float) -> NDArray[np.float64]:
    """Sh_x(a): x' = x + a y (eq. 14)."""
    return np.array([[1.0, a, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])


def shear_y(b: float) -> NDArray[np.float64]:
    """Sh_y(b): y' = b x + y."""
    return np.array([[1.0, 0.0, 0.0], [b, 1.0, 0.0], [0.0, 0.0, 1.0]])


def apply(matrix: ArrayLike, points: ArrayLike) -> NDArray[np.float64]:
    """Apply a 3x3 homogeneous transform to ``(N, 2)`` points (or one ``(2,)`` point)."""
    m = np.asarray(matrix, dtype=float)
    p = np.asarray(points, dtype=float)
    return p @ m[:2, :2].T + m[:2, 2]


# Quaternions are (x, y, z, w), as geometry_msgs and scipy order them; every package converts
# through these functions. The three that run on every message are closed forms: scipy's
# Rotation costs 40-90 us a call here (measured), 20-30x these, and cart_sim, galil_servo and
# the tracker call them 30-50 times per simulated second each.


def quaternion_from_rpy(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of the ZYX Euler angles [rad] (yaw about z, then pitch, then roll; REP-103);
    equal to scipy's ``Rotation.from_euler('ZYX', [yaw, pitch, roll]).as_quat()`` (test)."""
    cr, sr = math.cos(roll / 2.0), math.sin(roll / 2.0)
    cp, sp = math.cos(pitch / 2.0), math.sin(pitch / 2.0)
    cy, sy = math.cos(yaw / 2.0), math.sin(yaw / 2.0)
    return (
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    )


def quaternion_multiply(
    a: tuple[float, float, float, float], b: tuple[float, float, float, float]
) -> tuple[float, float, float, float]:
    """The rotation ``a`` then ``b`` in ``a``'s frame (Hamilton product, (x, y, z, w))."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    )


def yaw_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """The quaternion (x, y, z, w) of a rotation by ``yaw`` [rad] about z."""
    return 0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0)


class QuaternionLike(Protocol):
    """x, y, z, w attributes, as a geometry_msgs Quaternion has."""

    @property
    def x(self) -> float: ...
    @property
    def y(self) -> float: ...
    @property
    def z(self) -> float: ...
    @property
    def w(self) -> float: ...


def yaw_of(q: QuaternionLike) -> float:
    """Yaw [rad] of a quaternion with x, y, z, w attributes (a geometry_msgs Quaternion): the
    z angle of its ZYX Euler angles; 0 for an unset (all-zero) one, NaN for a non-finite one."""
    x, y, z, w = q.x, q.y, q.z, q.w
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def quaternion_from_matrix(r: ArrayLike) -> tuple[float, float, float, float]:
    """The unit quaternion (x, y, z, w), w >= 0, of a 3x3 rotation matrix (scipy's Rotation)."""
    x, y, z, w = Rotation.from_matrix(np.asarray(r, dtype=float).reshape(3, 3)).as_quat()
    sign = -1.0 if w < 0.0 else 1.0  # one of the two equal quaternions
    return sign * float(x), sign * float(y), sign * float(z), sign * float(w)


def rotation_matrix(x: float, y: float, z: float, w: float) -> NDArray[np.float64]:
    """The 3x3 rotation of a quaternion (normalised here; scipy's Rotation, once a camera frame);
    identity for a zero or non-finite one."""
    quat = [x, y, z, w]
    if not all(math.isfinite(v) for v in quat) or math.fsum(v * v for v in quat) < 1e-24:
        return np.eye(3)
    return Rotation.from_quat(quat).as_matrix()


def wrap_angle(angle: float) -> float:
    """Wrap to [-pi, pi)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


class Pose2D(NamedTuple):
    """A planar pose: position [m] and yaw [rad], counter-clockwise from the x axis."""

    x: float
    y: float
    yaw: float

    def matrix(self) -> NDArray[np.float64]:
        """Body-to-world transform: rotate by yaw, then translate."""
        return translation(self.x, self.y) @ rotation(self.yaw)

    def to_body(self, points: ArrayLike) -> NDArray[np.float64]:
        """World points to this pose's body frame (base_link)."""
        return apply(rotation(-self.yaw) @ translation(-self.x, -self.y), points)

    def to_world(self, points: ArrayLike) -> NDArray[np.float64]:
        """Body-frame points to world points."""
        return apply(self.matrix(), points)
