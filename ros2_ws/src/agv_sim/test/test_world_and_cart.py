from __future__ import annotations

import math

import numpy as np
import pytest

from agv_common.errors import ConfigError
from agv_sim.cart import CartModel, CartParams, CartState
from agv_sim.world import Terrain, load_world, world_from_dict


def test_segments_build_a_line_with_left_arcs_positive() -> None:
    w = world_from_dict(
        {'line': {'segments': [{'straight': 5.0}, {'arc': {'radius': 2.0, 'angle_deg': 90}}]}}
    )
    assert w.line.points[-1] == pytest.approx([7.0, 2.0], abs=1e-9)
    dist, heading, arc = w.line.project([[2.0, 0.5], [2.0, -0.25]])
    assert dist == pytest.approx([0.5, -0.25])
    assert heading == pytest.approx([0.0, 0.0])
    assert arc == pytest.approx([2.0, 2.0])


def _project_every_segment(points: np.ndarray, xy: np.ndarray):
    """The nearest foot over all segments (the first of equals): what Line.project must give."""
    a, seg = points[:-1], np.diff(points, axis=0)
    len2 = np.maximum((seg**2).sum(axis=1), 1e-12)
    rel = xy[:, None, :] - a[None]
    t = np.clip((rel * seg[None]).sum(axis=2) / len2[None], 0.0, 1.0)
    d2 = ((xy[:, None, :] - (a[None] + t[..., None] * seg[None])) ** 2).sum(axis=2)
    k = np.argmin(d2, axis=1)
    i = np.arange(len(xy))
    cross = seg[k, 0] * rel[i, k, 1] - seg[k, 1] * rel[i, k, 0]
    arc = np.concatenate([[0.0], np.cumsum(np.sqrt(len2))])
    return (
        np.sqrt(d2[i, k]) * np.where(cross >= 0.0, 1.0, -1.0),
        np.arctan2(seg[k, 1], seg[k, 0]),
        arc[k] + t[i, k] * np.sqrt(len2[k]),
    )


def test_projection_on_the_k_d_tree_equals_the_search_over_every_segment() -> None:
    # A hairpin, a self-crossing figure and uneven vertex spacing: near segments that are not
    # the nearest vertex's neighbours, and ties between branches.
    w = world_from_dict(
        {
            'line': {
                'segments': [
                    {'straight': 4.0},
                    {'arc': {'radius': 1.5, 'angle_deg': 180}},
                    {'straight': 6.0},
                    {'arc': {'radius': 2.0, 'angle_deg': -270}},
                    {'straight': 5.0},
                ]
            }
        }
    )
    line = w.line
    rng = np.random.default_rng(4)
    lo, hi = line.points.min(axis=0) - 3.0, line.points.max(axis=0) + 3.0
    xy = np.concatenate([rng.uniform(lo, hi, (2000, 2)), line.points, line.points + 0.013])
    for got, want in zip(line.project(xy), _project_every_segment(line.points, xy), strict=True):
        np.testing.assert_array_equal(got, want)
    assert all(len(v) == 0 for v in line.project(np.zeros((0, 2))))
    # A long segment whose ends are both farther than another branch's vertex: the foot on it
    # is still found.
    hook = world_from_dict({'line': {'points': [[0, 0], [10, 0], [10, 3], [5, 3]]}}).line
    dist, _, arc = hook.project([[5.0, 0.5]])
    assert dist == pytest.approx([0.5]) and arc == pytest.approx([5.0])


def test_dashes_and_raycast_against_cylinders_and_boxes() -> None:
    w = world_from_dict(
        {
            'line': {'points': [[0, 0], [10, 0]], 'dash': {'on_m': 1.0, 'off_m': 0.5}},
            'obstacles': [
                {'type': 'cylinder', 'x': 5.0, 'y': 0.0, 'radius': 0.3},
                {'type': 'box', 'x': 0.0, 'y': 3.0, 'length': 2.0, 'width': 1.0},
            ],
        }
    )
    assert list(w.line.painted([0.5, 1.2, 1.6])) == [True, False, True]
    d = w.raycast([0.0, 0.0], [[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0]])
    assert d == pytest.approx([4.7, 2.5, math.inf])


@pytest.mark.parametrize(
    ('doc', 'match'),
    [
        ({}, 'line: give either points or segments'),
        ({'line': {'points': [[0, 0]]}}, 'at least two'),
        ({'line': {'segments': [{'spiral': 1}]}}, 'unknown segment kind'),
        ({'line': {'points': [[0, 0], [1, 0]]}, 'terrain': {'type': 'lava'}}, 'terrain.type'),
        ({'line': {'points': [[0, 0], [1, 0]], 'width_m': 'wide'}}, 'width_m'),
        ({'line': {'points': [[0, 0], [1, 0]]}, 'obstacles': [{'type': 'cone'}]}, 'obstacles'),
    ],
)
def test_bad_world_descriptions_name_the_problem(doc: dict, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        world_from_dict(doc)


def test_a_broken_world_file_is_a_config_error(tmp_path) -> None:
    bad = tmp_path / 'w.yaml'
    bad.write_text('line: [unclosed')
    with pytest.raises(ConfigError, match='cannot read world file'):
        load_world(bad)
    with pytest.raises(ConfigError, match='cannot read'):
        load_world(tmp_path / 'missing.yaml')


def test_terrain_gradient_matches_finite_differences() -> None:
    t = Terrain(slope_x=0.05, hills=((3.0, 1.0, 0.8, 2.0),))
    gx, gy = t.gradient(2.0, 0.5)
    h = 1e-5
    assert gx == pytest.approx((t.height(2 + h, 0.5) - t.height(2 - h, 0.5)) / (2 * h), rel=1e-5)
    assert gy == pytest.approx((t.height(2, 0.5 + h) - t.height(2, 0.5 - h)) / (2 * h), rel=1e-5)


def test_cart_coasts_to_a_stop_and_rolls_back_on_a_slope() -> None:
    flat = CartModel(CartParams())
    s = CartState(v=1.0)
    for _ in range(20000):
        flat.step(s, 0.0, 0.0, 0.001)
    assert abs(s.v) < 0.01
    hill = CartModel(CartParams(), Terrain(slope_x=0.1))
    s = CartState()
    for _ in range(2000):
        hill.step(s, 0.0, 0.0, 0.001)
    assert s.v < -0.1 and s.x < 0.0


def test_equal_torques_drive_straight_and_opposite_torques_pivot() -> None:
    m = CartModel(CartParams())
    s = CartState()
    for _ in range(1000):
        m.step(s, 2.0, 2.0, 0.001)
    assert s.v > 0.0 and s.y == 0.0 and s.yaw == 0.0
    s = CartState()
    for _ in range(1000):
        m.step(s, -2.0, 2.0, 0.001)
    assert s.w > 0.0 and np.hypot(s.x, s.y) < 1e-9
