"""The view's rclpy-free core: scenes, frames, images and plot records from plain data."""

from __future__ import annotations

import json
import math
from pathlib import Path

import cv2
import numpy as np
import pytest
from fgdecode import decode
from foxglove.messages import CompressedImage, RawImage
from numpy.testing import assert_allclose

from agv_common.transforms import quaternion_from_matrix, rotation_matrix
from agv_eval.course import find_course, load_course
from agv_sim.camera import CameraConfig, PinholeCamera
from agv_sonar.layout import MOUNT_X_M, MOUNT_Y_M, MOUNT_YAW_RAD, NAMES
from agv_view import plots
from agv_view.errors import ViewError
from agv_view.frames import CAMERA_FRAME, frame_transforms, mounts
from agv_view.images import camera_calibration, image_message, to_array, window_annotations
from agv_view.layout import CHANNELS, layout_json
from agv_view.scene import (
    SonarCone,
    cart_scene,
    course_geometry,
    course_scene,
    lane_edges,
    sonar_entity,
    timestamp,
)

SHIPPED_LAYOUT = Path(__file__).resolve().parents[1] / 'config' / 'agv_view.layout.json'


def _mounts():
    return mounts(
        PinholeCamera(CameraConfig()), NAMES, MOUNT_X_M, MOUNT_Y_M, [0.5] * 6, MOUNT_YAW_RAD
    )


def test_timestamp_splits_nanoseconds_and_clamps_negative_to_zero() -> None:
    ts = timestamp(3_250_000_001)
    assert (ts.sec, ts.nsec) == (3, 250_000_001)
    assert (timestamp(-5).sec, timestamp(-5).nsec) == (0, 0)


def test_lane_edges_lie_half_a_width_either_side_of_a_straight_line() -> None:
    left, right = lane_edges([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]], 1.5)
    assert_allclose(left, [[0, 1.5], [1, 1.5], [2, 1.5]])
    assert_allclose(right, [[0, -1.5], [1, -1.5], [2, -1.5]])
    assert lane_edges([[0.0, 0.0], [1.0, 0.0]], math.inf)[0].shape == (0, 2)


def test_the_course_scene_draws_line_lane_and_every_obstacle() -> None:
    course = load_course(find_course('obstacle_curve'))
    geo = course_geometry(course)
    assert_allclose(geo.line[0, :2], course.world.line.points[0], atol=1e-9)
    assert_allclose(geo.line[-1, :2], course.world.line.points[-1], atol=1e-9)
    dist, _, _ = course.world.line.project(geo.left_edge[:, :2])
    assert_allclose(np.abs(dist), course.lane_half_width_m, atol=0.02)
    update = decode(course_scene(geo, 10))
    by_id = {e.id: e for e in update.entities}
    assert set(by_id) == {'course/line', 'course/lane', 'course/obstacles'}
    assert all(e.frame_id == 'odom' for e in update.entities)
    assert len(by_id['course/lane'].lines) == 2
    obstacles = by_id['course/obstacles']
    assert len(obstacles.cylinders) + len(obstacles.cubes) == len(course.world.obstacles) > 0


def test_a_sonar_cone_is_as_long_as_its_range_and_faint_without_echo() -> None:
    fov = math.radians(30.0)
    near = decode(sonar_entity(SonarCone('center_left', 2.0, fov), 10.7, 0))
    cyl = near.cylinders[0]
    assert near.frame_id == 'sonar_center_left_link'
    assert cyl.size.z == pytest.approx(2.0)
    assert cyl.size.x == pytest.approx(2 * 2.0 * math.tan(fov / 2))
    assert cyl.pose.position.x == pytest.approx(1.0)  # its axis turned onto the beam, x
    assert (cyl.bottom_scale, cyl.top_scale) == (0.0, 1.0)
    assert near.texts[0].text == 'center_left: 2.00 m'
    none = decode(sonar_entity(SonarCone('center_left', math.inf, fov), 10.7, 0))
    assert none.cylinders[0].size.z == pytest.approx(10.7)
    assert none.cylinders[0].color.a < cyl.color.a
    assert none.texts[0].text == 'center_left: no echo'


