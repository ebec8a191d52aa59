"""Faults in the whole graph, in process and in lockstep: a node dies, a sensor goes quiet or
blind. Each test asserts the safe outcome: the cart stops, or slows to what it can stop from, and
drives on once the fault is over."""

from __future__ import annotations

import numpy as np
import pytest
from rclpy.parameter import Parameter

from agv_common.ros import DiagnosticsPublisher
from agv_eval.course import find_course, load_course
from agv_eval.runner import RunView, run_in_process

STOP_WITHIN_M = 1.0


def _speed(log, t0: float, t1: float) -> np.ndarray:
    t = log.truth[:, 0]
    return log.truth[(t >= t0) & (t < t1), 4]


def test_a_killed_controller_leaves_the_cart_stopped_within_a_metre() -> None:
    killed: list[float] = []

    def kill(view: RunView) -> None:
        if not killed and view.sim_s >= 5.0:  # cruising at the course's 1.8 m/s, before the barrels
            view.kill('fuzzy_controller')
            killed.append(view.sim_s)

    r = run_in_process(
        load_course(find_course('straight')), 'fuzzy', 0, duration_s=14.0, monitor=kill
    )
    log = r.log
    t_last = float(log.cmd[-1, 0])  # the last command the controller published
    assert killed and t_last <= killed[0] + 0.1
    truth = log.truth
    at_last = truth[np.searchsorted(truth[:, 0], t_last)]
    assert at_last[4] > 1.0  # it was driving
    assert abs(truth[-1, 4]) < 1e-3  # and now it stands
    # galil_servo's cmd_timeout_s (0.25 s) at the speed it had, then the emergency stop at
    # 2.8 m/s^2 (limits.estop_decel_rps2): within a metre from 1.5 m/s, and as far from faster.
    v = at_last[4]
    bound = max(STOP_WITHIN_M, 0.25 * v + v * v / (2 * 2.8) + 0.1)
    assert truth[-1, 1] - at_last[1] < bound


def test_a_stalled_sonar_stream_caps_the_speed_and_says_so_until_it_returns() -> None:
    seen: dict[str, object] = {}

    def stall(view: RunView) -> None:
        sonar = view.nodes['sonar_sim']
        if view.sim_s >= 4.0 and 'stalled' not in seen:
            assert sonar.set_parameters([Parameter('fault_stall', value=True)])[0].successful
            seen['stalled'] = view.sim_s
        if view.sim_s >= 9.0 and 'diag' not in seen:
            seen['diag'] = view.nodes['fuzzy_controller']._collect()[0]
        if view.sim_s >= 10.0 and 'resumed' not in seen:
            assert sonar.set_parameters([Parameter('fault_stall', value=False)])[0].successful
            seen['resumed'] = view.sim_s

    r = run_in_process(
        load_course(find_course('straight')), 'fuzzy', 0, duration_s=17.0, monitor=stall
    )
    t0, t1 = float(seen['stalled']), float(seen['resumed'])
    assert _speed(r.log, 3.0, t0).max() > 1.2
    # sonar_timeout_s (1 s) after the last frame the cap holds; braking to it takes a moment more
    assert _speed(r.log, t0 + 2.5, t1).max() <= 0.42 + 0.01
    _name, level, message, values = seen['diag']
    assert level == DiagnosticsPublisher.WARN and 'sonar stale' in message
    assert values['sonar_blind'] is True
    assert _speed(r.log, t1 + 4.0, 17.0).max() > 1.2  # the stream is back: full speed again


def test_a_blank_camera_stops_the_cart_and_it_drives_on_when_the_image_returns() -> None:
    course = load_course(find_course('straight'))
    extra = {'camera_sim': {'loss_script': 'blank@4.0-10.0'}}
    r = run_in_process(course, 'fuzzy', 0, duration_s=18.0, extra=extra)
    log = r.log
    # Vision lost at 4.5 s (pose_timeout_s): slow to a creep (0.2 of top speed) at the jog DC
    # (from 1.8 m/s at 0.92 m/s^2: by 6.1 s), then stop after lost_timeout_s (3 s): from the
    # creep at the same DC by 7.9 s, a control step and a servo tick later, so still by 8.1 s.
    assert _speed(log, 6.2, 7.0).max() < 0.2 * 1.8 + 0.01
    assert np.abs(_speed(log, 8.1, 10.0)).max() < 1e-3
    assert np.abs(log.truth[:, 2]).max() < 0.1  # it stayed on the line
    assert _speed(log, 13.0, 18.0).max() > 1.2
    assert r.metrics['collisions'] == 0
    assert r.metrics['max_cross_track_m'] == pytest.approx(0.0, abs=0.05)
