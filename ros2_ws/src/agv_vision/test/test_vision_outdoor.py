"""The tracker core outdoors (agv_sim.outdoor): shade, glare, streaks, dashes, tight curves.

Each case is a 66-frame drive with the cart weaving about the line and odometry between frames;
the targets are the vision issue's, asserted over two drives each (``scripts/bench vision`` scores
five).
"""

from __future__ import annotations

import pytest

from agv_sim.outdoor import CASES, Score, evaluate
from agv_vision.calibration import load_calibration
from agv_vision.line_tracker_node import default_calibration_path
from agv_vision.tracker import LineTracker, TrackerConfig

CAL = load_calibration(default_calibration_path())


def _score(name: str, seeds: tuple[int, ...] = (0, 1), **cfg: object) -> Score:
    scores = [
        evaluate(CASES[name], lambda: LineTracker(TrackerConfig(**cfg), CAL, (640, 480)), s)
        for s in seeds
    ]
    return Score(
        sum(s.frames for s in scores),
        sum(s.tracked for s in scores),
        sum(s.wrong for s in scores),
        max(s.max_distance_err_m for s in scores),
        max(s.max_angle_err_deg for s in scores),
        max(s.max_curvature_err for s in scores),
    )


@pytest.mark.parametrize(
    ('name', 'tracked'),
    [
        ('exposure_0.5', 0.95),
        ('shadow_50', 0.90),
        ('low_contrast_170_200', 0.95),
        ('soft_glare_120', 0.0),
        ('streak_24_48', 0.0),
        ('dashes_0.3_0.3', 0.90),
        ('dashes_1.0_0.5', 0.95),
    ],
)
def test_outdoor_scenes_are_tracked_and_never_wrong(name: str, tracked: float) -> None:
    sc = _score(name)
    assert sc.wrong == 0, sc  # glare, streaks and the rest: lost is allowed, wrong is not
    assert sc.tracked_fraction >= tracked, sc
    assert sc.max_distance_err_m < 0.03 and sc.max_angle_err_deg < 2.0, sc


@pytest.mark.parametrize('name', ['curve_r5', 'curve_r5_weave', 'curve_r8'])
def test_a_tight_curve_is_measured_at_base_link(name: str) -> None:
    sc = _score(name)
    assert sc.tracked == sc.frames, sc
    assert sc.max_distance_err_m < 0.03, sc  # the chord of two windows: 31 cm on 5 m
    assert sc.max_angle_err_deg < 2.0, sc
    assert sc.max_curvature_err < 0.10, sc  # relative


def test_without_odometry_each_frame_stands_alone_and_a_curve_is_still_measured() -> None:
    from agv_sim.outdoor import frames

    tracker = LineTracker(TrackerConfig(), CAL, (640, 480))
    worst = 0.0
    for img, f in frames(CASES['curve_r5'], 0):
        res = tracker.process(img)  # no motion: no memory, no bridging
        assert res.line is not None and not res.line.bridged
        worst = max(worst, abs(res.line.curvature_1pm - f.curvature_1pm))
    assert worst < 0.05  # [1/m]: three windows alone, 25 % of 1/5 m


def test_a_gap_longer_than_the_bridge_is_loss() -> None:
    """Dashes 1.0 / 0.5 bridged with no memory at all: the gaps are loss, never a guess."""
    sc = _score('dashes_1.0_0.5', bridge_m=0.0, memory_m=0.0)
    assert sc.wrong == 0
    assert sc.tracked < sc.frames
