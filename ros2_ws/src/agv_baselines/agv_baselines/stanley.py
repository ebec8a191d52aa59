"""Stanley: heading error plus atan(k e / (k_soft + v)) on the cross-track error at the front axle.

Thrun et al., "Stanley: The Robot that Won the DARPA Grand Challenge", J. Field Robotics 23(9),
2006; Hoffmann, Tomlin, Montemerlo, Thrun, "Autonomous Automobile Trajectory Tracking for Off-Road
Driving", American Control Conference 2007. Stanley is defined for a car: the steering angle delta
of the front wheels is ``psi + atan(k e_f / (k_soft + v))`` with psi the heading error and e_f the
cross-track error of the front-axle centre.

Adaptation to a differential drive: base_link (the drive-axle midpoint) plays the rear axle, and a
virtual front axle is placed ``front_offset_m`` ahead of it. On a unicycle the velocity of the
point (d, 0) in base_link is (v, w d), so its direction makes the angle atan(w d / v) with the body;
making that angle the Stanley steering angle gives w = v tan(delta) / d, exactly the yaw rate of a
bicycle of wheelbase d steered by delta. The law then runs unchanged on that virtual car, and its
path curvature tan(delta) / d goes through the common speed law.
"""

from __future__ import annotations

import dataclasses
import math

from agv_common.config import param
from agv_follower import FollowerConfig, LineSample, Memberships, Percept, Steer

__all__ = ['Stanley', 'StanleyConfig', 'cross_track_error', 'stanley_steer_angle']


@dataclasses.dataclass(frozen=True)
class StanleyConfig(FollowerConfig):
    """Parameters of the ``stanley`` node (see config/stanley.yaml)."""

    gain_k: float = param(1.5, 'cross-track gain k [1/s]', 0.0, 50.0, live=True)
    softening_mps: float = param(
        0.5,
        'k_soft in atan(k e / (k_soft + v)): finite gain at standstill [m/s]',
        0.01,
        10.0,
        live=True,
    )
    front_offset_m: float = param(
        1.0, 'virtual front axle ahead of base_link: the reference point [m]', 0.05, 5.0
    )
    max_steer_rad: float = param(0.8, 'limit of the virtual steering angle [rad]', 0.05, 1.5)


def cross_track_error(line: LineSample, front_offset_m: float) -> float:
    """Signed distance [m] from the virtual front point (d, 0) to the line; > 0: line left."""
    s, c = math.sin(line.angle_rad), math.cos(line.angle_rad)
    return -s * (line.x_m - front_offset_m) + c * line.y_m


def stanley_steer_angle(
    heading_error_rad: float, cross_track_m: float, speed_mps: float, cfg: StanleyConfig
) -> float:
    """Stanley's steering angle [rad], limited to +-max_steer_rad."""
    delta = heading_error_rad + math.atan2(
        cfg.gain_k * cross_track_m, cfg.softening_mps + max(0.0, speed_mps)
    )
    return max(-cfg.max_steer_rad, min(cfg.max_steer_rad, delta))


class Stanley:
    """The ``stanley`` steering law; its error (slows the cart) = the front point's offset."""

    warn_counters: tuple[str, ...] = ()

    def __init__(self, cfg: StanleyConfig) -> None:
        self.cfg = cfg
        self.counters: dict[str, int] = {}

    def reconfigure(self, cfg: StanleyConfig) -> None:
        self.cfg = cfg

    def steer(
        self, line: LineSample, p: Percept, m: Memberships, speed_mps: float, dt_s: float
    ) -> Steer:
        e = cross_track_error(line, self.cfg.front_offset_m)
        # The line's yaw in base_link is the heading error; wrap it in case a tracker reports
        # the direction of travel backwards.
        psi = math.atan2(math.sin(line.angle_rad), math.cos(line.angle_rad))
        delta = stanley_steer_angle(psi, e, speed_mps, self.cfg)
        return Steer(math.tan(delta) / self.cfg.front_offset_m, True, e)
