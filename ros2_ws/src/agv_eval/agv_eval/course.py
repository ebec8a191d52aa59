"""Course files: a world file (agv_sim.world) plus noise, speed limit, duration and success.

The world part is read unchanged by ``agv_sim.world.world_from_dict``, so the same file is passed
to cart_sim, camera_sim and sonar_sim as their ``world``; the extra sections are ignored there and
read here (schema: docs/courses.md). The noise section maps onto the simulators' parameters.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from agv_common.config import check_keys
from agv_common.errors import ConfigError
from agv_common.share import share_path
from agv_eval.errors import CourseError
from agv_sim.camera import parse_loss_script
from agv_sim.world import World, world_from_dict

__all__ = [
    'Course',
    'Noise',
    'Success',
    'course_from_dict',
    'courses_dir',
    'find_course',
    'load_course',
    'shipped_courses',
]

_TOP_KEYS = {
    'name',
    'description',
    'paper_case',
    'start',
    'terrain',
    'line',
    'obstacles',
    'lane',
    'noise',
    'speed_limit_mps',
    'duration_s',
    'success',
}


@dataclass(frozen=True)
class Noise:
    """Sensor noise of a course; the run's seed is added to the seeds so seeds give new draws."""

    camera_loss_script: str = ''  # camera_sim loss_script, e.g. 'blank@5-6; glare@8-9' [s]
    camera_noise_std: float = 3.0  # camera_sim noise_std [grey levels]
    camera_seed: int = 0  # added to the run seed
    sonar_noise_frac: float = 0.01  # sonar_sim noise_frac [fraction of range, one sigma]
    sonar_miss_prob: float = 0.02  # sonar_sim miss_prob [probability per firing]
    sonar_seed: int = 1  # added to the run seed


@dataclass(frozen=True)
class Success:
    """What counts as success: completion plus limits on errors, departures and contacts."""

    end_tolerance_m: float = 1.5  # completion: foot of the cart within this of the line's end [m]
    max_cross_track_m: float = 0.5  # [m]
    max_lane_departures: int = 0
    max_collisions: int = 0
    settle_cross_track_m: float = 0.10  # settling band for the paper's settling time [m]
    settle_heading_deg: float = 5.0  # settling band for the paper's settling time [deg]


@dataclass(frozen=True)
class Course:
    name: str
    path: Path
    world: World
    description: str = ''
    paper_case: str = ''  # Table 1 row this course reproduces, if any
    lane_half_width_m: float = 1.5  # lane edges either side of the line; inf: no lane [m]
    noise: Noise = field(default_factory=Noise)
    speed_limit_mps: float = 1.8  # the controller's top speed on this course [m/s]
    duration_s: float = 60.0  # sim time allowed [s]
    success: Success = field(default_factory=Success)

    @property
    def line_length_m(self) -> float:
        return float(self.world.line.arclength[-1])


def _num(section: dict[str, Any], key: str, default: float, where: str, lo: float, hi: float):
    value = section.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int | float):
        msg = f'{where}{key}: expected a number, got {value!r}'
        raise CourseError(msg)
    if not (math.isfinite(value) or value == math.inf) or not lo <= value <= hi:
        msg = f'{where}{key}: must be within [{lo}, {hi}], got {value!r}'
        raise CourseError(msg)
    return value


def _section(doc: dict[str, Any], key: str, known: set[str], where: str = '') -> dict[str, Any]:
    """``doc[key]`` as a mapping with only ``known`` keys; CourseError names the path."""
    try:
        return check_keys(doc.get(key) or {}, known, f'{where}{key}')
    except ConfigError as err:
        raise CourseError(str(err)) from None


