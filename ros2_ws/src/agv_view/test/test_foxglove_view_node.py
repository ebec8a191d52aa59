"""The view node in process: one message on each input topic, a WebSocket client as Foxglove's app
connects, the advertised channels checked, and one message of each channel decoded."""

from __future__ import annotations

import dataclasses
import json
import math
import struct
import time
from collections.abc import Iterator
from pathlib import Path as FilePath
from typing import Any

import cv2
import numpy as np
import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from fgdecode import decode_payload
from geometry_msgs.msg import Point32, PolygonStamped, PoseStamped, TwistStamped
from nav_msgs.msg import Odometry, Path
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import Image, JointState, Range
from websockets.sync.client import ClientConnection, connect

from agv_common.config import params_file_view
from agv_common.errors import ConfigError
from agv_common.testing import Graph, ros_graph
from agv_description.cart import default_description
from agv_eval.course import find_course, load_course
from agv_sonar.layout import NAMES
from agv_view.config import ViewConfig
from agv_view.foxglove_view_node import FoxgloveViewNode
from agv_view.layout import CHANNELS
from agv_view.plots import CLASSES

R = default_description().wheel_radius_m  # the wheel speeds are joint_states x radius

SUBPROTOCOL = (
    'foxglove.sdk.v1'  # foxglove-sdk's server; the older servers spoke foxglove.websocket.v1
)
TIMEOUT_S = 30.0
OFFSET_M = 0.25  # the cart is put this far left of the line


def _stamp(msg: Any, ns: int) -> None:
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)


def _inputs(now_ns: int) -> dict[str, tuple[type, Any, Any]]:
    """topic -> (type, message, QoS) of one message on every topic the view listens to."""
    course = load_course(find_course('curved'))
    line = course.world.line
    p0, p1 = line.points[0], line.points[1]
    yaw = math.atan2(p1[1] - p0[1], p1[0] - p0[0])
    out: dict[str, tuple[type, Any, Any]] = {}

    def odom(frame: str, dx: float) -> Odometry:
        m = Odometry()
        _stamp(m, now_ns)
        m.header.frame_id, m.child_frame_id = frame, 'base_link'
        m.pose.pose.position.x = float(p0[0]) - OFFSET_M * math.sin(yaw) + dx
        m.pose.pose.position.y = float(p0[1]) + OFFSET_M * math.cos(yaw)
        m.pose.pose.orientation.z, m.pose.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
        return m

    out['sim/ground_truth'] = (Odometry, odom('odom', 0.0), 10)
    out['odom'] = (Odometry, odom('odom', 0.01), 10)
    pts = PolygonStamped()
    _stamp(pts, now_ns)
    pts.header.frame_id = 'base_link'
    pts.polygon.points = [Point32(x=x, y=0.05 * x, z=0.0) for x in (1.27, 1.73, 2.41)]
    out['line/points'] = (PolygonStamped, pts, 10)
    path = Path()
    _stamp(path, now_ns)
    path.header.frame_id = 'base_link'
    for x in np.arange(0.0, 2.5, 0.25):
        ps = PoseStamped()
        ps.header = path.header
        ps.pose.position.x, ps.pose.position.y = float(x), 0.05 * float(x)
        path.poses.append(ps)
    out['line/path'] = (Path, path, 10)
    pose = PoseStamped()
    _stamp(pose, now_ns)
    pose.header.frame_id = 'base_link'
    pose.pose.position.y = -OFFSET_M
    pose.pose.orientation.w = 1.0
    out['line/pose'] = (PoseStamped, pose, 10)
    for i, name in enumerate(NAMES):
        r = Range()
        _stamp(r, now_ns)
        r.header.frame_id = f'sonar_{name}_link'
        r.radiation_type = Range.ULTRASOUND
        r.range = math.inf if i == 0 else 1.0 + i
        out[f'sonar/{name}'] = (Range, r, qos_profile_sensor_data)
    for topic, enc, ch in (('camera/image_raw', 'mono8', 1), ('line/debug_image', 'bgr8', 3)):
        img = Image()
        _stamp(img, now_ns)
        img.header.frame_id = 'camera_optical_link'
        img.height, img.width, img.encoding, img.step = 48, 64, enc, 64 * ch
        img.data = bytes(np.full((48, 64 * ch), 128, np.uint8))
        out[topic] = (Image, img, qos_profile_sensor_data)
    js = JointState()
    _stamp(js, now_ns)
    js.name = ['left_wheel_joint', 'right_wheel_joint']
    js.position, js.velocity = [0.0, 0.0], [4.0, 5.0]
    out['joint_states'] = (JointState, js, 10)
    diag = DiagnosticArray()
    _stamp(diag, now_ns)
    diag.status = [
        DiagnosticStatus(name='galil_servo: link', values=[KeyValue(key='situation', value='x')]),
        DiagnosticStatus(
            name='fuzzy_controller: supervisor',
            values=[
                KeyValue(key='situation', value='sharp_curve'),
                KeyValue(key='membership_obstacle', value='0.0'),
                KeyValue(key='membership_curve', value='0.7'),
            ],
        ),
    ]
    out['/diagnostics'] = (DiagnosticArray, diag, 10)
    tw = TwistStamped()
    tw.twist.linear.x, tw.twist.angular.z = 1.2, -0.3
    out['cmd_vel'] = (TwistStamped, tw, 10)
    return out