def test_the_cart_scene_holds_footprint_cones_and_tracker() -> None:
    cones = [SonarCone(n, 3.0, 0.5) for n in NAMES]
    pts = [[1.3, 0.0, 0.0], [1.7, 0.05, 0.0], [2.4, 0.1, 0.0]]
    fit = [[0.0, 0.0, 0.0], [2.4, 0.1, 0.0]]
    update = decode(cart_scene(1.2, 0.6, cones, 10.7, (pts, fit, 'base_link'), 5))
    by_id = {e.id: e for e in update.entities}
    assert set(by_id) == {'cart/footprint', 'tracker', *(f'sonar/{n}' for n in NAMES)}
    assert by_id['cart/footprint'].cubes[0].size.x == pytest.approx(2.4)
    assert len(by_id['tracker'].spheres) == 3
    assert len(by_id['tracker'].lines) == 2  # the chord and the fitted line
    empty = decode(cart_scene(1.2, 0.6, cones, 10.7, None, 5))
    tracker = next(e for e in empty.entities if e.id == 'tracker')
    assert not tracker.spheres and not tracker.lines


def test_quaternion_of_matrix_inverts_the_camera_models_matrix_with_w_not_negative() -> None:
    from scipy.spatial.transform import Rotation

    for tilt, yaw in [(45.0, 0.0), (30.0, 170.0), (80.0, -90.0), (10.0, 180.0)]:
        cam = PinholeCamera(CameraConfig(tilt_deg=tilt, yaw_deg=yaw))
        q = quaternion_from_matrix(cam.R_base_opt)
        assert_allclose(rotation_matrix(*q), cam.R_base_opt, atol=1e-12)
        assert q[3] >= 0.0  # of q and -q, the one with w >= 0
        ref = Rotation.from_matrix(cam.R_base_opt).as_quat()
        assert_allclose(q, ref if ref[3] >= 0.0 else -ref, atol=1e-12)
    turned = Rotation.from_quat([0.0, 0.0, 0.6, -0.8]).as_matrix()  # given with w < 0
    assert_allclose(quaternion_from_matrix(turned), [0.0, 0.0, -0.6, 0.8], atol=1e-12)


def test_frame_transforms_put_the_sensors_under_base_link_and_base_link_under_odom() -> None:
    m = _mounts()
    base = ((1.0, 2.0, 0.0), (0.0, 0.0, math.sin(0.25), math.cos(0.25)))
    tfs = decode(frame_transforms(7, base, m)).transforms
    pairs = {(t.parent_frame_id, t.child_frame_id) for t in tfs}
    assert ('odom', 'base_link') in pairs
    assert ('base_link', CAMERA_FRAME) in pairs
    assert {f'sonar_{n}_link' for n in NAMES} <= {c for _, c in pairs}
    cam = next(t for t in tfs if t.child_frame_id == CAMERA_FRAME)
    assert (cam.translation.x, cam.translation.z) == (0.5, 1.5)
    # The optical axis (z) looks forward and 45 degrees down.
    r = rotation_matrix(cam.rotation.x, cam.rotation.y, cam.rotation.z, cam.rotation.w)
    assert_allclose(r[:, 2], [math.sqrt(0.5), 0.0, -math.sqrt(0.5)], atol=1e-12)
    left = next(t for t in tfs if t.child_frame_id == 'sonar_left_corner_link')
    assert 2 * math.atan2(left.rotation.z, left.rotation.w) == pytest.approx(MOUNT_YAW_RAD[0])
    assert len(decode(frame_transforms(7, None, m)).transforms) == 7  # the mounts alone


def test_images_become_jpeg_or_raw_and_bad_layouts_say_why() -> None:
    img = np.tile(np.arange(64, dtype=np.uint8), (48, 1))
    out = image_message('mono8', 64, 48, 64, img.tobytes(), CAMERA_FRAME, 1)
    assert isinstance(out, CompressedImage)
    jpeg = decode(out)
    assert jpeg.format == 'jpeg' and jpeg.frame_id == CAMERA_FRAME
    back = cv2.imdecode(np.frombuffer(jpeg.data, np.uint8), cv2.IMREAD_GRAYSCALE)
    assert back.shape == (48, 64) and np.abs(back.astype(int) - img).max() < 8
    padded = np.zeros((48, 70), np.uint8)
    padded[:, :64] = img
    out = image_message('mono8', 64, 48, 70, padded.tobytes(), CAMERA_FRAME, 1, fmt='raw')
    assert isinstance(out, RawImage)
    raw = decode(out)
    assert raw.step == 64 and raw.data == img.tobytes() and raw.encoding == 'mono8'
    assert to_array('bgr8', 2, 1, 6, bytes(range(6))).shape == (1, 2, 3)
    with pytest.raises(ViewError, match='unsupported image encoding'):
        to_array('yuv422', 2, 2, 4, bytes(8))
    with pytest.raises(ViewError, match='do not fit'):
        to_array('mono8', 4, 4, 4, bytes(8))


