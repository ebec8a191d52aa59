"""The follower shell's core without ROS: perception, supervisor, speed law, the loop."""

from __future__ import annotations

import math
from typing import Any

import pytest

from agv_common.errors import ConfigError
from agv_follower import (
    Follower,
    FollowerConfig,
    LineSample,
    Memberships,
    Percept,
    Perception,
    Recovery,
    Situation,
    Steer,
    arc_offset,
    chord_sample,
    dominant,
    memberships,
    ramp,
    shape,
    target_speed,
)

S = Situation


class Straight:
    """A law that steers a fixed curvature at full speed fraction, and records its inputs."""

    warn_counters = ('bad',)

    def __init__(self, kappa: float = 0.0, frac: float = 1.0) -> None:
        self.kappa, self.frac = kappa, frac
        self.counters = {'bad': 0}
        self.seen: list[tuple[LineSample, Percept, Memberships]] = []

    def steer(
        self, line: LineSample, p: Percept, m: Memberships, speed_mps: float, dt_s: float
    ) -> Steer:
        self.seen.append((line, p, m))
        return Steer(self.kappa, True, 0.0, self.frac)


def _follower(law: Any = None, **kw: Any) -> Follower:
    return Follower(FollowerConfig(**kw), law or Straight())


def _drive(f: Follower, t0: float, t1: float, ranges: dict[str, float] | None = None) -> Any:
    cmd = None
    for i in range(round((t1 - t0) / 0.05)):
        t = t0 + i * 0.05
        f.on_pose(0.0, 0.0, t)
        for n in f.cfg.sonar_names:
            f.on_range(n, (ranges or {}).get(n, math.inf), t)
        cmd = f.step(t)
    return cmd


# ---------------------------------------------------------------- perception


def test_chord_sample_is_the_line_through_the_end_points_with_the_circle_curvature() -> None:
    r = 8.0
    pts = [(r * math.sin(s / r), r * (1 - math.cos(s / r))) for s in (1.6, 2.4, 3.2)]
    line = chord_sample(pts, 1.0)
    assert line is not None
    assert line.curvature_1pm == pytest.approx(1 / r)  # bends left: > 0
    assert line.angle_rad == pytest.approx(math.atan2(pts[2][1] - pts[0][1], pts[2][0] - pts[0][0]))
    # The foot of the perpendicular lies on the chord and is perpendicular to it.
    ux, uy = math.cos(line.angle_rad), math.sin(line.angle_rad)
    assert line.x_m * ux + line.y_m * uy == pytest.approx(0.0, abs=1e-12)
    mirrored = chord_sample([(x, -y) for x, y in pts], 1.0)
    assert mirrored is not None and mirrored.curvature_1pm == pytest.approx(-1 / r)
    two = chord_sample([(1.0, 0.0), (2.0, 1.0)], 0.0)
    assert two is not None and math.isnan(two.curvature_1pm)
    assert two.angle_rad == pytest.approx(math.pi / 4)
    assert (two.x_m, two.y_m) == pytest.approx((0.5, -0.5))
    assert chord_sample([(1.0, 0.0)], 0.0) is None
    assert chord_sample([(1.0, 0.0), (1.0, 0.0)], 0.0) is None


def test_arc_offset_is_the_circle_of_the_chords_curvature_through_its_two_ends() -> None:
    for r in (12.0, -5.0):  # bending left, then right

        def on(a: float, r: float = r) -> tuple[float, float]:
            """The point arc length a along a circle tangent to x at base_link."""
            return abs(r) * math.sin(a / abs(r)), r * (1.0 - math.cos(a / abs(r)))

        line = chord_sample([on(1.27), on(1.73), on(2.41)], 0.0)
        assert line is not None
        c, s = math.cos(line.angle_rad), math.sin(line.angle_rad)
        ends = [(x - line.x_m) * c + (y - line.y_m) * s for x, y in (on(1.27), on(2.41))]
        assert (line.chord_from_m, line.chord_to_m) == pytest.approx(ends)
        for a in (0.0, 1.5, 4.0, 6.0):  # behind, between and beyond the windows
            dx, dy = on(a)[0] - line.x_m, on(a)[1] - line.y_m
            assert -dx * s + dy * c == pytest.approx(arc_offset(line, dx * c + dy * s), abs=1e-9)
    tangent = LineSample(0.0, 0.0, 0.0, 0.1, 0.0)  # no chord (line/pose): tangent at the foot
    assert arc_offset(tangent, 3.0) == pytest.approx(10.0 - math.sqrt(100.0 - 9.0))
    assert arc_offset(tangent, 30.0) == pytest.approx(10.0)  # beyond the half-turn: held there
    assert arc_offset(tangent._replace(curvature_1pm=math.nan), 3.0) == 0.0


