"""Metrics of one run, from the ground truth against the course's line (docs/metrics.md).

Pure numpy: a ``RunLog`` and its ``Course`` in, a flat mapping of named numbers out. Errors are
measured at base_link against ``Line.project`` (signed cross-track error, positive when the cart is
left of the line; heading error = cart yaw minus line direction, wrapped), each sample projected
with its arclength continuous (``Line.project_track``), so a line that passes near itself is
scored on the branch the cart drives. Everything is scored
from the start of the run up to completion (the foot of the cart reaching the end of the line), or
to the end of the log when the cart never got there.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from agv_description.cart import default_description
from agv_eval.course import Course
from agv_eval.runlog import RunLog
from agv_sim.world import Obstacle

__all__ = [
    'BODY_HALF_LENGTH_M',
    'BODY_HALF_WIDTH_M',
    'START_SPEED_MPS',
    'Tracking',
    'clearance',
    'compute_metrics',
    'settling',
    'tracking',
]

Array = NDArray[np.float64]

# The cart body, a rectangle centred on base_link (docs/architecture.md, "Cart geometry").
BODY_HALF_LENGTH_M = default_description().body_half_length_m  # the cart's URDF
BODY_HALF_WIDTH_M = default_description().body_half_width_m
START_SPEED_MPS = 0.2  # the cart counts as started at this ground speed [m/s]
# Ground truth at 50 Hz moves a few centimetres a sample: a foot further along the line than this
# from the last one is on another branch of the line (where it passes near itself).
TRACK_WINDOW_M = 1.0
_CORNERS = np.array(
    [
        [BODY_HALF_LENGTH_M, BODY_HALF_WIDTH_M],
        [BODY_HALF_LENGTH_M, -BODY_HALF_WIDTH_M],
        [-BODY_HALF_LENGTH_M, -BODY_HALF_WIDTH_M],
        [-BODY_HALF_LENGTH_M, BODY_HALF_WIDTH_M],
    ]
)


class Tracking(NamedTuple):
    """Per ground-truth sample: time [s], cross-track [m], heading error [rad], arclength [m]."""

    t_s: Array
    cross_track_m: Array
    heading_err_rad: Array
    arc_m: Array


def _wrap(a: Array) -> Array:
    return (a + np.pi) % (2.0 * np.pi) - np.pi


def tracking(log: RunLog, course: Course) -> Tracking:
    tr = log.truth
    if len(tr) == 0:
        empty = np.zeros(0)
        return Tracking(empty, empty, empty, empty)
    dist, heading, arc = course.world.line.project_track(tr[:, 1:3], TRACK_WINDOW_M)
    return Tracking(tr[:, 0], dist, _wrap(tr[:, 3] - heading), arc)


def _corners_world(truth: Array) -> Array:
    """(N, 4, 2) body corners in the world frame."""
    c, s = np.cos(truth[:, 3]), np.sin(truth[:, 3])
    rot = np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)  # (N, 2, 2)
    return truth[:, None, 1:3] + np.einsum('nij,kj->nki', rot, _CORNERS)


def _point_rect_distance(p: Array, hl: float, hw: float) -> Array:
    """Distance of points (..., 2) in a rectangle's own frame to it; 0 inside."""
    dx = np.maximum(np.abs(p[..., 0]) - hl, 0.0)
    dy = np.maximum(np.abs(p[..., 1]) - hw, 0.0)
    return np.hypot(dx, dy)


