"""``sonar_sim``: the six-transducer microcontroller on sim time, serving its serial byte stream.

Subscribes ``sim/ground_truth`` (the pose of base_link in odom) and, on each sample, advances
``agv_sim.sonar_mcu.SonarMcu`` to the sample's stamp: every firing since the last sample takes the
pose extrapolated with the twist to its firing time, and each frame whose transmission has ended by
then is written to loopback TCP (and a pty). Driven by the ground truth rather than a wall-clock
timer, the byte stream depends only on sim time, so a run is reproducible whatever the host's
speed; frames leave in bursts at the ground-truth rate (50 Hz), within 20 ms of a real device.
The chosen port and pty are logged and readable as the parameters ``bound_port`` and ``pty_path``.
Only ``fault_stall`` may change at run time (fault injection for tests).
"""

from __future__ import annotations

import math
import sys
from typing import Any

from nav_msgs.msg import Odometry
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from agv_common.ros import DiagnosticsPublisher, accept_live_changes, declare_config, node_main
from agv_common.stamps import stamp_s
from agv_common.transforms import Pose2D, yaw_of
from agv_sim.sonar_mcu import SonarMcu, SonarSimConfig, StreamServer, extrapolate
from agv_sim.world import load_world

__all__ = ['SonarSimNode', 'main']

_POLL_S = 0.01  # steady-clock period of accepting and dropping clients [s]


class SonarSimNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__('sonar_sim', **kwargs)
        self.cfg = declare_config(self, SonarSimConfig)
        world = load_world(self.cfg.world) if self.cfg.world else None
        self.mcu = SonarMcu(self.cfg, world)
        self.server = StreamServer(self.cfg.port, self.cfg.pty)
        ro = ParameterDescriptor(read_only=True)
        self.declare_parameter('bound_port', self.server.port, ro)
        self.declare_parameter('pty_path', self.server.pty_path, ro)
        accept_live_changes(self, lambda: self.cfg, self._reconfigure)
        self._truth: tuple[float, Pose2D, float, float] | None = None  # stamp, pose, v, omega
        self.create_subscription(Odometry, 'sim/ground_truth', self._on_truth, 10)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._timer = self.create_timer(_POLL_S, self.server.poll, clock=steady)
        self._diag = DiagnosticsPublisher(self, self._collect, 1.0)
        where = f'127.0.0.1:{self.server.port}'
        if self.server.pty_path:
            where += f' and {self.server.pty_path}'
        self.get_logger().info(f'serving sonar frames on {where}')

    def _reconfigure(self, cfg: SonarSimConfig) -> None:
        self.cfg = cfg  # the one live parameter: fault_stall, a stalled link on demand

    def _on_truth(self, msg: Odometry) -> None:
        p = msg.pose.pose
        values = (p.position.x, p.position.y, msg.twist.twist.linear.x, msg.twist.twist.angular.z)
        if not all(math.isfinite(v) for v in values):
            self.mcu.counters['nan_ground_truth'] += 1
            return
        stamp = stamp_s(msg.header.stamp)
        pose = Pose2D(p.position.x, p.position.y, yaw_of(p.orientation))
        self._truth = (stamp, pose, values[2], values[3])
        self._advance(stamp)

    def _pose_at(self, t_s: float) -> Pose2D | None:
        if self._truth is None:
            return None
        stamp, pose, v, w = self._truth
        dt = t_s - stamp
        if abs(dt) > self.cfg.max_extrapolation_s:
            return None
        return extrapolate(pose, v, w, dt)

    def _advance(self, now_s: float) -> None:
        data = self.mcu.advance(now_s, self._pose_at)
        if self.cfg.fault_stall:
            self.mcu.counters['stalled_bytes'] += len(data)
            return
        self.server.send(data)

    def _collect(self) -> list[tuple[str, int, str, dict[str, Any]]]:
        values = {'port': self.server.port, 'clients': self.server.n_clients}
        values.update(self.mcu.counters)
        values.update(self.server.counters)
        stall = self.cfg.fault_stall
        level = DiagnosticsPublisher.WARN if stall else DiagnosticsPublisher.OK
        return [('stream', level, 'stalled (fault)' if stall else 'serving', values)]

    def destroy_node(self) -> None:
        self.server.close()
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    sys.exit(node_main(SonarSimNode, args))
