"""The frame tree the view shows: ``odom -> base_link`` from an Odometry pose (the ground truth
where there is one, so the course lines up with the true cart), and ``base_link ->
camera_optical_link`` and ``base_link -> sonar_<name>_link`` at the mounts of the cart's URDF
(through the camera model of ``agv_sim.camera`` and the sonar layout of ``agv_sonar``, both of
which read it), the transforms ``/tf_static`` carries.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

from foxglove.messages import FrameTransform, FrameTransforms, Quaternion, Vector3

from agv_common.transforms import quaternion_from_matrix, yaw_quaternion
from agv_sim.camera import PinholeCamera
from agv_view.scene import BASE, ODOM, timestamp

__all__ = [
    'CAMERA_FRAME',
    'Mount',
    'Mounts',
    'frame_transforms',
    'mounts',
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
    camera_mount = Mount(CAMERA_FRAME, (t[0], t[1], t[2]), quaternion_from_matrix(cam.R_base_opt))
    sonars = tuple(
        Mount(
            f'sonar_{name}_link',
            (float(x), float(y), float(z)),
            yaw_quaternion(yaw),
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