def clearance(truth: Array, ob: Obstacle) -> Array:
    """Gap [m] between the cart body and one obstacle per sample; <= 0 means contact."""
    x, y, yaw = truth[:, 1], truth[:, 2], truth[:, 3]
    c, s = np.cos(yaw), np.sin(yaw)
    dxw, dyw = ob.x - x, ob.y - y
    local = np.stack([c * dxw + s * dyw, -s * dxw + c * dyw], -1)  # obstacle centre, cart frame
    if ob.kind == 'cylinder':
        return _point_rect_distance(local, BODY_HALF_LENGTH_M, BODY_HALF_WIDTH_M) - ob.radius
    # Box: separating axes for the overlap, corner-to-rectangle distances for the gap.
    hl, hw = ob.length / 2.0, ob.width / 2.0
    box = np.array([[hl, hw], [hl, -hw], [-hl, -hw], [-hl, hw]])
    cb, sb = math.cos(ob.yaw), math.sin(ob.yaw)
    box_w = np.array([ob.x, ob.y]) + box @ np.array([[cb, sb], [-sb, cb]])  # (4, 2) world
    cart_w = _corners_world(truth)  # (N, 4, 2)
    # Box corners in the cart frame, cart corners in the box frame.
    rel = box_w[None] - truth[:, None, 1:3]
    box_in_cart = np.stack(
        [
            c[:, None] * rel[..., 0] + s[:, None] * rel[..., 1],
            -s[:, None] * rel[..., 0] + c[:, None] * rel[..., 1],
        ],
        -1,
    )
    relb = cart_w - np.array([ob.x, ob.y])
    cart_in_box = np.stack(
        [cb * relb[..., 0] + sb * relb[..., 1], -sb * relb[..., 0] + cb * relb[..., 1]], -1
    )
    gap = np.minimum(
        _point_rect_distance(box_in_cart, BODY_HALF_LENGTH_M, BODY_HALF_WIDTH_M).min(axis=1),
        _point_rect_distance(cart_in_box, hl, hw).min(axis=1),
    )
    # Overlap (including crossing rectangles with no corner inside): no separating axis.
    separated = np.zeros(len(truth), dtype=bool)
    for pts, half in (
        (box_in_cart, (BODY_HALF_LENGTH_M, BODY_HALF_WIDTH_M)),
        (cart_in_box, (hl, hw)),
    ):
        for k in range(2):
            lo, hi = pts[..., k].min(axis=1), pts[..., k].max(axis=1)
            separated |= (lo > half[k]) | (hi < -half[k])
    return np.where(separated, gap, 0.0)


def _rising_edges(flag: NDArray[np.bool_]) -> NDArray[np.intp]:
    """Indices where ``flag`` becomes true (including a true first sample)."""
    f = flag.astype(np.int8)
    return np.flatnonzero(np.diff(np.concatenate([[0], f])) == 1)


def settling(
    truth: Array,
    cross_m: Array,
    heading_rad: Array,
    band_m: float,
    band_rad: float,
    start_speed_mps: float = START_SPEED_MPS,
) -> tuple[float, float, bool]:
    """The paper's starting time and settling time [s] (docs/metrics.md), and whether it settled.

    Starting time: from the start of the run until the cart first moves at ``start_speed_mps``
    (a start held up by a blind camera shows here). Settling time: from then until the last
    instant the errors are outside the band, after which they stay inside to the end of scoring
    (0 when they never leave it). A cart that never moves has neither: NaN, not settled.
    """
    t_s = truth[:, 0]
    if len(t_s) == 0:
        return math.nan, math.nan, False
    moving = np.abs(truth[:, 4]) >= start_speed_mps
    if not moving.any():
        return math.nan, math.nan, False  # a cart that never started has settled nowhere
    t0 = float(t_s[int(np.argmax(moving))])
    start = t0 - float(t_s[0])
    out = (np.abs(cross_m) > band_m) | (np.abs(heading_rad) > band_rad)
    if not out.any():
        return start, 0.0, True
    last = len(out) - 1 - int(np.argmax(out[::-1]))
    if last == len(out) - 1:
        return start, math.nan, False
    return start, max(0.0, float(t_s[last + 1]) - t0), True


def _rms(a: Array) -> float:
    return float(np.sqrt(np.mean(a * a))) if len(a) else math.nan


def _smoothness(cmd: Array, col: int) -> float:
    """RMS change between successive commands per nominal command period [unit/s].

    The period is the median spacing of the commands, so two commands that happen to be stamped
    a millisecond apart do not read as a huge rate of change.
    """
    if len(cmd) < 3:
        return math.nan
    period = float(np.median(np.diff(cmd[:, 0])))
    if period <= 0.0:
        return math.nan
    return _rms(np.diff(cmd[:, col])) / period


