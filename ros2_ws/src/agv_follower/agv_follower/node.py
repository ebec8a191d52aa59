"""The ROS shell every line-following controller shares: the line, sonar/<name> and a timer in,
cmd_vel out, with one set of topics, QoS, ``use_stamped``, stamps and diagnostics. Controllers
differ only in the steering law they put in it, so any of them replaces another in the graph
without any other change.

The line comes as ``line_input`` says: ``chord`` (default) takes ``line/points`` and hands the core
the line through the nearest and farthest window points, as the paper's ISCAN measured it (on a
curve or before a corner that line leans into the turn), with the curvature of the circle through
three of them; ``pose`` takes ``line/pose``, the tracker's fitted line at base_link.

Inputs reach the core at the next control step, in stamp order, and only those stamped before
that step's instant (integer nanoseconds, so a stamp of the step's own instant is equal to it, not
a rounding apart): a line or range stamped at the step's own instant waits for the next one. On
hardware every input is stamped before the step that reads it, so nothing changes; in a lockstep
simulation an input of the step's own instant may or may not have arrived when the timer fires,
and the command must not depend on which (runs in process and across processes agree).
"""

from __future__ import annotations

import functools
import heapq
import itertools
import math
import time
from collections.abc import Callable
from typing import Any, Generic

from geometry_msgs.msg import PolygonStamped, PoseStamped
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import Range

from agv_common.cmd_vel import cmd_vel_message, cmd_vel_type
from agv_common.errors import ConfigError
from agv_common.ros import DiagnosticsPublisher, accept_live_changes, declare_config
from agv_common.stamps import stamp_ns
from agv_common.transforms import yaw_of
from agv_follower.follower import Cfg, Command, Follower, SteeringLaw
from agv_follower.perception import LineSample, chord_sample

__all__ = ['FollowerNode']

INBOX_LIMIT = 256  # inputs held for the next step; more (a stalled clock) drops the oldest


class FollowerNode(Node, Generic[Cfg]):
    """A steering law in the follower core, wired to topics; ``Cfg`` is the law's record."""

    diagnostics_name = 'supervisor'

    def __init__(
        self,
        name: str,
        config_cls: type[Cfg],
        make_law: Callable[[Cfg], SteeringLaw[Cfg]],
        **kwargs: Any,
    ) -> None:
        super().__init__(name, **kwargs)
        cfg = declare_config(self, config_cls)
        self.core = Follower(cfg, make_law(cfg))
        accept_live_changes(self, lambda: self.core.cfg, self.core.reconfigure)
        self.last: Command | None = None
        self.step_times_s: list[float] = []  # wall time of recent steps, for diagnostics/bench
        # (due ns, stamp ns, arrival number, hand-over to the core): inputs for the next step
        self._inbox: list[tuple[int, int, int, Callable[[], object]]] = []
        self._arrivals = itertools.count()
        self.received = 0  # inputs taken off the wire (held or handed over)
        self.inbox_dropped = 0
        self._pub = self.create_publisher(cmd_vel_type(self.cfg.use_stamped), 'cmd_vel', 10)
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
                functools.partial(self._on_range, sonar),
                qos_profile_sensor_data,
            )
        self.create_timer(1.0 / self.cfg.rate_hz, self._step)
        self._diag = DiagnosticsPublisher(self, self._collect, self.cfg.diagnostics_period_s)

    @property
    def cfg(self) -> Cfg:
        """The node's record: the core's, so a live change has one copy to reach."""
        return self.core.cfg

    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def _stamp_ns(self, header: Any) -> int:
        """The input's stamp; an unset (zero) one counts as its arrival."""
        ns = stamp_ns(header.stamp)
        return ns if ns > 0 else self._now_ns()

    def _hold(self, stamp: int, deliver: Callable[[], object]) -> None:
        """Keep an input for the first step after its stamp; one stamped at or after the node's
        instant (its own instant, or another host's clock ahead) goes with the next step."""
        self.received += 1
        if len(self._inbox) >= INBOX_LIMIT:  # steps stopped (a stalled clock): the newest count
            heapq.heappop(self._inbox)
            self.inbox_dropped += 1
        due = min(stamp, self._now_ns())
        heapq.heappush(self._inbox, (due, stamp, next(self._arrivals), deliver))

    def _deliver_before(self, now_ns: int) -> None:
        inbox = self._inbox
        while inbox and inbox[0][0] < now_ns:
            heapq.heappop(inbox)[3]()

    def _on_pose(self, msg: PoseStamped) -> None:
        p = msg.pose.position
        yaw = yaw_of(msg.pose.orientation)
        ns = self._stamp_ns(msg.header)
        sample = LineSample(p.x, p.y, yaw, math.nan, ns * 1e-9)
        self._hold(ns, functools.partial(self.core.on_line, sample))

    def _on_points(self, msg: PolygonStamped) -> None:
        pts = [(q.x, q.y) for q in msg.polygon.points]
        ns = self._stamp_ns(msg.header)
        sample = chord_sample(pts, ns * 1e-9)
        if sample is not None:  # a NaN reaches the core, which counts and drops it
            self._hold(ns, functools.partial(self.core.on_line, sample))

    def _on_range(self, name: str, msg: Range) -> None:
        ns = self._stamp_ns(msg.header)
        self._hold(ns, functools.partial(self.core.on_range, name, msg.range, ns * 1e-9))

    def _step(self) -> None:
        t0 = time.perf_counter()
        now = self._now_ns()
        self._deliver_before(now)
        cmd = self.core.step(now * 1e-9)
        self.step_times_s.append(time.perf_counter() - t0)
        del self.step_times_s[:-200]
        self.last = cmd
        stamp = self.get_clock().now().to_msg()
        self._pub.publish(
            cmd_vel_message(self.cfg.use_stamped, cmd.speed_mps, cmd.yaw_rate_rps, stamp)
        )

    def _collect(self) -> list[tuple[str, int, str, dict[str, Any]]]:
        core = self.core
        c = core.counters
        sit = core.situation.value if core.situation else 'starting'
        level = DiagnosticsPublisher.OK
        warn = any(c.get(k) for k in core.law.warn_counters)
        if sit in ('emergency_stop', 'backing_off', 'stopped', 'vision_lost') or core.blind or warn:
            level = DiagnosticsPublisher.WARN
        message = sit
        if core.blind:
            message += f'; sonar stale or silent: speed capped at {self.cfg.blind_speed_mps:g} m/s'
        times = sorted(self.step_times_s)
        m = core.memberships
        values: dict[str, Any] = {
            'situation': sit,
            'sonar_blind': core.blind,
            'transitions': core.transitions,
            'inputs_dropped': self.inbox_dropped,
            'membership_obstacle': round(m.obstacle, 3),
            'membership_curve': round(m.curve, 3),
            **c,
        }
        if times:
            values['step_time_median_us'] = round(times[len(times) // 2] * 1e6, 1)
        if self.last is not None:
            values['speed_mps'] = round(self.last.speed_mps, 3)
            values['yaw_rate_rps'] = round(self.last.yaw_rate_rps, 3)
        if core.last_steer is not None:
            values['error_m'] = round(core.last_steer.error_m, 3)
        return [(self.diagnostics_name, level, message, values)]
