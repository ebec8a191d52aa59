"""One speed and braking law for every follower.

The target is ``top * fraction / (1 + |error| / error_speed_scale_m)`` (the law's speed fraction,
slower off the line), capped at ``blind_speed_mps`` while a sonar is stale and so that the cart
can stop ``stop_distance_m`` before the nearest echo in its path at ``brake_decel_mps2``. Then the
lateral acceleration, the yaw rate and the outer wheel are kept within their limits, and speed
rises no faster than ``max_accel_mps2`` (slowing is immediate). A law's curvature keeps its path
when the speed is limited (yaw rate = speed x curvature); a yaw rate is limited itself.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from agv_follower.config import FollowerConfig

__all__ = ['Steer', 'shape', 'target_speed']


class Steer(NamedTuple):
    """A steering law's answer: a curvature [1/m] or a yaw rate [rad/s], its tracking error
    [m] (slows the cart), the speed fraction it wants and whether every engine fired."""

    value: float
    is_curvature: bool
    error_m: float
    speed_fraction: float = 1.0
    fired: bool = True


def target_speed(cfg: FollowerConfig, steer: Steer, *, blind: bool, path_gap_m: float) -> float:
    frac = min(1.0, max(0.0, steer.speed_fraction))
    v = cfg.top_speed_mps * frac / (1.0 + abs(steer.error_m) / cfg.error_speed_scale_m)
    if blind:
        v = min(v, cfg.blind_speed_mps)
    if math.isfinite(path_gap_m):  # a stop stop_distance_m short of the echo must be possible
        room = max(0.0, path_gap_m - cfg.stop_distance_m)
        v = min(v, math.sqrt(2.0 * cfg.brake_decel_mps2 * room))
    return v


def shape(
    cfg: FollowerConfig, steer: Steer, target_mps: float, speed_mps: float, dt_s: float
) -> tuple[float, float]:
    """(speed, yaw rate) within the limits, from the last speed command ``speed_mps``."""
    v = min(target_mps, max(0.0, speed_mps) + cfg.max_accel_mps2 * dt_s)
    if steer.is_curvature:
        k = abs(steer.value)
        if k > 0.0:
            v = min(v, math.sqrt(cfg.max_lateral_accel_mps2 / k), cfg.max_yaw_rate_rps / k)
        v = max(0.0, min(v, cfg.top_speed_mps / (1.0 + k * cfg.track_m / 2.0)))
        return v, v * steer.value
    w = max(-cfg.max_yaw_rate_rps, min(cfg.max_yaw_rate_rps, steer.value))
    if w != 0.0:
        v = min(v, cfg.max_lateral_accel_mps2 / abs(w))
    v = max(0.0, min(v, cfg.top_speed_mps - abs(w) * cfg.track_m / 2.0))
    return v, w
