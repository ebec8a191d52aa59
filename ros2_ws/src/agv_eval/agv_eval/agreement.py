"""How closely a run in separate processes reproduces the same run in process (docs/metrics.md).

In lockstep the camera, the tracker, the controller and the odometry answer each instant before
the simulator moves on, and every node acts only on inputs stamped before its own instant, so the
two modes start alike and agree sample for sample until one of two links the gate cannot see
delivers a moment later: the sonar microcontroller's serial bytes (read at the driver's poll) and
a Galil command that reaches the driver after its own tick. From then on the runs differ by a
servo sample or a sonar poll, and the metrics by the tolerances below, which a test holds.
"""

from __future__ import annotations

import math
from typing import Any

__all__ = ['TOLERANCE', 'disagreements']

# metric -> (absolute, relative): |a - b| <= absolute + relative * max(|a|, |b|).
TOLERANCE: dict[str, tuple[float, float]] = {
    'completion_time_s': (0.1, 0.0),
    'duration_s': (0.1, 0.0),
    'starting_time_s': (0.1, 0.0),
    'settling_time_s': (0.5, 0.1),
    'progress_m': (0.05, 0.0),
    'settling_angle_deg': (0.5, 0.1),
    'rms_cross_track_m': (0.002, 0.1),
    'max_cross_track_m': (0.005, 0.1),
    'rms_heading_error_deg': (0.1, 0.1),
    'overshoot_m': (0.01, 0.1),
    'distance_before_departure_m': (0.1, 0.05),
    'min_clearance_m': (0.02, 0.05),
    'mean_speed_mps': (0.02, 0.03),
    'max_speed_mps': (0.02, 0.03),
    'cmd_accel_rms_mps2': (0.05, 0.25),
    'cmd_yaw_accel_rms_rps2': (0.02, 0.25),
    'line_pose_rate_hz': (0.5, 0.0),
}


def _missing(v: Any) -> bool:
    return v is None or (isinstance(v, float) and math.isnan(v))


def disagreements(a: dict[str, Any], b: dict[str, Any]) -> list[str]:
    """Every metric on which two runs' metrics differ beyond the tolerance, as 'name: a vs b'.
    A metric not in TOLERANCE must be equal (outcomes and counts: completed, success, settled,
    collisions, lane_departures, line_length_m, dropped_samples), and so must a new metric until
    it is given a tolerance here."""
    out = []
    for name in sorted(set(a) | set(b)):
        x: Any = a.get(name)
        y: Any = b.get(name)
        if _missing(x) or _missing(y):
            ok = _missing(x) and _missing(y)
        elif name in TOLERANCE:
            absolute, relative = TOLERANCE[name]
            ok = abs(x - y) <= absolute + relative * max(abs(x), abs(y))
        else:
            ok = x == y
        if not ok:
            out.append(f'{name}: {x!r} vs {y!r}')
    return out
