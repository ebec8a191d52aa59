"""agv_eval.agreement: which metric differences between two modes of one run are tolerated."""

from __future__ import annotations

import math

from agv_eval.agreement import disagreements

BASE = {
    'completed': True,
    'success': True,
    'collisions': 0,
    'rms_cross_track_m': 0.0200,
    'completion_time_s': 17.58,
    'settling_time_s': math.nan,
}


def test_equal_runs_agree():
    assert disagreements(BASE, dict(BASE)) == []


def test_a_difference_within_the_tolerance_is_accepted_and_one_beyond_it_named():
    assert disagreements(BASE, {**BASE, 'rms_cross_track_m': 0.0215}) == []  # 0.002 + 10 %
    out = disagreements(BASE, {**BASE, 'rms_cross_track_m': 0.03})
    assert out == ['rms_cross_track_m: 0.02 vs 0.03']
    assert disagreements(BASE, {**BASE, 'completion_time_s': 17.70}) != []


def test_outcomes_and_unlisted_metrics_must_be_equal():
    assert disagreements(BASE, {**BASE, 'success': False}) == ['success: True vs False']
    assert disagreements(BASE, {**BASE, 'collisions': 1}) == ['collisions: 0 vs 1']
    assert disagreements({'new_metric': 1.0}, {'new_metric': 1.0001}) != []


def test_no_value_agrees_only_with_no_value():
    assert disagreements(BASE, {**BASE, 'settling_time_s': None}) == []
    assert disagreements(BASE, {**BASE, 'settling_time_s': 2.0}) != []
    assert disagreements(BASE, {k: v for k, v in BASE.items() if k != 'collisions'}) != []
