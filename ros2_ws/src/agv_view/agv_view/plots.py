"""The time series the view plots, as JSON records with their JSON schemas: cross-track and
heading error against the course line, wheel speeds, the command, the supervisor's class.

Errors are measured as ``agv_eval.metrics`` measures them (docs/metrics.md): at base_link against
``Line.project``, signed cross-track positive when the cart is left of the line, heading error =
cart yaw minus the line's direction, wrapped; each sample is projected near the last one (the
arclength kept continuous, ``Line.project_near``), so a line that passes near itself is measured on
the branch the cart drives.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from agv_common.transforms import wrap_angle
from agv_eval.metrics import TRACK_WINDOW_M
from agv_follower.supervisor import Situation
from agv_sim.world import Line

__all__ = [
    'CLASSES',
    'SCHEMAS',
    'CrossTrack',
    'cmd_record',
    'errors_record',
    'finite',
    'supervisor_record',
    'wheels_record',
]

# The supervisor's classes in a fixed order, so a plot of ``class_index`` reads as a state chart.
CLASSES = ('starting', *(s.value for s in Situation))


def _obj(props: Mapping[str, str]) -> dict[str, Any]:
    return {
        'type': 'object',
        'properties': {k: {'type': [t, 'null'] if t == 'number' else t} for k, t in props.items()},
        'required': sorted(props),
    }


# topic -> (schema name, JSON schema) of each JSON channel.
SCHEMAS: dict[str, tuple[str, dict[str, Any]]] = {
    '/plot/errors': (
        'agv_view.TrackingErrors',
        _obj(
            {
                't_s': 'number',
                'cross_track_m': 'number',
                'heading_error_rad': 'number',
                'heading_error_deg': 'number',
                'arc_m': 'number',
            }
        ),
    ),
    '/plot/wheels': (
        'agv_view.WheelSpeeds',
        _obj(
            {
                't_s': 'number',
                'left_rad_s': 'number',
                'right_rad_s': 'number',
                'left_mps': 'number',
                'right_mps': 'number',
            }
        ),
    ),
    '/plot/cmd_vel': (
        'agv_view.Command',
        _obj({'t_s': 'number', 'linear_mps': 'number', 'angular_rps': 'number'}),
    ),
    '/plot/supervisor': (
        'agv_view.Supervisor',
        _obj(
            {
                't_s': 'number',
                'situation': 'string',
                'class_index': 'integer',
                'membership_obstacle': 'number',
                'membership_curve': 'number',
                'membership_line': 'number',
            }
        ),
    ),
    '/plot/line': (
        'agv_view.LinePose',
        _obj({'t_s': 'number', 'distance_m': 'number', 'angle_rad': 'number'}),
    ),
    '/plot/sonar': (
        'agv_view.SonarRanges',
        {
            'type': 'object',
            'properties': {'t_s': {'type': 'number'}},
            'additionalProperties': {'type': ['number', 'null']},
            'required': ['t_s'],
        },
    ),
}


class CrossTrack:
    """Cross-track and heading error of a stream of poses against one line."""

    def __init__(self, line: Line, window_m: float = TRACK_WINDOW_M) -> None:
        self.line = line
        self.window_m = window_m
        self._last: tuple[float, float, float] | None = None  # x, y, arc

    def update(self, x: float, y: float, yaw: float) -> tuple[float, float, float]:
        """(cross-track [m], heading error [rad], arclength [m]) of the pose (x, y, yaw)."""
        dist, heading, arc = self.line.project([[x, y]])
        last = self._last
        # A pose that moved more than the window since the last (a bag looping, a restart) is
        # projected afresh; otherwise near the last foot, as the metrics project a trajectory.
        if (
            last is not None
            and math.hypot(x - last[0], y - last[1]) <= self.window_m
            and abs(float(arc[0]) - last[2]) > self.window_m
        ):
            dist, heading, arc = self.line.project_near([[x, y]], last[2], self.window_m)
        self._last = (x, y, float(arc[0]))
        return float(dist[0]), wrap_angle(yaw - float(heading[0])), float(arc[0])


def finite(record: Mapping[str, Any]) -> dict[str, Any]:
    """``record`` with every non-finite number as None (JSON has no NaN or inf)."""
    return {
        k: None if isinstance(v, float) and not math.isfinite(v) else v for k, v in record.items()
    }


def errors_record(t_s: float, cross_m: float, heading_rad: float, arc_m: float) -> dict[str, Any]:
    return {
        't_s': t_s,
        'cross_track_m': cross_m,
        'heading_error_rad': heading_rad,
        'heading_error_deg': math.degrees(heading_rad),
        'arc_m': arc_m,
    }


def wheels_record(
    t_s: float,
    names: Sequence[str],
    velocities: Sequence[float],
    wheel_radius_m: float,
    left: str = 'left_wheel_joint',
    right: str = 'right_wheel_joint',
) -> dict[str, Any] | None:
    """The two wheels' speeds from a JointState's names and velocities [rad/s]; None without
    both."""
    v = dict(zip(names, velocities, strict=False))
    if left not in v or right not in v:
        return None
    lw, rw = float(v[left]), float(v[right])
    return {
        't_s': t_s,
        'left_rad_s': lw,
        'right_rad_s': rw,
        'left_mps': lw * wheel_radius_m,
        'right_mps': rw * wheel_radius_m,
    }


def cmd_record(t_s: float, linear_mps: float, angular_rps: float) -> dict[str, Any]:
    return {'t_s': t_s, 'linear_mps': linear_mps, 'angular_rps': angular_rps}


def _float(values: Mapping[str, str], key: str) -> float:
    try:
        return float(values.get(key, 'nan'))
    except ValueError:
        return math.nan


def supervisor_record(t_s: float, values: Mapping[str, str]) -> dict[str, Any] | None:
    """The supervisor's class and memberships from its diagnostic status's key/values (the
    follower's ``supervisor`` status); None if it names no situation."""
    situation = values.get('situation')
    if situation is None:
        return None
    curve = _float(values, 'membership_curve')
    return {
        't_s': t_s,
        'situation': situation,
        'class_index': CLASSES.index(situation) if situation in CLASSES else -1,
        'membership_obstacle': _float(values, 'membership_obstacle'),
        'membership_curve': curve,
        'membership_line': 1.0 - curve,
    }
