"""Vision figures: tracker frames/s (the default three windows, 640x480, one core, with odometry
as the node has it), the outdoor scenes of agv_sim.outdoor scored over five drives each (share of
frames tracked, wrong poses, worst errors), renderer frames/s and milliseconds per frame (with
sensor noise, on a straight and a curved line), and the image-to-line/pose latency through DDS in
one process (p50, p99)."""

from __future__ import annotations

import math
import os
import sys
import time
from collections.abc import Iterator
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
for pkg in ('agv_common', 'agv_sim', 'agv_vision'):
    src = str(ROOT / 'ros2_ws' / 'src' / pkg)
    if src not in sys.path:
        sys.path.append(src)  # running from the source tree; an installed workspace wins

import cv2  # noqa: E402
import numpy as np  # noqa: E402
from figures import Figure  # noqa: E402

from agv_sim import outdoor  # noqa: E402
from agv_sim.camera import CameraConfig, CameraRenderer, Pose3D  # noqa: E402
from agv_sim.world import load_world  # noqa: E402
from agv_vision.calibration import load_calibration  # noqa: E402
from agv_vision.line_tracker_node import default_calibration_path  # noqa: E402
from agv_vision.tracker import LineTracker, Motion, TrackerConfig  # noqa: E402

WORLD = ROOT / 'ros2_ws' / 'src' / 'agv_sim' / 'config' / 'straight.world.yaml'


def _frames(renderer: CameraRenderer, n: int) -> list[np.ndarray]:
    return [
        renderer.render(Pose3D.planar(5.0 + 0.07 * k, 0.02 * k - 0.08, math.radians(k - 4)))
        for k in range(n)
    ]


def _tracker_fps() -> float:
    """Frames/s of the tracker core over a drive on a 5 m curve, odometry between frames (its
    memory and prediction at work); the best of five passes, so a busy core shows less."""
    cal = load_calibration(default_calibration_path())
    drive = list(outdoor.frames(outdoor.CASES['curve_r5_weave'], 0))
    tracker = LineTracker(TrackerConfig(), cal, (640, 480))
    best = 0.0
    for _ in range(6):  # the first pass compiles and warms up
        tracker.reset()
        t0 = time.perf_counter()
        for img, f in drive:
            tracker.process(img, Motion(*f.motion))
        best = max(best, len(drive) / (time.perf_counter() - t0))
    return best


def _outdoor() -> Iterator[Figure]:
    cal = load_calibration(default_calibration_path())
    for name, case in outdoor.CASES.items():
        scores = [
            outdoor.evaluate(case, lambda: LineTracker(TrackerConfig(), cal, (640, 480)), seed)
            for seed in range(5)
        ]
        frames = sum(s.frames for s in scores)
        tracked = sum(s.tracked for s in scores)
        yield Figure(f'vision.outdoor.{name}.tracked', tracked / frames, 'fraction')
        yield Figure(f'vision.outdoor.{name}.wrong', sum(s.wrong for s in scores), 'poses')
        worst_d = max(s.max_distance_err_m for s in scores)
        yield Figure(f'vision.outdoor.{name}.max_distance_error', worst_d * 100, 'cm')
        worst_a = max(s.max_angle_err_deg for s in scores)
        yield Figure(f'vision.outdoor.{name}.max_angle_error', worst_a, 'deg')
        if case.curvature_1pm:
            worst_k = max(s.max_curvature_err for s in scores)
            yield Figure(f'vision.outdoor.{name}.max_curvature_error', worst_k * 100, '%')


def _render_ms(renderer: CameraRenderer, n: int = 300) -> np.ndarray:
    """Wall time of each of ``n`` frames [ms], the cart driving along x."""
    out = np.empty(n)
    for k in range(n):
        t0 = time.perf_counter()
        renderer.render(Pose3D.planar(0.5 + 0.02 * k, 0.0, 0.0), k / 30.0)
        out[k] = (time.perf_counter() - t0) * 1e3
    return out


def _latency_s(frames: list[np.ndarray], n: int = 300) -> np.ndarray:
    """Wall time from publishing camera/image_raw to receiving line/pose, per frame."""
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    import rclpy
    from geometry_msgs.msg import PoseStamped
    from rclpy.context import Context
    from rclpy.node import Node
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import Image

    from agv_common.ros import make_executor
    from agv_vision.line_tracker_node import LineTrackerNode

    ctx = Context()
    rclpy.init(context=ctx, domain_id=int(os.environ.get('ROS_DOMAIN_ID', 1 + os.getpid() % 100)))
    executor = make_executor(ctx)
    tracker = LineTrackerNode(context=ctx)
    probe = Node('bench_probe', context=ctx)
    executor.add_node(tracker)
    executor.add_node(probe)
    pub = probe.create_publisher(Image, 'camera/image_raw', qos_profile_sensor_data)
    got: dict[int, float] = {}
    probe.create_subscription(
        PoseStamped,
        'line/pose',
        lambda m: got.setdefault(m.header.stamp.nanosec, time.perf_counter()),
        10,
    )
    msgs = []
    for f in frames:
        m = Image()
        m.height, m.width, m.encoding, m.step = 480, 640, 'mono8', 640
        m.data.frombytes(f.tobytes())
        msgs.append(m)
    sent: dict[int, float] = {}
    try:
        deadline = time.monotonic() + 10.0
        while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.01)
        for k in range(n):
            j = k % (2 * len(msgs) - 2)  # back and forth: the line moves smoothly, no jumps
            m = msgs[j if j < len(msgs) else 2 * len(msgs) - 2 - j]
            m.header.stamp.sec, m.header.stamp.nanosec = 1, k + 1
            sent[k + 1] = time.perf_counter()
            pub.publish(m)
            deadline = time.monotonic() + 0.25
            while k + 1 not in got and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.005)
    finally:
        executor.remove_node(tracker)
        executor.remove_node(probe)
        tracker.destroy_node()
        probe.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown(context=ctx)
    return np.array([got[k] - sent[k] for k in sent if k in got])


def run() -> Iterator[Figure]:
    threads = cv2.getNumThreads()
    cv2.setNumThreads(1)  # per core
    try:
        renderer = CameraRenderer(CameraConfig(), load_world(WORLD))
        frames = _frames(renderer, 8)
        yield Figure('vision.tracker_fps_three_windows_640x480', _tracker_fps(), 'frames/s')
        yield from _outdoor()
        ms = _render_ms(renderer)
        yield Figure('vision.renderer_fps_640x480', 1e3 / ms.mean(), 'frames/s')
        yield Figure('vision.render_640x480_noise_median', float(np.median(ms)), 'ms/frame')
        curved = ROOT / 'ros2_ws' / 'src' / 'agv_eval' / 'config' / 'courses' / 'curved.yaml'
        ms = _render_ms(CameraRenderer(CameraConfig(), load_world(curved)))
        yield Figure('vision.render_640x480_noise_curved_median', float(np.median(ms)), 'ms/frame')
        lat = _latency_s(frames)
        yield Figure('vision.image_to_pose_latency_p50', float(np.percentile(lat, 50)) * 1e3, 'ms')
        yield Figure('vision.image_to_pose_latency_p99', float(np.percentile(lat, 99)) * 1e3, 'ms')
        yield Figure('vision.image_to_pose_delivered', len(lat) / 300.0, 'fraction')
    finally:
        cv2.setNumThreads(threads)


if __name__ == '__main__':
    for fig in run():
        print(f'{fig.name}: {fig.value:.6g} {fig.unit}')
