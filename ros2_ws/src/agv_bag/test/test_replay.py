"""Bags recorded from the simulator replayed into line_tracker and fuzzy_controller in process.

The line tracker is a function of each image, so the real player node replays with its timing.
The fuzzy controller also depends on where its inputs fall between timer ticks, which DDS does
not order across topics; its replay steps the bag record by record (the player's own reader and
decoder), waiting for each delivery, in the same lockstep as the recording.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pytest
from geometry_msgs.msg import PoseStamped, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Image, Range

from agv_bag.bagfile import BagWriter, bag_info, read_bag
from agv_bag.player_node import PlayerNode
from agv_bag.recorder_node import RecorderNode
from agv_bag.serde import decode
from agv_common.testing import ros_graph
from agv_fuzzy.fuzzy_controller_node import FuzzyControllerNode
from agv_sim.camera_sim_node import CameraSimNode
from agv_vision.line_tracker_node import LineTrackerNode

SIM_TIME = Parameter('use_sim_time', value=True)


def _odom(t_ns: int, x: float, y: float, yaw: float, v: float) -> Odometry:
    m = Odometry()
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(t_ns, 10**9)
    m.header.frame_id, m.child_frame_id = 'odom', 'base_link'
    m.pose.pose.position.x, m.pose.pose.position.y = x, y
    m.pose.pose.orientation.z, m.pose.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
    m.twist.twist.linear.x = v
    return m


def _clock(t_ns: int) -> Clock:
    c = Clock()
    c.clock.sec, c.clock.nanosec = divmod(t_ns, 10**9)
    return c


def _stamp(m: Any) -> tuple[int, int]:
    return (m.header.stamp.sec, m.header.stamp.nanosec)


def _record_camera_run(bag: Path, frames: int = 8) -> bool:
    """camera_sim and line_tracker on sim time, the cart driving along the line, recorded.

    True when the recorder and the tracker saw the same frames (best effort may drop one on
    either side; then the bag is not the tracker's input and the caller records again).
    """
    with ros_graph() as g:
        bgr = [SIM_TIME, Parameter('rate_hz', value=10.0)]
        cam = g.add(CameraSimNode(context=g.context, parameter_overrides=bgr))
        trk = g.add(LineTrackerNode(context=g.context, parameter_overrides=[SIM_TIME]))
        rec = g.add(
            RecorderNode(
                context=g.context,
                parameter_overrides=[
                    SIM_TIME,
                    Parameter('output', value=str(bag)),
                    Parameter('topics', value=['camera/image_raw', 'line/pose']),
                    # The tracker's own depth (sensor-data QoS): Fast DDS then delivers both
                    # readers alike, so a frame one loses the other loses too. The recorder's
                    # default 1000 gets frames a depth-5 reader misses, which is its purpose
                    # but not this test's: here the bag must be exactly the tracker's input.
                    Parameter('sensor_history_depth', value=5),
                ],
            )
        )
        probe = g.node('probe')
        clock_pub = probe.create_publisher(Clock, '/clock', 10)
        truth_pub = probe.create_publisher(Odometry, 'sim/ground_truth', 10)
        assert g.spin_until(
            lambda: (
                len(rec._subs) == 2
                and all(s.get_publisher_count() > 0 for s in rec._subs.values())
                and trk.sub.get_publisher_count() > 0
            ),
            10.0,
        )
        state = {'t_ns': 10**9, 'waits': 0, 'given_up': 0}
        x0, y, yaw, v = 5.0, -0.25, math.radians(6.0), 0.5

        def step() -> bool:
            if trk.counts['tracked'] >= frames:
                return True
            behind = min(trk.counts['frames'], rec.received['camera/image_raw'])
            if cam.counts['frames'] > max(behind, state['given_up']):  # a frame in flight
                state['waits'] += 1
                if state['waits'] < 100:
                    return False
                state['given_up'] = cam.counts['frames']  # dropped (best effort): move on
            state['waits'] = 0
            t = state['t_ns']
            state['t_ns'] = t + 20_000_000
            clock_pub.publish(_clock(t))
            dx = v * (t - 10**9) * 1e-9
            truth_pub.publish(_odom(t, x0 + dx * math.cos(yaw), y + dx * math.sin(yaw), yaw, v))
            return trk.counts['tracked'] >= frames

        assert g.spin_until(step, timeout_s=40.0), (cam.counts, trk.counts, rec.received)
        same = g.spin_until(
            lambda: (
                rec.received['line/pose'] == trk.counts['tracked']
                and rec.received['camera/image_raw'] == trk.counts['frames']
            ),
            3.0,
        )
        rec.close()
        return same


def _record_camera_bag(tmp_path: Path, frames: int = 8) -> Path:
    for attempt in range(3):
        bag = tmp_path / f'camera_run{attempt}'
        if _record_camera_run(bag, frames):
            return bag
    pytest.fail('three recordings in a row lost a frame on one side')


def _lockstep_into_tracker(bag: Path) -> list[Any]:
    """Each image record into a fresh line_tracker, one at a time; a frame lost on the
    best-effort link (the tracker's frame count did not move) is sent again, which is exact
    because a frame the tracker never saw did not touch its window state."""
    with ros_graph() as g:
        trk = g.add(LineTrackerNode(context=g.context))
        probe = g.node('probe')
        pub = probe.create_publisher(Image, 'camera/image_raw', qos_profile_sensor_data)
        got: list[Any] = []
        probe.create_subscription(PoseStamped, 'line/pose', got.append, 10)
        assert g.spin_until(lambda: pub.get_subscription_count() > 0, 10.0)
        for r in read_bag(bag, ['camera/image_raw']):
            img = decode(r.data, r.msgtype)
            seen = trk.counts['frames']
            for _ in range(5):
                pub.publish(img)
                if g.spin_until(lambda: trk.counts['frames'] > seen, 1.0):  # noqa: B023
                    break
            assert trk.counts['frames'] == seen + 1
        assert g.spin_until(lambda: len(got) >= trk.counts['tracked'], 5.0)
        return got


def _play_into_tracker(bag: Path) -> tuple[PlayerNode, LineTrackerNode, list[Any]]:
    with ros_graph() as g:
        trk = g.add(LineTrackerNode(context=g.context))
        player = g.add(
            PlayerNode(
                context=g.context,
                parameter_overrides=[
                    Parameter('bag', value=str(bag)),
                    Parameter('topics', value=['camera/image_raw']),
                    Parameter('wait_for_subscribers', value=True),
                    Parameter('start_delay_s', value=0.5),
                ],
            )
        )
        poses: list[Any] = []
        g.node('probe').create_subscription(PoseStamped, 'line/pose', poses.append, 10)
        assert g.spin_until(lambda: player.finished, 30.0)
        assert g.spin_until(lambda: len(poses) >= trk.counts['tracked'], 5.0)
        return player, trk, poses


def test_camera_bag_replayed_into_line_tracker_reproduces_line_pose_exactly(
    tmp_path: Path,
) -> None:
    bag = _record_camera_bag(tmp_path)
    recorded = [decode(r.data, r.msgtype) for r in read_bag(bag, ['line/pose'])]
    assert len(recorded) >= 8
    # Field by field, in order (CDR padding bytes are undefined, so raw bytes may differ).
    assert _lockstep_into_tracker(bag) == recorded


def test_player_skips_and_reports_a_corrupt_record_and_plays_the_rest(tmp_path: Path) -> None:
    bag = _record_camera_bag(tmp_path, frames=6)
    images = list(read_bag(bag, ['camera/image_raw']))
    bad = images[len(images) // 2]
    broken = tmp_path / 'broken'
    w = BagWriter(broken)
    for t in bag_info(bag).topics:
        w.add_topic(t.name, t.msgtype, t.qos)
    for r in read_bag(bag):
        w.write(r.topic, r.t_ns, r.data[:40] if r == bad else r.data)
    w.close()
    player, trk, poses = _play_into_tracker(broken)
    assert player.counts['corrupt'] == 1
    assert player.counts['published'] == len(images) - 1
    assert (
        'camera/image_raw' in player.last_corrupt and 'does not deserialise' in player.last_corrupt
    )
    good = {_stamp(decode(r.data, r.msgtype)) for r in images if r != bad}
    assert trk.counts['frames'] > 0 and trk.counts['dropped'] == 0
    assert poses and {_stamp(p) for p in poses} <= good  # the rest played; nothing from the bad one


NAMES = list(__import__('agv_fuzzy.controller').controller.ControllerConfig().sonar_names)
TICK_NS = 25_000_000  # the harness's sim-time step; the controller runs every other one


class _Lockstep:
    """Publishes one record at a time into a fuzzy_controller and waits until it has taken it."""

    def __init__(self, g: Any, ctl: FuzzyControllerNode) -> None:
        self.g, self.ctl = g, ctl
        node = g.node('stepper')
        self.pubs: dict[str, Any] = {
            '/clock': node.create_publisher(Clock, '/clock', 10),
            'line/pose': node.create_publisher(PoseStamped, 'line/pose', 10),
            **{
                f'sonar/{n}': node.create_publisher(Range, f'sonar/{n}', qos_profile_sensor_data)
                for n in NAMES
            },
        }
        self.cmds: list[Any] = []
        node.create_subscription(TwistStamped, 'cmd_vel', lambda m: self.cmds.append(m), 10)
        assert g.spin_until(
            lambda: all(p.get_subscription_count() > 0 for p in self.pubs.values()), 10.0
        )

    def send(self, topic: str, msg: Any) -> None:
        ctl = self.ctl
        before = ctl.received
        self.pubs[topic].publish(msg)
        if topic == '/clock':
            t_ns = msg.clock.sec * 10**9 + msg.clock.nanosec
            ok = self.g.spin_until(lambda: ctl.get_clock().now().nanoseconds == t_ns, 5.0)
        else:  # held for the controller's next step (inputs of an instant wait for the next)
            ok = self.g.spin_until(lambda: ctl.received > before, 5.0)
        assert ok, topic

    def wait_cmds(self, n: int) -> None:
        assert self.g.spin_until(lambda: len(self.cmds) >= n, 5.0), (len(self.cmds), n)


def _fuzzy(g: Any) -> FuzzyControllerNode:
    pose_in = Parameter('line_input', value='pose')  # the bag holds line/pose
    return g.add(FuzzyControllerNode(context=g.context, parameter_overrides=[SIM_TIME, pose_in]))


def test_fuzzy_bag_replayed_in_lockstep_reproduces_cmd_vel_exactly(tmp_path: Path) -> None:
    bag = tmp_path / 'fuzzy_run'
    ticks = 40
    with ros_graph() as g:
        ctl = _fuzzy(g)
        topics = ['/clock', 'line/pose', *[f'sonar/{n}' for n in NAMES], 'cmd_vel']
        rec = g.add(
            RecorderNode(
                context=g.context,
                parameter_overrides=[
                    SIM_TIME,
                    Parameter('output', value=str(bag)),
                    Parameter('topics', value=topics),
                ],
            )
        )
        assert g.spin_until(lambda: len(rec._subs) == len(topics), 10.0)
        step = _Lockstep(g, ctl)
        step.send('/clock', _clock(10**9))
        for k in range(1, ticks + 1):
            t_ns = 10**9 + k * TICK_NS
            before = len(step.cmds)
            step.send('/clock', _clock(t_ns))
            if k % 2 == 0:  # a controller tick is due every 50 ms
                step.wait_cmds(before + 1)
            pose = PoseStamped()
            pose.header.stamp.sec, pose.header.stamp.nanosec = divmod(t_ns, 10**9)
            pose.header.frame_id = 'base_link'
            pose.pose.position.y = 0.3 * math.sin(k / 6.0)  # the line wanders left and right
            angle = 0.2 * math.cos(k / 5.0)
            pose.pose.orientation.z, pose.pose.orientation.w = (
                math.sin(angle / 2),
                math.cos(angle / 2),
            )
            step.send('line/pose', pose)
            for i, n in enumerate(NAMES):
                r = Range()
                r.header.stamp = pose.header.stamp
                r.radiation_type = Range.ULTRASOUND
                r.range = max(0.5, 6.0 - 0.12 * k) if i in (2, 3) else math.inf  # approaching
                step.send(f'sonar/{n}', r)
            total = sum(rec.received.values())
            assert g.spin_until(
                lambda: (
                    sum(rec.received.values()) >= total  # noqa: B023
                    and rec.received['cmd_vel'] == len(step.cmds)
                ),
                5.0,
            )
        rec.close()
        recorded_cmds = step.cmds
    stored = [decode(r.data, r.msgtype) for r in read_bag(bag, ['cmd_vel'])]
    assert stored == recorded_cmds and len(stored) >= ticks // 2 - 1
    assert (
        len({(c.twist.linear.x, c.twist.angular.z) for c in stored}) > 3
    )  # the commands change along the run

    with ros_graph() as g:
        ctl = _fuzzy(g)
        step = _Lockstep(g, ctl)
        expected = 0
        for r in read_bag(bag):
            if r.topic == '/cmd_vel':
                expected += 1
                step.wait_cmds(expected)
            else:
                step.send(r.topic.lstrip('/').replace('clock', '/clock'), decode(r.data, r.msgtype))
        assert step.cmds == stored
