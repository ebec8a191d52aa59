"""Where the cart's six transducers sit, left to right, as the cart's URDF says
(``agv_description``): the one layout the driver names, the simulator fires and the controllers
sector, so none of them keeps a copy that could drift (a params file may still override each)."""

from __future__ import annotations

from agv_description.cart import default_description

__all__ = ['MOUNT_X_M', 'MOUNT_YAW_RAD', 'MOUNT_Y_M', 'MOUNT_Z_M', 'NAMES']

_SONARS = default_description().sonars
NAMES = [s.name for s in _SONARS]
MOUNT_X_M = [s.x_m for s in _SONARS]  # base_link [m]
MOUNT_Y_M = [s.y_m for s in _SONARS]  # base_link [m]
MOUNT_Z_M = [s.z_m for s in _SONARS]  # base_link [m]
MOUNT_YAW_RAD = [s.yaw_rad for s in _SONARS]  # CCW [rad]