def test_the_calibration_carries_the_camera_models_intrinsics() -> None:
    cal = decode(camera_calibration(PinholeCamera(CameraConfig()), 640, 480, CAMERA_FRAME, 1))
    assert (cal.width, cal.height, cal.frame_id) == (640, 480, CAMERA_FRAME)
    assert list(cal.K) == [500.0, 0.0, 319.5, 0.0, 500.0, 239.5, 0.0, 0.0, 1.0]
    assert list(cal.P)[:4] == [500.0, 0.0, 319.5, 0.0] and list(cal.D) == [0.0] * 5


def test_window_annotations_project_ground_points_into_the_image() -> None:
    cam = PinholeCamera(CameraConfig())
    # A point straight ahead on the optical axis lands on the principal point.
    ahead = [[0.5 + 1.5, 0.0, 0.0]]  # 45 degrees down from 1.5 m up, 0.5 m forward
    ann = decode(window_annotations(cam, ahead, 160, 40, 3))
    assert ann.circles[0].position.x == pytest.approx(319.5)
    assert ann.circles[0].position.y == pytest.approx(239.5)
    box = [(p.x, p.y) for p in ann.points[0].points]
    assert_allclose(box[0], (239.5, 219.5))
    assert not decode(window_annotations(cam, [[-3.0, 0.0, 0.0]], 160, 40, 3)).circles  # behind


def test_cross_track_is_signed_left_and_heading_error_wrapped() -> None:
    course = load_course(find_course('straight'))
    line = course.world.line
    x0, y0 = line.points[0]
    d = line.points[-1] - line.points[0]
    heading = math.atan2(d[1], d[0])
    left = np.array([-d[1], d[0]]) / np.hypot(*d)
    ct = plots.CrossTrack(line)
    cross, err, arc = ct.update(
        x0 + 5 * d[0] / np.hypot(*d) + 0.3 * left[0],
        y0 + 5 * d[1] / np.hypot(*d) + 0.3 * left[1],
        heading + 0.1,
    )
    assert cross == pytest.approx(0.3, abs=1e-6)
    assert err == pytest.approx(0.1, abs=1e-6)
    assert arc == pytest.approx(5.0, abs=1e-6)
    assert plots.CrossTrack(line).update(x0, y0, heading + 2 * math.pi - 0.1)[1] == pytest.approx(
        -0.1
    )


def test_plot_records_carry_wheels_supervisor_and_no_nan() -> None:
    w = plots.wheels_record(1.0, ['right_wheel_joint', 'left_wheel_joint'], [2.0, 1.0], 0.23)
    assert w is not None and w['left_mps'] == pytest.approx(0.23) and w['right_rad_s'] == 2.0
    assert plots.wheels_record(1.0, ['x'], [1.0], 0.23) is None
    values = {'situation': 'obstacle', 'membership_obstacle': '0.8', 'membership_curve': '0.25'}
    s = plots.supervisor_record(2.0, values)
    assert s is not None
    assert s['class_index'] == plots.CLASSES.index('obstacle')
    assert s['membership_line'] == pytest.approx(0.75)
    assert plots.supervisor_record(2.0, {'other': '1'}) is None
    rec = plots.finite({'a': math.inf, 'b': math.nan, 'c': 1.5, 'd': 'x'})
    assert rec == {'a': None, 'b': None, 'c': 1.5, 'd': 'x'}
    json.dumps(rec, allow_nan=False)
    assert set(plots.SCHEMAS) == {t for t in CHANNELS if t.startswith('/plot/')}
    assert all(CHANNELS[t] == name for t, (name, _) in plots.SCHEMAS.items())


def test_the_shipped_layout_is_the_one_the_module_builds() -> None:
    assert SHIPPED_LAYOUT.read_text(encoding='utf-8') == layout_json(), (
        'regenerate it: python -m agv_view.layout config/agv_view.layout.json'
    )
    text = SHIPPED_LAYOUT.read_text(encoding='utf-8')
    doc = json.loads(text)
    panels = []

    def walk(node: object) -> None:
        if isinstance(node, dict):
            if node.get('type') == 'panel':
                panels.append(node)
            for v in node.values():
                walk(v)
        elif isinstance(node, list):
            for v in node:
                walk(v)

    walk(doc)
    kinds = [p['panelType'] for p in panels]
    assert kinds.count('ThreeDee') == 1 and kinds.count('Image') == 1 and kinds.count('Plot') == 4
    for topic in (
        '/plot/errors.cross_track_m',
        '/plot/errors.heading_error_deg',
        '/plot/wheels.left_mps',
        '/plot/supervisor.class_index',
        '/camera/image',
    ):
        assert topic in text
        assert topic.split('.')[0] in CHANNELS
