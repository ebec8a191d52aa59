"""A kinematic unicycle driving a baseline core against an agv_sim line, for the core tests."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from agv_common.transforms import Pose2D, wrap_angle
from agv_sim.world import Line, world_from_dict


def straight_line(length_m: float = 200.0) -> Line:
    return world_from_dict({'line': {'segments': [{'straight': length_m}]}}).line


def curve_line() -> Line:
    """The closed-loop check's course: 8 m straight, 90 degree arc of 8 m radius, 10 m straight."""
    doc = {
        'line': {
            'segments': [
                {'straight': 8.0},
                {'arc': {'radius': 8.0, 'angle_deg': 90}},
                {'straight': 10.0},
            ]
        }
    }
    return world_from_dict(doc).line


def line_pose(line: Line, pose: Pose2D) -> tuple[float, float, float]:
    """What line_tracker reports: the foot of the perpendicular in base_link and the line's yaw."""
    d, heading, _ = line.project([[pose.x, pose.y]])
    normal = np.array([-math.sin(heading[0]), math.cos(heading[0])])
    foot = np.array([pose.x, pose.y]) - d[0] * normal  # d > 0: the cart is left of the line
    fx, fy = pose.to_body(foot[None])[0]
    return float(fx), float(fy), wrap_angle(float(heading[0]) - pose.yaw)


def drive(
    core: Any, line: Line, start: Pose2D, duration_s: float, dt_s: float = 0.05
) -> dict[str, list[float]]:
    """Close the loop at ``dt_s``: pose in, command out, unicycle integrated exactly enough."""
    x, y, yaw = start
    log: dict[str, list[float]] = {'t': [], 'xtrack': [], 'speed': [], 'yaw_rate': [], 'arc': []}
    for i in range(round(duration_s / dt_s)):
        t = i * dt_s
        fx, fy, angle = line_pose(line, Pose2D(x, y, yaw))
        core.on_pose(fy, angle, t, fx)
        cmd = core.step(t)
        d, _, arc = line.project([[x, y]])
        log['t'].append(t)
        log['xtrack'].append(float(d[0]))
        log['arc'].append(float(arc[0]))
        log['speed'].append(cmd.speed_mps)
        log['yaw_rate'].append(cmd.yaw_rate_rps)
        for _ in range(5):  # sub-steps of the unicycle
            h = dt_s / 5
            x += cmd.speed_mps * math.cos(yaw) * h
            y += cmd.speed_mps * math.sin(yaw) * h
            yaw += cmd.yaw_rate_rps * h
    return log
