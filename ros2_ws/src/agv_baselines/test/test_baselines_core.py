"""The baseline cores without ROS: signs, convergence, speed law, safety, NaN and staleness."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from baselines_sim import curve_line, drive, line_pose, straight_line

from agv_baselines import (
    Pid,
    PidFollower,
    PidFollowerConfig,
    PurePursuit,
    PurePursuitConfig,
    Stanley,
    StanleyConfig,
    cross_track_error,
    pursuit_curvature,
)
from agv_common.config import params_file_view
from agv_common.errors import ConfigError
from agv_common.transforms import Pose2D
from agv_follower import Follower, LineSample, Situation, goal_point

CORES = {
    'pure_pursuit': (PurePursuit, PurePursuitConfig),
    'stanley': (Stanley, StanleyConfig),
    'pid_follower': (PidFollower, PidFollowerConfig),
}
NO_SONARS: dict[str, Any] = {'sonar_names': []}


# The two centre transducers, straight ahead: their echoes are in the cart's path.
TWO: dict[str, Any] = {
    'sonar_names': ['left', 'right'],
    'sonar_x_m': [1.2, 1.2],
    'sonar_y_m': [0.12, -0.12],
    'sonar_yaws_rad': [0.0, 0.0],
}


def _core(name: str, **kw: Any) -> Follower:
    cls, cfg_cls = CORES[name]
    cfg = cfg_cls(**{**NO_SONARS, **kw})
    return Follower(cfg, cls(cfg))


def LinePose(x: float, y: float, angle: float, stamp: float) -> LineSample:  # noqa: N802
    return LineSample(x, y, angle, math.nan, stamp)


def _run_steady(core: Any, distance_m: float, angle_rad: float, seconds: float = 3.0) -> Any:
    """Feed one pose at 20 Hz until the speed has ramped; return the last command."""
    cmd = None
    for i in range(int(seconds * 20)):
        t = i * 0.05
        core.on_pose(distance_m, angle_rad, t)
        cmd = core.step(t)
    return cmd


# ---------------------------------------------------------------- geometry of the laws


def test_goal_point_lies_on_the_line_at_the_lookahead_distance() -> None:
    line = LinePose(0.0, 0.5, 0.3, 0.0)
    gx, gy = goal_point(line, 2.0)
    assert math.hypot(gx, gy) == pytest.approx(2.0)
    # On the ray through the foot (0, 0.5) with direction 0.3 rad, ahead of the foot.
    assert math.atan2(gy - 0.5, gx) == pytest.approx(0.3)
    assert gx > 0.0


def test_goal_point_is_the_nearest_point_when_the_line_is_beyond_the_lookahead() -> None:
    gx, gy = goal_point(LinePose(0.0, -3.0, 0.0, 0.0), 1.0)
    assert (gx, gy) == pytest.approx((0.0, -3.0))
    assert pursuit_curvature(gx, gy) == pytest.approx(2.0 / -3.0)


def test_pursuit_curvature_is_two_y_over_l_squared() -> None:
    gx, gy = goal_point(LinePose(0.0, 0.4, 0.0, 0.0), 2.0)
    assert pursuit_curvature(gx, gy) == pytest.approx(2.0 * 0.4 / 4.0)
    assert pursuit_curvature(0.0, 0.0) == 0.0


def test_cross_track_error_is_measured_at_the_virtual_front_point() -> None:
    # Cart on the line but the line turns left: the front point is right of it, error > 0.
    assert cross_track_error(LinePose(0.0, 0.0, 0.2, 0.0), 1.0) == pytest.approx(math.sin(0.2))
    assert cross_track_error(LinePose(0.0, -0.3, 0.0, 0.0), 1.0) == pytest.approx(-0.3)


def test_pid_matches_a_hand_computed_sequence_with_derivative_filter() -> None:
    pid = Pid(2.0, 0.5, 1.0, tau_s=0.1, limit=10.0, integral_limit=10.0, max_gap_s=1.0)
    assert pid.update(1.0, 0.0) == pytest.approx(2.0)  # first sample: P only
    # dt 0.1: raw rate 1/0.1 = 10, alpha = 0.5 -> d = 5; integral 0.2.
    assert pid.update(2.0, 0.1) == pytest.approx(4.0 + 0.5 * 0.2 + 5.0)
    assert pid.update(2.0, 0.1) == pytest.approx(9.1)  # not newer: unchanged
    assert pid.derivative == pytest.approx(5.0)


def test_pid_anti_windup_stops_integrating_while_saturated() -> None:
    pid = Pid(1.0, 1.0, 0.0, tau_s=0.0, limit=1.0, integral_limit=100.0, max_gap_s=1.0)
    for i in range(100):
        pid.update(5.0, i * 0.1)
    assert pid.output == 1.0
    assert pid.integral == pytest.approx(0.0)  # saturated from the start: never wound up
    # Error reverses: the output leaves saturation at once, no stored integral to unwind.
    assert pid.update(-0.5, 10.0) == pytest.approx(-0.5 - 0.05)


def test_pid_integral_is_clamped_and_a_gap_is_not_integrated() -> None:
    pid = Pid(0.0, 1.0, 1.0, tau_s=0.0, limit=100.0, integral_limit=0.3, max_gap_s=0.5)
    for i in range(20):
        pid.update(1.0, i * 0.1)
    assert pid.integral == pytest.approx(0.3)
    pid.update(-1.0, 10.0)  # 8 s gap
    assert pid.integral == pytest.approx(0.3)
    assert pid.derivative == 0.0


# ---------------------------------------------------------------- signs


@pytest.mark.parametrize('name', CORES)
def test_a_line_to_the_left_turns_left_and_to_the_right_turns_right(name: str) -> None:
    assert _run_steady(_core(name), 0.4, 0.0).yaw_rate_rps > 0.05
    assert _run_steady(_core(name), -0.4, 0.0).yaw_rate_rps < -0.05
    assert _run_steady(_core(name), 0.0, 0.3).yaw_rate_rps > 0.05  # the line turns left
    cmd = _run_steady(_core(name), 0.0, 0.0)
    assert cmd.yaw_rate_rps == pytest.approx(0.0)
    assert cmd.speed_mps == pytest.approx(2.2)
    assert cmd.situation is Situation.LINE_CLEAR


# ---------------------------------------------------------------- closed loop


@pytest.mark.parametrize('name', CORES)
@pytest.mark.parametrize(('offset_m', 'angle_rad'), [(1.0, 0.0), (-0.8, 0.4), (0.0, -0.5)])
def test_converges_onto_a_straight_line_from_an_offset_and_an_angle(
    name: str, offset_m: float, angle_rad: float
) -> None:
    log = drive(_core(name), straight_line(), Pose2D(0.0, offset_m, angle_rad), 20.0)
    x = np.abs(log['xtrack'])
    t = np.asarray(log['t'])
    assert x[t > 12.0].max() < 0.05
    assert x.max() < abs(offset_m) + 1.0  # no runaway on the way
    assert np.mean(np.asarray(log['speed'])[t > 12.0]) > 2.0


@pytest.mark.parametrize(
    ('name', 'limit_m'), [('pure_pursuit', 0.3), ('stanley', 0.3), ('pid_follower', 0.35)]
)
def test_follows_the_curve_course_and_slows_in_the_arc(name: str, limit_m: float) -> None:
    line = curve_line()
    log = drive(_core(name), line, Pose2D(0.0, 0.0, 0.0), 25.0)
    arc = np.asarray(log['arc'])
    on = arc < line.arclength[-1] - 1.0
    assert np.abs(np.asarray(log['xtrack'])[on]).max() < limit_m
    assert arc[-1] > line.arclength[-1] - 0.5  # reached the end
    speed = np.asarray(log['speed'])
    in_arc = (arc > 10.0) & (arc < 18.0)
    # Lateral acceleration limit 1 m/s^2 on an 8 m radius: v <= sqrt(8) but the wheel limit and
    # the law's error slow it below top speed; on the straights it is at top.
    assert speed[in_arc].mean() < speed[(arc > 22.0) & (arc < 28.0)].mean()
    assert (speed * np.abs(log['yaw_rate'])).max() <= 1.0 + 1e-9


@pytest.mark.parametrize('name', CORES)
def test_speed_drops_with_error_and_with_curvature(name: str) -> None:
    near = _run_steady(_core(name), 0.1, 0.0).speed_mps
    far = _run_steady(_core(name), 1.2, 0.0).speed_mps
    assert far < near - 0.3
    tight = _run_steady(_core(name, max_lateral_accel_mps2=0.3), 0.6, 0.0)
    assert tight.speed_mps * abs(tight.yaw_rate_rps) <= 0.3 + 1e-9
    assert tight.speed_mps + abs(tight.yaw_rate_rps) * 0.9 / 2 <= 2.2 + 1e-9


@pytest.mark.parametrize('name', CORES)
def test_acceleration_is_limited_and_slowing_is_immediate(name: str) -> None:
    core = _core(name, max_accel_mps2=1.0)
    speeds = []
    for i in range(10):
        core.on_pose(0.0, 0.0, i * 0.05)
        speeds.append(core.step(i * 0.05).speed_mps)
    assert np.diff(speeds).max() <= 0.05 + 1e-9
    assert speeds[-1] == pytest.approx(0.5)


# ---------------------------------------------------------------- safety


@pytest.mark.parametrize('name', CORES)
def test_vision_loss_slows_holds_heading_then_stops(name: str) -> None:
    core = _core(name, lost_timeout_s=1.0, max_accel_mps2=5.0)
    for i in range(40):
        core.on_pose(0.3, 0.0, i * 0.05)
        core.step(i * 0.05)
    assert core.step(2.0).speed_mps > 1.0
    # No pose after t = 1.95: stale after 0.5 s.
    lost = core.step(2.6)
    assert lost.situation is Situation.VISION_LOST
    assert lost.speed_mps == pytest.approx(0.2 * 2.2)
    assert lost.yaw_rate_rps == 0.0
    stopped = core.step(3.7)
    assert stopped.situation is Situation.STOPPED
    assert (stopped.speed_mps, stopped.yaw_rate_rps) == (0.0, 0.0)
    assert core.counters['stale_pose_steps'] == 2
    # The line comes back: the cart starts again from standstill.
    core.on_pose(0.0, 0.0, 3.75)
    again = core.step(3.75)
    assert again.situation is Situation.LINE_CLEAR
    assert 0.0 < again.speed_mps <= 5.0 * 0.05 + 1e-9


@pytest.mark.parametrize('name', CORES)
def test_never_seen_line_means_stopped(name: str) -> None:
    cmd = _core(name).step(0.0)
    assert cmd.situation is Situation.STOPPED
    assert (cmd.speed_mps, cmd.yaw_rate_rps) == (0.0, 0.0)


@pytest.mark.parametrize('name', CORES)
def test_nan_pose_is_counted_ignored_and_leads_to_vision_loss(name: str) -> None:
    core = _core(name)
    assert core.on_pose(0.1, 0.0, 0.0)
    core.step(0.0)
    assert not core.on_pose(math.nan, 0.0, 0.1)
    assert not core.on_pose(0.1, math.inf, 0.1)
    assert not core.on_pose(0.1, 0.0, 0.1, x_m=math.nan)
    assert core.counters['nan_pose'] == 3
    cmd = core.step(0.1)
    assert math.isfinite(cmd.speed_mps) and math.isfinite(cmd.yaw_rate_rps)
    assert core.step(0.7).situation is Situation.VISION_LOST


@pytest.mark.parametrize('name', CORES)
def test_sonar_stop_distance_stops_and_stale_sonars_cap_the_speed(name: str) -> None:
    names = ['left', 'right']
    core = _core(name, **TWO, max_accel_mps2=10.0)
    for i in range(20):
        t = i * 0.05
        core.on_pose(0.0, 0.0, t)
        for n in names:
            core.on_range(n, math.inf, t)
        cmd = core.step(t)
    assert cmd.speed_mps == pytest.approx(2.2)
    core.on_range('right', 0.5, 1.0)
    core.on_pose(0.0, 0.0, 1.0)
    cmd = core.step(1.0)
    assert cmd.situation is Situation.EMERGENCY_STOP
    assert (cmd.speed_mps, cmd.yaw_rate_rps) == (0.0, 0.0)
    core.on_range('right', -math.inf, 1.05)  # REP-117 too close: 0 m
    core.on_pose(0.0, 0.0, 1.05)
    assert core.step(1.05).speed_mps == 0.0
    core.on_range('right', 3.0, 1.1)
    assert not core.on_range('right', math.nan, 1.1)
    assert not core.on_range('bogus', 1.0, 1.1)
    assert core.counters['nan_range'] == 1 and core.counters['unknown_sonar'] == 1
    # 'left' last reported at t = 0.95; stale after 1 s -> the speed is capped at 0.3 top.
    for i in range(30):
        t = 1.1 + i * 0.05
        core.on_pose(0.0, 0.0, t)
        core.on_range('right', 3.0, t)
        cmd = core.step(t)
    assert cmd.situation is Situation.LINE_CLEAR
    assert cmd.speed_mps == pytest.approx(0.42)  # blind_speed_mps
    assert core.counters['stale_sonar_steps'] > 0


def test_inconsistent_timeouts_are_a_config_error() -> None:
    cfg = StanleyConfig(lost_timeout_s=0.2, pose_timeout_s=0.5)
    with pytest.raises(ConfigError, match='lost_timeout_s'):
        Follower(cfg, Stanley(cfg))


def test_line_pose_helper_agrees_with_the_architecture_signs() -> None:
    # Cart right of a line along +x (y = -0.5), heading along it: the line is 0.5 m to the left.
    fx, fy, angle = line_pose(straight_line(), Pose2D(3.0, -0.5, 0.0))
    assert (fx, fy, angle) == pytest.approx((0.0, 0.5, 0.0))
    _, _, angle = line_pose(straight_line(), Pose2D(3.0, 0.0, 0.2))
    assert angle == pytest.approx(-0.2)  # cart turned left: the line turns clockwise relative


def test_configs_are_frozen_and_extend_the_common_fields() -> None:
    for _, cfg_cls in CORES.values():
        names = {f.name for f in dataclasses.fields(cfg_cls)}
        assert {'rate_hz', 'use_stamped', 'stop_distance_m', 'lost_timeout_s'} <= names
        with pytest.raises(dataclasses.FrozenInstanceError):
            cfg_cls().rate_hz = 1.0  # type: ignore[misc]


@pytest.mark.parametrize('name', CORES)
def test_params_file_names_every_field_with_its_default(name: str) -> None:
    path = Path(__file__).resolve().parents[1] / f'config/{name}.yaml'
    given = yaml.safe_load(path.read_text())[name]['ros__parameters']
    cfg = CORES[name][1]()
    assert given == params_file_view(cfg)


@pytest.mark.parametrize('name', CORES)
def test_an_echo_ahead_caps_the_speed_to_what_can_stop_before_the_stop_distance(name: str) -> None:
    names = ['left', 'right']
    core = _core(name, **TWO, max_accel_mps2=10.0)
    for i, rng in enumerate([math.inf] * 10 + [1.3] * 10):
        t = i * 0.05
        core.on_pose(0.0, 0.0, t)
        for n in names:
            core.on_range(n, rng, t)
        cmd = core.step(t)
    assert cmd.situation is Situation.OBSTACLE  # 1.3 m: the obstacle class, graded
    # 0.5 m of room at 0.9 m/s^2: sqrt(2 * 0.9 * 0.5) = 0.95 m/s, not the 2.2 m/s top speed.
    assert cmd.speed_mps == pytest.approx(math.sqrt(2 * 0.9 * 0.5))
