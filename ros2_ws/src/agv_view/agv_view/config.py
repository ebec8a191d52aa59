"""Parameters of the ``foxglove_view`` node (defaults: config/foxglove_view.yaml).

The geometry defaults are the project's own: the sonar layout and the camera mount, both from the
cart's URDF (``agv_description``), the intrinsics of ``agv_sim.camera.CameraConfig``, the body
of ``agv_eval.metrics`` and the tracker's window size, so the view draws what the stack uses
unless a params file says otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass

from agv_common.config import param
from agv_description.cart import default_description
from agv_eval.metrics import BODY_HALF_LENGTH_M, BODY_HALF_WIDTH_M
from agv_sim.camera import CameraConfig
from agv_sonar.layout import MOUNT_X_M, MOUNT_Y_M, MOUNT_YAW_RAD, MOUNT_Z_M, NAMES

__all__ = ['ViewConfig']

_CAM = CameraConfig()


@dataclass(frozen=True)
class ViewConfig:
    """What the view serves, where, and the cart geometry it draws."""

    host: str = param('127.0.0.1', 'address the Foxglove WebSocket server binds to')
    port: int = param(8765, 'TCP port of the Foxglove WebSocket server; 0: any free port', 0, 65535)
    course: str = param(
        '', 'course the run uses: a shipped course name (curved) or a course file; empty: none'
    )
    scene_period_s: float = param(
        0.1,
        'period of the cart scene (footprint, sonar cones, tracker) [s of wall time]',
        0.01,
        10.0,
    )
    course_period_s: float = param(
        1.0, 'period the static course scene is sent again, for late clients [s]', 0.1, 60.0
    )
    image_format: str = param('jpeg', "'jpeg' (CompressedImage) or 'raw' (RawImage)")
    jpeg_quality: int = param(80, 'JPEG quality of the camera images [1-100]', 1, 100)
    image_max_rate_hz: float = param(
        15.0, 'camera images sent at most this often per topic [Hz of wall time]', 0.1, 240.0
    )
    use_stamped: bool = param(True, 'cmd_vel is geometry_msgs/TwistStamped; false: Twist')
    sonar_names: list[str] = param(
        NAMES, 'transducer names, left to right; topics sonar/<name>, frames sonar_<name>_link'
    )
    sonar_mount_x_m: list[float] = param(
        MOUNT_X_M, 'x of each transducer in base_link [m]', -5, 5, urdf=True
    )
    sonar_mount_y_m: list[float] = param(
        MOUNT_Y_M, 'y of each transducer in base_link [m]', -5, 5, urdf=True
    )
    sonar_mount_z_m: list[float] = param(
        MOUNT_Z_M, 'height of each transducer [m]', 0.0, 5.0, urdf=True
    )
    sonar_mount_yaw_rad: list[float] = param(
        MOUNT_YAW_RAD,
        'yaw of each transducer, CCW from base_link x [rad]',
        -3.1416,
        3.1416,
        urdf=True,
    )
    sonar_fov_rad: float = param(0.5236, 'full cone angle of a transducer [rad]', 0.01, 3.0)
    sonar_max_range_m: float = param(10.7, 'cone length drawn for no echo [m]', 0.1, 100.0)
    camera_mount_x_m: float = param(
        _CAM.mount_x_m, 'camera forward of base_link [m]', -5.0, 5.0, urdf=True
    )
    camera_mount_y_m: float = param(
        _CAM.mount_y_m, 'camera left of base_link [m]', -5.0, 5.0, urdf=True
    )
    camera_mount_z_m: float = param(_CAM.mount_z_m, 'camera height [m]', 0.1, 10.0, urdf=True)
    camera_tilt_deg: float = param(
        _CAM.tilt_deg, 'optical axis below horizontal [deg]', 1, 89, urdf=True
    )
    camera_yaw_deg: float = param(
        _CAM.yaw_deg, 'camera yaw, CCW from base_link x [deg]', -180, 180, urdf=True
    )
    camera_focal_px: float = param(_CAM.focal_px, 'focal length fx = fy [px]', 10.0, 100000.0)
    camera_cx_px: float = param(_CAM.cx_px, 'principal point column [px]', 0.0, 4096.0)
    camera_cy_px: float = param(_CAM.cy_px, 'principal point row [px]', 0.0, 4096.0)
    window_width_px: int = param(160, 'tracker window width drawn on the image [px]', 1, 4096)
    window_height_px: int = param(40, 'tracker window height drawn on the image [px]', 1, 4096)
    body_half_length_m: float = param(
        BODY_HALF_LENGTH_M, 'cart body half length [m]', 0.1, 10, urdf=True
    )
    body_half_width_m: float = param(
        BODY_HALF_WIDTH_M, 'cart body half width [m]', 0.1, 10, urdf=True
    )
    wheel_radius_m: float = param(
        default_description().wheel_radius_m,
        'wheel radius, for wheel speeds in m/s [m]',
        0.01,
        2.0,
        urdf=True,
    )
    supervisor_status: str = param(
        'supervisor', "diagnostic status name (after '<node>: ') that carries the situation"
    )
