"""``line_tracker``: camera/image_raw (+ odom) -> line/pose, line/pose_with_covariance,
line/path, line/points (and line/debug_image).

Thin shell over ``agv_vision.tracker``: parameters are the fields of ``TrackerConfig``, the
calibration file is read once at start-up (a missing, malformed or NaN-bearing one, or one fitted
at another Zg, stops the node with exit status 2), and every frame that cannot be used is dropped
and counted in diagnostics. ``odom`` gives the cart's motion between frames, which moves the
tracker's memory of the line and its prediction; without it each frame stands alone. Every output
carries the image's stamp, so consumers can measure its age. Every frame is answered on
``line/points``, the window points the line was measured from: empty when the line is lost or the
frame could not be used (then no line/pose, covariance pose or path, and diagnostics say so), so a
lockstep simulator can wait for the tracker's answer to each frame.
"""

from __future__ import annotations

import math
import sys
from collections import Counter, deque
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from geometry_msgs.msg import (
    Point32,
    PolygonStamped,
    PoseStamped,
    PoseWithCovarianceStamped,
)
from nav_msgs.msg import Odometry
from nav_msgs.msg import Path as PathMsg
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from rclpy.qos_overriding_options import QoSOverridingOptions
from sensor_msgs.msg import Image

from agv_common.errors import ConfigError
from agv_common.ros import DiagnosticsPublisher, accept_live_changes, declare_config, node_main
from agv_common.share import share_path
from agv_common.stamps import stamp_s
from agv_common.transforms import Pose2D, wrap_angle, yaw_of, yaw_quaternion
from agv_vision.calibration import load_calibration
from agv_vision.errors import CalibrationError, ImageError
from agv_vision.tracker import (
    LineEstimate,
    LineTracker,
    Motion,
    TrackerConfig,
    TrackResult,
    decode_image,
)

__all__ = ['LineTrackerNode', 'default_calibration_path', 'main']

DEFAULT_CALIBRATION = 'sim_camera.calibration.yaml'
UNKNOWN_VARIANCE = 1e6  # z, roll and pitch of line/pose_with_covariance: not measured [m^2, rad^2]
ODOM_REACH_S = 0.2  # odometry older than this at an image's stamp: the motion is unknown [s]
PATH_STEP_M = 0.25  # line/path: a pose every this much arclength [m]


def default_calibration_path() -> Path:
    """The simulated camera's calibration: installed share/ first, else the source tree."""
    return share_path('agv_vision', 'config', DEFAULT_CALIBRATION)


class LineTrackerNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__('line_tracker', **kwargs)
        self.cfg = declare_config(self, TrackerConfig)
        path = self.cfg.calibration_file or str(default_calibration_path())
        try:
            self.calibration = load_calibration(path)
        except CalibrationError as err:
            raise ConfigError(str(err)) from None
        if self.cfg.style not in ('bright', 'dark'):
            msg = f"parameter 'style': 'bright' or 'dark', got {self.cfg.style!r}"
            raise ConfigError(msg)
        try:
            self.calibration.check_height(self.cfg.ground_z_m)
        except CalibrationError as err:
            raise ConfigError(f'{path}: {err}') from None
        self.tracker: LineTracker | None = None
        if self.calibration.image_size is not None:  # a bad window layout stops us at start-up
            try:
                self.tracker = LineTracker(self.cfg, self.calibration, self.calibration.image_size)
            except ValueError as err:
                raise ConfigError(str(err)) from None
        accept_live_changes(self, lambda: self.cfg, self._reconfigure)
        self.counts: Counter[str] = Counter()
        self.last_drop = ''
        self.lost_run = 0
        self.last_sigma_d = math.nan
        self.last_curvature = math.nan
        # Recent odometry (stamp s, x, y, yaw, v, w): the cart's pose at each image's stamp, so
        # the motion between frames does not depend on which odom message arrived first.
        self.odom: deque[tuple[float, ...]] = deque(maxlen=64)
        self.odom_at_frame: tuple[float, float, float] | None = None
        self.pose_pub = self.create_publisher(PoseStamped, 'line/pose', 10)
        self.cov_pub = self.create_publisher(
            PoseWithCovarianceStamped, 'line/pose_with_covariance', 10
        )
        self.path_pub = self.create_publisher(PathMsg, 'line/path', 10)
        self.points_pub = self.create_publisher(PolygonStamped, 'line/points', 10)
        self.create_subscription(Odometry, 'odom', self._on_odom, 10)
        self.debug_pub = (
            self.create_publisher(Image, 'line/debug_image', qos_profile_sensor_data)
            if self.cfg.publish_debug_image
            else None
        )
        self.sub = self.create_subscription(
            Image,
            'camera/image_raw',
            self._on_image,
            qos_profile_sensor_data,
            # qos_overrides./camera/image_raw.subscription.reliability: a lockstep run makes it
            # reliable (with the camera's publisher) so no frame is lost to the wire
            qos_overriding_options=QoSOverridingOptions.with_default_policies(),
        )
        self.diagnostics = DiagnosticsPublisher(self, self._collect, 1.0)
        self.get_logger().info(f'calibration {path}: {self.calibration.summary()}')

    def _reconfigure(self, cfg: TrackerConfig) -> None:
        """Detection thresholds from the next frame on (the window layout is fixed at start)."""
        self.cfg = cfg
        if self.tracker is not None:
            self.tracker.cfg = cfg

    def _tracker_for(self, width: int, height: int) -> LineTracker:
        if self.tracker is not None and self.tracker.size == (width, height):
            return self.tracker
        size = self.calibration.image_size
        if size is not None and size != (width, height):
            msg = f'frame is {width}x{height} but the calibration is for {size[0]}x{size[1]}'
            raise ImageError(msg)
        try:
            self.tracker = LineTracker(self.cfg, self.calibration, (width, height))
        except ValueError as err:
            raise ImageError(str(err)) from None
        return self.tracker

    def _on_odom(self, msg: Odometry) -> None:
        p, t = msg.pose.pose, msg.twist.twist
        stamp = stamp_s(msg.header.stamp)
        row = (stamp, p.position.x, p.position.y, yaw_of(p.orientation), t.linear.x, t.angular.z)
        if all(math.isfinite(v) for v in row):
            self.odom.append(row)
        else:
            self.counts['odom_rejected'] += 1

    def _odom_at(self, stamp_s: float) -> tuple[float, float, float] | None:
        """The cart's odom pose at ``stamp_s``: the last odometry stamped before it, carried on
        with its twist (at most ODOM_REACH_S). Strictly before: in a lockstep simulation odometry
        of the image's own instant may or may not have arrived yet, and the answer must not
        depend on which."""
        for t, x, y, yaw, v, w in reversed(self.odom):
            if t < stamp_s:
                dt = stamp_s - t
                if dt > ODOM_REACH_S:
                    return None
                mid = yaw + 0.5 * w * dt
                return x + v * dt * math.cos(mid), y + v * dt * math.sin(mid), yaw + w * dt
        return None

    def _motion(self, now: tuple[float, float, float] | None) -> Motion | None:
        """The cart's motion since the last processed frame, in its base_link (None: unknown)."""
        then = self.odom_at_frame
        if now is None or then is None:
            return None
        dx, dy = Pose2D(*then).to_body(now[:2])
        return Motion(float(dx), float(dy), wrap_angle(now[2] - then[2]))

    def _on_image(self, msg: Image) -> None:
        self.counts['frames'] += 1
        at = self._odom_at(stamp_s(msg.header.stamp))
        try:
            gray = decode_image(msg.encoding, msg.width, msg.height, msg.step, msg.data)
            result = self._tracker_for(msg.width, msg.height).process(gray, self._motion(at))
        except (ImageError, CalibrationError) as err:
            self.counts['dropped'] += 1
            self.last_drop = str(err)
            self.get_logger().warn(f'frame dropped: {err}', throttle_duration_sec=5.0)
            self._publish_points(msg, [])
            return  # the tracker did not see it: the next motion counts from the last one it did
        self.odom_at_frame = at
        for win in result.windows:
            if win.status != 'found':
                self.counts[f'windows_{win.status}'] += 1
        if result.line is None:
            self.counts['lost'] += 1
            self.lost_run += 1
            self._publish_points(msg, [])
        else:
            self.counts['bridged' if result.line.bridged else 'tracked'] += 1
            self.lost_run = 0
            self._publish(msg, result)
        if self.debug_pub is not None:
            self.debug_pub.publish(_debug_image(msg, gray, result))

    def _publish(self, image: Image, result: TrackResult) -> None:
        line = result.line
        if line is None:
            return
        z = float(self.cfg.ground_z_m)
        pose = PoseStamped()
        pose.header.stamp = image.header.stamp
        pose.header.frame_id = 'base_link'
        pose.pose.position.x, pose.pose.position.y = line.foot_m
        pose.pose.position.z = z
        q = pose.pose.orientation
        q.x, q.y, q.z, q.w = yaw_quaternion(line.angle_rad)
        self.pose_pub.publish(pose)
        # The covariance pose and the path cost more to build than the tracking itself (Python
        # message objects): built only for someone listening.
        if self.cov_pub.get_subscription_count() > 0:
            self.cov_pub.publish(_with_covariance(pose, line.angle_rad, line.covariance))
        if self.path_pub.get_subscription_count() > 0:
            self.path_pub.publish(_path(line, pose.header, z))
        self.last_sigma_d = math.sqrt(max(line.covariance[0], 0.0))
        self.last_curvature = line.curvature_1pm
        # every window that saw the line, near first (the ISCAN's points)
        self._publish_points(
            image,
            [
                Point32(x=w.ground_m[0], y=w.ground_m[1], z=z)
                for w in result.windows
                if w.ground_m is not None and w.status in ('found', 'dropped')
            ],
        )

    def _publish_points(self, image: Image, points: list[Point32]) -> None:
        poly = PolygonStamped()
        poly.header.stamp = image.header.stamp
        poly.header.frame_id = 'base_link'
        poly.polygon.points = points
        self.points_pub.publish(poly)

    def _collect(self) -> list[tuple[str, int, str, dict[str, Any]]]:
        keys = ('frames', 'tracked', 'bridged', 'lost', 'dropped', 'odom_rejected')
        values: dict[str, Any] = {k: self.counts[k] for k in keys}
        for status in ('none', 'ambiguous', 'gated', 'dropped'):
            values[f'windows_{status}'] = self.counts[f'windows_{status}']
        values['consecutive_lost'] = self.lost_run
        values['distance_sigma_m'] = self.last_sigma_d
        values['curvature_1pm'] = self.last_curvature
        values['odometry'] = bool(self.odom)
        values['last_drop_reason'] = self.last_drop
        if self.counts['frames'] == 0:
            return [('line', DiagnosticsPublisher.STALE, 'no images yet', values)]
        if self.lost_run > 0:
            return [
                ('line', DiagnosticsPublisher.WARN, f'line lost ({self.lost_run} frames)', values)
            ]
        return [('line', DiagnosticsPublisher.OK, 'tracking', values)]


