"""The supervising expert system: classify the situation, so the right inference engine fires.

The paper's single engine failed its extreme case (steep curves, obstacles, lost vision at once) and
names the fix: divide the environment into classes by the input data and fire a dedicated engine per
class. The classes and their priority (first match wins) are:

``EMERGENCY_STOP``  an echo nearer than the stop distance: stop, whatever the engines say
``STOPPED``         the line has been lost for longer than the timeout: stop
``OBSTACLE_AHEAD``  the centre sector is nearer than the ahead distance: obstacle engine alone
``VISION_LOST``     no fresh line pose: slow down and hold the heading
``OBSTACLE_SIDE``   a side sector is nearer than the side distance: line and obstacle engines
``SHARP_CURVE``     the line angle exceeds the curve threshold: sharp-curve engine
``LINE_CLEAR``      otherwise: line-following engine

Obstacle and curve classes are left only past a hysteresis margin, so a reading hovering at a
threshold does not switch engines every cycle.
"""

from __future__ import annotations

import dataclasses
import enum
import math

from agv_common.config import param
from agv_sonar.layout import NAMES

__all__ = ['FollowerConfig', 'Perception', 'Situation', 'SupervisorConfig', 'classify']


@dataclasses.dataclass(frozen=True)
class FollowerConfig:
    """Parameters every cmd_vel line follower has (the fuzzy controller and the baselines): the
    node shell, the speed limits, and the inputs and timeouts the classes above are judged on."""

    rate_hz: float = param(20.0, 'control loop rate on the node clock [Hz]', 1.0, 200.0)
    use_stamped: bool = param(False, 'publish geometry_msgs/TwistStamped instead of Twist')
    line_input: str = param(
        'chord',
        "'chord': distance and angle of the line through the nearest and farthest window points "
        "(line/points; the paper's ISCAN output, with its look-ahead); 'pose': line/pose, the "
        'fitted line at base_link',
    )
    max_yaw_rate_rps: float = param(1.2, 'yaw rate limit [rad/s]', 0.05, 5.0)
    track_m: float = param(
        0.9, 'wheel separation; caps speed so no wheel exceeds top [m]', 0.1, 3.0
    )
    max_accel_mps2: float = param(1.0, 'speed-up limit; slowing is immediate [m/s^2]', 0.05, 10.0)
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
    stop_distance_m: float = param(0.8, 'any echo nearer than this stops the cart [m]', 0.0, 5.0)
    sonar_names: list[str] = param(NAMES, 'sonar names; topics sonar/<name>; empty = no sonars')
    diagnostics_period_s: float = param(1.0, 'diagnostics period [s]', 0.1, 60.0)


class Situation(enum.Enum):
    EMERGENCY_STOP = 'emergency_stop'
    STOPPED = 'stopped'
    OBSTACLE_AHEAD = 'obstacle_ahead'
    VISION_LOST = 'vision_lost'
    OBSTACLE_SIDE = 'obstacle_side'
    SHARP_CURVE = 'sharp_curve'
    LINE_CLEAR = 'line_clear'


@dataclasses.dataclass(frozen=True)
class SupervisorConfig:
    stop_distance_m: float = 0.8
    ahead_distance_m: float = 3.0
    side_distance_m: float = 1.5
    hysteresis_m: float = 0.3
    sharp_curve_angle_rad: float = 0.45
    curve_hysteresis_rad: float = 0.1
    lost_timeout_s: float = 3.0


@dataclasses.dataclass(frozen=True)
class Perception:
    """What the supervisor looks at; ranges are the nearest echo per sector [m], inf = none."""

    line_visible: bool
    angle_rad: float
    lost_for_s: float  # time since the last fresh line pose [s] (0 while visible)
    left_m: float = math.inf
    center_m: float = math.inf
    right_m: float = math.inf
    nearest_m: float = math.inf  # over every sonar, sectors or not


def classify(p: Perception, cfg: SupervisorConfig, previous: Situation | None = None) -> Situation:
    """The situation class for ``p``; ``previous`` widens the thresholds of the class we are in."""
    S = Situation  # noqa: N806
    if p.nearest_m < cfg.stop_distance_m:
        return S.EMERGENCY_STOP
    if not p.line_visible and p.lost_for_s >= cfg.lost_timeout_s:
        return S.STOPPED
    ahead = cfg.ahead_distance_m + (cfg.hysteresis_m if previous is S.OBSTACLE_AHEAD else 0.0)
    if p.center_m < ahead:
        return S.OBSTACLE_AHEAD
    if not p.line_visible:
        return S.VISION_LOST
    side = cfg.side_distance_m + (cfg.hysteresis_m if previous is S.OBSTACLE_SIDE else 0.0)
    if min(p.left_m, p.right_m) < side:
        return S.OBSTACLE_SIDE
    curve = cfg.sharp_curve_angle_rad - (
        cfg.curve_hysteresis_rad if previous is S.SHARP_CURVE else 0.0
    )
    if abs(p.angle_rad) > curve:
        return S.SHARP_CURVE
    return S.LINE_CLEAR
