"""Baseline steering laws (pure pursuit, Stanley, PID) in the agv_follower shell, drop-in for
fuzzy_controller."""

from __future__ import annotations

from agv_baselines.pid_follower import Pid, PidFollower, PidFollowerConfig
from agv_baselines.pure_pursuit import (
    PurePursuit,
    PurePursuitConfig,
    pursuit_curvature,
)
from agv_baselines.stanley import (
    Stanley,
    StanleyConfig,
    cross_track_error,
    stanley_steer_angle,
)

__all__ = [
    'Pid',
    'PidFollower',
    'PidFollowerConfig',
    'PurePursuit',
    'PurePursuitConfig',
    'Stanley',
    'StanleyConfig',
    'cross_track_error',
    'pursuit_curvature',
    'stanley_steer_angle',
]