def _path(line: LineEstimate, header: Any, z: float) -> PathMsg:
    """The fitted curve from the foot to the farthest window point, a pose every PATH_STEP_M."""
    far = max((math.hypot(*p) for p in line.points_m), default=3.0)
    s = np.arange(0.0, far + PATH_STEP_M, PATH_STEP_M)
    path = PathMsg()
    path.header = header
    for sk, (x, y) in zip(s, line.sample(s), strict=True):
        step = PoseStamped()
        step.header = header
        step.pose.position.x, step.pose.position.y, step.pose.position.z = float(x), float(y), z
        q = step.pose.orientation
        q.x, q.y, q.z, q.w = yaw_quaternion(line.angle_rad + line.curvature_1pm * float(sk))
        path.poses.append(step)
    return path


def _with_covariance(
    pose: PoseStamped, angle: float, cov: tuple[float, ...]
) -> PoseWithCovarianceStamped:
    """The pose with the covariance of (x, y, yaw): the distance's variance along the line's
    normal, its covariance with the angle, the angle's variance; z, roll, pitch unknown."""
    out = PoseWithCovarianceStamped()
    out.header = pose.header
    out.pose.pose = pose.pose
    n = (-math.sin(angle), math.cos(angle))
    var_d, cov_da, var_a = cov[0], cov[1], cov[4]
    c = [0.0] * 36
    for i in range(2):
        for j in range(2):
            c[6 * i + j] = var_d * n[i] * n[j]
        c[6 * i + 5] = c[6 * 5 + i] = cov_da * n[i]
    c[6 * 2 + 2] = c[6 * 3 + 3] = c[6 * 4 + 4] = UNKNOWN_VARIANCE
    c[35] = var_a
    out.pose.covariance = c
    return out


_STATUS_COLOUR = {
    'found': (0, 200, 0),
    'none': (0, 0, 255),
    'ambiguous': (0, 128, 255),
    'gated': (255, 0, 255),
    'dropped': (255, 128, 0),
}


def _debug_image(src: Image, gray: np.ndarray, result: TrackResult) -> Image:
    img = cv2.cvtColor(gray, cv2.COLOR_GRAY2BGR)
    for win in result.windows:
        x0, y0, x1, y1 = win.box
        colour = _STATUS_COLOUR.get(win.status, (0, 0, 255))
        cv2.rectangle(img, (x0, y0), (x1 - 1, y1 - 1), colour, 1)
        if win.centroid_px is not None:
            cu, cv_ = win.centroid_px
            cv2.drawMarker(img, (round(cu), round(cv_)), (0, 255, 255), cv2.MARKER_CROSS, 9)
    out = Image()
    out.header = src.header
    out.height, out.width = img.shape[:2]
    out.encoding = 'bgr8'
    out.step = out.width * 3
    out.data.frombytes(img.tobytes())
    return out


def main(args: list[str] | None = None) -> None:
    sys.exit(node_main(LineTrackerNode, args))


if __name__ == '__main__':
    main()
