"""The parameters every line follower has: the shell's, whatever steering law it carries."""

from __future__ import annotations

import dataclasses

from agv_common.config import param
from agv_description.cart import default_description
from agv_sonar.layout import MOUNT_X_M, MOUNT_Y_M, MOUNT_YAW_RAD, NAMES

__all__ = ['FollowerConfig']


@dataclasses.dataclass(frozen=True)
class FollowerConfig:
    """Node shell, perception, supervisor and speed law (agv_follower); a controller's config
    subclasses it and adds its steering law's parameters."""

    rate_hz: float = param(20.0, 'control loop rate on the node clock [Hz]', 1.0, 200.0)
    use_stamped: bool = param(
        True, 'publish geometry_msgs/TwistStamped (stamp, base_link); false: Twist'
    )
    line_input: str = param(
        'chord',
        "'chord': distance and angle of the line through the nearest and farthest window points "
        "(line/points; the paper's ISCAN output, with its look-ahead), curvature through three "
        "of them; 'pose': line/pose, the fitted line at base_link (no curvature)",
    )
    top_speed_mps: float = param(
        2.2, 'forward speed at speed fraction 1 [m/s]', 0.1, 2.2, live=True
    )
    max_yaw_rate_rps: float = param(1.2, 'yaw rate limit [rad/s]', 0.05, 5.0, live=True)
    track_m: float = param(
        default_description().track_m,
        'wheel separation; caps speed so no wheel exceeds top [m]; default: the URDF',
        0.1,
        3.0,
        urdf=True,
    )
    max_accel_mps2: float = param(
        1.0, 'speed-up limit; slowing is immediate [m/s^2]', 0.05, 10.0, live=True
    )
    max_lateral_accel_mps2: float = param(
        1.0, 'speed * yaw rate limit: slows the cart in curves [m/s^2]', 0.05, 20.0, live=True
    )
    error_speed_scale_m: float = param(
        1.0,
        'speed = top * fraction / (1 + |error| / this): slows the cart when off the line [m]',
        0.01,
        100.0,
        live=True,
    )
    brake_decel_mps2: float = param(
        0.9,
        'braking the drive can do (galil_servo DC 4 rad/s^2 x 0.23 m): speed is capped so the '
        'cart can stop stop_distance_m before an echo in its path [m/s^2]',
        0.05,
        10.0,
    )
    rate_filter_tau_s: float = param(
        0.2, "low-pass time constant of the line angle's rate of change [s]", 0.0, 5.0
    )
    pose_timeout_s: float = param(
        0.5, 'a line pose older than this means vision lost [s]', 0.01, 10.0
    )
    sonar_timeout_s: float = param(
        1.0, 'a range older than this is stale; sonars report every 0.375 s [s]', 0.01, 10.0
    )
    lost_speed_fraction: float = param(0.2, 'speed fraction while vision is lost', 0.0, 1.0)
    blind_speed_mps: float = param(
        0.42,
        'speed cap while any sonar is stale or silent: a stop from it (0.1 s to react, the '
        "jog profile's 0.92 m/s^2) takes 0.14 m, inside the sonars' 0.15 m minimum range [m/s]",
        0.0,
        1.0,
    )
    lost_timeout_s: float = param(3.0, 'stop after vision has been lost this long [s]', 0.0, 60.0)
    stop_distance_m: float = param(
        0.8, 'an echo in the path nearer than this to the body front stops the cart [m]', 0.0, 5.0
    )
    contact_stop_m: float = param(
        0.8,
        'an echo of any sonar nearer than this stops the cart too, in the path or not: a law that '
        'does not steer round obstacles would sweep its body into one beside a curve, which the '
        'front sonars no longer see once it is alongside [m]',
        0.0,
        5.0,
    )
    body_front_m: float = param(
        default_description().body_half_length_m,
        'body front ahead of base_link [m]',
        0.0,
        5.0,
        urdf=True,
    )
    body_half_width_m: float = param(
        default_description().body_half_width_m, 'half the body width [m]', 0.05, 3.0, urdf=True
    )
    path_margin_m: float = param(
        0.1, 'echoes within body_half_width_m + this of the centreline are in the path [m]', 0, 2
    )
    stop_wait_s: float = param(
        2.0, 'stopped for an echo in the path this long, the cart backs off [s]', 0.0, 60.0
    )
    back_off_mps: float = param(0.2, 'reverse speed while backing off [m/s]', 0.0, 0.3)
    back_off_clear_m: float = param(
        0.5, 'back off until the path is clear to stop_distance_m + this [m]', 0.0, 5.0
    )
    back_off_max_m: float = param(1.0, 'back off at most this far at a time [m]', 0.0, 5.0)
    obstacle_near_m: float = param(
        1.0, "nearest echo at or below this: the obstacle class's membership is 1 [m]", 0.0, 10.0
    )
    obstacle_far_m: float = param(
        3.0, "nearest echo at or beyond this: the obstacle class's membership is 0 [m]", 0.0, 11.0
    )
    curve_angle_low_rad: float = param(
        0.25, '|line angle| at or below this: the sharp-curve membership is 0 [rad]', 0.0, 3.2
    )
    curve_angle_high_rad: float = param(
        0.45, '|line angle| at or above this: the sharp-curve membership is 1 [rad]', 0.0, 3.2
    )
    sonar_names: list[str] = param(NAMES, 'sonar names; topics sonar/<name>; empty = no sonars')
    sonar_x_m: list[float] = param(
        MOUNT_X_M, 'mounting x of each sonar in base_link [m]', -5, 5, urdf=True
    )
    sonar_y_m: list[float] = param(
        MOUNT_Y_M, 'mounting y of each sonar in base_link [m]', -5, 5, urdf=True
    )
    sonar_yaws_rad: list[float] = param(
        MOUNT_YAW_RAD, 'mounting yaw of each sonar, CCW + [rad]', -3.2, 3.2, urdf=True
    )
    sonar_fov_rad: float = param(
        0.5236, "full beam cone angle: where along its arc an echo's obstacle may be [rad]", 0, 3
    )
    diagnostics_period_s: float = param(1.0, 'diagnostics period [s]', 0.1, 60.0)