def test_perception_counts_bad_input_and_judges_freshness() -> None:
    p = Perception(FollowerConfig())
    assert not p.on_line(LineSample(0.0, math.nan, 0.0, math.nan, 0.0))
    assert not p.on_line(LineSample(0.0, 0.1, 0.0, math.inf, 0.0))  # NaN curvature only
    assert p.on_line(LineSample(0.0, 0.1, 0.0, math.nan, 0.0))
    assert not p.on_range('bogus', 1.0, 0.0)
    assert not p.on_range('center_left', math.nan, 0.0)
    assert p.counters['nan_pose'] == 2
    assert p.counters['unknown_sonar'] == 1 and p.counters['nan_range'] == 1
    seen = p.observe(0.1)
    assert seen.line is not None and seen.lost_for_s == 0.0 and seen.blind  # no ranges yet
    stale = p.observe(0.7)  # older than pose_timeout_s
    assert stale.line is None and stale.lost_for_s == pytest.approx(0.6)
    assert Perception(FollowerConfig()).observe(0.0).lost_for_s == math.inf  # never seen


def test_echoes_are_points_in_base_link_and_only_those_ahead_in_the_path_close_it() -> None:
    p = Perception(FollowerConfig(contact_stop_m=0.25))
    for n in FollowerConfig().sonar_names:
        p.on_range(n, math.inf, 0.0)
    assert p.observe(0.0).echoes == () and not p.observe(0.0).blind
    p.on_range('center_left', 2.0, 0.0)  # straight ahead from (1.2, 0.12)
    p.on_range('left_corner', 0.3, 0.0)  # beside the body at 60 degrees
    seen = p.observe(0.0)
    by = {e.name: e for e in seen.echoes}
    assert (by['center_left'].x_m, by['center_left'].y_m) == pytest.approx((3.2, 0.12))
    assert seen.nearest_m == pytest.approx(0.3)
    assert seen.path_gap_m == pytest.approx(2.0)  # the corner echo is not in the path
    p.on_range('left_corner', 0.2, 0.0)  # nearer than contact_stop_m: in the path wherever it is
    assert p.observe(0.0).path_gap_m == pytest.approx(0.2)
    p.on_range('left_corner', 0.3, 0.0)
    # The right-hand centre sonar hears nothing within its cone: the left one's echo cannot lie
    # on the right part of its arc, so the arc's middle lies left of the beam's axis.
    _, mid_y = seen.arc_middle(by['center_left'])
    assert 0.12 < mid_y < 0.12 + 2.0 * math.tan(0.5 * FollowerConfig().sonar_fov_rad)
    p.on_range('center_left', -math.inf, 0.1)  # REP-117 too close: 0 m
    assert p.observe(0.1).path_gap_m == 0.0


def test_the_compiled_arc_middles_are_the_python_loop() -> None:
    import numpy as np

    from agv_follower.perception import _ARC_MIDDLES, _arc_middles_py

    p = Perception(FollowerConfig())
    rng = np.random.default_rng(2)
    for _ in range(50):
        ranges = rng.uniform(0.2, 6.0, 6)
        ranges[rng.uniform(size=6) < 0.3] = math.inf  # nothing in that cone
        ranges[rng.uniform(size=6) < 0.15] = math.nan  # not fresh
        args = (p._mount_rows, ranges, p._neighbours, p._arc_dirs, p._cos_half, 0.15)
        a, b = np.full((6, 2), -1.0), np.full((6, 2), -1.0)
        _ARC_MIDDLES.compile()(*args, a)
        _arc_middles_py(*args, b)
        np.testing.assert_array_equal(a, b)


def test_mount_lists_must_match_the_names() -> None:
    with pytest.raises(ConfigError, match='sonar_x_m'):
        Perception(FollowerConfig(sonar_names=['a', 'b']))
    with pytest.raises(ConfigError, match='lost_timeout_s'):
        Perception(FollowerConfig(lost_timeout_s=0.2, pose_timeout_s=0.5))
    Perception(FollowerConfig(sonar_names=[]))  # no sonars at all


# ---------------------------------------------------------------- supervisor


def test_ramp_and_memberships_grade_the_classes() -> None:
    assert ramp(0.5, 0.0, 1.0) == 0.5 and ramp(2.0, 0.0, 1.0) == 1.0 and ramp(-1, 0, 1) == 0
    assert ramp(2.0, 3.0, 1.0) == 0.5  # falling
    cfg = FollowerConfig()
    line = LineSample(0.0, 0.0, 0.35, math.nan, 0.0)
    p = Percept(line, 0.0, 0.0, (), 2.0, math.inf, False)
    m = memberships(p, cfg)
    assert m.obstacle == pytest.approx(0.5)  # 2 m between far 3 m and near 1 m
    assert m.curve == pytest.approx(0.5)  # 0.35 rad between 0.25 and 0.45
    assert m.line == pytest.approx(0.5)
    assert dominant(m) is S.OBSTACLE
    assert dominant(Memberships(0.2, 0.7)) is S.SHARP_CURVE
    assert dominant(Memberships(0.0, 0.2)) is S.LINE_CLEAR
    assert memberships(p._replace(nearest_m=math.inf), cfg).obstacle == 0.0


