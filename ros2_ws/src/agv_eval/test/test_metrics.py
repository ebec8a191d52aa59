"""Metrics on synthetic run logs, where every value is known in closed form."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from agv_eval.course import course_from_dict
from agv_eval.errors import RunLogError
from agv_eval.metrics import clearance, compute_metrics, settling
from agv_eval.runlog import Recorder, RunLog, load_runlog
from agv_sim.world import Obstacle

DT = 0.02  # [s]


def _course(obstacles=(), **extra):
    doc = {
        'line': {'segments': [{'straight': 20.0}]},
        'obstacles': list(obstacles),
        'lane': {'half_width_m': 1.5},
        'duration_s': 30.0,
        'success': {'end_tolerance_m': 1.0, 'max_cross_track_m': 0.5},
        **extra,
    }
    return course_from_dict(doc, Path('synthetic.yaml'))


def _log(x, y, yaw=None, v=1.0, t=None, cmd=None):
    x = np.asarray(x, dtype=float)
    t = np.arange(len(x)) * DT if t is None else t
    y = np.broadcast_to(np.asarray(y, dtype=float), x.shape)
    yaw = np.zeros_like(x) if yaw is None else np.broadcast_to(yaw, x.shape)
    vv = np.broadcast_to(np.asarray(v, dtype=float), x.shape)
    truth = np.stack([t, x, y, yaw, vv, np.zeros_like(x)], 1)
    cmd = np.stack([t, vv, np.zeros_like(x)], 1) if cmd is None else cmd
    return RunLog(truth, cmd, np.zeros((0, 3)), np.zeros((0, 3)))


def test_a_cart_on_the_line_completes_with_zero_errors():
    x = np.arange(0.0, 19.5, 1.0 * DT)
    m = compute_metrics(_log(x, 0.0), _course())
    assert m['completed'] and m['success']
    assert m['completion_time_s'] == pytest.approx(19.0, abs=DT)
    assert m['rms_cross_track_m'] == pytest.approx(0.0, abs=1e-9)
    assert m['settling_time_s'] == 0.0 and m['settling_angle_deg'] == pytest.approx(0.0)
    assert m['mean_speed_mps'] == pytest.approx(1.0, rel=1e-3)
    assert m['lane_departures'] == 0 and m['collisions'] == 0


def test_a_constant_offset_gives_its_value_as_rms_and_max_and_never_settles():
    x = np.arange(0.0, 19.5, DT)
    m = compute_metrics(_log(x, -0.3), _course())
    assert m['rms_cross_track_m'] == pytest.approx(0.3)
    assert m['max_cross_track_m'] == pytest.approx(0.3)
    assert not m['settled'] and math.isnan(m['settling_time_s'])
    assert m['success'] is True  # 0.3 m is within the course's 0.5 m limit


def test_a_run_that_stops_short_is_not_completed():
    x = np.linspace(0.0, 10.0, 500)
    m = compute_metrics(_log(x, 0.0), _course())
    assert not m['completed'] and not m['success']
    assert m['progress_m'] == pytest.approx(10.0)
    assert math.isnan(m['completion_time_s'])


def test_starting_and_settling_time_and_overshoot_of_a_decaying_oscillation():
    t = np.arange(0.0, 20.0, DT)
    v = np.where(t < 2.0, 0.0, 1.0)  # held up 2 s at the start
    x = np.cumsum(v) * DT
    e = np.where(t < 2.0, 0.5, 0.5 * np.exp(-(t - 2.0) / 2.0) * np.cos(t - 2.0))
    m = compute_metrics(_log(x, e, v=v, t=t), _course())
    assert m['starting_time_s'] == pytest.approx(2.0, abs=DT)
    # Band 0.1 m: the last time |e| > 0.1 is during the first negative lobe (t - 2 near pi).
    last_out = t[np.abs(e) > 0.1][-1]
    assert m['settling_time_s'] == pytest.approx(last_out + DT - 2.0, abs=1e-9)
    assert m['overshoot_m'] == pytest.approx(-e[t > 2.0].min(), rel=1e-6)


def test_settling_on_a_run_that_never_leaves_the_band():
    truth = np.array([[0.0, 0, 0, 0, 1.0, 0], [0.1, 0.1, 0, 0, 1.0, 0]])
    assert settling(truth, np.zeros(2), np.zeros(2), 0.1, 0.1) == (0.0, 0.0, True)


def test_heading_error_is_wrapped_and_measured_in_degrees():
    x = np.arange(0.0, 19.5, DT)
    yaw = np.full_like(x, math.radians(10.0)) + 2.0 * math.pi  # wrap must remove the 2 pi
    m = compute_metrics(_log(x, 0.0, yaw=yaw), _course())
    assert m['rms_heading_error_deg'] == pytest.approx(10.0)
    assert m['settling_angle_deg'] == pytest.approx(10.0)


def test_lane_departures_count_episodes_of_a_body_corner_beyond_the_edge():
    x = np.arange(0.0, 19.5, DT)
    # Corners are 0.6 m either side: base_link at 1.0 m puts a corner at 1.6 m > 1.5 m.
    y = np.where((x > 5.0) & (x < 7.0), 1.0, 0.0) + np.where((x > 12.0) & (x < 13.0), -1.0, 0.0)
    m = compute_metrics(_log(x, y), _course())
    assert m['lane_departures'] == 2
    assert m['distance_before_departure_m'] == pytest.approx(5.0, abs=0.05)
    assert not m['success']


def test_cylinder_clearance_and_collisions():
    x = np.arange(0.0, 19.5, DT)
    ob = {'type': 'cylinder', 'x': 10.0, 'y': 1.5, 'radius': 0.3}
    m = compute_metrics(_log(x, 0.0), _course([ob]))
    assert m['min_clearance_m'] == pytest.approx(1.5 - 0.6 - 0.3, abs=1e-9)
    assert m['collisions'] == 0
    hit = {'type': 'cylinder', 'x': 10.0, 'y': 0.5, 'radius': 0.3}
    m = compute_metrics(_log(x, 0.0), _course([hit]))
    assert m['collisions'] == 1 and m['min_clearance_m'] == 0.0 and not m['success']


def test_box_clearance_handles_gaps_rotation_and_crossing_overlap():
    truth = np.array([[0.0, 0.0, 0.0, 0.0, 0.0, 0.0]])
    box = Obstacle('box', x=3.2, y=0.0, length=1.0, width=1.0)
    assert clearance(truth, box)[0] == pytest.approx(3.2 - 0.5 - 1.2)
    turned = Obstacle('box', x=0.0, y=2.0, length=1.0, width=1.0, yaw=math.pi / 4)
    assert clearance(truth, turned)[0] == pytest.approx(2.0 - math.sqrt(0.5) - 0.6)
    # A long thin box across the cart's middle: no corner of either inside the other.
    cross = Obstacle('box', x=0.0, y=0.0, length=0.2, width=5.0)
    assert clearance(truth, cross)[0] == 0.0


def test_command_smoothness_is_rate_of_change_per_command_period():
    t = np.arange(0.0, 10.0, 0.05)
    w = np.where(np.arange(len(t)) % 2 == 0, 0.1, -0.1)  # flips by 0.2 rad/s every 0.05 s
    cmd = np.stack([t, np.ones_like(t), w], 1)
    x = np.arange(0.0, 19.5, DT)
    m = compute_metrics(_log(x, 0.0, cmd=cmd), _course())
    assert m['cmd_yaw_accel_rms_rps2'] == pytest.approx(0.2 / 0.05)
    assert m['cmd_accel_rms_mps2'] == pytest.approx(0.0)


def test_recorder_counts_and_drops_nan_and_the_log_round_trips(tmp_path: Path):
    rec = Recorder()
    assert rec.add('cmd', 0.0, 1.0, 0.1)
    assert not rec.add('cmd', 0.1, math.nan, 0.1)
    assert not rec.add('truth', 0.1, 0.0, math.inf, 0.0, 0.0, 0.0)
    with pytest.raises(RunLogError, match='takes 3 values'):
        rec.add('cmd', 0.0, 1.0)
    log = rec.freeze({'course': 'x'})
    assert log.cmd.shape == (1, 3) and log.truth.shape == (0, 6)
    assert log.dropped == {'cmd': 1, 'truth': 1}
    log.save(tmp_path / 'log.json')
    back = load_runlog(tmp_path / 'log.json')
    np.testing.assert_array_equal(back.cmd, log.cmd)
    assert back.meta == {'course': 'x'} and back.dropped == log.dropped


def test_a_malformed_run_log_is_refused(tmp_path: Path):
    (tmp_path / 'a.json').write_text('{"cmd": [[1, 2]]}')
    with pytest.raises(RunLogError, match=r"a\.json: channel 'cmd'"):
        load_runlog(tmp_path / 'a.json')
    with pytest.raises(RunLogError, match='cannot read run log'):
        load_runlog(tmp_path / 'missing.json')


def test_recorder_drops_samples_that_go_back_in_time():
    rec = Recorder()
    assert rec.add('line', 1.0, 0.0, 0.0)
    assert not rec.add('line', 0.5, 0.0, 0.0)  # e.g. a second graph on the same domain
    assert rec.add('line', 1.0, 0.1, 0.0)
    assert rec.count('line') == 2 and rec.dropped == {'line_backwards': 1}


def test_a_cart_that_never_moves_fails_and_has_no_settling_time():
    x = np.zeros(500)
    short = _course(success={'end_tolerance_m': 25.0})  # "done" at the start: still no run
    for course in (_course(), short):
        m = compute_metrics(_log(x, 0.0, v=0.0), course)
        assert not m['settled'] and not m['success']
        assert math.isnan(m['starting_time_s']) and math.isnan(m['settling_time_s'])


def test_metrics_json_is_strict_with_null_for_what_has_no_value(tmp_path: Path):
    import json

    from agv_eval.jsonio import dumps_json

    m = compute_metrics(_log(np.zeros(100), 0.0, v=0.0), _course())
    text = dumps_json({'metrics': m, 'big': math.inf, 'arr': np.float64('nan')})
    doc = json.loads(text, parse_constant=lambda c: pytest.fail(f'bare {c} in JSON'))
    assert doc['metrics']['settling_time_s'] is None and doc['big'] is None and doc['arr'] is None
    assert doc['metrics']['collisions'] == 0 and doc['metrics']['settled'] is False


def test_a_line_that_crosses_itself_is_scored_on_the_branch_driven():
    # A figure eight: 10 m straight, a 270-degree left loop of 3 m radius, 10 m straight back
    # across the first leg at right angles, driven 5 cm left of the line all the way.
    course = _course(
        line={
            'segments': [
                {'straight': 10.0},
                {'arc': {'radius': 3.0, 'angle_deg': 270.0}},
                {'straight': 10.0},
            ]
        },
        lane={'half_width_m': 1.5},
        duration_s=60.0,
    )
    line = course.world.line
    s = np.arange(0.0, line.arclength[-1] - 0.5, 0.02)
    pts = np.stack([np.interp(s, line.arclength, line.points[:, k]) for k in (0, 1)], 1)
    seg = np.clip(np.searchsorted(line.arclength, s, side='right') - 1, 0, len(line.points) - 2)
    d = np.diff(line.points, axis=0)[seg]
    yaw = np.arctan2(d[:, 1], d[:, 0])
    pts += 0.05 * np.stack([-np.sin(yaw), np.cos(yaw)], 1)
    # The nearest foot alone puts samples at the crossing on the other leg, 90 degrees off.
    _, heading, _ = line.project(pts)
    assert np.degrees(np.abs(np.angle(np.exp(1j * (yaw - heading))))).max() > 80.0
    m = compute_metrics(_log(pts[:, 0], pts[:, 1], yaw=yaw, t=s), course)
    assert m['settling_angle_deg'] < 1.0
    assert m['rms_cross_track_m'] == pytest.approx(0.05, abs=1e-3)
    assert m['max_cross_track_m'] == pytest.approx(0.05, abs=1e-3)
    assert m['lane_departures'] == 0 and m['completed']
