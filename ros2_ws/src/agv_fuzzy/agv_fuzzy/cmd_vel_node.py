"""The ROS shell every line-following controller shares: the line, sonar/<name> and a timer in,
cmd_vel out, with one set of topics, QoS, ``use_stamped``, stamps and diagnostics. The fuzzy
controller and the baselines (agv_baselines) differ only in the core they put in it, so any of
them replaces another in the graph without any other change.

The line comes as ``line_input`` says: ``chord`` (default) takes ``line/points`` and hands the core
the line through the nearest and farthest window points, as the paper's ISCAN measured it (on a
curve or before a corner that line leans into the turn: the controllers were designed on it);
``pose`` takes ``line/pose``, the tracker's fitted line at base_link.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

from geometry_msgs.msg import PolygonStamped, PoseStamped, Twist, TwistStamped
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import Range

from agv_common.errors import ConfigError
from agv_common.ros import DiagnosticsPublisher, declare_config
from agv_common.transforms import yaw_of, yaw_quaternion

__all__ = ['CmdVelNode', 'chord_pose']


class CmdVelNode(Node):
    """A controller core wired to topics. The core has ``on_pose``, ``on_range``, ``step``,
    ``counters``, ``situation``, ``transitions`` and ``blind``; its config ``use_stamped``,
    ``rate_hz``, ``sonar_names``, ``blind_speed_mps`` and ``diagnostics_period_s``."""

    diagnostics_name = 'controller'

    def __init__(
        self, name: str, config_cls: type, make_core: Callable[[Any], Any], **kwargs: Any
    ) -> None:
        super().__init__(name, **kwargs)
        self.cfg = declare_config(self, config_cls)
        self.core = make_core(self.cfg)
        self.last: Any = None  # the last Command
        self.step_times_s: list[float] = []  # wall time of recent steps, for diagnostics/bench
        msg_type = TwistStamped if self.cfg.use_stamped else Twist
        self._pub = self.create_publisher(msg_type, 'cmd_vel', 10)
        if self.cfg.line_input == 'chord':
            self.create_subscription(PolygonStamped, 'line/points', self._on_points, 10)
        elif self.cfg.line_input == 'pose':
            self.create_subscription(PoseStamped, 'line/pose', self._on_pose, 10)
        else:
            msg = f"parameter 'line_input': 'chord' or 'pose', got {self.cfg.line_input!r}"
            raise ConfigError(msg)
        for sonar in self.cfg.sonar_names:
            self.create_subscription(
                Range,
                f'sonar/{sonar}',
                lambda m, n=sonar: self._on_range(n, m),
                qos_profile_sensor_data,
            )
        self.create_timer(1.0 / self.cfg.rate_hz, self._step)
        self._diag = DiagnosticsPublisher(self, self._collect, self.cfg.diagnostics_period_s)

    def _now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _stamp_s(self, header: Any) -> float:
        s = header.stamp.sec + header.stamp.nanosec * 1e-9
        return s if s > 0.0 else self._now_s()

    def pose_args(self, msg: PoseStamped) -> tuple[float, ...]:
        """What the core's ``on_pose`` takes: distance [m], angle [rad], stamp [s]."""
        return msg.pose.position.y, yaw_of(msg.pose.orientation), self._stamp_s(msg.header)

    def _on_pose(self, msg: PoseStamped) -> None:
        self.core.on_pose(*self.pose_args(msg))

    def _on_points(self, msg: PolygonStamped) -> None:
        pose = chord_pose(msg)
        if pose is None:
            return
        self.core.on_pose(*self.pose_args(pose))

    def _on_range(self, name: str, msg: Range) -> None:
        self.core.on_range(name, msg.range, self._stamp_s(msg.header))

    def _step(self) -> None:
        t0 = time.perf_counter()
        cmd = self.core.step(self._now_s())
        self.step_times_s.append(time.perf_counter() - t0)
        del self.step_times_s[:-200]
        self.last = cmd
        twist = Twist()
        twist.linear.x = cmd.speed_mps
        twist.angular.z = cmd.yaw_rate_rps
        if self.cfg.use_stamped:
            out = TwistStamped()
            out.header.stamp = self.get_clock().now().to_msg()
            out.header.frame_id = 'base_link'
            out.twist = twist
            self._pub.publish(out)
        else:
            self._pub.publish(twist)

    def warn(self, counters: dict[str, int]) -> bool:
        """Whether the counters alone make the status a warning (cores may add theirs)."""
        return False

    def extra_values(self) -> dict[str, Any]:
        return {}

    def _collect(self) -> list[tuple[str, int, str, dict[str, Any]]]:
        c = self.core.counters
        sit = self.core.situation.value if self.core.situation else 'starting'
        level = DiagnosticsPublisher.OK
        blind = self.core.blind
        if sit in ('emergency_stop', 'stopped', 'vision_lost') or blind or self.warn(c):
            level = DiagnosticsPublisher.WARN
        message = sit
        if blind:
            message += f'; sonar stale or silent: speed capped at {self.cfg.blind_speed_mps:g} m/s'
        times = sorted(self.step_times_s)
        values: dict[str, Any] = {
            'situation': sit,
            'sonar_blind': blind,
            'transitions': self.core.transitions,
            **c,
        }
        if times:
            values['step_time_median_us'] = round(times[len(times) // 2] * 1e6, 1)
        if self.last is not None:
            values['speed_mps'] = round(self.last.speed_mps, 3)
            values['yaw_rate_rps'] = round(self.last.yaw_rate_rps, 3)
        values.update(self.extra_values())
        return [(self.diagnostics_name, level, message, values)]


def chord_pose(msg: PolygonStamped) -> PoseStamped | None:
    """The line through the first and last point of ``msg`` as a line/pose: position the foot of
    the perpendicular from base_link, yaw its direction (None for fewer than two distinct
    points; a NaN reaches the core, which counts and drops it)."""
    pts = msg.polygon.points
    if len(pts) < 2:
        return None
    x0, y0, x1, y1 = pts[0].x, pts[0].y, pts[-1].x, pts[-1].y
    length = math.hypot(x1 - x0, y1 - y0)
    if not length > 1e-6:
        return None
    dx, dy = (x1 - x0) / length, (y1 - y0) / length
    dist = -x0 * dy + y0 * dx  # near . n, n = (-dy, dx)
    out = PoseStamped()
    out.header = msg.header
    out.pose.position.x, out.pose.position.y = -dist * dy, dist * dx
    q = out.pose.orientation
    q.x, q.y, q.z, q.w = yaw_quaternion(math.atan2(dy, dx))
    return out