def _cart_complete(scene: Any) -> bool:
    """A cart scene drawn after every sonar reading and the tracker's points came in (the scene
    timer may fire before the view has heard them)."""
    by_id = {e.id: e for e in scene.entities}
    heard = [by_id[f'sonar/{n}'].texts[0].text.endswith(' m') for n in NAMES[1:]]
    return len(by_id['tracker'].spheres) == 3 and all(heard)


# Channels whose first messages may predate the inputs: the first message that shows them all.
COMPLETE = {
    '/scene/cart': _cart_complete,
    '/tf': lambda m: any(t.child_frame_id == 'base_link' for t in m.transforms),
}


def _recv(ws: ClientConnection, timeout_s: float) -> str | bytes | None:
    try:
        return ws.recv(timeout=timeout_s)
    except TimeoutError:
        return None


@pytest.fixture
def graph() -> Iterator[Graph]:
    with ros_graph() as g:
        yield g


def test_a_websocket_client_sees_every_channel_and_decodes_one_message_of_each(
    graph: Graph,
) -> None:
    view = graph.add(
        FoxgloveViewNode(
            context=graph.context,
            parameter_overrides=[
                Parameter('port', value=0),
                Parameter('course', value='curved'),
                Parameter('scene_period_s', value=0.05),
                Parameter('course_period_s', value=0.2),
            ],
        )
    )
    assert view.port > 0 and view.url == f'ws://127.0.0.1:{view.port}'
    probe = graph.node('probe')
    now_ns = probe.get_clock().now().nanoseconds
    inputs = _inputs(now_ns)
    pubs = {t: probe.create_publisher(typ, t, qos) for t, (typ, _, qos) in inputs.items()}
    assert graph.spin_until(
        lambda: all(p.get_subscription_count() > 0 for p in pubs.values()), TIMEOUT_S
    ), 'the view did not subscribe to every input topic'

    with connect(view.url, subprotocols=[SUBPROTOCOL], max_size=None) as ws:
        assert ws.subprotocol == SUBPROTOCOL
        info = json.loads(ws.recv(timeout=TIMEOUT_S))
        assert info['op'] == 'serverInfo' and info['name'] == 'agv_view'
        channels: dict[str, dict[str, Any]] = {}
        deadline = time.monotonic() + TIMEOUT_S
        while set(channels) != set(CHANNELS):
            assert time.monotonic() < deadline, f'advertised only {sorted(channels)}'
            frame = _recv(ws, 0.5)
            if isinstance(frame, str) and json.loads(frame)['op'] == 'advertise':
                channels |= {c['topic']: c for c in json.loads(frame)['channels']}
        for topic, schema_name in CHANNELS.items():
            c = channels[topic]
            assert c['schemaName'] == schema_name, topic
            if topic.startswith('/plot/'):
                assert (c['encoding'], c['schemaEncoding']) == ('json', 'jsonschema'), topic
                assert json.loads(c['schema'])['type'] == 'object'
            else:
                assert (c['encoding'], c['schemaEncoding']) == ('protobuf', 'protobuf'), topic
        by_sub = {i: channels[t] for i, t in enumerate(sorted(channels), start=1)}
        ws.send(
            json.dumps(
                {
                    'op': 'subscribe',
                    'subscriptions': [{'id': i, 'channelId': c['id']} for i, c in by_sub.items()],
                }
            )
        )
        # The server forwards only what is logged after the subscription: publish now, and again
        # every half second for what has not come through (best-effort sensor topics).
        got: dict[str, Any] = {}
        deadline = time.monotonic() + TIMEOUT_S
        next_publish = 0.0
        while set(got) != set(CHANNELS):
            assert time.monotonic() < deadline, f'no message on {sorted(set(CHANNELS) - set(got))}'
            if time.monotonic() >= next_publish:
                for topic, (_, msg, _) in inputs.items():
                    pubs[topic].publish(msg)
                next_publish = time.monotonic() + 0.5
            graph.executor.spin_once(timeout_sec=0.01)
            while (frame := _recv(ws, 0.0)) is not None:
                if not isinstance(frame, bytes) or frame[0] != 1:  # 1: messageData
                    continue
                sub_id, log_time = struct.unpack_from('<IQ', frame, 1)
                c = by_sub[sub_id]
                if c['topic'] in got:
                    continue
                msg = decode_payload(
                    c['encoding'], c['schemaName'], c.get('schema', ''), frame[13:]
                )
                if COMPLETE.get(c['topic'], lambda _: True)(msg):
                    got[c['topic']] = msg
                assert log_time >= 0

    _check_messages(got)


