"""``foxglove_view``: the stack's topics, live or from a bag being replayed, served to Foxglove over
its WebSocket protocol (foxglove-sdk's server, on ``host:port``, ws://127.0.0.1:8765 by default).

Channels (``agv_view.layout.CHANNELS``): ``/tf`` (the frame tree, ``agv_view.frames``),
``/scene/course`` (line, lane edges, obstacles of the ``course`` parameter's course, sent again
every ``course_period_s`` for clients that join late), ``/scene/cart`` (footprint, sonar cones with
their ranges, the tracker's window ground points and fitted line, every ``scene_period_s``),
``/pose/*``, ``/camera/image`` with ``/camera/windows`` (the windows drawn over it) and
``/camera/calibration``,
``/camera/debug_image`` (the tracker's own drawing, when it publishes ``line/debug_image``) and the
JSON plots ``/plot/*``. The node only listens: it runs beside a live graph or ``scripts/replay``
(with ``use_sim_time``, messages carry the /clock time of the run). All drawing is in the rclpy-free
modules ``scene``, ``frames``, ``images`` and ``plots``.
"""

from __future__ import annotations

import functools
import json
import math
import sys
import time
from typing import Any

import foxglove
import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from foxglove.channels import (
    CameraCalibrationChannel,
    CompressedImageChannel,
    FrameTransformsChannel,
    ImageAnnotationsChannel,
    PoseInFrameChannel,
    RawImageChannel,
    SceneUpdateChannel,
)
from foxglove.messages import Pose, PoseInFrame, Quaternion, Vector3
from geometry_msgs.msg import PolygonStamped, PoseStamped, Twist
from nav_msgs.msg import Odometry, Path
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import Image, JointState, Range

from agv_common.cmd_vel import subscribe_cmd_vel
from agv_common.errors import ConfigError
from agv_common.ros import declare_config, node_main
from agv_common.stamps import stamp_ns
from agv_common.transforms import yaw_of
from agv_eval.course import find_course, load_course
from agv_eval.errors import CourseError
from agv_sim.camera import CameraConfig, PinholeCamera
from agv_view import plots
from agv_view.config import ViewConfig
from agv_view.errors import ViewError
from agv_view.frames import CAMERA_FRAME, frame_transforms, mounts
from agv_view.images import camera_calibration, image_message, window_annotations
from agv_view.layout import CHANNELS
from agv_view.scene import (
    SonarCone,
    cart_scene,
    course_geometry,
    course_scene,
    timestamp,
)

__all__ = ['FoxgloveViewNode', 'main']

TRACKER_STALE_S = 1.0  # the tracker's points are dropped from the scene after this [s of wall time]
GROUND_TRUTH_STALE_S = 1.0  # odom drives /tf when no ground truth came for this long [s of wall]


def _pose(p: Any, q: Any) -> Pose:
    return Pose(
        position=Vector3(x=p.x, y=p.y, z=p.z),
        orientation=Quaternion(x=q.x, y=q.y, z=q.z, w=q.w),
    )


