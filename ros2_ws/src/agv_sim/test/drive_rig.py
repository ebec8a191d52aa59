"""The cart and its driver in one process, for the drive and fault tests: cart_sim in lockstep on
the driver's odometry, galil_servo talking DMC to it over TCP, and a probe publishing cmd_vel."""

from __future__ import annotations

import math

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.parameter import Parameter

from agv_common.testing import Graph
from agv_motion.galil_servo_node import GalilServoNode
from agv_sim.cart_sim_node import CartSimNode

SIM_TIME = [Parameter('use_sim_time', value=True)]


class Rig:
    def __init__(self, g: Graph, **servo: object) -> None:
        self.g = g
        # Lockstep on the driver's odometry: every 20 ms step waits for its TP/TV poll, so the
        # run is the same however loaded the host is.
        lock = Parameter('lockstep_topics', value=['odom nav_msgs/msg/Odometry 0.02'])
        wait = Parameter('lockstep_timeout_s', value=0.3)
        self.sim = g.add(CartSimNode(context=g.context, parameter_overrides=[lock, wait]))
        url = f'socket://127.0.0.1:{self.sim.port}'
        overrides = [Parameter('servo.url', value=url), *SIM_TIME]
        overrides += [Parameter(f'servo.{k}', value=v) for k, v in servo.items()]
        self.servo = g.add(GalilServoNode(context=g.context, parameter_overrides=overrides))
        self.probe = g.node('probe', parameter_overrides=SIM_TIME)
        self.pub = self.probe.create_publisher(TwistStamped, 'cmd_vel', 10)
        self.truth: Odometry | None = None
        self.history: list[Odometry] = []
        self.odom: Odometry | None = None
        self.odom_count = 0
        self.diag: list[DiagnosticArray] = []
        self.probe.create_subscription(Odometry, 'sim/ground_truth', self._truth, 10)
        self.probe.create_subscription(Odometry, 'odom', self._odom, 10)
        self.probe.create_subscription(DiagnosticArray, '/diagnostics', self.diag.append, 10)
        self.cmd: Twist | None = None
        self.probe.create_timer(0.1, self._send)

    def _truth(self, m: Odometry) -> None:
        self.truth = m
        self.history.append(m)

    def truth_at(self, m: Odometry) -> Odometry:
        """The ground truth nearest in stamp to ``m`` (odometry is stamped when TP was asked)."""

        def t(x: Odometry) -> float:
            return x.header.stamp.sec + x.header.stamp.nanosec * 1e-9

        return min(self.history, key=lambda h: abs(t(h) - t(m)))

    def _odom(self, m: Odometry) -> None:
        self.odom = m
        self.odom_count += 1

    def _send(self) -> None:
        if self.cmd is not None:  # galil_servo's default cmd_vel type
            msg = TwistStamped(twist=self.cmd)
            msg.header.stamp = self.probe.get_clock().now().to_msg()
            msg.header.frame_id = 'base_link'
            self.pub.publish(msg)

    def sim_time(self) -> float:
        return self.sim.sim.time_s

    def drive(self, v: float | None, w: float, seconds: float) -> None:
        self.cmd = None if v is None else Twist()
        if self.cmd is not None:
            self.cmd.linear.x, self.cmd.angular.z = v, w
        end = self.sim_time() + seconds
        assert self.g.spin_until(lambda: self.sim_time() >= end, timeout_s=60.0)

    def pose(self, m: Odometry | None) -> tuple[float, float, float]:
        assert m is not None
        p = m.pose.pose
        return p.position.x, p.position.y, 2.0 * math.atan2(p.orientation.z, p.orientation.w)
