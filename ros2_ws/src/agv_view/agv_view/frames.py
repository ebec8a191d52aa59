"""The frame tree the view shows, until the stack publishes /tf: ``odom -> base_link`` from an
Odometry pose, and ``base_link -> camera_optical_link`` and ``base_link -> sonar_<name>_link``
from the mounts the project already has (the camera model of ``agv_sim.camera``, the sonar
layout of ``agv_sonar``).

``frame_transforms`` is the one place the tree is made: when a robot description and /tf arrive,
the node gives it the transforms it heard instead, and nothing else changes.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from foxglove.messages import FrameTransform, FrameTransforms, Quaternion, Vector3
from numpy.typing import ArrayLike

from agv_sim.camera import PinholeCamera
from agv_view.scene import BASE, ODOM, timestamp

__all__ = [
    'CAMERA_FRAME',
    'Mount',
    'Mounts',
    'frame_transforms',
    'mounts',
    'quaternion_of_matrix',
]

CAMERA_FRAME = 'camera_optical_link'


class Mount(NamedTuple):
    """A child frame fixed to base_link: translation [m] and rotation (x, y, z, w)."""

    child: str
    translation: tuple[float, float, float]
    rotation: tuple[float, float, float, float]


class Mounts(NamedTuple):
    """The sensor frames on the cart."""

    camera: Mount
    sonars: tuple[Mount, ...]

    def all(self) -> tuple[Mount, ...]:
        return (self.camera, *self.sonars)


def quaternion_of_matrix(r: ArrayLike) -> tuple[float, float, float, float]:
    """The unit quaternion (x, y, z, w) of a rotation matrix (Shepperd's method)."""
    m = np.asarray(r, dtype=float).reshape(3, 3)
    tr = float(np.trace(m))
    if tr > 0.0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = (
            (m[2, 1] - m[1, 2]) / s,
            (m[0, 2] - m[2, 0]) / s,
            (m[1, 0] - m[0, 1]) / s,
            0.25 * s,
        )
    else:
        i = int(np.argmax(np.diag(m)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(max(1.0 + m[i, i] - m[j, j] - m[k, k], 1e-300))
        v = [0.0, 0.0, 0.0]
        v[i] = 0.25 * s
        v[j] = (m[j, i] + m[i, j]) / s
        v[k] = (m[k, i] + m[i, k]) / s
        q = (v[0], v[1], v[2], (m[k, j] - m[j, k]) / s)
    n = math.sqrt(sum(c * c for c in q))
    sign = -1.0 if q[3] < 0.0 else 1.0  # w >= 0: one of the two equal quaternions
    return (sign * q[0] / n, sign * q[1] / n, sign * q[2] / n, sign * q[3] / n)


def mounts(
    camera: PinholeCamera,
    sonar_names: Sequence[str],
    sonar_x_m: Sequence[float],
    sonar_y_m: Sequence[float],
    sonar_z_m: Sequence[float],
    sonar_yaw_rad: Sequence[float],
) -> Mounts:
    """The camera's optical frame as the camera model has it (``PinholeCamera``), and
    each transducer's frame (x along its beam) at its mount."""
    cam = camera
    t = tuple(float(v) for v in cam.t_base_opt)
    camera_mount = Mount(CAMERA_FRAME, (t[0], t[1], t[2]), quaternion_of_matrix(cam.R_base_opt))
    sonars = tuple(
        Mount(
            f'sonar_{name}_link',
            (float(x), float(y), float(z)),
            (0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0)),
        )
        for name, x, y, z, yaw in zip(
            sonar_names, sonar_x_m, sonar_y_m, sonar_z_m, sonar_yaw_rad, strict=True
        )
    )
    return Mounts(camera_mount, sonars)


def _transform(stamp_ns: int, parent: str, m: Mount) -> FrameTransform:
    return FrameTransform(
        timestamp=timestamp(stamp_ns),
        parent_frame_id=parent,
        child_frame_id=m.child,
        translation=Vector3(x=m.translation[0], y=m.translation[1], z=m.translation[2]),
        rotation=Quaternion(x=m.rotation[0], y=m.rotation[1], z=m.rotation[2], w=m.rotation[3]),
    )


def frame_transforms(
    stamp_ns: int,
    base_pose: tuple[Sequence[float], Sequence[float]] | None,
    sensor_mounts: Mounts,
) -> FrameTransforms:
    """The frame tree at ``stamp_ns``: ``odom -> base_link`` from ``base_pose`` ((x, y, z),
    (qx, qy, qz, qw)) when there is one, and every sensor mount under base_link."""
    out = []
    if base_pose is not None:
        (x, y, z), (qx, qy, qz, qw) = base_pose
        base = Mount(BASE, (float(x), float(y), float(z)), (qx, qy, qz, qw))
        out.append(_transform(stamp_ns, ODOM, base))
    out += [_transform(stamp_ns, BASE, m) for m in sensor_mounts.all()]
    return FrameTransforms(transforms=out)