class FoxgloveViewNode(Node):
    """Subscribes to the stack's topics and logs them to a Foxglove WebSocket server."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('foxglove_view', **kwargs)
        self.cfg = cfg = declare_config(self, ViewConfig)
        if cfg.image_format not in ('jpeg', 'raw'):
            msg = f"parameter 'image_format' must be 'jpeg' or 'raw', got {cfg.image_format!r}"
            raise ConfigError(msg)
        n = len(cfg.sonar_names)
        lengths = (cfg.sonar_mount_x_m, cfg.sonar_mount_y_m, cfg.sonar_mount_z_m)
        if any(len(v) != n for v in (*lengths, cfg.sonar_mount_yaw_rad)):
            msg = 'sonar_names and every sonar_mount_* list must have the same length'
            raise ConfigError(msg)
        self.course = None
        self.cross_track: plots.CrossTrack | None = None
        if cfg.course:
            try:
                self.course = load_course(find_course(cfg.course))
            except CourseError as err:
                raise ConfigError(str(err)) from None
            self.course_geo = course_geometry(self.course)
            self.cross_track = plots.CrossTrack(self.course.world.line)
        self.camera = PinholeCamera(
            CameraConfig(
                mount_x_m=cfg.camera_mount_x_m,
                mount_y_m=cfg.camera_mount_y_m,
                mount_z_m=cfg.camera_mount_z_m,
                tilt_deg=cfg.camera_tilt_deg,
                yaw_deg=cfg.camera_yaw_deg,
                focal_px=cfg.camera_focal_px,
                cx_px=cfg.camera_cx_px,
                cy_px=cfg.camera_cy_px,
            )
        )
        self.mounts = mounts(
            self.camera,
            cfg.sonar_names,
            cfg.sonar_mount_x_m,
            cfg.sonar_mount_y_m,
            cfg.sonar_mount_z_m,
            cfg.sonar_mount_yaw_rad,
        )
        self._ranges = {name: math.inf for name in cfg.sonar_names}
        self._tracker_points = np.zeros((0, 3))
        self._tracker_fit = np.zeros((0, 3))
        self._tracker_frame = 'base_link'
        self._tracker_wall = -math.inf
        self._truth_wall = -math.inf
        self._odom_seen = False
        self._image_wall: dict[str, float] = {}
        self.counters = {'images_sent': 0, 'images_dropped': 0, 'bad_images': 0}

        self.fox = foxglove.Context()
        ctx = self.fox
        image_channel = CompressedImageChannel if cfg.image_format == 'jpeg' else RawImageChannel
        self.ch: dict[str, Any] = {
            '/tf': FrameTransformsChannel('/tf', context=ctx),
            '/scene/course': SceneUpdateChannel('/scene/course', context=ctx),
            '/scene/cart': SceneUpdateChannel('/scene/cart', context=ctx),
            '/pose/ground_truth': PoseInFrameChannel('/pose/ground_truth', context=ctx),
            '/pose/odom': PoseInFrameChannel('/pose/odom', context=ctx),
            '/camera/image': image_channel('/camera/image', context=ctx),
            '/camera/windows': ImageAnnotationsChannel('/camera/windows', context=ctx),
            '/camera/calibration': CameraCalibrationChannel('/camera/calibration', context=ctx),
            '/camera/debug_image': image_channel('/camera/debug_image', context=ctx),
        }
        for topic, (name, schema) in plots.SCHEMAS.items():
            self.ch[topic] = foxglove.Channel(
                topic,
                schema=foxglove.Schema(
                    name=name, encoding='jsonschema', data=json.dumps(schema).encode()
                ),
                message_encoding='json',
                context=ctx,
            )
        if set(self.ch) != set(CHANNELS):  # the layout names every channel, and only those
            msg = f'channels {sorted(self.ch)} differ from the layout {sorted(CHANNELS)}'
            raise ConfigError(msg)
        try:
            self.server = foxglove.start_server(
                name='agv_view', host=cfg.host, port=cfg.port, context=ctx
            )
        except (RuntimeError, OSError, ValueError) as err:
            msg = f'cannot serve Foxglove on {cfg.host}:{cfg.port}: {err}'
            raise ConfigError(msg) from None
        self.port = self.server.port
        self.url = f'ws://{cfg.host}:{self.port}'
        self.get_logger().info(
            f'Foxglove WebSocket server on {self.url}'
            + (f"; course '{self.course.name}'" if self.course else '; no course')
        )

        sensor = qos_profile_sensor_data
        self.create_subscription(Odometry, 'sim/ground_truth', self._on_truth, 10)
        self.create_subscription(Odometry, 'odom', self._on_odom, 10)
        self.create_subscription(PolygonStamped, 'line/points', self._on_points, 10)
        self.create_subscription(Path, 'line/path', self._on_path, 10)
        self.create_subscription(PoseStamped, 'line/pose', self._on_line_pose, 10)
        for name in cfg.sonar_names:
            self.create_subscription(
                Range, f'sonar/{name}', functools.partial(self._on_range, name), sensor
            )
        self.create_subscription(
            Image, 'camera/image_raw', functools.partial(self._on_image, '/camera/image'), sensor
        )
        self.create_subscription(
            Image,
            'line/debug_image',
            functools.partial(self._on_image, '/camera/debug_image'),
            sensor,
        )
        self.create_subscription(JointState, 'joint_states', self._on_joints, 10)
        self.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics, 10)
        subscribe_cmd_vel(self, cfg.use_stamped, self._on_cmd)
        # Wall-time timers: the scene keeps coming while a bag is paused or sim time stalls.
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._scene_timer = self.create_timer(cfg.scene_period_s, self._send_scene, clock=steady)
        self._course_timer = self.create_timer(cfg.course_period_s, self._send_course, clock=steady)
        self._send_course()

    # --- time -------------------------------------------------------------------------------

    def _now_ns(self) -> int:
        return int(self.get_clock().now().nanoseconds)

    def _wanted(self, topic: str) -> bool:
        """Whether a client subscribes to ``topic``: nothing is drawn or encoded for nobody."""
        return bool(self.ch[topic].has_sinks())

    def _log(self, topic: str, msg: Any, stamp_ns: int) -> None:
        if not self._wanted(topic):
            return  # nobody listens: nothing to filter or encode
        ch = self.ch[topic]
        if isinstance(msg, dict):
            ch.log(plots.finite(msg), log_time=max(0, stamp_ns))
        else:
            ch.log(msg, log_time=max(0, stamp_ns))

    # --- periodic scenes --------------------------------------------------------------------

    def _send_course(self) -> None:
        if self.course is not None and self._wanted('/scene/course'):
            now = self._now_ns()
            self._log('/scene/course', course_scene(self.course_geo, now), now)

    def _send_scene(self) -> None:
        cfg = self.cfg
        now = self._now_ns()
        if self._truth_wall == -math.inf and not self._odom_seen and self._wanted('/tf'):
            # No pose yet: the sensor frames alone, so the scene shows the cart at the origin.
            self._log('/tf', frame_transforms(now, None, self.mounts), now)
        if not self._wanted('/scene/cart'):
            return
        cones = [SonarCone(n, self._ranges[n], cfg.sonar_fov_rad) for n in cfg.sonar_names]
        fresh = time.monotonic() - self._tracker_wall <= TRACKER_STALE_S
        tracker = (self._tracker_points, self._tracker_fit, self._tracker_frame) if fresh else None
        scene = cart_scene(
            cfg.body_half_length_m,
            cfg.body_half_width_m,
            cones,
            cfg.sonar_max_range_m,
            tracker,
            now,
        )
        self._log('/scene/cart', scene, now)

    # --- callbacks ----------------------------------------------------------------------------

    def _on_truth(self, msg: Odometry) -> None:
        self._truth_wall = time.monotonic()
        self._pose_msg('/pose/ground_truth', msg, tf=True)
        if self.cross_track is not None:
            p = msg.pose.pose
            cross, heading, arc = self.cross_track.update(
                p.position.x, p.position.y, yaw_of(p.orientation)
            )
            stamp = stamp_ns(msg.header.stamp)
            if self._wanted('/plot/errors'):
                self._log(
                    '/plot/errors', plots.errors_record(stamp * 1e-9, cross, heading, arc), stamp
                )

    def _on_odom(self, msg: Odometry) -> None:
        self._odom_seen = True
        truth_fresh = time.monotonic() - self._truth_wall <= GROUND_TRUTH_STALE_S
        self._pose_msg('/pose/odom', msg, tf=not truth_fresh)

    def _pose_msg(self, topic: str, msg: Odometry, tf: bool) -> None:
        stamp = stamp_ns(msg.header.stamp)
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        frame = msg.header.frame_id or 'odom'
        if self._wanted(topic):
            pose = PoseInFrame(timestamp=timestamp(stamp), frame_id=frame, pose=_pose(p, q))
            self._log(topic, pose, stamp)
        if tf and self._wanted('/tf'):
            base = ((p.x, p.y, p.z), (q.x, q.y, q.z, q.w))
            self._log('/tf', frame_transforms(stamp, base, self.mounts), stamp)

    def _on_points(self, msg: PolygonStamped) -> None:
        pts = np.array([[p.x, p.y, p.z] for p in msg.polygon.points], dtype=float).reshape(-1, 3)
        self._tracker_points = pts
        self._tracker_frame = msg.header.frame_id or 'base_link'
        if len(pts):  # an empty answer is a lost line: the last fit goes stale, as before
            self._tracker_wall = time.monotonic()
        if not self._wanted('/camera/windows'):
            return
        stamp = stamp_ns(msg.header.stamp)
        ann = window_annotations(
            self.camera, pts, self.cfg.window_width_px, self.cfg.window_height_px, stamp
        )
        self._log('/camera/windows', ann, stamp)

    def _on_path(self, msg: Path) -> None:
        self._tracker_fit = np.array(
            [[s.pose.position.x, s.pose.position.y, s.pose.position.z] for s in msg.poses],
            dtype=float,
        ).reshape(-1, 3)
        self._tracker_wall = time.monotonic()

    def _on_line_pose(self, msg: PoseStamped) -> None:
        stamp = stamp_ns(msg.header.stamp)
        rec = {
            't_s': stamp * 1e-9,
            'distance_m': msg.pose.position.y,
            'angle_rad': yaw_of(msg.pose.orientation),
        }
        self._log('/plot/line', rec, stamp)

    def _on_range(self, name: str, msg: Range) -> None:
        self._ranges[name] = float(msg.range)
        stamp = stamp_ns(msg.header.stamp)
        self._log('/plot/sonar', {'t_s': stamp * 1e-9, **self._ranges}, stamp)

    def _on_image(self, topic: str, msg: Image) -> None:
        if not self._wanted(topic):
            return
        wall = time.monotonic()
        if wall - self._image_wall.get(topic, -math.inf) < 1.0 / self.cfg.image_max_rate_hz:
            self.counters['images_dropped'] += 1
            return
        stamp = stamp_ns(msg.header.stamp)
        try:
            out = image_message(
                msg.encoding,
                msg.width,
                msg.height,
                msg.step,
                msg.data,  # the message's buffer; to_array copies it once
                msg.header.frame_id or CAMERA_FRAME,
                stamp,
                self.cfg.image_format,
                self.cfg.jpeg_quality,
            )
        except ViewError as err:
            self.counters['bad_images'] += 1
            self.get_logger().warning(f'{topic}: {err}', throttle_duration_sec=5.0)
            return
        self._image_wall[topic] = wall
        self.counters['images_sent'] += 1
        self._log(topic, out, stamp)
        if topic == '/camera/image' and self._wanted('/camera/calibration'):
            cal = camera_calibration(
                self.camera, msg.width, msg.height, msg.header.frame_id or CAMERA_FRAME, stamp
            )
            self._log('/camera/calibration', cal, stamp)

    def _on_joints(self, msg: JointState) -> None:
        stamp = stamp_ns(msg.header.stamp)
        rec = plots.wheels_record(
            stamp * 1e-9, list(msg.name), list(msg.velocity), self.cfg.wheel_radius_m
        )
        if rec is not None:
            self._log('/plot/wheels', rec, stamp)

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        want = self.cfg.supervisor_status
        for st in msg.status:
            if st.name == want or st.name.endswith(f': {want}'):
                stamp = stamp_ns(msg.header.stamp)
                values = {kv.key: kv.value for kv in st.values}
                rec = plots.supervisor_record(stamp * 1e-9, values)
                if rec is not None:
                    self._log('/plot/supervisor', rec, stamp)

    def _on_cmd(self, msg: Twist, _stamp_ns: int | None) -> None:
        now = self._now_ns()
        self._log('/plot/cmd_vel', plots.cmd_record(now * 1e-9, msg.linear.x, msg.angular.z), now)

    def destroy_node(self) -> None:
        server = getattr(self, 'server', None)
        if server is not None:
            server.stop()
            del self.server  # stopped once: a second destroy_node finds none
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    sys.exit(node_main(FoxgloveViewNode, args))


if __name__ == '__main__':
    main()
