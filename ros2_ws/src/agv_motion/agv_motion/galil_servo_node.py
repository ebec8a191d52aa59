"""`galil_servo`: cmd_vel in, Galil DMC commands out, encoder odometry back.

Wiring only: parameters into ``ServoConfig``, ``cmd_vel`` into ``GalilServo.command``, a timer at
``feedback_rate_hz`` into ``GalilServo.tick``, feedback out as ``odom`` and ``joint_states``.

A command goes to the controller when it arrives, unless it is stamped at the node's own instant
(in integer nanoseconds), or less than a tick after it: then it waits for the next tick, which
sends it before that tick's queries. In a lockstep simulation a command of the tick's own instant
may arrive before or after the tick, and when the wheels get it must not depend on which. On
hardware a command is stamped before it arrives and goes out at once; only a sender whose clock
runs up to a tick ahead of the driver's has its commands held, for at most one feedback period. A
plain Twist has no stamp to judge by: it goes out at once (so runs across processes agree less
closely with it). A non-finite command is never held: the servo counts and drops it.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field
from typing import Any

from geometry_msgs.msg import TransformStamped, Twist
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.time import Time
from sensor_msgs.msg import JointState
from tf2_msgs.msg import TFMessage

from agv_common.cmd_vel import subscribe_cmd_vel
from agv_common.config import param
from agv_common.ros import DiagnosticsPublisher, declare_config, node_main
from agv_common.transforms import yaw_quaternion
from agv_motion.servo import Feedback, GalilServo, ServoConfig

__all__ = ['GalilServoNode', 'NodeConfig', 'main']


@dataclass(frozen=True)
class NodeConfig:
    use_stamped: bool = param(True, 'cmd_vel is geometry_msgs/TwistStamped; false: Twist')
    odom_frame: str = param('odom', 'Odometry frame (REP-105)')
    base_frame: str = param('base_link', 'Robot frame (REP-105)')
    left_joint: str = param('left_wheel_joint', 'JointState name of axis A')
    right_joint: str = param('right_wheel_joint', 'JointState name of axis B')
    publish_tf: bool = param(True, 'also odom_frame -> base_frame on /tf (REP-105)')
    servo: ServoConfig = field(default_factory=ServoConfig)


class GalilServoNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__('galil_servo', **kwargs)
        self.cfg = declare_config(self, NodeConfig)
        logger = self.get_logger()
        self.servo = GalilServo(self.cfg.servo, log=lambda m: logger.warning(m))
        # Connect and ask for the first feedback before the outputs exist: a lockstep simulator
        # starts once the odom publisher is seen and then waits for the odometry of its first step.
        self.servo.tick(self._now())
        self._held: tuple[float, float, int] | None = None  # (v, w, stamp ns) for the next tick
        subscribe_cmd_vel(self, self.cfg.use_stamped, self._on_cmd)
        self.odom_pub = self.create_publisher(Odometry, 'odom', 10)
        self.joint_pub = self.create_publisher(JointState, 'joint_states', 10)
        self.tf_pub = self.create_publisher(TFMessage, '/tf', 100) if self.cfg.publish_tf else None
        self._period_ns = round(1e9 / self.cfg.servo.feedback_rate_hz)
        self.timer = self.create_timer(self._period_ns * 1e-9, self._tick)
        self.diag = DiagnosticsPublisher(self, self._diagnostics, hardware_id=self.cfg.servo.url)

    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def _now(self) -> float:
        return self._now_ns() * 1e-9

    def _on_cmd(self, msg: Twist, stamp_ns: int | None) -> None:
        now_ns = self._now_ns()
        v, w = msg.linear.x, msg.angular.z
        finite = math.isfinite(v) and math.isfinite(w)  # the servo counts and drops the rest
        held = self._held
        if finite and stamp_ns is not None:
            if now_ns <= stamp_ns < now_ns + self._period_ns:  # for the next tick
                if held is None or stamp_ns >= held[2]:
                    self._held = (v, w, stamp_ns)
                return
            if held is not None and stamp_ns >= held[2]:
                self._held = None  # superseded
        self.servo.command(v, w, now_ns * 1e-9)

    def _tick(self) -> None:
        now_ns = self._now_ns()
        now = now_ns * 1e-9
        held = self._held
        if held is not None and held[2] < now_ns:
            self._held = None
            self.servo.command(held[0], held[1], now)
        elif held is not None and held[2] > now_ns + self._period_ns:
            self._held = None  # the clock went back (a restarted simulation): stale
        fb = self.servo.tick(now)
        if fb is not None:
            self._publish(fb)

    def _publish(self, fb: Feedback) -> None:
        stamp = Time(nanoseconds=round(fb.stamp_s * 1e9)).to_msg()
        odom = Odometry()
        odom.header.stamp = stamp
        odom.header.frame_id = self.cfg.odom_frame
        odom.child_frame_id = self.cfg.base_frame
        odom.pose.pose.position.x = fb.pose.x
        odom.pose.pose.position.y = fb.pose.y
        q = odom.pose.pose.orientation
        q.x, q.y, q.z, q.w = yaw_quaternion(fb.pose.yaw)
        odom.twist.twist.linear.x = fb.v_mps
        odom.twist.twist.angular.z = fb.w_rps
        self.odom_pub.publish(odom)
        if self.tf_pub is not None:
            t = TransformStamped(header=odom.header, child_frame_id=self.cfg.base_frame)
            t.transform.translation.x, t.transform.translation.y = fb.pose.x, fb.pose.y
            t.transform.rotation = q
            self.tf_pub.publish(TFMessage(transforms=[t]))
        js = JointState()
        js.header.stamp = stamp
        js.name = [self.cfg.left_joint, self.cfg.right_joint]
        js.position = [fb.left_rad, fb.right_rad]
        js.velocity = [fb.left_rad_s, fb.right_rad_s]
        self.joint_pub.publish(js)

    def _diagnostics(self) -> list[tuple[str, int, str, dict[str, Any]]]:
        s = self.servo
        if s.connected:
            level, message = DiagnosticsPublisher.OK, f'connected to {self.cfg.servo.url}'
        else:
            level, message = DiagnosticsPublisher.ERROR, f'disconnected: {s.last_error}'
        values: dict[str, Any] = dict(s.counters)
        values['last_error'] = s.last_error
        values['odometry_reanchors'] = s.odometry.jumps  # a controller reset under the driver
        if s.client is not None:
            values['commands_sent'] = s.client.sent
            values['commands_rejected'] = s.client.rejected
        return [('galil link', level, message, values)]

    def destroy_node(self) -> None:
        self.servo.close(self._now())
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    sys.exit(node_main(lambda: GalilServoNode(), args))
