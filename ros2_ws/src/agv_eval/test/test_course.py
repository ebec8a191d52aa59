"""Course files: the shipped set loads, the world part is the simulator's, bad input is named."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from agv_eval.course import course_from_dict, find_course, load_course, shipped_courses
from agv_eval.errors import CourseError
from agv_sim.world import load_world

PAPER_CASES = {'straight', 'curved', 'angular', 'extreme'}
MORE = {'s_curve', 'hairpin', 'hill', 'dashed', 'obstacle_curve', 'chicane'}


def test_shipped_courses_include_the_paper_cases_and_six_more():
    names = {load_course(p).name for p in shipped_courses()}
    assert names >= PAPER_CASES | MORE


@pytest.mark.parametrize('path', shipped_courses(), ids=lambda p: p.stem)
def test_a_course_file_is_a_world_file_the_simulator_reads_unchanged(path: Path):
    course = load_course(path)
    world = load_world(path)
    np.testing.assert_allclose(course.world.line.points, world.line.points)
    assert course.world.obstacles == world.obstacles
    assert course.duration_s > 0.0
    assert 0.1 <= course.speed_limit_mps <= 2.2


@pytest.mark.parametrize('path', shipped_courses(), ids=lambda p: p.stem)
def test_shipped_obstacles_do_not_sit_on_the_line_or_outside_the_lane_by_accident(path: Path):
    course = load_course(path)
    for ob in course.world.obstacles:
        d, _, _ = course.world.line.project([[ob.x, ob.y]])
        assert 0.5 < abs(d[0]) < 3.0, f'{course.name}: obstacle at ({ob.x}, {ob.y}) is {d[0]} m off'


def test_noise_and_success_sections_are_read():
    course = load_course(find_course('angular'))
    assert course.noise.camera_loss_script.startswith('blank@2.2-2.6;')
    assert course.noise.sonar_miss_prob == pytest.approx(0.05)
    assert course.success.max_cross_track_m == pytest.approx(0.6)
    assert course.paper_case == 'Angular Path'


def test_dashed_course_has_gaps_and_hill_course_has_elevation():
    dashed = load_course(find_course('dashed'))
    assert not dashed.world.line.painted(np.arange(0.0, 10.0, 0.05)).all()
    hill = load_course(find_course('hill'))
    z = hill.world.terrain.height(hill.world.line.points[:, 0], hill.world.line.points[:, 1])
    assert z.max() > 0.8


def test_defaults_fill_a_bare_world():
    course = course_from_dict({'line': {'points': [[0, 0], [5, 0]]}}, Path('bare.yaml'))
    assert course.name == 'bare'
    assert course.line_length_m == pytest.approx(5.0)
    assert math.isfinite(course.lane_half_width_m)


def test_unknown_top_level_key_is_refused_by_name():
    with pytest.raises(CourseError, match='unknown top-level keys'):
        course_from_dict({'line': {'points': [[0, 0], [5, 0]]}, 'noyse': {}}, Path('x.yaml'))


def test_bad_numbers_are_named():
    doc = {'line': {'points': [[0, 0], [5, 0]]}, 'noise': {'sonar': {'miss_prob': 2.0}}}
    with pytest.raises(CourseError, match=r'noise\.sonar\.miss_prob'):
        course_from_dict(doc, Path('x.yaml'))
    doc = {'line': {'points': [[0, 0], [5, 0]]}, 'duration_s': 'long'}
    with pytest.raises(CourseError, match='duration_s: expected a number'):
        course_from_dict(doc, Path('x.yaml'))


def test_broken_world_part_and_missing_file_name_the_file(tmp_path: Path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text(yaml.safe_dump({'line': {'segments': [{'spiral': 3}]}}))
    with pytest.raises(CourseError, match=r'bad\.yaml.*unknown segment kind'):
        load_course(bad)
    with pytest.raises(CourseError, match='cannot read course file'):
        load_course(tmp_path / 'missing.yaml')
    with pytest.raises(CourseError, match='no course'):
        find_course('nowhere')


BASE = {'line': {'segments': [{'straight': 10.0}]}}


@pytest.mark.parametrize(
    ('extra', 'path'),
    [
        ({'noise': {'camera': {'noise_sdt': 3.0}}}, "noise.camera: unknown keys ['noise_sdt']"),
        ({'noise': {'sonr': {}}}, "noise: unknown keys ['sonr']"),
        (
            {'obstacles': [{'type': 'cylinder', 'raduis': 0.3}]},
            "obstacles[0]: unknown keys ['raduis']",
        ),
        ({'terrain': {'type': 'plane', 'slopex': 0.1}}, "terrain: unknown keys ['slopex']"),
        ({'terrain': {'type': 'hills', 'hills': [{'x': 1, 'hight': 2}]}}, 'terrain.hills[0]'),
        ({'success': {'max_cross_track': 0.3}}, "success: unknown keys ['max_cross_track']"),
        ({'lane': {'half_width': 1.0}}, "lane: unknown keys ['half_width']"),
        ({'start': {'yaw': 90}}, "start: unknown keys ['yaw']"),
        ({'line': {'segments': [{'arc': {'radius': 5, 'angle': 90}}]}}, 'line.segments[0].arc'),
        ({'line': {'segments': [{'straight': 5}], 'dash': {'on': 1}}}, 'line.dash'),
        (
            {'noise': {'camera': {'loss_script': ['blank@5-4']}}},
            "noise.camera.loss_script item 'blank@5-4': need finite start < end",
        ),
        (
            {'noise': {'camera': {'loss_script': 'flash@1-2'}}},
            "noise.camera.loss_script item 'flash@1-2'",
        ),
    ],
)
def test_a_nested_typo_or_a_bad_loss_script_is_refused_with_its_path(extra, path) -> None:
    with pytest.raises(CourseError) as err:
        course_from_dict({**BASE, **extra}, Path('typo.yaml'))
    assert path in str(err.value)