def test_recovery_stops_waits_backs_off_and_drives_on_once_clear() -> None:
    cfg = FollowerConfig(stop_distance_m=0.5, stop_wait_s=2.0, back_off_mps=0.2)
    r = Recovery(cfg)
    assert r.update(3.0, 0.0, 0.05) is None
    assert r.update(0.4, 1.0, 0.05) is S.EMERGENCY_STOP
    assert r.update(0.4, 2.9, 0.05) is S.EMERGENCY_STOP  # still waiting
    assert r.update(0.4, 3.0, 0.05) is S.BACKING_OFF
    t, gap = 3.0, 0.4
    while r.update(gap, t, 0.05) is S.BACKING_OFF:
        t += 0.05
        gap += 0.2 * 0.05  # backing away from it
    assert gap >= 0.5 + 0.5 - 1e-9  # backed off until clear to stop + back_off_clear_m
    assert r.back_offs == 1
    assert r.update(gap, t + 0.05, 0.05) is None  # clear: drive on
    # A way that clears while waiting: drive on at once.
    assert r.update(0.3, 10.0, 0.05) is S.EMERGENCY_STOP
    assert r.update(0.7, 10.5, 0.05) is None


def test_backing_off_ends_after_back_off_max_m_even_if_still_blocked() -> None:
    r = Recovery(FollowerConfig(stop_wait_s=0.5, back_off_mps=0.2, back_off_max_m=0.1))
    states = [r.update(0.1, 0.05 * i, 0.05) for i in range(40)]
    first = states.index(S.BACKING_OFF)
    assert first == 10  # after stop_wait_s
    run = states[first:].index(S.EMERGENCY_STOP)
    assert run == pytest.approx(0.1 / (0.2 * 0.05), abs=1)  # back_off_max_m at back_off_mps
    assert states[first + run + 10] is S.BACKING_OFF  # waits again, then backs off again


# ---------------------------------------------------------------- speed law


def test_speed_law_caps_blind_and_braking_and_keeps_the_curvature() -> None:
    cfg = FollowerConfig()
    steer = Steer(0.0, True, 0.0)
    assert target_speed(cfg, steer, blind=False, path_gap_m=math.inf) == 2.2
    assert target_speed(cfg, steer, blind=True, path_gap_m=math.inf) == 0.42
    v = target_speed(cfg, steer, blind=False, path_gap_m=1.3)
    assert v == pytest.approx(math.sqrt(2 * 0.9 * (1.3 - 0.8)))
    assert target_speed(cfg, Steer(0.0, True, 1.0), blind=False, path_gap_m=math.inf) == 1.1
    assert target_speed(cfg, Steer(0.0, True, 0.0, 3.0), blind=False, path_gap_m=math.inf) == 2.2
    v, w = shape(cfg, Steer(0.5, True, 0.0), 2.2, 2.2, 0.05)
    assert w == pytest.approx(0.5 * v)  # the path holds while slowed
    assert v == pytest.approx(math.sqrt(1.0 / 0.5))  # lateral acceleration 1 m/s^2
    v, w = shape(cfg, Steer(5.0, False, 0.0), 2.2, 2.2, 0.05)
    assert w == 1.2 and v == pytest.approx(1.0 / 1.2)
    v, _ = shape(cfg, steer, 2.2, 0.0, 0.05)
    assert v == pytest.approx(0.05)  # max_accel_mps2 x dt


# ---------------------------------------------------------------- the loop


def test_follower_drives_at_top_speed_and_passes_percept_and_memberships() -> None:
    law = Straight(kappa=0.1)
    f = _follower(law, max_accel_mps2=10.0)
    cmd = _drive(f, 0.0, 2.0)
    assert cmd.situation is S.LINE_CLEAR
    assert cmd.yaw_rate_rps == pytest.approx(0.1 * cmd.speed_mps)
    line, p, m = law.seen[-1]
    assert line.y_m == 0.0 and not p.blind and m.obstacle == 0.0
    assert f.counters['steps'] == 40 and 'bad' in f.counters


def test_vision_loss_creeps_holding_the_heading_then_stops() -> None:
    f = _follower(max_accel_mps2=10.0)
    _drive(f, 0.0, 2.0)
    lost = f.step(2.6)
    assert lost.situation is S.VISION_LOST and lost.yaw_rate_rps == 0.0
    assert lost.speed_mps == pytest.approx(0.2 * 2.2)
    assert f.step(5.1).situation is S.STOPPED and f.step(5.1).speed_mps == 0.0
    assert _follower().step(0.0).situation is S.STOPPED  # never seen a line


def test_an_echo_in_the_path_stops_then_backs_off_and_never_freezes() -> None:
    f = _follower(max_accel_mps2=10.0, stop_distance_m=0.5)
    _drive(f, 0.0, 1.0)
    cmd = _drive(f, 1.0, 1.5, {'center_left': 0.3})
    assert cmd.situation is S.EMERGENCY_STOP and (cmd.speed_mps, cmd.yaw_rate_rps) == (0, 0)
    cmd = _drive(f, 1.5, 3.6, {'center_left': 0.3})
    assert cmd.situation is S.BACKING_OFF and cmd.speed_mps == pytest.approx(-0.2)
    cmd = _drive(f, 3.6, 4.0)  # the way clears
    assert cmd.situation is S.LINE_CLEAR and cmd.speed_mps > 0.0
    assert f.counters['back_offs'] == 1 and f.transitions >= 4