def _check_messages(got: dict[str, Any]) -> None:
    tf = {(t.parent_frame_id, t.child_frame_id): t for t in got['/tf'].transforms}
    truth = load_course(find_course('curved')).world.line.points[0]
    base = tf['odom', 'base_link'].translation
    assert math.hypot(base.x - truth[0], base.y - truth[1]) == pytest.approx(OFFSET_M, abs=0.02)
    assert {f'sonar_{n}_link' for n in NAMES} | {'camera_optical_link'} <= {c for _, c in tf}
    course = {e.id: e for e in got['/scene/course'].entities}
    assert set(course) == {'course/line', 'course/lane', 'course/obstacles'}
    assert len(course['course/line'].lines[0].points) > 100
    cart = {e.id: e for e in got['/scene/cart'].entities}
    assert {'cart/footprint', 'tracker', *(f'sonar/{n}' for n in NAMES)} <= set(cart)
    assert len(cart['tracker'].spheres) == 3 and cart['tracker'].frame_id == 'base_link'
    lengths = [cart[f'sonar/{n}'].cylinders[0].size.z for n in NAMES]
    assert lengths == pytest.approx([10.7, 2.0, 3.0, 4.0, 5.0, 6.0])  # no echo: the full cone
    assert cart['sonar/left_front'].texts[0].text == 'left_front: 2.00 m'
    assert got['/pose/ground_truth'].frame_id == 'odom'
    assert got['/pose/odom'].frame_id == 'odom'
    for topic, shape in (('/camera/image', (48, 64)), ('/camera/debug_image', (48, 64, 3))):
        img = got[topic]
        assert img.format == 'jpeg' and img.frame_id == 'camera_optical_link'
        decoded = cv2.imdecode(np.frombuffer(img.data, np.uint8), cv2.IMREAD_UNCHANGED)
        assert decoded.shape == shape
    assert len(got['/camera/windows'].points) == 3  # one box per window ground point
    cal = got['/camera/calibration']
    assert (cal.width, cal.height, cal.frame_id) == (64, 48, 'camera_optical_link')
    assert cal.K[0] == pytest.approx(500.0)
    errors = got['/plot/errors']
    assert errors['cross_track_m'] == pytest.approx(OFFSET_M, abs=0.02)
    assert abs(errors['heading_error_deg']) < 2.0
    wheels = got['/plot/wheels']
    assert (wheels['left_mps'], wheels['right_mps']) == pytest.approx((4.0 * R, 5.0 * R))
    sup = got['/plot/supervisor']
    assert sup['situation'] == 'sharp_curve'
    assert sup['class_index'] == CLASSES.index('sharp_curve')
    assert sup['membership_line'] == pytest.approx(0.3)
    assert got['/plot/cmd_vel']['linear_mps'] == pytest.approx(1.2)
    assert got['/plot/line']['distance_m'] == pytest.approx(-OFFSET_M)
    assert set(got['/plot/sonar']) >= {'t_s'}


@pytest.mark.parametrize(
    ('name', 'value', 'match'),
    [
        ('course', 'no_such_course', "no course 'no_such_course'"),
        ('image_format', 'png', "'image_format' must be 'jpeg' or 'raw'"),
        ('sonar_names', ['only_one'], 'same length'),
    ],
)
def test_a_bad_parameter_stops_the_view_with_a_config_error(
    graph: Graph, name: str, value: Any, match: str
) -> None:
    with pytest.raises(ConfigError, match=match):
        FoxgloveViewNode(
            context=graph.context,
            parameter_overrides=[Parameter('port', value=0), Parameter(name, value=value)],
        )


def test_the_shipped_params_file_loads_and_matches_the_defaults(graph: Graph) -> None:
    params_file = FilePath(__file__).resolve().parents[1] / 'config' / 'foxglove_view.yaml'
    doc = yaml.safe_load(params_file.read_text(encoding='utf-8'))
    assert doc['foxglove_view']['ros__parameters'] == params_file_view(ViewConfig())
    view = graph.add(
        FoxgloveViewNode(
            context=graph.context,
            cli_args=['--ros-args', '--params-file', str(params_file)],
            parameter_overrides=[Parameter('port', value=0)],
        )
    )
    assert view.cfg == dataclasses.replace(ViewConfig(), port=0)
    assert view.course is None and view.port > 0
