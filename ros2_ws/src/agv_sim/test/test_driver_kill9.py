"""kill -9 of a real galil_servo process at 1.5 m/s: the controller-side watchdog, not the dead
driver, stops the wheels, within 1 m of the last command that reached the controller."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest
import rclpy
from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node


def _node(module: str, *params: str) -> subprocess.Popen[bytes]:
    code = f'from {module} import main; main()'
    args = [x for p in params for x in ('-p', p)]
    env = {**os.environ, 'PYTHONPATH': os.pathsep.join(sys.path)}
    return subprocess.Popen(
        [sys.executable, '-c', code, '--ros-args', *args],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )


@pytest.mark.slow
def test_kill_9_of_the_driver_process_is_stopped_by_the_controller_watchdog(tmp_path: Path) -> None:
    port_file = tmp_path / 'galil.port'
    sim = _node('agv_sim.cart_sim_node', 'real_time_factor:=1.0', f'port_file:={port_file}')
    servo = None
    ctx = Context()
    rclpy.init(context=ctx)
    try:
        deadline = time.monotonic() + 30.0
        while not (port_file.is_file() and port_file.read_text().strip()):
            assert time.monotonic() < deadline and sim.poll() is None, 'cart_sim did not start'
            time.sleep(0.05)
        port = int(port_file.read_text())
        servo = _node('agv_motion.galil_servo_node', f'servo.url:=socket://127.0.0.1:{port}')
        node = Node('probe', context=ctx)
        truth: list[tuple[float, float, float]] = []  # (wall, x, v)
        node.create_subscription(
            Odometry,
            'sim/ground_truth',
            lambda m: truth.append(
                (time.monotonic(), m.pose.pose.position.x, m.twist.twist.linear.x)
            ),
            50,
        )
        pub = node.create_publisher(TwistStamped, 'cmd_vel', 10)  # galil_servo.yaml's type
        cmd = TwistStamped()
        cmd.header.frame_id = 'base_link'
        cmd.twist.linear.x = 1.5
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)

        def spin_until(pred: Callable[[], bool], timeout_s: float, publish: bool) -> bool:
            end = time.monotonic() + timeout_s
            next_pub = 0.0
            while not pred():
                if time.monotonic() > end:
                    return False
                if publish and time.monotonic() >= next_pub:
                    pub.publish(cmd)
                    next_pub = time.monotonic() + 0.05
                ex.spin_once(timeout_sec=0.01)
            return True

        assert spin_until(lambda: bool(truth) and truth[-1][2] > 1.48, 60.0, publish=True)
        servo.send_signal(signal.SIGKILL)  # no ST, no close: the socket just goes
        servo.wait()
        x_kill = truth[-1][1]
        assert spin_until(lambda: abs(truth[-1][2]) < 1e-3, 10.0, publish=False)
        stopped = truth[-1]
        # The last command reached the controller at most one 50 ms publication before the kill.
        assert stopped[1] - x_kill < 1.0 - 1.5 * 0.05
        ex.shutdown()
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
        for p in (servo, sim):
            if p is not None and p.poll() is None:
                p.send_signal(signal.SIGINT)
                try:
                    p.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    p.kill()
