"""The calibration_rig and calibrate commands, end to end in a temporary directory."""

from __future__ import annotations

import numpy as np
import pytest

from agv_sim import calibration_rig
from agv_sim.calibration_rig import CONTROL_FIELD
from agv_sim.camera import CameraConfig, PinholeCamera
from agv_vision import calibrate
from agv_vision.calibration import (
    Correspondences,
    load_calibration,
    load_correspondences,
    save_correspondences,
)
from agv_vision.line_tracker_node import default_calibration_path


def test_rig_writes_correspondences_calibration_and_plot(tmp_path, capsys) -> None:
    corr, cal, png = tmp_path / 'c.yaml', tmp_path / 'cal.yaml', tmp_path / 'err.png'
    args = ['--correspondences', str(corr), '--calibration', str(cal), '--plot', str(png)]
    assert calibration_rig.main(args) == 0
    out = capsys.readouterr().out
    assert 'affine: 12 points' in out
    assert 'projective: 12 points' in out
    c = load_correspondences(corr)
    assert c.ground.shape == (12, 3)
    fitted = load_calibration(cal)
    assert fitted.model == 'projective'
    assert fitted.image_size == (640, 480)
    assert fitted.rms_px < 1.0
    assert png.stat().st_size > 10_000


def test_rig_render_mode_measures_targets_in_a_rendered_frame(tmp_path) -> None:
    cam = PinholeCamera(CameraConfig())
    uv = calibration_rig.measure(cam, CONTROL_FIELD, 0.0, np.random.default_rng(0), 'render')
    truth, _ = cam.project(CONTROL_FIELD)
    assert np.abs(uv - truth).max() < 0.5  # [px]


def test_packaged_calibration_is_the_rigs_projective_fit() -> None:
    cal = load_calibration(default_calibration_path())
    assert cal.model == 'projective'
    cam = PinholeCamera(CameraConfig())
    g = np.array([[1.35, 0.0, 0.0], [2.26, 0.3, 0.0]])  # around the two windows
    xy = cal.to_ground(cam.project(g)[0], 0.0)
    assert np.abs(xy - g[:, :2]).max() < 0.01  # [m]


def test_calibrate_fits_and_prints_residuals(tmp_path, capsys) -> None:
    cam = PinholeCamera(CameraConfig())
    uv, _ = cam.project(CONTROL_FIELD)
    save_correspondences(Correspondences(CONTROL_FIELD, uv), tmp_path / 'c.yaml')
    out_path = tmp_path / 'projective.yaml'
    assert calibrate.main([str(tmp_path / 'c.yaml'), str(out_path)]) == 0
    out = capsys.readouterr().out
    assert out.count(' cm\n') == 12  # each point: residual and leave-one-out ground error
    assert 'projective: 12 points' in out
    assert 'leave-one-out ground error median 0.00 cm, max 0.00 cm' in out
    assert load_calibration(out_path).model == 'projective'
    # The paper's affine model misses a pinhole camera's perspective by decimetres: refused with
    # the numbers, and written only when the user accepts that error.
    out_path = tmp_path / 'affine.yaml'
    args = [str(tmp_path / 'c.yaml'), str(out_path), '--model', 'affine']
    assert calibrate.main(args) == 2
    err = capsys.readouterr().err
    assert 'leave-one-out ground error' in err and 'Nothing written' in err
    assert not out_path.exists()
    assert calibrate.main([*args, '--max-loo-error', '2.0']) == 0
    assert load_calibration(out_path).model == 'affine'


def test_calibrate_explains_a_degenerate_set(tmp_path, capsys) -> None:
    flat = CONTROL_FIELD.copy()
    flat[:, 2] = 0.0
    uv, _ = PinholeCamera(CameraConfig()).project(flat)
    save_correspondences(Correspondences(flat, uv), tmp_path / 'c.yaml')
    assert calibrate.main([str(tmp_path / 'c.yaml'), str(tmp_path / 'o.yaml')]) == 2
    assert 'unidentifiable' in capsys.readouterr().err
    args = [str(tmp_path / 'c.yaml'), str(tmp_path / 'o.yaml'), '--model', 'homography']
    assert calibrate.main(args) == 0


@pytest.mark.parametrize('text', ['points: [{ground: [1, 2], image: [3, 4]}]', 'nope: 1'])
def test_calibrate_refuses_a_malformed_correspondences_file(tmp_path, capsys, text) -> None:
    (tmp_path / 'c.yaml').write_text(text)
    assert calibrate.main([str(tmp_path / 'c.yaml'), str(tmp_path / 'o.yaml')]) == 2
    assert 'c.yaml' in capsys.readouterr().err
