"""The supervising expert system: situation classes as fuzzy memberships, so a steering law
blends its engines by them, and the crisp safety it never blends.

The paper's single engine failed its extreme case and names the fix: divide the environment into
classes by the input data and fire a dedicated engine per class. A crisp switch between engines
toggles where an input hovers at its threshold (on 6 m loops the line angle averages its
threshold: 28 switches and a weave), so the classes are graded here: ``obstacle`` rises from 0
at ``obstacle_far_m`` to 1 at ``obstacle_near_m`` (nearest echo), ``curve`` from 0 at
``curve_angle_low_rad`` to 1 at ``curve_angle_high_rad`` (line angle), and ``line`` is what the
curve class leaves. A law weighs its engines' outputs by them.

Only safety is crisp, and it wins whatever a law says, in this order:

``EMERGENCY_STOP``  an echo in the path nearer than ``stop_distance_m`` to the body front, or
                    any echo nearer than ``contact_stop_m``: stop
``BACKING_OFF``     stopped for ``stop_wait_s`` and still blocked: reverse at ``back_off_mps``
                    until the path is clear to ``stop_distance_m + back_off_clear_m`` (or after
                    ``back_off_max_m``), then wait for the path to clear and drive on
``STOPPED``         the line has been lost for ``lost_timeout_s``: stop
``VISION_LOST``     no fresh line: hold the heading and creep at ``lost_speed_fraction``

Otherwise the class reported (diagnostics) is ``OBSTACLE`` from an obstacle membership of one
half, else ``SHARP_CURVE`` or ``LINE_CLEAR``, whichever membership is larger.
"""

from __future__ import annotations

import enum
from typing import NamedTuple

from agv_follower.config import FollowerConfig
from agv_follower.perception import Percept

__all__ = ['Memberships', 'Recovery', 'Situation', 'dominant', 'memberships', 'ramp']


class Situation(enum.Enum):
    EMERGENCY_STOP = 'emergency_stop'
    BACKING_OFF = 'backing_off'
    STOPPED = 'stopped'
    VISION_LOST = 'vision_lost'
    OBSTACLE = 'obstacle'
    SHARP_CURVE = 'sharp_curve'
    LINE_CLEAR = 'line_clear'


class Memberships(NamedTuple):
    obstacle: float
    curve: float

    @property
    def line(self) -> float:
        return 1.0 - self.curve


def ramp(x: float, zero_at: float, one_at: float) -> float:
    """0 at ``zero_at``, 1 at ``one_at``, linear between (either order), clipped."""
    if zero_at == one_at:
        return 1.0 if (x >= one_at if one_at >= zero_at else x <= one_at) else 0.0
    return min(1.0, max(0.0, (x - zero_at) / (one_at - zero_at)))


def memberships(p: Percept, cfg: FollowerConfig) -> Memberships:
    angle = abs(p.line.angle_rad) if p.line is not None else 0.0
    obstacle = ramp(p.nearest_m, cfg.obstacle_far_m, cfg.obstacle_near_m)  # no echo (inf): 0
    return Memberships(obstacle, ramp(angle, cfg.curve_angle_low_rad, cfg.curve_angle_high_rad))


def dominant(m: Memberships) -> Situation:
    """The class reported: obstacle from a membership of one half, else curve or line."""
    if m.obstacle >= 0.5:
        return Situation.OBSTACLE
    return Situation.SHARP_CURVE if m.curve > m.line else Situation.LINE_CLEAR


class Recovery:
    """The emergency stop and its way out: stop, wait, back off, wait for a clear path."""

    def __init__(self, cfg: FollowerConfig) -> None:
        self.cfg = cfg
        self.state = 'drive'  # drive | stopped | backing
        self._since_s = 0.0
        self._backed_m = 0.0
        self.back_offs = 0

    def update(self, gap_m: float, now_s: float, dt_s: float) -> Situation | None:
        """The safety class for this step, or None to drive."""
        cfg = self.cfg
        if self.state == 'backing':
            self._backed_m += cfg.back_off_mps * dt_s
            if gap_m >= cfg.stop_distance_m + cfg.back_off_clear_m or (
                self._backed_m >= cfg.back_off_max_m
            ):
                self.state, self._since_s = 'stopped', now_s
            else:
                return Situation.BACKING_OFF
        if self.state == 'drive':
            if gap_m >= cfg.stop_distance_m:
                return None
            self.state, self._since_s = 'stopped', now_s
        # stopped: drive on once clear; back off once waited long enough and still blocked
        if gap_m >= cfg.stop_distance_m + min(0.1, cfg.back_off_clear_m):
            self.state = 'drive'
            return None
        if now_s - self._since_s < cfg.stop_wait_s:
            return Situation.EMERGENCY_STOP
        if gap_m >= cfg.stop_distance_m:
            self.state = 'drive'  # clear, if only just: creep on under the braking cap
            return None
        if cfg.back_off_mps > 0.0 and cfg.back_off_max_m > 0.0:
            self.state, self._backed_m = 'backing', 0.0
            self.back_offs += 1
            return Situation.BACKING_OFF
        return Situation.EMERGENCY_STOP
