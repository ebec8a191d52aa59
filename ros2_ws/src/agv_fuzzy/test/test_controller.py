"""The fuzzy steering law in the follower core, driven with explicit times: signs, top speed,
curvature, the blend, obstacle shifts, and the rule files it is made of."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import pytest
import yaml

from agv_common.config import params_file_view
from agv_common.errors import ConfigError
from agv_follower import Follower, LineSample, Memberships, Percept, Situation, chord_sample
from agv_follower.perception import Echo
from agv_fuzzy.controller import (
    ControllerConfig,
    FuzzyLaw,
    Pass,
    load_engines,
    lookahead_offset,
    planned_shift,
    scheduled_lookahead,
)
from agv_fuzzy.design import (
    BOUNDS,
    Design,
    load_design,
    rulebase_texts,
    with_params,
    write_design,
)
from agv_fuzzy.design import main as design_main
from agv_fuzzy.errors import RuleBaseError

CONFIG = Path(__file__).resolve().parents[1] / 'config'
NAMES = ControllerConfig().sonar_names
ENGINES = load_engines(ControllerConfig())


def _follower(**kw: Any) -> Follower:
    cfg = dataclasses.replace(ControllerConfig(), **kw)
    return Follower(cfg, FuzzyLaw(cfg, *ENGINES))


def _drive(f: Follower, t0: float, t1: float, distance: float, ranges: dict | None = None) -> Any:
    cmd = None
    for i in range(round((t1 - t0) / 0.05)):
        t = t0 + i * 0.05
        f.on_pose(distance, 0.0, t)
        for n in NAMES:
            f.on_range(n, (ranges or {}).get(n, math.inf), t)
        cmd = f.step(t)
    return cmd


def _law() -> FuzzyLaw:
    return FuzzyLaw(ControllerConfig(), *ENGINES)


def _percept(*echoes: Echo, now: float = math.nan) -> Percept:
    return Percept(None, 0.0, 0.0, echoes, math.inf, math.inf, False, now_s=now)


ON_LINE = LineSample(0.0, 0.0, 0.0, 0.0, 0.0)


def test_line_to_the_left_turns_left_and_a_straight_reaches_top_speed() -> None:
    left = _drive(_follower(), 0.0, 3.0, 0.3)
    right = _drive(_follower(), 0.0, 3.0, -0.3)
    centred = _drive(_follower(), 0.0, 3.0, 0.0)
    assert left.situation is Situation.LINE_CLEAR
    assert left.yaw_rate_rps > 0.1
    assert right.yaw_rate_rps == pytest.approx(-left.yaw_rate_rps, abs=1e-9)
    assert abs(centred.yaw_rate_rps) < 1e-9
    assert centred.speed_mps == pytest.approx(2.2)  # top speed on a straight
    assert centred.speed_mps > left.speed_mps > 0.5  # off the line: slower


def test_the_error_is_the_lines_offset_at_the_lookahead() -> None:
    assert lookahead_offset(LineSample(0.0, 0.5, 0.0, math.nan, 0.0), 0.0, 1.5) == 0.5
    assert lookahead_offset(LineSample(0.0, 0.5, 0.0, math.nan, 0.0), 0.3, 1.5) == 0.8
    a = 0.2  # a line through base_link at angle a: its point 1.5 m away
    assert lookahead_offset(LineSample(0.0, 0.0, a, math.nan, 0.0), 0.0, 1.5) == pytest.approx(
        1.5 * math.sin(a)
    )
    far = LineSample(0.0, 3.0, 0.0, math.nan, 0.0)  # beyond the look-ahead: the nearest point
    assert lookahead_offset(far, 0.0, 1.5) == pytest.approx(3.0)


def test_the_lookahead_shortens_on_tight_curves_only_where_the_schedule_says() -> None:
    assert scheduled_lookahead(ControllerConfig(), 0.9) == 1.5  # shipped: one look-ahead
    cfg = dataclasses.replace(
        ControllerConfig(),
        lookahead_tight_m=1.2,
        lookahead_kappa_low_1pm=0.1,
        lookahead_kappa_high_1pm=0.3,
    )
    assert scheduled_lookahead(cfg, 0.05) == 1.5
    assert scheduled_lookahead(cfg, -0.2) == pytest.approx(1.35)  # either turn, linear between
    assert scheduled_lookahead(cfg, 0.5) == pytest.approx(1.2)
    step = dataclasses.replace(cfg, lookahead_kappa_high_1pm=0.1)
    assert [scheduled_lookahead(step, k) for k in (0.09, 0.1)] == [1.5, 1.2]
    # The law schedules on the line's curvature, not on the line engine's clipped input.
    law = FuzzyLaw(cfg, *ENGINES)
    assert law._kappa_bounds[1] < 0.5
    line = LineSample(0.0, 0.0, 0.2, 0.5, 0.0)  # at an angle: the offset grows with look-ahead
    s = law.steer(line, _percept(), Memberships(0.0, 0.0), 1.0, 0.05)
    assert s.error_m == pytest.approx(lookahead_offset(line, 0.0, 1.2, 0.0))  # a kink: chord


def test_the_error_is_taken_on_the_arc_the_windows_measure_and_on_the_chord_at_a_kink() -> None:
    r = 7.0  # s_curve's arcs, and its windows 1.27-2.41 m ahead

    def on(a: float) -> tuple[float, float]:
        return r * math.sin(a / r), r * (1.0 - math.cos(a / r))

    line = chord_sample([on(1.27), on(1.73), on(2.41)], 0.0)
    assert line is not None
    on_circle = 1.5**2 / (2.0 * r)  # the offset of the circle's point 1.5 m from base_link
    assert lookahead_offset(line, 0.0, 1.5) == pytest.approx(on_circle, abs=1e-3)
    chord = lookahead_offset(line, 0.0, 1.5, 0.0)
    assert chord - on_circle == pytest.approx(0.015, abs=0.002)  # the chord reads it farther in
    law, p, m = _law(), _percept(), Memberships(0.0, 0.0)
    assert law.steer(line, p, m, 1.0, 0.05).error_m == pytest.approx(on_circle, abs=1e-3)
    cfg = law.cfg  # between arc_kappa_low_1pm and arc_kappa_high_1pm, from one to the other
    mid = line._replace(curvature_1pm=0.5 * (cfg.arc_kappa_low_1pm + cfg.arc_kappa_high_1pm))
    half = 0.5 * (lookahead_offset(mid, 0.0, 1.5) + lookahead_offset(mid, 0.0, 1.5, 0.0))
    assert law.steer(mid, p, m, 1.0, 0.05).error_m == pytest.approx(half)
    kink = line._replace(curvature_1pm=0.6)  # a corner's chords read a tight curve
    assert law.steer(kink, p, m, 1.0, 0.05).error_m == pytest.approx(chord)


def test_the_curvature_input_is_measured_or_from_the_angle_rate() -> None:
    law = _law()
    p = _percept()._replace(angle_rate_rps=0.1)
    m = Memberships(0.0, 0.0)
    assert law._curvature(ON_LINE._replace(curvature_1pm=math.nan), p, 1.0) == pytest.approx(0.1)
    assert law._curvature(ON_LINE._replace(curvature_1pm=math.nan), p, 0.1) == 0.0  # too slow
    bent = law.steer(ON_LINE._replace(curvature_1pm=0.1), p, m, 1.0, 0.05)
    assert bent.is_curvature and bent.value > 0.0  # the arc ahead bends left


def test_the_curve_membership_blends_in_the_sharp_curve_engine() -> None:
    line = LineSample(0.0, 0.1, 0.6, math.nan, 0.0)
    p = _percept()
    alone = _law().steer(line, p, Memberships(0.0, 0.0), 1.0, 0.05)
    curve = _law().steer(line, p, Memberships(0.0, 1.0), 1.0, 0.05)
    half = _law().steer(line, p, Memberships(0.0, 0.5), 1.0, 0.05)
    assert half.value == pytest.approx((alone.value + curve.value) / 2)
    assert half.speed_fraction == pytest.approx((alone.speed_fraction + curve.speed_fraction) / 2)
    assert curve.speed_fraction < alone.speed_fraction  # the sharp-curve engine is slower


def _echo(x: float, y: float, stamp: float = math.nan) -> Echo:
    return Echo('center_right', math.hypot(x - 1.2, y), x, y, stamp)


def test_a_barrel_right_of_the_line_shifts_the_followed_line_left_while_the_body_passes() -> None:
    law = _law()
    m = Memberships(1.0, 0.0)
    # A barrel centred 0.9 m right of the line (its side 0.6 m from it): its front, which the
    # sonar hears, 1 m ahead of the body front; then heard again, 0.05 m nearer.
    s = law.steer(ON_LINE, _percept(_echo(2.2, -0.9, 0.0), now=0.0), m, 1.0, 0.05)
    assert law.shift_m == pytest.approx(-0.6 + 0.6 + Design()['clearance_m'], abs=0.06)
    assert s.value > 0.0  # steer left, away from it
    assert s.speed_fraction < 1.0
    law.steer(ON_LINE, _percept(_echo(2.15, -0.9, 0.05), now=0.05), m, 1.0, 0.05)
    held = law.shift_m
    assert len(law._seen[0].heard) == 2 and held > 0.3  # confirmed: the fit moved it a little
    for _ in range(40):  # 2 m at 1 m/s, unheard: the body is abreast of it
        law.steer(ON_LINE, _percept(), m, 1.0, 0.05)
    assert law.shift_m == pytest.approx(held, abs=0.02)
    for _ in range(60):  # 3 m more: the body is past it, and it is let go
        law.steer(ON_LINE, _percept(), m, 1.0, 0.05)
    assert law.shift_m == 0.0


def test_an_echo_fresh_for_several_steps_is_placed_once_from_where_it_was_heard() -> None:
    # A sonar fires a few times a second; its echo stays fresh for several 20 Hz steps, while
    # the cart drives on at 1 m/s. It joins its obstacle once, from where the sonar heard it.
    m = Memberships(1.0, 0.0)
    law = _law()
    for k in range(6):
        law.steer(ON_LINE, _percept(_echo(2.2, -0.9, 0.0), now=0.05 * k), m, 1.0, 0.05)
    (sighting,) = law._seen
    assert len(sighting.heard) == 1
    # Heard 0.1 s before the step (0.1 m back): the obstacle is 0.1 m nearer than one heard at
    # the step's instant at the same range.
    late, now = _law(), _law()
    for law, stamp in ((late, 0.1), (now, 0.2)):
        law.steer(ON_LINE, _percept(now=0.1), m, 1.0, 0.1)
        law.steer(ON_LINE, _percept(_echo(2.2, -0.9, stamp), now=0.2), m, 1.0, 0.1)
    assert now._seen[0].s_m - late._seen[0].s_m == pytest.approx(0.1, abs=1e-9)


def test_an_obstacle_heard_once_counts_only_while_that_echo_is_fresh() -> None:
    # One echo's place (the middle of its arc) can be far off; a second one confirms it.
    m = Memberships(1.0, 0.0)
    law = _law()
    law.steer(ON_LINE, _percept(_echo(2.2, -0.9, 0.0), now=0.0), m, 1.0, 0.05)
    law.steer(ON_LINE, _percept(_echo(2.2, -0.9, 0.0), now=0.05), m, 1.0, 0.05)
    assert law.shift_m > 0.3
    law.steer(ON_LINE, _percept(now=0.1), m, 1.0, 0.05)  # the sonar heard nothing since
    assert law.shift_m == 0.0
    assert len(law._seen) == 1  # remembered: a second echo would confirm it


def test_an_obstacle_whose_place_the_sonars_look_through_is_forgotten() -> None:
    # Two echoes place a barrel 0.9 m right of the line; then every sonar hears nothing, twice,
    # and right_front's beam holds that place: nothing is there (an arc's middle far off the
    # barrel that echoed). It is forgotten, and the pass let go; with forget_misses 0 it is held.
    m = Memberships(1.0, 0.0)
    shifts = []
    for forget in (2, 0):
        law = FuzzyLaw(dataclasses.replace(ControllerConfig(), forget_misses=forget), *ENGINES)
        law.steer(ON_LINE, _percept(_echo(2.2, -0.9, 0.0), now=0.0), m, 1.0, 0.05)
        law.steer(ON_LINE, _percept(_echo(2.15, -0.9, 0.05), now=0.05), m, 1.0, 0.05)
        assert law.shift_m > 0.3
        for k in (1, 2):
            t = 0.05 + 0.05 * k
            p = _percept(now=t)._replace(readings=tuple((n, math.inf, t) for n in NAMES))
            law.steer(ON_LINE, p, m, 1.0, 0.05)
            law.steer(ON_LINE, p._replace(now_s=t + 0.01), m, 1.0, 0.01)  # read once
            if k == 1:
                assert len(law._seen) == 1  # one look through it so far
        shifts.append(law.shift_m)
        assert len(law._seen) == (0 if forget else 1)
    assert shifts[0] == 0.0 and shifts[1] > 0.3


def test_echoes_after_the_clock_went_back_are_heard() -> None:
    # A looped bag or a restarted simulation: stamps start over below the last one fused.
    m = Memberships(1.0, 0.0)
    law = _law()
    law.steer(ON_LINE, _percept(_echo(2.2, -0.9, 5.0), now=5.0), m, 1.0, 0.05)
    law.steer(ON_LINE, _percept(_echo(2.15, -0.9, 1.0), now=1.0), m, 1.0, 0.05)
    assert len(law._seen[0].heard) == 2


def test_the_plan_holds_each_pass_ramps_between_them_and_lets_go() -> None:
    chicane = [Pass(7.5, 10.7, 0.4), Pass(13.8, 17.0, -0.5)]
    assert planned_shift(chicane, 3.0, 3.0) == 0.0  # before the first ramp
    assert planned_shift(chicane, 6.0, 3.0) == pytest.approx(0.2)  # half way up it
    assert planned_shift(chicane, 9.0, 3.0) == pytest.approx(0.4)
    # 3.1 m between them, under two ramps: straight from one shift to the other.
    assert planned_shift(chicane, 12.25, 3.0) == pytest.approx(-0.05)
    assert planned_shift(chicane, 15.0, 3.0) == pytest.approx(-0.5)
    assert planned_shift(chicane, 18.5, 3.0) == pytest.approx(-0.25)
    assert planned_shift(chicane, 20.5, 3.0) == 0.0
    # Overlapping the same way: the larger over both; the opposite way: the first to its end.
    assert planned_shift([Pass(1, 3, 0.4), Pass(2, 4, 0.6)], 2.5, 1.0) == pytest.approx(0.6)
    assert planned_shift([Pass(1, 3, 0.4), Pass(2, 4, -0.6)], 2.5, 1.0) == pytest.approx(0.4)
    assert planned_shift([Pass(1, 3, 0.4), Pass(2, 4, -0.6)], 3.5, 1.0) == pytest.approx(-0.6)
    assert planned_shift([], 1.0, 1.0) == 0.0


def test_an_echo_beside_the_way_the_cart_heads_asks_for_nothing() -> None:
    law = _law()
    # 1.3 m right of the cart (beyond body_half_width_m + obstacle_corridor_m), though the line
    # bends toward it: a barrel beyond a corner.
    line = LineSample(0.0, 0.0, -0.6, -0.3, 0.0)
    law.steer(line, _percept(_echo(3.0, -1.3)), Memberships(1.0, 0.0), 1.0, 0.05)
    assert law.shift_m == 0.0


def test_a_shift_that_cannot_be_made_is_not_asked_for() -> None:
    law = _law()
    # Dead on the line: a pass needs half the body plus the clearance, over max_shift_m.
    law.steer(ON_LINE, _percept(_echo(2.2, 0.0)), Memberships(1.0, 0.0), 1.0, 0.05)
    assert law.shift_m == 0.0


def test_no_shift_drives_toward_the_side_the_face_is_on() -> None:
    # A barrel centred 0.4 m left of the line, its face 0.1 m left of it: between passing left
    # of a face on the line and right of one farther left, the engine asks for a small shift
    # left, into the barrel. No pass is planned (neither side has room: the braking law stops).
    assert ENGINES[2].evaluate({'side': 0.1, 'ahead': 1.0}).outputs['shift'] > 0.1
    law = _law()
    law.steer(ON_LINE, _percept(_echo(2.2, 0.4)), Memberships(1.0, 0.0), 1.0, 0.05)
    (sighting,) = law._seen
    assert sighting.face(law.cfg.obstacle_radius_m)[1] == pytest.approx(0.1, abs=0.05)
    assert law.shift_m == 0.0


def test_a_barrel_in_the_path_stops_the_cart_at_the_stop_distance() -> None:
    f = _follower(max_accel_mps2=10.0)
    _drive(f, 0.0, 1.0, 0.0)
    cmd = _drive(f, 1.0, 1.5, 0.0, {'center_left': 0.4, 'center_right': 0.4})
    assert cmd.situation is Situation.EMERGENCY_STOP and cmd.speed_mps == 0.0


def test_rule_bases_with_other_inputs_are_refused() -> None:
    cfg = ControllerConfig(line_rules=str(CONFIG / 'obstacle_avoidance.rules.yaml'))
    with pytest.raises(RuleBaseError, match="gives the inputs \\['error', 'curvature'\\]"):
        load_engines(cfg)


def test_the_params_file_sets_every_field_and_the_design_it_was_made_from() -> None:
    ours = yaml.safe_load((CONFIG / 'fuzzy_controller.yaml').read_text())
    params = ours['fuzzy_controller']['ros__parameters']
    assert set(params) == set(params_file_view(ControllerConfig()))  # the URDF's fields aside
    design = load_design(CONFIG / 'fuzzy_design.yaml')
    for k, v in design.node_params().items():
        assert params[k] == pytest.approx(v)
    for name, text in rulebase_texts(design).items():  # the shipped rule files are its output
        assert (CONFIG / name).read_text() == text


def test_design_values_are_clamped_to_their_bounds_and_unknown_names_refused(
    tmp_path: Path,
) -> None:
    # Inside, not on, the bounds: CMA-ES moves a start on a bound inward.
    assert all(lo < d < hi for d, lo, hi in BOUNDS.values())
    d = Design({'lookahead_m': 99.0})
    assert d['lookahead_m'] == BOUNDS['lookahead_m'][2]
    with pytest.raises(ValueError, match='unknown design parameters'):
        Design({'lookahed_m': 1.0})
    bad = tmp_path / 'd.yaml'
    bad.write_text('design: {lookahead_m: fast}\n')
    with pytest.raises(ConfigError, match='must be numbers'):
        load_design(bad)
    bad.write_text('[1, 2')
    with pytest.raises(ConfigError, match='cannot read'):
        load_design(bad)


def test_shipping_a_design_writes_its_rule_files_and_its_node_parameters(tmp_path: Path) -> None:
    shipped = (CONFIG / 'fuzzy_controller.yaml').read_text()
    values = load_design(CONFIG / 'fuzzy_design.yaml').values
    tuned = Design({**values, 'lookahead_tight_m': 1.3, 'shift_margin_m': 0.25, 'error_1': 0.2})
    write_design(tuned, tmp_path / 'tuned')
    args = [str(tmp_path / 'tuned' / 'fuzzy_design.yaml'), str(tmp_path)]
    # A params file without one of the design's parameters: refused before anything is written.
    lines = [ln for ln in shipped.splitlines(True) if 'lookahead_tight_m:' not in ln]
    (tmp_path / 'fuzzy_controller.yaml').write_text(''.join(lines))
    assert design_main(args) == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ['fuzzy_controller.yaml', 'tuned']
    (tmp_path / 'fuzzy_controller.yaml').write_text(shipped)
    assert design_main(args) == 0
    doc = yaml.safe_load((tmp_path / 'fuzzy_controller.yaml').read_text())
    params = doc['fuzzy_controller']['ros__parameters']
    assert params['lookahead_tight_m'] == 1.3 and params['shift_margin_m'] == 0.25
    for name, text in rulebase_texts(tuned).items():
        assert (tmp_path / name).read_text() == text


def test_with_params_rewrites_values_and_keeps_comments() -> None:
    text = 'n:\n  ros__parameters:\n    lookahead_m: 1.5   # why\n    other: 2\n'
    assert (
        with_params(text, {'lookahead_m': 1.25}).splitlines()[2] == '    lookahead_m: 1.25   # why'
    )
    with pytest.raises(ValueError, match="'missing'"):
        with_params(text, {'missing': 1.0})
