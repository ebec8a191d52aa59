"""Placing an obstacle from the echoes heard on the way to it (agv_follower.sightings)."""

from __future__ import annotations

import math

import pytest

from agv_follower import LineSample
from agv_follower.sightings import Heard, Sighting, fuse, look_through, to_line_frame

HALF_FOV = 0.5 * 0.5236
RADIUS = 0.3


def _echo(centre: tuple[float, float], sonar: tuple[float, float], yaw: float) -> Heard:
    """What a sonar at ``sonar`` (line frame) pointing ``yaw`` hears of a barrel at ``centre``,
    with the middle of its arc on the beam's axis (the worst guess one echo allows)."""
    r = math.hypot(centre[0] - sonar[0], centre[1] - sonar[1]) - RADIUS
    c, s = math.cos(yaw), math.sin(yaw)
    return Heard(sonar[0], sonar[1], c, s, r, sonar[0] + r * c, sonar[1] + r * s)


def test_echoes_heard_on_the_way_find_the_centre_the_arc_middles_miss() -> None:
    centre = (9.0, -0.9)  # a barrel 0.9 m right of the line, its side 0.6 m from it
    seen: list[Sighting] = []
    for k in range(20):  # the cart drives up the line from 5 m to 7 m
        travel = 5.0 + 0.1 * k
        for sy, yaw in ((-0.3, -0.2), (-0.6, -0.45)):  # two sonars, right of centre
            sonar = (travel + 1.1, sy)
            bearing = math.atan2(centre[1] - sonar[1], centre[0] - sonar[0])
            if abs(bearing - yaw) <= HALF_FOV:  # it hears the barrel
                seen = fuse(seen, [_echo(centre, sonar, yaw)], 0.6, RADIUS, HALF_FOV)
    assert len(seen) == 1
    q = seen[0]
    mids = [(h.mid_s_m, h.mid_d_m) for h in q.heard]
    mean_mid_d = sum(d for _, d in mids) / len(mids)
    assert abs(q.d_m - centre[1]) < 0.08
    assert abs(q.s_m - centre[0]) < 0.15
    assert abs(mean_mid_d - (centre[1] + RADIUS)) > 0.1  # the arc middles alone are off
    assert q.face(RADIUS) == pytest.approx((q.s_m - RADIUS, q.d_m + RADIUS))


def test_an_echo_far_from_every_sighting_is_another_obstacle() -> None:
    a = _echo((9.0, -0.9), (6.1, -0.3), -0.2)
    b = _echo((15.0, 0.8), (12.1, 0.3), 0.2)
    seen = fuse([], [a, b], 0.6, RADIUS, HALF_FOV)
    assert len(seen) == 2
    assert seen[0] == Sighting.first(a, RADIUS)  # one echo: the arc's middle, a radius deeper
    assert seen[1].d_m > 0.0


def test_a_reading_that_reached_past_a_sightings_place_looked_through_it() -> None:
    ghost = Sighting(9.0, 0.0, ())
    behind = (6.0, 0.0, 1.0, 0.0)  # a sonar 3 m short of it, its beam on it
    near = 3.0 - RADIUS

    def misses(sonar: tuple[float, float, float, float], r: float, reach: float = 5.0) -> int:
        return look_through([ghost], sonar, r, RADIUS, HALF_FOV, reach, 0.3)[0].misses

    # Past its near side by more than the margin and 5 % of the range, or nothing heard: a miss.
    assert misses(behind, near * 1.05 + 0.31) == 1
    assert misses(behind, math.inf) == 1
    # Heard at it, or nearer (something in front of it), or within the margin: none.
    assert misses(behind, near) == misses(behind, 1.0) == misses(behind, near * 1.05 + 0.29) == 0
    # Its centre off the middle half of the beam (the cone's edge may miss a barrel), beyond
    # reach, or behind the sonar: none.
    for off, counts in ((0.4, 1), (0.6, 0)):
        a = off * HALF_FOV
        assert misses((6.0, 0.0, math.cos(a), math.sin(a)), math.inf) == counts
    assert misses(behind, math.inf, reach=2.0) == 0
    assert misses((10.0, 0.0, 1.0, 0.0), math.inf) == 0
    # Misses add up; an echo that joins it again (the refit) starts them over.
    twice = look_through([ghost._replace(misses=1)], behind, math.inf, RADIUS, HALF_FOV, 5.0, 0.3)
    assert twice[0].misses == 2
    barrel = Sighting.first(_echo((9.0, 0.0), (6.0, 0.0), 0.0), RADIUS)
    again = fuse([barrel._replace(misses=1)], [_echo((9.0, 0.0), (6.2, 0.0), 0.0)], 0.6, RADIUS,
                 HALF_FOV)  # fmt: skip
    assert len(again) == 1 and again[0].misses == 0


def test_a_point_of_base_link_in_the_line_frame() -> None:
    # The line 0.5 m to the left, running along x: a point on it is 0.0 off it.
    line = LineSample(0.0, 0.5, 0.0, 0.0, 0.0)
    assert to_line_frame(line, 10.0, 2.0, 0.5) == pytest.approx((12.0, 0.0))
    assert to_line_frame(line, 10.0, 0.0, 0.0) == pytest.approx((10.0, -0.5))
    # On a left bend of 10 m radius the line at 2 m ahead has come 0.2 m left.
    bend = line._replace(curvature_1pm=0.1)
    assert to_line_frame(bend, 0.0, 2.0, 0.7)[1] == pytest.approx(0.0)


def test_the_compiled_fit_is_the_python_loop() -> None:
    import numpy as np

    from agv_follower.sightings import _FIT, _fit_py

    rng = np.random.default_rng(4)
    for n in (1, 2, 7, 40):
        sonar = np.column_stack([rng.uniform(0.0, 6.0, n), rng.uniform(-0.5, 0.5, n)])
        yaw = rng.uniform(-1.0, 1.0, n)
        r = rng.uniform(0.5, 5.0, n)
        u = np.column_stack([np.cos(yaw), np.sin(yaw)])
        heard = np.column_stack([sonar, u, r, sonar + r[:, None] * u])
        args = (heard, 8.0, -0.5, RADIUS, HALF_FOV, 4, 0.15, 0.5)
        assert _FIT.compile()(*args) == pytest.approx(_fit_py(*args), abs=1e-12)
