"""Calibration core: affine (paper eq. 1-2, 15-19) and projective models, without rclpy."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from agv_sim.calibration_rig import CONTROL_FIELD
from agv_sim.camera import CameraConfig, PinholeCamera
from agv_vision.calibration import (
    Calibration,
    Correspondences,
    distinct_points,
    fit,
    fit_affine,
    fit_affine_fixed_z,
    fit_homography,
    fit_projective,
    leave_one_out,
    load_calibration,
    load_correspondences,
    save_calibration,
    save_correspondences,
)
from agv_vision.errors import CalibrationError, DegenerateSetError

A_TRUE = np.array([[120.0, -240.0, -60.0, 330.0], [-90.0, 15.0, -150.0, 600.0]])


def _affine_points(n: int = 12, seed: int = 1) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    g = np.column_stack([rng.uniform(1, 4, n), rng.uniform(-1, 1, n), rng.uniform(0, 0.6, n)])
    return g, np.column_stack([g, np.ones(n)]) @ A_TRUE.T


def test_affine_fit_recovers_a_known_mapping_from_noisy_points() -> None:
    g, uv = _affine_points(12)
    rng = np.random.default_rng(2)
    cal = fit_affine(g, uv + rng.normal(0, 0.5, uv.shape))
    # 0.5 px noise on 12 points: coefficients within a few px per metre, RMS close to the noise.
    assert_allclose(cal.matrix, A_TRUE, atol=3.0)
    assert 0.2 < cal.rms_px < 0.8
    assert cal.residuals_px.shape == (12,)


def test_affine_fit_is_exact_without_noise_and_ill_scaled_columns() -> None:
    g, _uv = _affine_points(12)
    g_mm = g * 1000.0  # columns badly scaled against the constant one: the solver stays accurate
    uv_mm = np.column_stack([g_mm, np.ones(12)]) @ (A_TRUE / [1000.0, 1000.0, 1000.0, 1.0]).T
    cal = fit_affine(g_mm, uv_mm)
    assert cal.rms_px < 1e-8


def test_inverse_mapping_eq19_round_trips_vectorised() -> None:
    g, uv = _affine_points(12)
    cal = fit_affine(g, uv)
    z = 0.25
    grid = np.column_stack([np.linspace(1, 4, 50), np.linspace(-1, 1, 50), np.full(50, z)])
    xy = cal.to_ground(cal.to_image(grid), z)
    assert_allclose(xy, grid[:, :2], atol=1e-9)


def test_all_points_at_one_height_are_refused_and_the_fixed_z_model_is_offered() -> None:
    g, _ = _affine_points(12)
    g[:, 2] = 0.0
    uv = np.column_stack([g, np.ones(12)]) @ A_TRUE.T
    with pytest.raises(DegenerateSetError, match=r"one Zg.*unidentifiable.*'affine_fixed_z'"):
        fit_affine(g, uv)
    with pytest.raises(DegenerateSetError, match='homography'):
        fit_projective(g, uv)
    cal = fit_affine_fixed_z(g, uv)
    assert cal.fixed_z_m == 0.0
    assert_allclose(cal.to_ground(uv[:3], 0.0), g[:3, :2], atol=1e-6)


@pytest.mark.parametrize(
    ('mutate', 'match'),
    [
        (lambda g: g[:5], 'at least 6'),
        (lambda g: np.column_stack([g[:, 0], 2 * g[:, 0], g[:, 2]]), 'collinear'),
        (lambda g: np.column_stack([g[:, :2], 0.1 * g[:, 0]]), 'one .tilted. plane'),
    ],
)
def test_degenerate_sets_are_refused_with_a_reason(mutate, match) -> None:
    g, _ = _affine_points(12)
    g = mutate(g)
    uv = np.column_stack([g, np.ones(len(g))]) @ A_TRUE.T
    with pytest.raises(DegenerateSetError, match=match):
        fit_affine(g, uv)


def test_fixed_z_fit_refuses_points_at_different_heights() -> None:
    g, uv = _affine_points(12)
    with pytest.raises(DegenerateSetError, match=r"span .* use 'affine'"):
        fit_affine_fixed_z(g, uv)


def test_near_singular_q_is_refused() -> None:
    a = np.array([[100.0, 200.0, 0.0, 300.0], [50.0, 100.0 + 1e-7, 0.0, 200.0]])
    with pytest.raises(CalibrationError, match='near-singular'):
        Calibration('affine', a)


def test_nan_inputs_are_refused() -> None:
    g, uv = _affine_points(12)
    uv[3, 1] = math.nan
    with pytest.raises(CalibrationError, match=r'NaN.*rows \[3\]'):
        fit_affine(g, uv)


def _pinhole_points(noise_px: float, seed: int = 0) -> tuple[PinholeCamera, np.ndarray]:
    cam = PinholeCamera(CameraConfig())
    uv, _ = cam.project(CONTROL_FIELD)
    return cam, uv + np.random.default_rng(seed).normal(0, noise_px, uv.shape)


def test_projective_model_recovers_the_pinhole_camera_to_millimetres() -> None:
    cam, uv = _pinhole_points(0.5)
    cal = fit_projective(CONTROL_FIELD, uv)
    assert cal.rms_px < 0.8
    # Held-out ground points around the tracker's windows (1.2-2.5 m ahead).
    xs, ys = np.meshgrid(np.linspace(1.2, 2.5, 14), np.linspace(-0.6, 0.6, 7))
    g = np.column_stack([xs.ravel(), ys.ravel(), np.zeros(xs.size)])
    truth_uv, _ = cam.project(g)
    err = np.linalg.norm(cal.to_ground(truth_uv, 0.0) - g[:, :2], axis=1)
    assert np.median(err) < 0.005  # [m]
    assert err.max() < 0.02


def test_projective_model_is_exact_on_noise_free_points_at_any_height() -> None:
    cam, uv = _pinhole_points(0.0)
    cal = fit_projective(CONTROL_FIELD, uv)
    g = np.array([[2.0, 0.3, 0.4], [3.0, -0.5, 0.1]])
    uvh, _ = cam.project(g)
    assert_allclose(cal.to_image(g), uvh, atol=1e-6)
    assert_allclose(cal.to_ground(uvh[:1], 0.4), g[:1, :2], atol=1e-6)


def test_affine_model_has_the_large_error_the_docs_state() -> None:
    _, uv = _pinhole_points(0.5)
    cal = fit_affine(CONTROL_FIELD, uv)
    assert cal.rms_px > 10.0  # an affine map cannot represent a 45-degree perspective


def test_projective_points_above_the_horizon_map_to_nan() -> None:
    _, uv = _pinhole_points(0.0)
    cal = fit_projective(CONTROL_FIELD, uv)
    xy = cal.to_ground([[319.5, -2000.0], [319.5, 300.0]], 0.0)
    assert np.isnan(xy[0]).all()
    assert np.isfinite(xy[1]).all()


def test_homography_fixed_z_matches_the_camera_on_its_plane() -> None:
    cam = PinholeCamera(CameraConfig())
    g = CONTROL_FIELD.copy()
    g[:, 2] = 0.0
    uv, _ = cam.project(g)
    cal = fit_homography(g, uv)
    test = np.array([[1.7, 0.2, 0.0]])
    assert_allclose(cal.to_ground(cam.project(test)[0], 0.0), test[:, :2], atol=1e-6)


def test_calibration_and_correspondence_files_round_trip(tmp_path) -> None:
    _, uv = _pinhole_points(0.5)
    corr = Correspondences(CONTROL_FIELD, uv)
    save_correspondences(corr, tmp_path / 'c.yaml')
    back = load_correspondences(tmp_path / 'c.yaml')
    assert_allclose(back.image, uv, atol=1e-4)
    cal = fit(back.ground, back.image, 'projective')
    save_calibration(cal, tmp_path / 'cal.yaml')
    loaded = load_calibration(tmp_path / 'cal.yaml')
    assert loaded.model == 'projective'
    assert_allclose(loaded.matrix, cal.matrix)
    assert loaded.rms_px == pytest.approx(cal.rms_px)


@pytest.mark.parametrize(
    ('text', 'match'),
    [
        (None, 'cannot read calibration file'),
        ('model: [unclosed', 'cannot read calibration file'),
        ('- 1\n- 2\n', 'expected a YAML mapping'),
        ('matrix: [[1, 0, 0, 0], [0, 1, 0, 0]]\n', "missing key 'model'"),
        ('model: fisheye\nmatrix: [[1]]\n', 'unknown calibration model'),
        ('model: projective\nmatrix: [[1, 0, 0, 0], [0, 1, 0, 0]]\n', '3x4 matrix'),
        ('model: affine\nmatrix: [[1, 0, .nan, 0], [0, 1, 0, 0]]\n', 'NaN'),
        ('model: affine\nmatrix: [[1, x, 0, 0], [0, 1, 0, 0]]\n', 'malformed'),
    ],
)
def test_bad_calibration_files_raise_naming_the_file(tmp_path, text, match) -> None:
    path = tmp_path / 'bad.yaml'
    if text is not None:
        path.write_text(text)
    with pytest.raises(CalibrationError, match=match) as info:
        load_calibration(path)
    assert 'bad.yaml' in str(info.value)


def test_unknown_model_name_is_refused() -> None:
    with pytest.raises(CalibrationError, match='unknown calibration model'):
        fit(CONTROL_FIELD, np.zeros((12, 2)), 'cubic')


# --- sets that cannot determine the model (the vision issue's cases) ---------------------------


def _camera_points(g: np.ndarray, noise_px: float = 0.0, seed: int = 3) -> np.ndarray:
    uv, _ = PinholeCamera(CameraConfig()).project(g)
    return uv + np.random.default_rng(seed).normal(0.0, noise_px, uv.shape)


def test_a_duplicate_point_does_not_count() -> None:
    g = np.vstack([CONTROL_FIELD[:7], CONTROL_FIELD[3]])  # 7 distinct + 1 repeated
    assert distinct_points(g) == 7
    with pytest.raises(DegenerateSetError, match=r'7 distinct control points \(8 given, 1 of'):
        fit_projective(g, _camera_points(g))
    g5 = np.vstack([CONTROL_FIELD[:5], CONTROL_FIELD[0]])  # the issue's: 5 distinct + 1
    with pytest.raises(DegenerateSetError, match=r'5 distinct .* needs at least 6'):
        fit_affine(g5, _camera_points(g5))


def test_six_points_are_too_few_for_the_projective_model() -> None:
    g = CONTROL_FIELD[:6]  # exactly determined: 0 px residual whatever the noise
    with pytest.raises(DegenerateSetError, match='needs at least 8'):
        fit_projective(g, _camera_points(g, 2.0))


def test_heights_spread_over_millimetres_are_refused_with_the_spread_needed() -> None:
    g = CONTROL_FIELD.copy()
    g[:, 2] = np.linspace(0.001, 0.020, len(g))  # the 1-20 mm
    with pytest.raises(DegenerateSetError, match=r'span 19 mm in Zg over a field 2.30 m across'):
        fit_projective(g, _camera_points(g))
    with pytest.raises(DegenerateSetError, match='at least 69 mm'):
        fit_affine(g, _camera_points(g))


def test_a_one_height_model_refuses_another_height() -> None:
    g = CONTROL_FIELD.copy()
    g[:, 2] = 0.0
    for cal in (fit_homography(g, _camera_points(g)), fit_affine_fixed_z(g, _camera_points(g))):
        uv = _camera_points(np.array([[2.0, 0.1, 0.0]]))
        assert np.isfinite(cal.to_ground(uv, 0.0)).all()
        with pytest.raises(
            CalibrationError, match=r'fitted at Zg = 0 m and cannot map at Zg = 0\.1'
        ):
            cal.to_ground(uv, 0.1)
        with pytest.raises(CalibrationError, match='cannot map'):
            cal.plane_matrix(0.1)


def test_leave_one_out_reports_the_error_a_new_point_gets() -> None:
    exact = leave_one_out(CONTROL_FIELD, _camera_points(CONTROL_FIELD), 'projective')
    assert exact.shape == (12,) and exact.max() < 1e-6
    noisy = leave_one_out(CONTROL_FIELD, _camera_points(CONTROL_FIELD, 2.0), 'projective')
    assert 0.005 < float(np.median(noisy)) < float(noisy.max())  # [m]: centimetres at 2 px
    affine = leave_one_out(CONTROL_FIELD, _camera_points(CONTROL_FIELD), 'affine')
    assert affine.max() > 0.2  # the paper's model misses the perspective by decimetres


def test_an_ill_conditioned_design_is_refused() -> None:
    from agv_vision.calibration import _check_design

    _check_design(np.array([3.0, 2.0, 1.0, 1e-12]), 3, 'DLT')  # rank 3 of 4 wanted: fine
    with pytest.raises(DegenerateSetError, match=r'ill-conditioned \(condition number 3e\+09'):
        _check_design(np.array([3.0, 2.0, 1e-9, 0.0]), 3, 'DLT')
    with pytest.raises(DegenerateSetError, match='rank 2 < 3'):
        _check_design(np.array([3.0, 2.0]), 3, 'DLT')
