"""Pure pursuit: steer onto the circle through a goal point on the line a lookahead ahead.

Coulter, "Implementation of the Pure Pursuit Path Tracking Algorithm", CMU-RI-TR-92-01, 1992.
``line/pose`` gives the line locally as a straight ray in base_link (the foot of the perpendicular
and the line's yaw); the goal point is where that ray meets the circle of radius L round base_link,
and the arc from base_link (the axle midpoint, where pure pursuit puts its reference) through the
goal has curvature k = 2 y_g / L^2. The yaw rate is then w = v k.
"""

from __future__ import annotations

import dataclasses

from agv_common.config import param
from agv_follower import FollowerConfig, LineSample, Memberships, Percept, Steer, goal_point

__all__ = ['PurePursuit', 'PurePursuitConfig', 'pursuit_curvature']


@dataclasses.dataclass(frozen=True)
class PurePursuitConfig(FollowerConfig):
    """Parameters of the ``pure_pursuit`` node (see config/pure_pursuit.yaml)."""

    lookahead_m: float = param(1.5, 'lookahead distance L at standstill [m]', 0.1, 20.0, live=True)
    lookahead_time_s: float = param(
        0.0, 'L grows with speed: L = lookahead_m + lookahead_time_s * v [s]', 0.0, 10.0, live=True
    )


def pursuit_curvature(goal_x_m: float, goal_y_m: float) -> float:
    """Curvature [1/m] of the arc tangent to x at base_link through the goal: 2 y / (x^2 + y^2)."""
    d2 = goal_x_m * goal_x_m + goal_y_m * goal_y_m
    return 0.0 if d2 < 1e-12 else 2.0 * goal_y_m / d2


class PurePursuit:
    """The ``pure_pursuit`` steering law; its error (slows the cart) = the goal point's offset."""

    warn_counters: tuple[str, ...] = ()

    def __init__(self, cfg: PurePursuitConfig) -> None:
        self.cfg = cfg
        self.counters: dict[str, int] = {}

    def reconfigure(self, cfg: PurePursuitConfig) -> None:
        self.cfg = cfg

    def steer(
        self, line: LineSample, p: Percept, m: Memberships, speed_mps: float, dt_s: float
    ) -> Steer:
        lookahead = self.cfg.lookahead_m + self.cfg.lookahead_time_s * max(0.0, speed_mps)
        gx, gy = goal_point(line, lookahead)
        return Steer(pursuit_curvature(gx, gy), True, gy)