def compute_metrics(log: RunLog, course: Course) -> dict[str, Any]:
    """Every metric of docs/metrics.md; NaN (null in JSON) where a metric has no data."""
    trk = tracking(log, course)
    length = course.line_length_m
    sc = course.success
    n = len(trk.t_s)
    done = np.flatnonzero(trk.arc_m >= length - sc.end_tolerance_m) if n else np.zeros(0, int)
    completed = bool(len(done)) and float(trk.t_s[done[0]]) <= course.duration_s + 1e-9
    stop = int(done[0]) + 1 if completed else n
    t, e, h, arc = (a[:stop] for a in trk)
    truth = log.truth[:stop]
    cmd = log.cmd[log.cmd[:, 0] <= t[-1]] if n else log.cmd
    out: dict[str, Any] = {
        'completed': completed,
        'completion_time_s': float(t[-1]) if completed else math.nan,
        'duration_s': float(t[-1] - t[0]) if n else 0.0,
        'progress_m': float(arc.max()) if n else 0.0,
        'line_length_m': length,
    }
    start_s, settle_s, settled = settling(
        truth, e, h, sc.settle_cross_track_m, math.radians(sc.settle_heading_deg)
    )
    out['starting_time_s'] = start_s
    out['settling_angle_deg'] = float(np.degrees(np.abs(h).max())) if n else math.nan
    out['settling_time_s'] = settle_s
    out['settled'] = settled
    out['rms_cross_track_m'] = _rms(e)
    out['max_cross_track_m'] = float(np.abs(e).max()) if n else math.nan
    out['rms_heading_error_deg'] = float(np.degrees(_rms(h))) if n else math.nan
    band_exit = np.flatnonzero(np.abs(e) > sc.settle_cross_track_m)
    if len(band_exit):
        side = math.copysign(1.0, e[band_exit[0]])
        out['overshoot_m'] = float(max(0.0, (-side * e[band_exit[0] :]).max()))
    else:
        out['overshoot_m'] = 0.0
    # Lane: the body's corners against the lane edges either side of the line.
    if n and math.isfinite(course.lane_half_width_m):
        corners = _corners_world(truth).reshape(-1, 2)
        # Each corner onto the stretch of line around its own sample's foot (the body is 2.4 m).
        near = np.repeat(arc, 4)
        ce, _, _ = course.world.line.project_near(corners, near, TRACK_WINDOW_M + 2.0)
        outside = np.abs(ce.reshape(-1, 4)).max(axis=1) > course.lane_half_width_m
        edges = _rising_edges(outside)
        out['lane_departures'] = len(edges)
        out['distance_before_departure_m'] = float(arc[edges[0]]) if len(edges) else math.nan
    else:
        out['lane_departures'] = 0
        out['distance_before_departure_m'] = math.nan
    # Obstacles: contact episodes and the smallest gap.
    collisions, min_gap = 0, math.inf
    for ob in course.world.obstacles:
        if not n:
            break
        gap = clearance(truth, ob)
        collisions += len(_rising_edges(gap <= 0.0))
        min_gap = min(min_gap, float(gap.min()))
    out['collisions'] = collisions
    out['min_clearance_m'] = max(min_gap, 0.0) if math.isfinite(min_gap) else math.nan
    if n > 1:
        travelled = float(np.hypot(*np.diff(truth[:, 1:3], axis=0).T).sum())
        out['mean_speed_mps'] = travelled / max(float(t[-1] - t[0]), 1e-9)
        out['max_speed_mps'] = float(np.abs(truth[:, 4]).max())
    else:
        out['mean_speed_mps'] = out['max_speed_mps'] = math.nan
    out['cmd_accel_rms_mps2'] = _smoothness(cmd, 1)
    out['cmd_yaw_accel_rms_rps2'] = _smoothness(cmd, 2)
    line = log.line[log.line[:, 0] <= t[-1]] if n else log.line
    out['line_pose_rate_hz'] = len(line) / out['duration_s'] if out['duration_s'] > 0 else 0.0
    out['dropped_samples'] = int(sum(log.dropped.values()))
    out['success'] = bool(
        completed
        and math.isfinite(start_s)  # it moved: a line shorter than the end tolerance is no run
        and out['max_cross_track_m'] <= sc.max_cross_track_m
        and out['lane_departures'] <= sc.max_lane_departures
        and collisions <= sc.max_collisions
    )
    return out
