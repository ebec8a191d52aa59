"""In process: camera_sim renders for line_tracker, whose line/pose matches the ground truth."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PolygonStamped, PoseStamped, PoseWithCovarianceStamped
from nav_msgs.msg import Odometry
from nav_msgs.msg import Path as PathMsg
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Image

from agv_common.errors import ConfigError
from agv_common.testing import ros_graph
from agv_common.transforms import wrap_angle
from agv_sim.camera import CameraConfig, CameraRenderer, Pose3D
from agv_sim.camera_sim_node import CameraSimNode
from agv_sim.world import load_world
from agv_vision.line_tracker_node import LineTrackerNode

SIM_TIME = [Parameter('use_sim_time', value=True)]
ROOT = Path(__file__).resolve().parents[4]
WORLD = load_world(ROOT / 'ros2_ws/src/agv_sim/config/straight.world.yaml')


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


def _yaw(p: PoseStamped) -> float:
    q = p.pose.orientation
    return 2.0 * math.atan2(q.z, q.w)


def test_sim_camera_into_line_tracker_gives_the_ground_truth_line() -> None:
    with ros_graph() as g:
        bgr = [*SIM_TIME, Parameter('encoding', value='bgr8')]
        cam = g.add(CameraSimNode(context=g.context, parameter_overrides=bgr))
        trk = g.add(LineTrackerNode(context=g.context, parameter_overrides=SIM_TIME))
        probe = g.node('probe')
        clock_pub = probe.create_publisher(Clock, '/clock', 10)
        truth_pub = probe.create_publisher(Odometry, 'sim/ground_truth', 10)
        poses: list[PoseStamped] = []
        points: list[PolygonStamped] = []
        images: dict[tuple[int, int], Image] = {}
        probe.create_subscription(PoseStamped, 'line/pose', poses.append, 10)
        probe.create_subscription(PolygonStamped, 'line/points', points.append, 10)
        covs: list[PoseWithCovarianceStamped] = []
        paths: list[PathMsg] = []
        probe.create_subscription(
            PoseWithCovarianceStamped, 'line/pose_with_covariance', covs.append, 10
        )
        probe.create_subscription(PathMsg, 'line/path', paths.append, 10)
        probe.create_subscription(
            Image,
            'camera/image_raw',
            lambda m: images.update({(m.header.stamp.sec, m.header.stamp.nanosec): m}),
            qos_profile_sensor_data,
        )
        x0, y, yaw, v = 5.0, -0.25, math.radians(6.0), 0.5  # driving along, line to the left
        state = {'t_ns': 10**9}

        truth_pub.publish(_odom(10**9, math.nan, 0.0, 0.0, 0.0))  # counted and ignored
        assert g.spin_until(lambda: cam.counts['truth_nan'] == 1, 10.0)

        def step() -> bool:
            t = state['t_ns']
            state['t_ns'] = t + 20_000_000  # 20 ms of sim time per step, like cart_sim
            clock_pub.publish(_clock(t))
            dx = v * (t - 10**9) * 1e-9
            truth_pub.publish(_odom(t, x0 + dx * math.cos(yaw), y + dx * math.sin(yaw), yaw, v))
            return len(poses) >= 5

        ok = g.spin_until(step, timeout_s=30.0)
        assert ok, (cam.counts, trk.counts, len(images), state)
        for p in poses:
            stamp = (p.header.stamp.sec, p.header.stamp.nanosec)
            assert stamp in images  # line/pose carries its image's stamp
            assert p.header.frame_id == 'base_link'
            t = stamp[0] + stamp[1] * 1e-9 - 1.0
            px, py = x0 + v * t * math.cos(yaw), y + v * t * math.sin(yaw)
            dist, heading, _ = WORLD.line.project([[px, py]])
            d_true, a_true = -float(dist[0]), wrap_angle(float(heading[0]) - yaw)
            a = _yaw(p)
            d = p.pose.position.y / math.cos(a)  # position is the foot of the perpendicular
            assert d == pytest.approx(d_true, abs=0.03)
            assert a == pytest.approx(a_true, abs=math.radians(2.0))
        assert len(points[-1].polygon.points) == 3  # one ground point per window
        assert covs and paths
        c, pose = covs[-1].pose.covariance, covs[-1].pose.pose
        assert any(p.header == covs[-1].header and p.pose == pose for p in poses)
        # No odometry here, so each frame stands alone: centimetres and a degree or two.
        assert 0.0 < c[0] < 1e-3 and 0.0 < c[35] < 1e-2
        assert c[14] == c[21] == c[28] == 1e6  # z, roll, pitch: not measured
        path = paths[-1]
        assert path.header.frame_id == 'base_link' and len(path.poses) >= 9  # every 0.25 m
        first = path.poses[0].pose.position
        assert (first.x, first.y) == pytest.approx((pose.position.x, pose.position.y))
        far = path.poses[-1].pose.position
        assert far.x > 2.0  # the fitted line reaches the far window
        assert all(m.encoding == 'bgr8' for m in images.values())


def _image(img: np.ndarray, encoding: str = 'mono8', step: int | None = None) -> Image:
    m = Image()
    m.header.frame_id = 'camera_optical_link'
    m.height, m.width = img.shape[:2]
    m.encoding = encoding
    m.step = step if step is not None else m.width * (img.shape[2] if img.ndim == 3 else 1)
    m.data.frombytes(img.tobytes())
    return m


def test_bad_frames_are_dropped_and_counted_and_loss_is_diagnosed() -> None:
    with ros_graph() as g:
        debug = [Parameter('publish_debug_image', value=True)]
        tracker = g.add(LineTrackerNode(context=g.context, parameter_overrides=debug))
        probe = g.node('probe')
        pub = probe.create_publisher(Image, 'camera/image_raw', qos_profile_sensor_data)
        poses: list[PoseStamped] = []
        diags: list[DiagnosticArray] = []
        probe.create_subscription(PoseStamped, 'line/pose', poses.append, 10)
        points: list[PolygonStamped] = []  # every frame is answered here, a lockstep's cue
        probe.create_subscription(PolygonStamped, 'line/points', points.append, 10)
        probe.create_subscription(DiagnosticArray, '/diagnostics', diags.append, 10)
        debug_images: list[Image] = []
        probe.create_subscription(
            Image, 'line/debug_image', debug_images.append, qos_profile_sensor_data
        )
        assert g.spin_until(lambda: pub.get_subscription_count() > 0, 10.0)
        good = CameraRenderer(CameraConfig(), WORLD).render(Pose3D.planar(5.0, 0.1, 0.0))
        bad = [
            _image(good, encoding='yuv422'),
            _image(good, step=100),
            _image(good[:240, :320]),  # not the calibrated size
            _image(np.zeros((0, 0), np.uint8)),
        ]
        for m in bad:
            pub.publish(m)
        assert g.spin_until(lambda: tracker.counts['dropped'] == len(bad), 10.0)
        assert 'empty image' in tracker.last_drop  # the last bad frame's reason
        pub.publish(_image(np.full((480, 640), 5, np.uint8)))  # a blank frame: loss
        assert g.spin_until(lambda: tracker.counts['lost'] == 1, 10.0)
        assert not poses
        # Dropped and lost frames are answered with no points, stamped as their image.
        assert g.spin_until(lambda: len(points) == len(bad) + 1, 5.0)
        assert all(not m.polygon.points and m.header.frame_id == 'base_link' for m in points)
        (status,) = tracker._collect()
        assert status[1] == tracker.diagnostics.WARN
        assert 'lost' in status[2]
        pub.publish(_image(good))
        pub.publish(_image(good))
        assert g.spin_until(lambda: len(poses) >= 1, 10.0)
        assert g.spin_until(lambda: len(points[-1].polygon.points) == 3, 5.0)
        assert g.spin_until(lambda: len(debug_images) >= 2, 5.0)
        assert debug_images[-1].encoding == 'bgr8'
        assert g.spin_until(lambda: any(d.status for d in diags), 5.0)
        assert tracker.counts['dropped'] == len(bad)


def test_a_missing_or_broken_calibration_stops_the_node_at_start_up(tmp_path) -> None:
    broken = tmp_path / 'cal.yaml'
    broken.write_text('model: affine\nmatrix: [[1, 0, .nan, 0], [0, 1, 0, 0]]\n')
    with ros_graph() as g:
        for path, match in ((tmp_path / 'none.yaml', 'cannot read'), (broken, 'NaN')):
            over = [Parameter('calibration_file', value=str(path))]
            with pytest.raises(ConfigError, match=match):
                LineTrackerNode(context=g.context, parameter_overrides=over)
        rows = [Parameter('window_rows_px', value=[300, 700])]
        with pytest.raises(ConfigError, match='outside the image rows'):
            LineTrackerNode(context=g.context, parameter_overrides=rows)
        with pytest.raises(ConfigError, match='cannot read world file'):
            CameraSimNode(
                context=g.context,
                parameter_overrides=[Parameter('world', value=str(tmp_path / 'no.world.yaml'))],
            )


def test_detection_thresholds_change_live_and_the_window_layout_is_read_only() -> None:
    with ros_graph() as g:
        trk = g.add(LineTrackerNode(context=g.context, parameter_overrides=SIM_TIME))
        assert trk.tracker is not None
        ok = trk.set_parameters([Parameter('min_contrast', value=20.0)])[0]
        assert ok.successful and trk.tracker.cfg.min_contrast == 20.0
        fixed = trk.set_parameters([Parameter('window_width_px', value=200)])[0]
        assert not fixed.successful and 'read-only' in fixed.reason
        bad = trk.set_parameters([Parameter('contrast_fraction', value=2.0)])[0]
        assert not bad.successful and 'out of range' in bad.reason
        assert trk.tracker.cfg.contrast_fraction == 0.25 and trk.cfg.window_width_px == 160
