"""The line-follower shell: perception, supervisor, speed law and node around a steering law."""

from __future__ import annotations

from agv_follower.config import FollowerConfig
from agv_follower.follower import Command, Follower, SteeringLaw
from agv_follower.perception import (
    Echo,
    LineSample,
    Percept,
    Perception,
    arc_offset,
    chord_sample,
    goal_point,
)
from agv_follower.speed import Steer, shape, target_speed
from agv_follower.supervisor import (
    Memberships,
    Recovery,
    Situation,
    dominant,
    memberships,
    ramp,
)

__all__ = [
    'Command',
    'Echo',
    'Follower',
    'FollowerConfig',
    'LineSample',
    'Memberships',
    'Percept',
    'Perception',
    'Recovery',
    'Situation',
    'Steer',
    'SteeringLaw',
    'arc_offset',
    'chord_sample',
    'dominant',
    'goal_point',
    'memberships',
    'ramp',
    'shape',
    'target_speed',
]
