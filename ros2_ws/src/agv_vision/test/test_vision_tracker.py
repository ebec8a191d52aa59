"""The ISCAN-style tracker on rendered frames: accuracy, signs, loss, re-centring, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agv_common.transforms import wrap_angle
from agv_sim.calibration_rig import CONTROL_FIELD
from agv_sim.camera import CameraConfig, CameraRenderer, PinholeCamera, Pose3D
from agv_sim.world import World, world_from_dict
from agv_vision.calibration import fit_affine, load_calibration
from agv_vision.errors import ImageError
from agv_vision.line_tracker_node import default_calibration_path
from agv_vision.tracker import LineTracker, TrackerConfig, decode_image, line_from_points

SIZE = (640, 480)


@pytest.fixture(scope='module')
def straight() -> World:
    return world_from_dict({'line': {'points': [[-5.0, 0.0], [60.0, 0.0]], 'width_m': 0.076}})


@pytest.fixture(scope='module')
def renderer(straight: World) -> CameraRenderer:
    return CameraRenderer(CameraConfig(seed=7), straight)


def _truth(world: World, x: float, y: float, yaw: float) -> tuple[float, float]:
    """Distance (positive: line to the left) and angle of the line, from World.line.project."""
    dist, heading, _ = world.line.project([[x, y]])
    return -float(dist[0]), wrap_angle(float(heading[0]) - yaw)


def _track(tracker: LineTracker, img: np.ndarray):
    tracker.reset()
    tracker.process(img)  # search frame: the windows find and centre on the line
    return tracker.process(img)


def test_line_geometry_signs_follow_rep103() -> None:
    est = line_from_points(np.array([1.0, 0.5]), np.array([2.0, 0.5]))
    assert est is not None
    assert est.distance_m == pytest.approx(0.5)  # line on the left: positive
    assert est.angle_rad == pytest.approx(0.0)
    est = line_from_points(np.array([1.0, 0.0]), np.array([2.0, 1.0]))  # y = x - 1
    assert est is not None
    assert est.angle_rad == pytest.approx(math.pi / 4)  # turning counter-clockwise: positive
    assert est.distance_m == pytest.approx(-math.sqrt(0.5))  # passes the robot on its right
    assert est.foot_m == pytest.approx((0.5, -0.5))
    assert line_from_points(np.array([1.0, 0.0]), np.array([1.0, 0.0])) is None


def test_tracker_matches_ground_truth_over_offsets_and_angles(
    straight: World, renderer: CameraRenderer
) -> None:
    tracker = LineTracker(TrackerConfig(), load_calibration(default_calibration_path()), SIZE)
    worst_d = worst_a = 0.0
    for off in (-0.5, -0.25, 0.0, 0.25, 0.5):
        for ang_deg in (-15.0, -7.5, 0.0, 7.5, 15.0):
            x, y, yaw = 5.0 + off, -off, -math.radians(ang_deg)
            res = _track(tracker, renderer.render(Pose3D.planar(x, y, yaw)))
            assert res.line is not None, (off, ang_deg)
            d_true, a_true = _truth(straight, x, y, yaw)
            worst_d = max(worst_d, abs(res.line.distance_m - d_true))
            worst_a = max(worst_a, abs(res.line.angle_rad - a_true))
    assert worst_d < 0.03  # [m], the bound with the default (projective) model
    assert math.degrees(worst_a) < 2.0


def test_the_affine_model_misses_the_bound_the_projective_one_meets(
    straight: World, renderer: CameraRenderer
) -> None:
    cam = PinholeCamera(CameraConfig())
    uv, _ = cam.project(CONTROL_FIELD)
    uv += np.random.default_rng(0).normal(0.0, 0.5, uv.shape)
    tracker = LineTracker(TrackerConfig(), fit_affine(CONTROL_FIELD, uv), SIZE)
    x, y, yaw = 5.0, -0.4, math.radians(10.0)
    res = _track(tracker, renderer.render(Pose3D.planar(x, y, yaw)))
    assert res.line is not None
    d_true, _ = _truth(straight, x, y, yaw)
    assert abs(res.line.distance_m - d_true) > 0.05  # docs/vision.md: decimetres of error


def test_dark_line_on_light_ground_is_tracked() -> None:
    world = world_from_dict({'line': {'points': [[-5, 0], [60, 0]], 'style': 'dark'}})
    r = CameraRenderer(CameraConfig(seed=2), world)
    cfg = TrackerConfig(style='dark')
    tracker = LineTracker(cfg, load_calibration(default_calibration_path()), SIZE)
    x, y, yaw = 3.0, 0.2, math.radians(5.0)
    res = _track(tracker, r.render(Pose3D.planar(x, y, yaw)))
    assert res.line is not None
    d_true, a_true = _truth(world, x, y, yaw)
    assert res.line.distance_m == pytest.approx(d_true, abs=0.03)
    assert res.line.angle_rad == pytest.approx(a_true, abs=math.radians(2.0))


def test_windows_recentre_on_a_moving_line(renderer: CameraRenderer) -> None:
    tracker = LineTracker(TrackerConfig(), load_calibration(default_calibration_path()), SIZE)
    tracker.process(renderer.render(Pose3D.planar(5.0, 0.0, 0.0)))
    for y in np.linspace(0.0, 0.6, 13):  # the cart drifts right: the line moves left in the image
        res = tracker.process(renderer.render(Pose3D.planar(5.0, -float(y), 0.0)))
        assert res.line is not None
        assert all(w.box[2] - w.box[0] == 160 for w in res.windows)
        for w in res.windows:
            assert w.centroid_px is not None
            assert abs((w.box[0] + w.box[2]) / 2 - w.centroid_px[0]) < 20.0
    assert res.windows[0].centroid_px[0] < 200  # it followed the line well off centre


def test_loss_is_reported_not_guessed_and_the_line_is_reacquired(
    straight: World, renderer: CameraRenderer
) -> None:
    cfg = CameraConfig(loss_script='blank@1-2; occlude@3-4')
    lossy = CameraRenderer(cfg, straight)
    tracker = LineTracker(TrackerConfig(), load_calibration(default_calibration_path()), SIZE)
    pose = Pose3D.planar(5.0, 0.1, 0.0)
    assert tracker.process(lossy.render(pose, 0.0)).line is not None
    blank = tracker.process(lossy.render(pose, 1.5))
    assert blank.line is None
    assert all(w.centroid_px is None for w in blank.windows)
    assert all(b[0] == 0 and b[2] == 640 for b in tracker.boxes())  # searching full width
    assert tracker.process(lossy.render(pose, 3.5)).line is None  # the near window is covered
    assert tracker.process(lossy.render(pose, 5.0)).line is not None


def test_a_line_out_of_view_is_loss(renderer: CameraRenderer) -> None:
    tracker = LineTracker(TrackerConfig(), load_calibration(default_calibration_path()), SIZE)
    assert _track(tracker, renderer.render(Pose3D.planar(5.0, 4.0, 0.0))).line is None


def test_glare_filling_a_window_is_refused(straight: World) -> None:
    tracker = LineTracker(TrackerConfig(), load_calibration(default_calibration_path()), SIZE)
    img = CameraRenderer(CameraConfig(), straight).render(Pose3D.planar(5.0, 0.0, 0.0))
    img[380:420, :] = 250  # a saturated band across the near window
    res = _track(tracker, img)
    assert res.windows[0].centroid_px is None
    assert res.line is not None  # the other two windows still see the line, and say it right
    assert res.line.distance_m == pytest.approx(0.0, abs=0.01)
    assert res.line.angle_rad == pytest.approx(0.0, abs=math.radians(1.0))
    img[180:420, :] = 250  # now all three: no pose
    assert _track(tracker, img).line is None


def test_tracker_refuses_frames_of_the_wrong_size() -> None:
    tracker = LineTracker(TrackerConfig(), load_calibration(default_calibration_path()), SIZE)
    with pytest.raises(ImageError, match='640x480 mono8'):
        tracker.process(np.zeros((240, 320), np.uint8))


def test_decode_image_accepts_mono8_bgr8_and_padded_rows() -> None:
    gray = np.arange(12, dtype=np.uint8).reshape(3, 4)
    padded = np.zeros((3, 6), np.uint8)
    padded[:, :4] = gray
    assert np.array_equal(decode_image('mono8', 4, 3, 6, padded.tobytes()), gray)
    bgr = np.repeat(gray[..., None], 3, axis=2)
    assert np.array_equal(decode_image('bgr8', 4, 3, 12, bgr.tobytes()), gray)


@pytest.mark.parametrize(
    ('args', 'match'),
    [
        (('yuv422', 4, 3, 8, bytes(24)), 'unsupported encoding'),
        (('mono8', 0, 0, 0, b''), 'empty image'),
        (('mono8', 4, 3, 3, bytes(9)), 'step 3 B is shorter'),
        (('mono8', 4, 3, 4, bytes(11)), 'data holds 11 B'),
        (('bgr8', 4, 3, 12, bytes(12)), 'data holds 12 B'),
    ],
)
def test_decode_image_refuses_bad_messages(args: tuple, match: str) -> None:
    with pytest.raises(ImageError, match=match):
        decode_image(*args)


def test_bad_window_layouts_are_refused() -> None:
    cal = load_calibration(default_calibration_path())
    with pytest.raises(ValueError, match='two windows or more'):
        LineTracker(TrackerConfig(window_rows_px=[300]), cal, SIZE)
    with pytest.raises(ValueError, match='outside the image rows'):
        LineTracker(TrackerConfig(window_rows_px=[300, 600]), cal, SIZE)


def test_a_line_half_out_of_its_window_is_remeasured_whole(
    straight: World, renderer: CameraRenderer
) -> None:
    cal = load_calibration(default_calibration_path())
    x, y, yaw = 5.0, -0.28, 0.0  # one frame later the line sits on the windows' left edges
    # A jump that far (8 m/s sideways at 30 frames/s) is beyond the gate: refused, not followed.
    tracker = LineTracker(TrackerConfig(), cal, SIZE)
    tracker.process(renderer.render(Pose3D.planar(5.0, 0.0, 0.0)))
    res = tracker.process(renderer.render(Pose3D.planar(x, y, yaw)))
    assert res.line is None
    assert tracker.process(renderer.render(Pose3D.planar(x, y, yaw))).line is not None  # search
    # With a gate that admits it, the clipped blob is measured again in a window centred on it.
    tracker = LineTracker(TrackerConfig(gate_m=0.5, gate_angle_deg=30.0), cal, SIZE)
    tracker.process(renderer.render(Pose3D.planar(5.0, 0.0, 0.0)))
    res = tracker.process(renderer.render(Pose3D.planar(x, y, yaw)))
    assert res.line is not None
    assert res.line.distance_m == pytest.approx(_truth(straight, x, y, yaw)[0], abs=0.01)


def test_a_line_running_up_a_hill_ahead_stays_within_bounds() -> None:
    hill = {'type': 'hills', 'hills': [{'x': 7.5, 'y': 0.0, 'h': 0.3, 'sigma': 1.5}]}
    world = world_from_dict({'line': {'points': [[-5, 0], [60, 0]]}, 'terrain': hill})
    r = CameraRenderer(CameraConfig(seed=5), world)
    tracker = LineTracker(TrackerConfig(), load_calibration(default_calibration_path()), SIZE)
    x, y, yaw = 5.0, -0.3, math.radians(5.0)
    z = float(world.terrain.height(x, y))
    pitch = -math.atan(world.terrain.gradient(x, y)[0])  # nose up on the rising ground
    level = Pose3D.planar(x, y, yaw, z)
    c, s = math.cos(pitch), math.sin(pitch)
    pose = Pose3D(level.position, level.rotation @ np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]))
    flat = _track(tracker, CameraRenderer(CameraConfig(seed=5), world_from_dict(
        {'line': {'points': [[-5, 0], [60, 0]]}})).render(Pose3D.planar(x, y, yaw)))  # fmt: skip
    res = _track(tracker, r.render(pose))
    assert res.line is not None
    assert flat.line is not None
    assert res.line.points_m[-1] != pytest.approx(
        flat.line.points_m[-1], abs=1e-3
    )  # the hill shows
    d_true, a_true = _truth(world, x, y, yaw)
    assert res.line.distance_m == pytest.approx(d_true, abs=0.03)
    assert res.line.angle_rad == pytest.approx(a_true, abs=math.radians(2.0))


def test_glare_sweeping_the_image_gives_loss_or_a_right_answer_never_a_wrong_one(
    straight: World,
) -> None:
    r = CameraRenderer(CameraConfig(loss_script='glare@0-100'), straight)
    tracker = LineTracker(TrackerConfig(), load_calibration(default_calibration_path()), SIZE)
    x, y, yaw = 5.0, -0.1, 0.05
    d_true, a_true = _truth(straight, x, y, yaw)
    outcomes = []
    for t_s in np.linspace(0.0, 6.3, 24):  # the glare blob crosses the image and the line
        res = tracker.process(r.render(Pose3D.planar(x, y, yaw), float(t_s)))
        outcomes.append(res.line is not None)
        if res.line is not None:
            assert res.line.distance_m == pytest.approx(d_true, abs=0.03)
            assert res.line.angle_rad == pytest.approx(a_true, abs=math.radians(2.0))
    assert sum(outcomes) >= len(outcomes) - 2  # the windows the glare leaves still give the line
