"""The cart's URDF as data: the mounts every package reads, and the transforms it implies.

One file (``urdf/agv_cart.urdf``) says where the wheels, the camera and the six sonars are. The
sonar driver's names, the simulator's transducers and camera, the controllers' sonar sectors and
the wheel geometry all take their defaults from it, and ``description_publisher`` puts the same
file on ``/robot_description`` and its fixed joints on ``/tf_static``, so what RViz or Foxglove
draws is what the software assumed. Plain Python (xml.etree), no rclpy.
"""

from __future__ import annotations

import functools
import math
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

from agv_common.errors import ConfigError
from agv_common.share import share_path
from agv_common.transforms import quaternion_from_rpy

__all__ = [
    'CartDescription',
    'Joint',
    'SonarMount',
    'default_description',
    'default_urdf_path',
    'load_description',
    'parse_description',
]

_SONAR = re.compile(r'^sonar_([a-z][a-z0-9_]*)_link$')


@dataclass(frozen=True)
class Joint:
    """One URDF joint: its type, the parent and child frames and the origin (xyz [m], rpy [rad])."""

    name: str
    type: str
    parent: str
    child: str
    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float]
    axis: tuple[float, float, float] = (1.0, 0.0, 0.0)  # unit length (the parser normalises it)

    @functools.cached_property
    def quaternion(self) -> tuple[float, float, float, float]:
        """The origin's rotation; a joint's moves are turned after it, every message."""
        return quaternion_from_rpy(*self.rpy)


@dataclass(frozen=True)
class SonarMount:
    """A transducer in base_link: position [m] and axis yaw [rad, CCW]."""

    name: str
    x_m: float
    y_m: float
    z_m: float
    yaw_rad: float

    @property
    def frame(self) -> str:
        return f'sonar_{self.name}_link'


@dataclass(frozen=True)
class CartDescription:
    """What the URDF says, in the units the packages use."""

    urdf: str  # the file's text, as /robot_description carries it
    joints: tuple[Joint, ...]
    sonars: tuple[SonarMount, ...]  # left to right, as the file lists them
    track_m: float
    wheel_radius_m: float
    camera_xyz_m: tuple[float, float, float]  # camera_link in base_link
    camera_tilt_rad: float  # optical axis below horizontal
    camera_yaw_rad: float
    body_length_m: float
    body_width_m: float

    @property
    def body_half_length_m(self) -> float:
        return self.body_length_m / 2.0

    @property
    def body_half_width_m(self) -> float:
        return self.body_width_m / 2.0

    @property
    def fixed_joints(self) -> tuple[Joint, ...]:
        """What /tf_static carries: every fixed joint."""
        return tuple(j for j in self.joints if j.type == 'fixed')

    @property
    def wheel_joints(self) -> tuple[Joint, ...]:
        """What joint_states moves: the continuous joints."""
        return tuple(j for j in self.joints if j.type in ('continuous', 'revolute'))


def _floats(text: str | None, n: int, where: str) -> tuple[float, ...]:
    try:
        values = tuple(float(v) for v in (text or ' '.join(['0'] * n)).split())
    except ValueError:
        values = ()
    if len(values) != n or not all(math.isfinite(v) for v in values):
        msg = f'{where}: expected {n} finite numbers, got {text!r}'
        raise ConfigError(msg)
    return values


def _vec3(text: str | None, where: str) -> tuple[float, float, float]:
    x, y, z = _floats(text, 3, where)
    return x, y, z


def _joint(el: ET.Element) -> Joint:
    name = el.get('name', '')
    parent, child, origin = el.find('parent'), el.find('child'), el.find('origin')
    if not name or parent is None or child is None:
        msg = f'joint {name!r}: needs a name, a parent and a child'
        raise ConfigError(msg)
    where = f'joint {name!r}'
    xyz = _vec3(origin.get('xyz') if origin is not None else None, where)
    rpy = _vec3(origin.get('rpy') if origin is not None else None, where)
    axis_el = el.find('axis')
    axis = _vec3(axis_el.get('xyz'), where) if axis_el is not None else (1.0, 0.0, 0.0)
    norm = math.sqrt(sum(a * a for a in axis))
    if not norm > 0.0:
        msg = f'{where}: axis {axis} has no direction'
        raise ConfigError(msg)
    axis = (axis[0] / norm, axis[1] / norm, axis[2] / norm)
    return Joint(
        name, el.get('type', ''), parent.get('link', ''), child.get('link', ''), xyz, rpy, axis
    )


def _cylinder_radius(root: ET.Element, link: str) -> float:
    cyl = root.find(f"link[@name='{link}']/collision/geometry/cylinder")
    if cyl is None:
        cyl = root.find(f"link[@name='{link}']/visual/geometry/cylinder")
    if cyl is None:
        msg = f'link {link!r}: no cylinder geometry to read the wheel radius from'
        raise ConfigError(msg)
    return _floats(cyl.get('radius'), 1, f'link {link!r}')[0]


def parse_description(text: str, where: str = 'URDF') -> CartDescription:
    """The cart from URDF text; ConfigError (naming what is missing) for anything unusable."""
    try:
        root = ET.fromstring(text)
    except ET.ParseError as err:
        msg = f'{where}: not XML: {err}'
        raise ConfigError(msg) from None
    if root.tag != 'robot':
        msg = f'{where}: the root element is <{root.tag}>, not <robot>'
        raise ConfigError(msg)
    try:
        joints = tuple(_joint(el) for el in root.findall('joint'))
        by_name = {j.name: j for j in joints}
        for need in ('left_wheel_joint', 'right_wheel_joint', 'camera_joint'):
            if need not in by_name:
                msg = f'no joint {need!r}'
                raise ConfigError(msg)
        sonars = []
        for j in joints:
            m = _SONAR.match(j.child)
            if m and j.type == 'fixed' and j.parent == 'base_link':
                sonars.append(SonarMount(m.group(1), *j.xyz, j.rpy[2]))
        left, right = by_name['left_wheel_joint'], by_name['right_wheel_joint']
        track = left.xyz[1] - right.xyz[1]
        if track <= 0.0:
            msg = 'the left wheel must be to the left of the right one (y)'
            raise ConfigError(msg)
        body = root.find("link[@name='base_link']/collision/geometry/box")
        size = _floats(body.get('size') if body is not None else None, 3, 'base_link box')
        cam = by_name['camera_joint']
        return CartDescription(
            urdf=text,
            joints=joints,
            sonars=tuple(sonars),
            track_m=track,
            wheel_radius_m=_cylinder_radius(root, left.child),
            camera_xyz_m=cam.xyz,
            camera_tilt_rad=cam.rpy[1],
            camera_yaw_rad=cam.rpy[2],
            body_length_m=size[0],
            body_width_m=size[1],
        )
    except ConfigError as err:
        msg = f'{where}: {err}'
        raise ConfigError(msg) from None


def load_description(path: str | Path) -> CartDescription:
    try:
        text = Path(path).read_text(encoding='utf-8')
    except (OSError, UnicodeDecodeError) as err:
        msg = f'cannot read the cart description {path}: {err}'
        raise ConfigError(msg) from None
    return parse_description(text, str(path))


def default_urdf_path() -> Path:
    return share_path('agv_description', 'urdf', 'agv_cart.urdf')


@functools.cache
def default_description() -> CartDescription:
    """The shipped cart (read once per process)."""
    return load_description(default_urdf_path())
