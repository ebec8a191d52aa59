"""Foundation figures: the simulator's real-time factor with galil_servo in the loop over TCP
(in process, 1 kHz servo, 50 Hz odometry), raw physics speed, the DMC command round trip, and how
far the cart runs from 1.5 m/s after each fault before it stands."""

from __future__ import annotations

import os
import socket
import statistics
import sys
import time
from collections.abc import Iterator
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(p) for p in (ROOT / 'ros2_ws' / 'src').iterdir()]
os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 100))
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'

from figures import Figure  # noqa: E402
from geometry_msgs.msg import TwistStamped  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

from agv_common.testing import ros_graph  # noqa: E402
from agv_motion.galil_servo_node import GalilServoNode  # noqa: E402
from agv_motion.servo import GalilServo, ServoConfig  # noqa: E402
from agv_sim.cart_sim_node import CartSimNode  # noqa: E402
from agv_sim.sim import SimConfig, Simulation  # noqa: E402
from agv_sim.world import world_from_dict  # noqa: E402

SIM_S = 60.0


def _rtf(pace: float, lockstep: bool = False) -> tuple[float, float, int]:
    with ros_graph() as g:
        rtf = [Parameter('real_time_factor', value=pace)]
        if lockstep:
            rtf.append(Parameter('lockstep_topics', value=['odom nav_msgs/msg/Odometry 0.02']))
        sim = g.add(CartSimNode(context=g.context, parameter_overrides=rtf))
        st = [Parameter('use_sim_time', value=True)]
        url = Parameter('servo.url', value=f'socket://127.0.0.1:{sim.port}')
        servo = g.add(GalilServoNode(context=g.context, parameter_overrides=[url, *st]))
        probe = g.node('probe', parameter_overrides=st)
        pub = probe.create_publisher(TwistStamped, 'cmd_vel', 10)
        cmd = TwistStamped()
        cmd.twist.linear.x, cmd.twist.angular.z = 1.0, 0.1
        probe.create_timer(0.05, lambda: pub.publish(cmd))
        odom = []
        probe.create_subscription(type(servo.odom_pub.msg_type()), 'odom', odom.append, 10)
        g.spin_until(lambda: servo.servo.connected and sim.sim.time_s > 1.0, 30.0)
        t0, s0, n0 = time.perf_counter(), sim.sim.time_s, len(odom)
        g.spin_until(lambda: sim.sim.time_s >= s0 + SIM_S, 600.0)
        wall = time.perf_counter() - t0
        sim_s = sim.sim.time_s - s0
        return sim_s / wall, (len(odom) - n0) / sim_s, sim.sim.controller.commands


def _physics() -> float:
    sim = Simulation(SimConfig(), world_from_dict({'line': {'points': [[0, 0], [1, 0]]}}))
    t0 = time.perf_counter()
    sim.advance(10.0)
    wall = time.perf_counter() - t0
    sim.close()
    return 10.0 / wall


def _round_trip(n: int = 2000) -> list[float]:
    """TP AB round trips over loopback TCP to a simulation stepping in its own loop."""
    import threading

    sim = Simulation(SimConfig(), world_from_dict({'line': {'points': [[0, 0], [1, 0]]}}))
    stop = threading.Event()

    def serve() -> None:
        while not stop.is_set():
            sim.step()

    th = threading.Thread(target=serve, daemon=True)
    th.start()
    sock = socket.create_connection(('127.0.0.1', sim.server.port))
    sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        sock.sendall(b'TP AB\r')
        buf = b''
        while not buf.endswith(b':'):
            buf += sock.recv(256)
        times.append(time.perf_counter() - t0)
    stop.set()
    th.join()
    sock.close()
    sim.close()
    return times


def _stop_distance(fault: str, v: float = 1.5) -> float:
    """Metres from the last command that reached the controller to where the cart stands.

    The driver core talks to the simulated Galil over its real TCP port, ticking at 50 Hz and
    commanding at 20 Hz of sim time; after 4 s at ``v`` the fault begins: ``cmd_timeout`` (the
    commands stop), ``driver_killed`` (no tick, no command, no ST: the socket just closes),
    ``blackholed`` (the controller hears nothing more), ``zero_twist`` (the controller's stop).
    """
    sim = Simulation(SimConfig(), world_from_dict({'line': {'points': [[0, 0], [60, 0]]}}))
    servo = GalilServo(ServoConfig(url=f'socket://127.0.0.1:{sim.server.port}'))
    x_last = 0.0
    try:
        for k in range(1000):
            t = sim.time_s
            faulted = k >= 200
            if faulted and fault == 'blackholed':
                sim.server.stalled = True
            if faulted and fault == 'driver_killed' and servo.client is not None:
                servo.client.transport.close()
                servo.client = None
            alive = not (faulted and fault == 'driver_killed')
            if alive and (k % 5 in (0, 3) or k == 200) and not (faulted and fault == 'cmd_timeout'):
                servo.command(0.0 if faulted and fault == 'zero_twist' else v, 0.0, t)
                if not faulted or (fault == 'zero_twist' and k == 200):
                    x_last = sim.state.x  # the zero twist's distance counts from its first
            if alive:
                servo.tick(t)
            sim.advance(0.02)
            if faulted and abs(sim.state.v) < 1e-3:
                return sim.state.x - x_last
        return float('inf')
    finally:
        servo.close(sim.time_s)
        sim.close()


def run() -> Iterator[Figure]:
    # Free-running, the simulator outruns the driver's sim-time timer (it skips clock steps);
    # paced at 25x the driver keeps up on an idle host; in lockstep it answers every step.
    for label, pace, lock in (
        ('free', 0.0, False),
        ('paced25', 25.0, False),
        ('lockstep', 0.0, True),
    ):
        rtf, odom_hz, _ = _rtf(pace, lock)
        yield Figure(f'motion.{label}.rtf_in_process_galil_tcp', rtf, 'x')
        yield Figure(f'motion.{label}.rtf_target_ratio', rtf / 20.0, 'x of 20x target')
        yield Figure(f'motion.{label}.odom_rate_sim', odom_hz, 'Hz')
    yield Figure('motion.physics_rtf_no_ros', _physics(), 'x')
    for fault in ('cmd_timeout', 'driver_killed', 'blackholed', 'zero_twist'):
        yield Figure(f'motion.stop_{fault}_from_1.5mps', _stop_distance(fault), 'm')
    rt = sorted(_round_trip())
    yield Figure('motion.dmc_round_trip_p50', statistics.median(rt) * 1e6, 'us')
    yield Figure('motion.dmc_round_trip_p99', rt[int(0.99 * len(rt))] * 1e6, 'us')
