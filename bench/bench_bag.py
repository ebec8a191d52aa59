"""Bag figures: recording throughput with no drops, raw writer throughput, replay timing error.

Recording: one process, one executor; a feeder publishes 640x480 mono8 images at 30 Hz, six
sonar ranges at 10 Hz each, line/pose at 30 Hz and cmd_vel at 20 Hz for ``RECORD_S`` wall
seconds into the real ``recorder`` node (MCAP), once on an idle machine and once with both cores
kept busy by two other processes. Drops are what was published minus what was written; the
queue's own drops are those the recorder counted. The raw figure writes the same images straight
through ``BagWriter``. Replay: the real ``player`` plays a 30 Hz Twist bag; the error is each
arrival's steady time minus its planned time (recorded offset, plus the median lag of all
arrivals as the schedule's origin).
"""

from __future__ import annotations

import os
import statistics
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

from figures import Figure

_SRC = Path(__file__).resolve().parent.parent / 'ros2_ws' / 'src'
for _pkg in ('agv_common', 'agv_bag'):
    if str(_SRC / _pkg) not in sys.path:
        sys.path.append(str(_SRC / _pkg))

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 100))

import rclpy  # noqa: E402
from geometry_msgs.msg import PoseStamped, Twist  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import qos_profile_sensor_data  # noqa: E402
from sensor_msgs.msg import Image, Range  # noqa: E402

from agv_bag.bagfile import BagWriter  # noqa: E402
from agv_bag.player_node import PlayerNode  # noqa: E402
from agv_bag.recorder import DEFAULT_TOPICS, SONAR_NAMES  # noqa: E402
from agv_bag.recorder_node import RecorderNode  # noqa: E402
from agv_bag.serde import encode  # noqa: E402
from agv_common.ros import make_executor  # noqa: E402

RECORD_S = 4.0
REPLAY_N = 60
W, H = 640, 480


