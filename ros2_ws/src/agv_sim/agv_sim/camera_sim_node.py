"""``camera_sim``: renders camera/image_raw from sim/ground_truth at ``rate_hz`` of sim time.

The ground-truth pose (base_link in odom) is extrapolated with its twist to each frame's stamp, so
a frame shows the world at the instant it is stamped. The pose used is the newest one stamped
before that instant: under lockstep the ground truth of the frame's own instant may or may not have
arrived when the timer fires, and a frame must not depend on which. Parameters are the fields of
``agv_sim.camera.CameraConfig``; ``world`` empty means the package's straight.world.yaml.
"""

from __future__ import annotations

import math
import sys
from collections import Counter, deque
from pathlib import Path
from typing import Any

import numpy as np
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from rclpy.qos_overriding_options import QoSOverridingOptions
from rclpy.time import Time
from sensor_msgs.msg import Image

from agv_common.ros import DiagnosticsPublisher, declare_config, node_main
from agv_common.share import share_path
from agv_common.stamps import stamp_ns
from agv_common.transforms import rotation_matrix
from agv_sim.camera import CameraConfig, CameraRenderer, Pose3D
from agv_sim.world import load_world

__all__ = ['CameraSimNode', 'extrapolate', 'main']

MAX_EXTRAPOLATION_S = 0.25  # beyond this the ground truth is stale: hold it instead [s]


def _default_world() -> Path:
    return share_path('agv_sim', 'config', 'straight.world.yaml')


def extrapolate(odom: Odometry, dt_s: float) -> Pose3D:
    """The Odometry pose moved on by its twist (base_link frame) for ``dt_s`` seconds."""
    p, q = odom.pose.pose.position, odom.pose.pose.orientation
    rot = rotation_matrix(q.x, q.y, q.z, q.w)
    v, w = odom.twist.twist.linear, odom.twist.twist.angular.z
    dt = min(max(dt_s, -MAX_EXTRAPOLATION_S), MAX_EXTRAPOLATION_S)
    dyaw = w * dt
    c, s = math.cos(dyaw / 2.0), math.sin(dyaw / 2.0)  # midpoint heading for the translation
    v_mid = rot @ np.array([c * v.x - s * v.y, s * v.x + c * v.y, v.z])
    cz, sz = math.cos(dyaw), math.sin(dyaw)
    turn = np.array([[cz, -sz, 0.0], [sz, cz, 0.0], [0.0, 0.0, 1.0]])
    return Pose3D(np.array([p.x, p.y, p.z]) + v_mid * dt, turn @ rot)


def _finite(odom: Odometry) -> bool:
    p, q = odom.pose.pose.position, odom.pose.pose.orientation
    t = odom.twist.twist
    vals = (p.x, p.y, p.z, q.x, q.y, q.z, q.w, t.linear.x, t.linear.y, t.linear.z, t.angular.z)
    return all(math.isfinite(v) for v in vals)


class CameraSimNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__('camera_sim', **kwargs)
        self.cfg = declare_config(self, CameraConfig)
        world_path = self.cfg.world or str(_default_world())
        self.renderer = CameraRenderer(self.cfg, load_world(world_path))
        self.truths: deque[tuple[int, Odometry]] = deque(maxlen=8)  # (stamp ns, message)
        self.counts: Counter[str] = Counter()
        self.pub = self.create_publisher(  # sensor data; qos_overrides.* may make it reliable
            Image,
            'camera/image_raw',
            qos_profile_sensor_data,
            qos_overriding_options=QoSOverridingOptions.with_default_policies(),
        )
        self.sub = self.create_subscription(Odometry, 'sim/ground_truth', self._on_truth, 10)
        self._last_frame_ns = -1
        self.timer = self.create_timer(1.0 / self.cfg.rate_hz, self._on_timer)
        self.diagnostics = DiagnosticsPublisher(self, self._collect, 1.0)
        self.get_logger().info(
            f'world {world_path}, {self.cfg.width_px}x{self.cfg.height_px} '
            f'{self.cfg.encoding} at {self.cfg.rate_hz} Hz'
        )

    def _on_truth(self, msg: Odometry) -> None:
        if not _finite(msg):
            self.counts['truth_nan'] += 1
            return
        self.truths.append((stamp_ns(msg.header.stamp), msg))

    def _truth_before(self, now_ns: int) -> Odometry | None:
        return next((m for t, m in reversed(self.truths) if t < now_ns), None)

    def _on_timer(self) -> None:
        now = self.get_clock().now()
        truth = self._truth_before(now.nanoseconds)
        if truth is None:
            self.counts['no_truth'] += 1
            return
        if now.nanoseconds == self._last_frame_ns:
            # A sim-time timer catching up after a /clock jump fires again at the same instant;
            # a camera exposes one frame per instant (a burst would overflow sensor queues).
            self.counts['same_instant'] += 1
            return
        self._last_frame_ns = now.nanoseconds
        dt = (now - Time.from_msg(truth.header.stamp, clock_type=now.clock_type)).nanoseconds
        pose = extrapolate(truth, dt * 1e-9)
        img = self.renderer.render(pose, now.nanoseconds * 1e-9)
        msg = Image()
        msg.header.stamp = now.to_msg()
        msg.header.frame_id = 'camera_optical_link'
        msg.height, msg.width = img.shape[:2]
        msg.encoding = self.cfg.encoding
        msg.step = msg.width * (3 if img.ndim == 3 else 1)
        msg.data.frombytes(img)  # the buffer itself: tobytes() would copy 300 kB first
        self.pub.publish(msg)
        self.counts['frames'] += 1

    def _collect(self) -> list[tuple[str, int, str, dict[str, Any]]]:
        values = dict(self.counts)
        if not self.truths:
            return [('camera', DiagnosticsPublisher.STALE, 'waiting for sim/ground_truth', values)]
        return [('camera', DiagnosticsPublisher.OK, 'rendering', values)]


def main(args: list[str] | None = None) -> None:
    sys.exit(node_main(CameraSimNode, args))


if __name__ == '__main__':
    main()
