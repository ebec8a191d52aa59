"""The controller core driven with explicit times: signs, obstacles, vision loss, safety, NaN."""

from __future__ import annotations

import dataclasses
import math

import pytest

from agv_fuzzy.controller import Controller, ControllerConfig, load_engines
from agv_fuzzy.supervisor import Situation

NAMES = ControllerConfig().sonar_names
ENGINES = load_engines(ControllerConfig())


def _ctl(**kw: object) -> Controller:
    cfg = dataclasses.replace(ControllerConfig(), **kw)
    return Controller(cfg, *ENGINES)


def _feed(c: Controller, t: float, distance: float | None, ranges: dict[str, float] | None = None):
    if distance is not None:
        c.on_pose(distance, 0.0, t)
    for n in NAMES:
        c.on_range(n, (ranges or {}).get(n, math.inf), t)


def _drive(c: Controller, t0: float, t1: float, distance: float | None, ranges=None):  # type: ignore[no-untyped-def]
    cmd = None
    t = t0
    while t < t1 - 1e-9:
        _feed(c, t, distance, ranges)
        cmd = c.step(t)
        t += 0.05
    return cmd


def test_line_to_the_left_turns_left_and_to_the_right_turns_right() -> None:
    left = _drive(_ctl(), 0.0, 3.0, 0.4)
    right = _drive(_ctl(), 0.0, 3.0, -0.4)
    centred = _drive(_ctl(), 0.0, 3.0, 0.0)
    assert left.situation is Situation.LINE_CLEAR
    assert left.yaw_rate_rps > 0.1
    assert right.yaw_rate_rps == pytest.approx(-left.yaw_rate_rps, abs=1e-9)
    assert abs(centred.yaw_rate_rps) < 1e-9
    assert centred.speed_mps > left.speed_mps > 0.5  # further from the line: slower
    assert centred.speed_mps <= 2.2


def test_speed_ramps_up_at_the_acceleration_limit() -> None:
    c = _ctl()
    first = _drive(c, 0.0, 0.05, 0.0)
    assert first.speed_mps == pytest.approx(1.0 * 0.05)


def test_obstacle_ahead_slows_and_steers_toward_the_free_side() -> None:
    clear = _drive(_ctl(), 0.0, 3.0, 0.0)
    # obstacle ahead, a little to the left: right side has more room
    ranges = {'center_left': 1.8, 'center_right': 2.2, 'left_front': 2.0}
    c = _ctl()
    _drive(c, 0.0, 3.0, 0.0)
    cmd = _drive(c, 3.0, 3.5, 0.0, ranges)
    assert cmd.situation is Situation.OBSTACLE_AHEAD
    assert cmd.speed_mps < 0.5 * clear.speed_mps
    assert cmd.yaw_rate_rps < -0.05  # away from the obstacle: right
    mirrored = {'center_right': 1.8, 'center_left': 2.2, 'right_front': 2.0}
    c2 = _ctl()
    assert _drive(c2, 0.0, 0.5, 0.0, mirrored).yaw_rate_rps > 0.05


def test_vision_loss_slows_then_stops_after_the_timeout() -> None:
    c = _ctl()
    before = _drive(c, 0.0, 3.0, 0.0)
    lost = _drive(c, 3.0, 4.5, None)  # no pose since t=2.95
    assert lost.situation is Situation.VISION_LOST
    assert 0.0 < lost.speed_mps < before.speed_mps
    assert lost.speed_mps == pytest.approx(0.2 * 2.2)
    assert lost.yaw_rate_rps == 0.0  # holds the heading
    stopped = _drive(c, 4.5, 7.0, None)
    assert stopped.situation is Situation.STOPPED
    assert stopped.speed_mps == 0.0
    again = _drive(c, 7.0, 9.0, 0.0)  # line back: drives again
    assert again.situation is Situation.LINE_CLEAR
    assert again.speed_mps > 0.5


@pytest.mark.parametrize('name', NAMES)
def test_the_stop_distance_always_wins(name: str) -> None:
    c = _ctl()
    _drive(c, 0.0, 3.0, 0.5)
    cmd = _drive(c, 3.0, 3.1, 0.5, {name: 0.5})
    assert cmd.situation is Situation.EMERGENCY_STOP
    assert (cmd.speed_mps, cmd.yaw_rate_rps) == (0.0, 0.0)


def test_too_close_echo_minus_infinity_stops() -> None:
    c = _ctl()
    cmd = _drive(c, 0.0, 0.2, 0.0, {'left_front': -math.inf})
    assert cmd.situation is Situation.EMERGENCY_STOP


def test_nan_inputs_are_counted_and_ignored() -> None:
    c = _ctl()
    _drive(c, 0.0, 1.0, 0.3)
    ref = c.step(1.0)
    assert not c.on_pose(math.nan, 0.0, 1.02)
    assert not c.on_range('left_front', math.nan, 1.02)
    assert not c.on_range('bogus', 1.0, 1.02)
    cmd = c.step(1.05)
    assert c.counters['nan_pose'] == 1
    assert c.counters['nan_range'] == 1
    assert c.counters['unknown_sonar'] == 1
    assert cmd.yaw_rate_rps == pytest.approx(ref.yaw_rate_rps, abs=0.05)


def test_silent_sonars_cap_the_speed_and_are_counted() -> None:
    c = _ctl()
    t = 0.0
    cmd = None
    while t < 4.0:
        c.on_pose(0.0, 0.0, t)
        cmd = c.step(t)
        t += 0.05
    assert cmd is not None
    assert cmd.speed_mps == pytest.approx(0.42)  # blind_speed_mps
    assert c.counters['stale_sonar_steps'] == c.counters['steps']


def test_sharp_curve_fires_its_engine_and_turns_with_the_line() -> None:
    c = _ctl()
    t = 0.0
    cmd = None
    while t < 2.0:
        c.on_pose(0.0, 0.7, t)
        for n in NAMES:
            c.on_range(n, math.inf, t)
        cmd = c.step(t)
        t += 0.05
    assert cmd is not None
    assert cmd.situation is Situation.SHARP_CURVE
    assert cmd.yaw_rate_rps > 0.3
    assert cmd.speed_mps < 0.6 * 2.2


def test_the_cart_does_not_move_before_it_has_seen_the_line() -> None:
    c = _ctl()
    cmd = _drive(c, 0.0, 1.0, None)
    assert cmd.situation is Situation.STOPPED
    assert cmd.speed_mps == 0.0
    assert _drive(c, 1.0, 1.5, 0.0).situation is Situation.LINE_CLEAR


def test_the_params_file_sets_every_field_and_matches_the_sonar_driver_sectors() -> None:
    from pathlib import Path

    import yaml

    root = Path(__file__).resolve().parents[2] / 'ros2_ws/src'
    ours = yaml.safe_load((root / 'agv_fuzzy/config/fuzzy_controller.yaml').read_text())
    params = ours['fuzzy_controller']['ros__parameters']
    assert set(params) == {f.name for f in dataclasses.fields(ControllerConfig)}
    c = Controller(ControllerConfig(**params), *ENGINES)
    assert c._sector == {
        'left_corner': 'left',
        'left_front': 'left',
        'center_left': 'center',
        'center_right': 'center',
        'right_front': 'right',
        'right_corner': 'right',
    }