def _image() -> Image:
    img = Image()
    img.width, img.height, img.encoding, img.step = W, H, 'mono8', W
    img.data = bytes(range(256)) * (W * H // 256)
    return img


class _Feeder(Node):
    def __init__(self, context: Context) -> None:
        super().__init__('feeder', context=context)
        self.sent = 0
        self.img = _image()
        self.cam = self.create_publisher(Image, 'camera/image_raw', qos_profile_sensor_data)
        self.pose = self.create_publisher(PoseStamped, 'line/pose', 10)
        self.cmd = self.create_publisher(Twist, 'cmd_vel', 10)
        self.sonar = [
            self.create_publisher(Range, f'sonar/{n}', qos_profile_sensor_data) for n in SONAR_NAMES
        ]
        self.running = False
        self.create_timer(1 / 30, self._frame)
        self.create_timer(1 / 20, self._cmd)
        self.create_timer(1 / 10, self._ranges)

    def _frame(self) -> None:
        if self.running:
            self.img.header.stamp = self.get_clock().now().to_msg()
            self.cam.publish(self.img)
            self.pose.publish(PoseStamped())
            self.sent += 2

    def _cmd(self) -> None:
        if self.running:
            self.cmd.publish(Twist())
            self.sent += 1

    def _ranges(self) -> None:
        if self.running:
            for p in self.sonar:
                p.publish(Range())
            self.sent += len(self.sonar)


def _spin_until(ex: object, pred: object, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while not pred():  # type: ignore[operator]
        if time.monotonic() > deadline:
            return False
        ex.spin_once(timeout_sec=0.005)  # type: ignore[attr-defined]
    return True


def _recording(tmp: Path, loaded: bool = False) -> Iterator[Figure]:
    """With ``loaded``, two processes keep both cores busy while it records (a field laptop
    running the stack, a build, a viewer): what the issue saw drop 9 images in one stall."""
    import subprocess

    burners = (
        [subprocess.Popen([sys.executable, '-c', 'while True: pass']) for _ in range(2)]
        if loaded
        else []
    )
    name = 'record_loaded' if loaded else 'record'
    try:
        yield from _record(tmp / name, name)
    finally:
        for b in burners:
            b.kill()
            b.wait()


def _record(out: Path, name: str) -> Iterator[Figure]:
    ctx = Context()
    rclpy.init(context=ctx, domain_id=int(os.environ['ROS_DOMAIN_ID']))
    ex = make_executor(ctx, 'events')
    try:
        topics = [t for t in DEFAULT_TOPICS if t not in ('odom', 'sim/ground_truth')]
        rec = RecorderNode(
            context=ctx,
            parameter_overrides=[
                Parameter('output', value=str(out)),
                Parameter('topics', value=topics),
            ],
        )
        feed = _Feeder(ctx)
        for n in (rec, feed):
            ex.add_node(n)
        _spin_until(ex, lambda: feed.cam.get_subscription_count() > 0, 10.0)
        _spin_until(ex, lambda: False, 0.5)  # let discovery settle both ways
        feed.running = True
        t0 = time.monotonic()
        _spin_until(ex, lambda: time.monotonic() - t0 > RECORD_S, RECORD_S + 1)
        feed.running = False
        _spin_until(ex, lambda: sum(rec.received.values()) >= feed.sent, 2.0)
        elapsed = time.monotonic() - t0
        rec.close()  # drains the writer queue
        written = sum(rec.writer.counts.values())
        mbytes = rec.writer.bytes_written / 1e6
        yield Figure(f'bag.{name}_msgs_per_s', round(written / elapsed, 1), 'msg/s')
        yield Figure(f'bag.{name}_mb_per_s', round(mbytes / elapsed, 2), 'MB/s')
        images = rec.writer.counts.get('/camera/image_raw', 0)
        yield Figure(f'bag.{name}_images', images, 'msgs')
        yield Figure(f'bag.{name}_dropped', feed.sent - written, 'msgs')
        yield Figure(f'bag.{name}_queue_dropped', sum(rec.writer.dropped.values()), 'msgs')
        yield Figure(f'bag.{name}_queue_high_water', rec.writer.high_water, 'msgs')
        for n in (rec, feed):
            ex.remove_node(n)
            n.destroy_node()
    finally:
        ex.shutdown()
        rclpy.try_shutdown(context=ctx)


def _raw_writer(tmp: Path) -> Iterator[Figure]:
    data = encode(_image())
    w = BagWriter(tmp / 'raw')
    w.add_topic('camera/image_raw', 'sensor_msgs/msg/Image')
    t0 = time.perf_counter()
    for i in range(300):
        w.write('camera/image_raw', i * 33_333_333, data)
    w.close()
    dt = time.perf_counter() - t0
    yield Figure('bag.writer_images_per_s', round(300 / dt, 1), 'msg/s')
    yield Figure('bag.writer_mb_per_s', round(300 * len(data) / 1e6 / dt, 1), 'MB/s')


def _replay(tmp: Path) -> Iterator[Figure]:
    bag = tmp / 'twist'
    w = BagWriter(bag)
    w.add_topic('cmd_vel', 'geometry_msgs/msg/Twist')
    period_ns = 33_333_333
    for i in range(REPLAY_N):
        t = Twist()
        t.linear.x = float(i)
        w.write('cmd_vel', 10**9 + i * period_ns, encode(t))
    w.close()
    ctx = Context()
    rclpy.init(context=ctx, domain_id=int(os.environ['ROS_DOMAIN_ID']))
    ex = make_executor(ctx, 'events')
    try:
        probe = Node('probe', context=ctx)
        got: list[tuple[int, float]] = []
        probe.create_subscription(
            Twist, 'cmd_vel', lambda m: got.append((time.monotonic_ns(), m.linear.x)), 10
        )
        player = PlayerNode(
            context=ctx,
            parameter_overrides=[
                Parameter('bag', value=str(bag)),
                Parameter('wait_for_subscribers', value=True),
                Parameter('publish_clock', value=False),
            ],
        )
        for n in (probe, player):
            ex.add_node(n)
        _spin_until(ex, lambda: len(got) >= REPLAY_N, 20.0)
        lags_ns = [t - round(v) * period_ns for t, v in got]  # arrival minus plan
        offset_ns = statistics.median(lags_ns)  # the schedule's origin as received
        errs_ms = sorted(abs(lag - offset_ns) / 1e6 for lag in lags_ns)
        yield Figure('bag.replay_error_median', round(statistics.median(errs_ms), 3), 'ms')
        p95 = errs_ms[int(0.95 * (len(errs_ms) - 1))]
        yield Figure('bag.replay_error_p95', round(p95, 3), 'ms')
        yield Figure('bag.replay_received', len(got), 'msgs')
        for n in (probe, player):
            ex.remove_node(n)
            n.destroy_node()
    finally:
        ex.shutdown()
        rclpy.try_shutdown(context=ctx)


def run() -> Iterator[Figure]:
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        yield from _recording(tmp)
        yield from _recording(tmp, loaded=True)
        yield from _raw_writer(tmp)
        yield from _replay(tmp)
