"""`cart_sim`: the golf cart and its Galil controller, publishing `/clock` and ground truth.

The node is the clock of the simulated graph: it advances the physics in chunks of
``clock_period_s`` of simulated time, answering the Galil port every servo sample, and publishes
``/clock`` after each chunk. With ``real_time_factor`` 0 it runs as fast as the host allows; 1 is
real time. It keeps its own timers on the wall clock (it must not use sim time: it makes it).

In lockstep the first step waits until every participant topic, and every topic of
``lockstep_start_topics`` (the graph's other outputs), has a publisher, and every
``lockstep_start_inputs`` entry ('TOPIC NODE': what the participants read) is subscribed by that
node (at most ``lockstep_start_timeout_s``), so a graph of separate processes starts as soon as it
is connected and no first message is lost to a subscription not matched yet; and while the gate is
shut ``/clock`` is announced again every 0.1 s of wall time, so a node whose subscription matched
late still learns the time it has to answer.
"""

from __future__ import annotations

import functools
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from rclpy.time import Time
from rosgraph_msgs.msg import Clock

from agv_common.config import param
from agv_common.msgtypes import import_message
from agv_common.ros import DiagnosticsPublisher, declare_config, node_main
from agv_common.share import share_path
from agv_common.transforms import quaternion_from_rpy
from agv_sim.lockstep import LockstepGate, parse_lockstep, parse_start_inputs
from agv_sim.sim import SimConfig, Simulation
from agv_sim.world import load_world

_REANNOUNCE_S = 0.1  # wall time between repeats of /clock while the lockstep gate is shut

__all__ = ['CartSimConfig', 'CartSimNode', 'default_world', 'main']


@dataclass(frozen=True)
class CartSimConfig:
    world: str = param('', 'World YAML file; empty: the packaged straight.world.yaml')
    clock_period_s: float = param(0.02, '/clock publication period in sim time [s]', 0.001, 1.0)
    ground_truth_rate_hz: float = param(50.0, 'sim/ground_truth rate in sim time [Hz]', 1.0, 1000.0)
    real_time_factor: float = param(
        0.0, 'Sim seconds per wall second; 0: as fast as possible', 0.0, 1000.0
    )
    port_file: str = param('', 'If set, the Galil TCP port chosen is written to this file')
    lockstep_topics: list[str] = param(
        [], "Lockstep participants, 'TOPIC TYPE PERIOD_S' each; empty: free-running"
    )
    lockstep_timeout_s: float = param(
        2.0, 'Wall time a silent lockstep participant is waited for [s]', 0.001, 600.0
    )
    lockstep_start_topics: list[str] = param(
        [], 'More topics that must have a publisher before the first lockstep step'
    )
    lockstep_start_inputs: list[str] = param(
        [], "'TOPIC NODE' each: that node subscribes that topic before the first lockstep step"
    )
    lockstep_start_settle_s: float = param(
        0.0,
        'Wall time the graph must stay connected before the first step: another process may '
        'match a subscription a moment after this node sees it [s]',
        0.0,
        10.0,
    )
    lockstep_start_timeout_s: float = param(
        60.0, 'Wall time the first lockstep step waits for those publishers [s]', 0.0, 3600.0
    )
    odom_frame: str = param('odom', 'World frame of the ground truth')
    base_frame: str = param('base_link', 'Cart frame of the ground truth')
    sim: SimConfig = field(default_factory=SimConfig)


def default_world() -> Path:
    """The packaged default world file."""
    return share_path('agv_sim', 'config', 'straight.world.yaml')


class CartSimNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__('cart_sim', **kwargs)
        self.cfg = declare_config(self, CartSimConfig)
        world = load_world(self.cfg.world or default_world())
        self.sim = Simulation(self.cfg.sim, world)
        port = self.sim.server.port if self.sim.server else 0
        if self.cfg.port_file:
            Path(self.cfg.port_file).write_text(f'{port}\n')
        self.get_logger().info(f'simulated Galil listening on 127.0.0.1:{port}')
        self.clock_pub = self.create_publisher(Clock, '/clock', 10)
        self.gt_pub = self.create_publisher(Odometry, 'sim/ground_truth', 10)
        self._gt_every = max(1, round(1.0 / (self.cfg.ground_truth_rate_hz * self.sim.dt)))
        self._chunk = max(1, round(self.cfg.clock_period_s / self.sim.dt))
        self._wall0 = time.monotonic()
        self.diag = DiagnosticsPublisher(self, self._diagnostics)
        self.gate = LockstepGate(
            parse_lockstep(self.cfg.lockstep_topics), self.cfg.lockstep_timeout_s
        )
        self._start_inputs = parse_start_inputs(self.cfg.lockstep_start_inputs)
        self._started = not self.gate.topics
        self._announced = -math.inf  # wall time of the last /clock
        self._connected_since: float | None = None  # wall time the start conditions held from
        # Best effort matches any publisher; only the arrival matters, so the message stays
        # serialized (an image is not converted to Python just to be dropped).
        self._gate_subs = [
            self.create_subscription(
                import_message(t.type_name),
                t.topic,
                functools.partial(self._heard, t.topic),
                qos_profile_sensor_data,
                raw=True,
            )
            for t in self.gate.topics
        ]
        rtf = self.cfg.real_time_factor
        period = 0.0 if rtf == 0.0 else self._chunk * self.sim.dt / rtf
        if self.gate.topics and rtf == 0.0:
            period = 0.001  # lockstep steps from the callbacks; the timer only ends waits
        self.timer = self.create_timer(period, self._tick)

    @property
    def port(self) -> int:
        return self.sim.server.port if self.sim.server else 0

    def _heard(self, topic: str, _data: bytes) -> None:
        self.gate.heard(topic, self.sim.time_s)
        if self.cfg.real_time_factor == 0.0:
            self._tick()

    def _tick(self) -> None:
        rtf = self.cfg.real_time_factor
        if rtf > 0.0 and self.sim.time_s > rtf * (time.monotonic() - self._wall0):
            self.sim.answer()
            return  # ahead of the wall clock: the timer paces, this only absorbs jitter
        now = time.monotonic()
        if not self._started and not self._start(now):
            self.sim.answer()
            return
        if not self.gate.ready(self.sim.time_s, now):
            if now - self._announced >= _REANNOUNCE_S:
                self._publish_clock(now)
            return
        if self.gate.timed_out:
            self.get_logger().warning(
                f'lockstep: no answer on {self.gate.timed_out} at {self.sim.time_s:.3f} s within '
                f'{self.gate.timeout_s:g} s; stepping on without them until they are heard again',
                throttle_duration_sec=5.0,
            )
        sim = self.sim
        for _ in range(self._chunk):
            sim.step()
            if sim.steps % self._gt_every == 0:
                self._publish_ground_truth()
        self._publish_clock(now)

    def _start(self, now: float) -> bool:
        """Whether lockstep may begin: every participant's publisher is matched with this node's
        subscription (seen in the graph is not enough: a first answer sent before the match is
        lost, and the gate would wait it out), every start topic has a publisher and every start
        input its subscriber, for ``lockstep_start_settle_s``; or the wait has lasted
        ``lockstep_start_timeout_s``."""
        missing = [
            t.topic
            for t, sub in zip(self.gate.topics, self._gate_subs, strict=True)
            if sub.get_publisher_count() == 0
        ]
        missing += [t for t in self.cfg.lockstep_start_topics if self.count_publishers(t) == 0]
        for topic, node in self._start_inputs:
            if node not in {i.node_name for i in self.get_subscriptions_info_by_topic(topic)}:
                missing.append(f'{topic} {node}')
        if missing:
            self._connected_since = None
            if now - self._wall0 < self.cfg.lockstep_start_timeout_s:
                return False
            self.get_logger().warning(f'lockstep starts without (publisher or reader) {missing}')
        else:
            self._connected_since = self._connected_since or now
            if now - self._connected_since < self.cfg.lockstep_start_settle_s:
                return False
        # Nothing has happened before the first step: every participant has answered t = 0.
        for t in self.gate.topics:
            self.gate.heard(t.topic, self.sim.time_s)
        self._started = True
        self._wall0 = now  # pacing and the diagnostics' real-time factor count from here
        self._publish_clock(now)
        return True

    def _publish_clock(self, now: float) -> None:
        self.clock_pub.publish(Clock(clock=self._stamp()))
        self._announced = now

    def _stamp(self) -> Any:
        return Time(nanoseconds=round(self.sim.time_s * 1e9)).to_msg()

    def _publish_ground_truth(self) -> None:
        x, y, z, roll, pitch, yaw = self.sim.pose3d()
        msg = Odometry()
        msg.header.stamp = self._stamp()
        msg.header.frame_id = self.cfg.odom_frame
        msg.child_frame_id = self.cfg.base_frame
        p = msg.pose.pose
        p.position.x, p.position.y, p.position.z = x, y, z
        q = quaternion_from_rpy(roll, pitch, yaw)
        p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w = q
        msg.twist.twist.linear.x = self.sim.state.v
        msg.twist.twist.angular.z = self.sim.state.w
        self.gt_pub.publish(msg)

    def _diagnostics(self) -> list[tuple[str, int, str, dict[str, Any]]]:
        elapsed = time.monotonic() - self._wall0
        server = self.sim.server
        return [
            (
                'simulation',
                DiagnosticsPublisher.OK,
                f'sim time {self.sim.time_s:.2f} s',
                {
                    'real_time_factor': round(self.sim.time_s / elapsed, 2) if elapsed else 0.0,
                    'galil_port': self.port,
                    'galil_clients': server.clients if server else 0,
                    'galil_commands': self.sim.controller.commands,
                    'lockstep_waits': self.gate.waits,
                    **{f'lockstep_timeouts {k}': v for k, v in self.gate.timeouts.items()},
                },
            )
        ]

    def destroy_node(self) -> None:
        self.sim.close()
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    sys.exit(node_main(lambda: CartSimNode(), args))
