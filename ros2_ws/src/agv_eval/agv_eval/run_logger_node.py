"""``run_logger``: records what the metrics need during a run and writes the run log at the end.

Subscribes ``sim/ground_truth``, ``cmd_vel``, ``joint_states`` and ``line/pose``; ends the run when
the cart has reached the end of the course's line (plus ``linger_s``) or the course's duration
has passed in sim time, then writes ``out_file`` (a RunLog JSON) and, in its own process, exits.
"""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import rclpy
from geometry_msgs.msg import PoseStamped, Twist
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.task import Future
from sensor_msgs.msg import JointState

from agv_common.cmd_vel import subscribe_cmd_vel
from agv_common.config import param
from agv_common.errors import ConfigError
from agv_common.ros import declare_config, node_main
from agv_common.stamps import stamp_s
from agv_common.transforms import yaw_of
from agv_eval.course import load_course
from agv_eval.errors import CourseError
from agv_eval.runlog import Recorder, RunLog

__all__ = ['RunLoggerConfig', 'RunLoggerNode', 'main']


@dataclass(frozen=True)
class RunLoggerConfig:
    course: str = param('', 'Course YAML file of this run (its line decides completion)')
    out_file: str = param('', 'Run log JSON written at the end; empty: nothing is written')
    duration_s: float = param(0.0, "Sim time of the run; 0: the course's duration_s [s]", 0.0, 1e5)
    linger_s: float = param(1.0, 'Sim time recorded after completion [s]', 0.0, 600.0)
    meta_json: str = param('{}', 'JSON object stored as the log metadata (course, seed, ...)')
    exit_when_done: bool = param(True, 'Shut the process down once the log is written')
    left_joint: str = param('left_wheel_joint', 'joint_states name of the left wheel')
    right_joint: str = param('right_wheel_joint', 'joint_states name of the right wheel')
    use_stamped: bool = param(True, 'cmd_vel is geometry_msgs/TwistStamped; false: Twist')


class RunLoggerNode(Node):
    """``time_source`` (in-process runs) stamps cmd_vel exactly; otherwise the node clock does."""

    def __init__(self, time_source: Callable[[], float] | None = None, **kwargs: Any) -> None:
        super().__init__('run_logger', **kwargs)
        self.cfg = declare_config(self, RunLoggerConfig)
        try:
            self.course = load_course(self.cfg.course)
            self.meta = json.loads(self.cfg.meta_json)
        except (CourseError, json.JSONDecodeError) as err:
            raise ConfigError(f'run_logger: {err}') from None
        if not isinstance(self.meta, dict):
            raise ConfigError('run_logger: meta_json must be a JSON object')
        self.duration_s = self.cfg.duration_s or self.course.duration_s
        self._end_arc = self.course.line_length_m - self.course.success.end_tolerance_m
        self._now = time_source or (lambda: self.get_clock().now().nanoseconds * 1e-9)
        self.rec = Recorder()
        self.completed_at: float | None = None
        self.done = False
        self.finished = Future()  # done once the log is frozen: an executor can spin until then
        self.log: RunLog | None = None
        self._wall_first: float | None = None  # wall time of the first ground truth [s]
        self._unchecked: list[tuple[float, float, float]] = []  # (t, x, y) not yet projected
        self._check_every_s = min(0.5, self.cfg.linger_s / 2.0)
        self.create_subscription(Odometry, 'sim/ground_truth', self._on_truth, 50)
        subscribe_cmd_vel(self, self.cfg.use_stamped, self._on_cmd, 50)
        self.create_subscription(JointState, 'joint_states', self._on_joints, 50)
        self.create_subscription(PoseStamped, 'line/pose', self._on_line, 50)

    def _on_truth(self, m: Odometry) -> None:
        if self.done:
            return
        t = stamp_s(m.header.stamp)
        p = m.pose.pose
        tw = m.twist.twist
        if not self.rec.add(
            'truth', t, p.position.x, p.position.y, yaw_of(p.orientation), tw.linear.x, tw.angular.z
        ):
            return
        if self._wall_first is None:
            self._wall_first = time.monotonic()
        if self.completed_at is None:
            self._unchecked.append((t, p.position.x, p.position.y))
            if t - self._unchecked[0][0] >= self._check_every_s:
                self._check_completion()
        if t >= self.duration_s or (
            self.completed_at is not None and t >= self.completed_at + self.cfg.linger_s
        ):
            self.finish()

    def _check_completion(self) -> None:
        """Project the samples since the last check at once (one sample at a time costs about
        70 us) and note the first at the line's end. Checks come at most half ``linger_s``
        apart, so completion is known before the run must end for it."""
        rows = np.array(self._unchecked)
        self._unchecked.clear()
        _, _, arc = self.course.world.line.project(rows[:, 1:])
        done = np.flatnonzero(arc >= self._end_arc)
        if done.size:
            self.completed_at = float(rows[done[0], 0])

    def _on_cmd(self, m: Twist, _stamp_ns: int | None) -> None:
        if not self.done:
            self.rec.add('cmd', self._now(), m.linear.x, m.angular.z)

    def _on_joints(self, m: JointState) -> None:
        if self.done:
            return
        try:
            il, ir = m.name.index(self.cfg.left_joint), m.name.index(self.cfg.right_joint)
            wl, wr = m.velocity[il], m.velocity[ir]
        except (ValueError, IndexError):
            self.rec.dropped['wheels'] += 1
            return
        self.rec.add('wheels', stamp_s(m.header.stamp), wl, wr)

    def _on_line(self, m: PoseStamped) -> None:
        if not self.done:
            self.rec.add(
                'line', stamp_s(m.header.stamp), m.pose.position.y, yaw_of(m.pose.orientation)
            )

    def finish(self) -> RunLog:
        """Freeze and write the log (once); in a process of its own, then exit."""
        if self.log is None:
            self.done = True
            if self.completed_at is None and self._unchecked:
                self._check_completion()
            meta = {**self.meta, 'course_file': self.cfg.course}
            if self._wall_first is not None:
                # Wall time from the first to the last ground truth: the run without start-up.
                meta['wall_run_s'] = round(time.monotonic() - self._wall_first, 3)
            self.log = self.rec.freeze(meta)
            self.finished.set_result(self.log)
            if self.cfg.out_file:
                self.log.save(self.cfg.out_file)
                self.get_logger().info(f'run log written to {self.cfg.out_file}')
            if self.cfg.exit_when_done:
                rclpy.try_shutdown(context=self.context)
        return self.log


def main(args: list[str] | None = None) -> None:
    sys.exit(node_main(RunLoggerNode, args))


if __name__ == '__main__':
    main()