def course_from_dict(doc: Any, path: Path, name: str | None = None) -> Course:
    """Build a Course; CourseError names the offending key."""
    if not isinstance(doc, dict):
        msg = 'a course file must be a YAML mapping'
        raise CourseError(msg)
    unknown = sorted(set(doc) - _TOP_KEYS)
    if unknown:
        msg = f'unknown top-level keys {unknown} (known: {sorted(_TOP_KEYS)})'
        raise CourseError(msg)
    try:
        world = world_from_dict(doc)
    except ConfigError as err:
        raise CourseError(str(err)) from None
    except (TypeError, ValueError, KeyError, AttributeError) as err:
        msg = f'malformed world part: {err!r}'
        raise CourseError(msg) from None
    nz = _section(doc, 'noise', {'camera', 'sonar'})
    cam = _section(nz, 'camera', {'loss_script', 'noise_std', 'seed'}, 'noise.')
    son = _section(nz, 'sonar', {'noise_frac', 'miss_prob', 'seed'}, 'noise.')
    loss = cam.get('loss_script', '')
    if isinstance(loss, list):
        loss = '; '.join(str(x) for x in loss)
    if not isinstance(loss, str):
        msg = f'noise.camera.loss_script: expected a string or list, got {loss!r}'
        raise CourseError(msg)
    try:
        parse_loss_script(loss)  # what camera_sim would refuse mid-run, refused here
    except ConfigError as err:
        msg = f'noise.camera.{err}'
        raise CourseError(msg) from None
    noise = Noise(
        camera_loss_script=loss,
        camera_noise_std=float(_num(cam, 'noise_std', 3.0, 'noise.camera.', 0.0, 255.0)),
        camera_seed=int(_num(cam, 'seed', 0, 'noise.camera.', 0, 2**30)),
        sonar_noise_frac=float(_num(son, 'noise_frac', 0.01, 'noise.sonar.', 0.0, 1.0)),
        sonar_miss_prob=float(_num(son, 'miss_prob', 0.02, 'noise.sonar.', 0.0, 1.0)),
        sonar_seed=int(_num(son, 'seed', 1, 'noise.sonar.', 0, 2**30)),
    )
    sc = _section(doc, 'success', set(Success.__dataclass_fields__))
    success = Success(
        end_tolerance_m=float(_num(sc, 'end_tolerance_m', 1.5, 'success.', 0.0, 100.0)),
        max_cross_track_m=float(_num(sc, 'max_cross_track_m', 0.5, 'success.', 0.0, 100.0)),
        max_lane_departures=int(_num(sc, 'max_lane_departures', 0, 'success.', 0, 10**6)),
        max_collisions=int(_num(sc, 'max_collisions', 0, 'success.', 0, 10**6)),
        settle_cross_track_m=float(_num(sc, 'settle_cross_track_m', 0.1, 'success.', 0.0, 10.0)),
        settle_heading_deg=float(_num(sc, 'settle_heading_deg', 5.0, 'success.', 0.0, 90.0)),
    )
    lane = _section(doc, 'lane', {'half_width_m'})
    text = doc.get('description', '')
    return Course(
        name=str(doc.get('name') or name or path.stem.removesuffix('.course')),
        path=path,
        world=world,
        description=str(text).strip(),
        paper_case=str(doc.get('paper_case', '')),
        lane_half_width_m=float(_num(lane, 'half_width_m', 1.5, 'lane.', 0.1, math.inf)),
        noise=noise,
        speed_limit_mps=float(_num(doc, 'speed_limit_mps', 1.8, '', 0.1, 5.0)),
        duration_s=float(_num(doc, 'duration_s', 60.0, '', 0.1, 36000.0)),
        success=success,
    )


def load_course(path: str | Path) -> Course:
    """Read a course YAML file; CourseError names the file and the key."""
    p = Path(path)
    try:
        doc = yaml.safe_load(p.read_text(encoding='utf-8'))
    except (OSError, yaml.YAMLError) as err:
        msg = f'cannot read course file {p}: {err}'
        raise CourseError(msg) from None
    try:
        return course_from_dict(doc, p.resolve())
    except CourseError as err:
        msg = f'{p}: {err}'
        raise CourseError(msg) from None


def courses_dir() -> Path:
    """The shipped courses: the installed share directory, else the source tree."""
    return share_path('agv_eval', 'config', 'courses')


def shipped_courses() -> list[Path]:
    """Every shipped course file, sorted by name."""
    return sorted(courses_dir().glob('*.yaml'))


def find_course(name_or_path: str) -> Path:
    """A course by file path, or by the name of a shipped course (``curved``)."""
    p = Path(name_or_path)
    if p.suffix in ('.yaml', '.yml') and p.is_file():
        return p
    cand = courses_dir() / f'{name_or_path}.yaml'
    if cand.is_file():
        return cand
    names = ', '.join(q.stem for q in shipped_courses())
    msg = f'no course {name_or_path!r}: give a course file or one of {names}'
    raise CourseError(msg)
