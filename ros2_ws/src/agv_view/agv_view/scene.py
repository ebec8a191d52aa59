"""Plain data to Foxglove scene messages: the course, the cart's footprint, the sonar cones and the
tracker's window ground points and fitted line. No ROS here: the node passes lists and arrays.

The course is drawn in ``odom`` (the simulator's world frame, where the cart starts at the course's
start pose); the footprint and the tracker in ``base_link``; each sonar cone in its
``sonar_<name>_link``, so the 3D panel places them with the frame transforms (``frames.py``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from foxglove.messages import (
    Color,
    CubePrimitive,
    CylinderPrimitive,
    LinePrimitive,
    LinePrimitiveLineType,
    Point3,
    Pose,
    Quaternion,
    SceneEntity,
    SceneUpdate,
    SpherePrimitive,
    TextPrimitive,
    Timestamp,
    Vector3,
)
from numpy.typing import ArrayLike, NDArray

from agv_common.transforms import yaw_quaternion
from agv_eval.course import Course
from agv_sim.world import Obstacle

__all__ = [
    'CourseGeometry',
    'SonarCone',
    'cart_scene',
    'course_geometry',
    'course_scene',
    'footprint_entity',
    'lane_edges',
    'sonar_entity',
    'timestamp',
    'tracker_entity',
]

Array = NDArray[np.float64]

ODOM = 'odom'
BASE = 'base_link'
_LIFT_M = 0.01  # drawn this far above the terrain, so the ground grid does not hide it [m]
_SAMPLE_M = 0.1  # the course line is drawn from points this far apart [m]

LINE_COLOUR = Color(r=1.0, g=1.0, b=1.0, a=1.0)
EDGE_COLOUR = Color(r=1.0, g=0.8, b=0.0, a=1.0)
OBSTACLE_COLOUR = Color(r=0.9, g=0.35, b=0.1, a=0.9)
BODY_COLOUR = Color(r=0.2, g=0.5, b=1.0, a=0.35)
OUTLINE_COLOUR = Color(r=0.2, g=0.5, b=1.0, a=1.0)
ECHO_COLOUR = Color(r=1.0, g=0.2, b=0.2, a=0.35)
NO_ECHO_COLOUR = Color(r=0.6, g=0.6, b=0.6, a=0.12)
POINT_COLOUR = Color(r=0.0, g=1.0, b=1.0, a=1.0)
FIT_COLOUR = Color(r=1.0, g=0.0, b=1.0, a=1.0)
CHORD_COLOUR = Color(r=0.0, g=1.0, b=0.3, a=1.0)
TEXT_COLOUR = Color(r=1.0, g=1.0, b=1.0, a=1.0)


class CourseGeometry(NamedTuple):
    """What the view draws of a course, in odom."""

    name: str
    line: Array  # (N, 3) points along the line [m]
    painted: NDArray[np.bool_]  # (N - 1,) whether paint covers each segment (dashes)
    line_width_m: float
    lane_half_width_m: float  # inf: no lane edges
    left_edge: Array  # (N, 3); empty without a lane
    right_edge: Array
    obstacles: tuple[Obstacle, ...]
    obstacle_z_m: Array  # (K,) terrain height under each obstacle [m]


class SonarCone(NamedTuple):
    """One transducer's reading for drawing: its name, the range [m] (``inf``: no echo) and the
    full cone angle [rad]."""

    name: str
    range_m: float
    fov_rad: float


def timestamp(ns: int) -> Timestamp:
    """A Foxglove timestamp of ``ns`` nanoseconds (negative clamps to 0)."""
    ns = max(0, int(ns))
    return Timestamp(ns // 1_000_000_000, ns % 1_000_000_000)


def _pt(p: Sequence[float] | Array) -> Point3:
    return Point3(x=float(p[0]), y=float(p[1]), z=float(p[2]) if len(p) > 2 else 0.0)


def _yaw_pose(x: float, y: float, z: float, yaw: float) -> Pose:
    qx, qy, qz, qw = yaw_quaternion(yaw)
    return Pose(position=Vector3(x=x, y=y, z=z), orientation=Quaternion(x=qx, y=qy, z=qz, w=qw))


def lane_edges(line_xy: ArrayLike, half_width_m: float) -> tuple[Array, Array]:
    """The polylines ``half_width_m`` left and right of ``line_xy`` (N, 2), along its normals."""
    p = np.asarray(line_xy, dtype=float).reshape(-1, 2)
    if len(p) < 2 or not math.isfinite(half_width_m):
        return np.zeros((0, 2)), np.zeros((0, 2))
    t = np.gradient(p, axis=0)
    t /= np.maximum(np.linalg.norm(t, axis=1, keepdims=True), 1e-12)
    n = np.column_stack([-t[:, 1], t[:, 0]])  # left normal
    return p + half_width_m * n, p - half_width_m * n


def course_geometry(course: Course, step_m: float = _SAMPLE_M) -> CourseGeometry:
    """A course's line (resampled every ``step_m``, on the terrain), lane edges and obstacles."""
    world = course.world
    line = world.line
    arc = line.arclength
    s = np.unique(np.append(np.arange(0.0, float(arc[-1]), step_m), float(arc[-1])))
    xy = np.column_stack(
        [np.interp(s, arc, line.points[:, 0]), np.interp(s, arc, line.points[:, 1])]
    )
    z = np.asarray(world.terrain.height(xy[:, 0], xy[:, 1]), dtype=float) + _LIFT_M
    mid = 0.5 * (s[1:] + s[:-1])
    painted = np.asarray(line.painted(mid), dtype=bool)
    left, right = lane_edges(xy, course.lane_half_width_m)

    def on_ground(e: Array) -> Array:
        if len(e) == 0:
            return np.zeros((0, 3))
        return np.column_stack([e, np.asarray(world.terrain.height(e[:, 0], e[:, 1])) + _LIFT_M])

    obs = tuple(world.obstacles)
    oz = np.array([float(world.terrain.height(o.x, o.y)) for o in obs], dtype=float)
    return CourseGeometry(
        name=course.name,
        line=np.column_stack([xy, z]),
        painted=painted,
        line_width_m=line.width_m,
        lane_half_width_m=course.lane_half_width_m,
        left_edge=on_ground(left),
        right_edge=on_ground(right),
        obstacles=obs,
        obstacle_z_m=oz,
    )


def _obstacle(ob: Obstacle, z: float) -> tuple[list[CylinderPrimitive], list[CubePrimitive]]:
    pose = _yaw_pose(ob.x, ob.y, z + ob.height / 2.0, ob.yaw)
    if ob.kind == 'cylinder':
        d = 2.0 * ob.radius
        cyl = CylinderPrimitive(
            pose=pose,
            size=Vector3(x=d, y=d, z=ob.height),
            bottom_scale=1.0,
            top_scale=1.0,
            color=OBSTACLE_COLOUR,
        )
        return [cyl], []
    cube = CubePrimitive(
        pose=pose, size=Vector3(x=ob.length, y=ob.width, z=ob.height), color=OBSTACLE_COLOUR
    )
    return [], [cube]


def course_scene(geo: CourseGeometry, stamp_ns: int) -> SceneUpdate:
    """The static scene of a course in odom: entities ``course/line``, ``course/lane`` and
    ``course/obstacles``."""
    ts = timestamp(stamp_ns)
    seg = np.flatnonzero(geo.painted)
    pts = [_pt(geo.line[j]) for i in seg for j in (i, i + 1)]
    line = LinePrimitive(
        type=LinePrimitiveLineType.LineList,
        thickness=max(geo.line_width_m, 0.02),
        points=pts,
        color=LINE_COLOUR,
    )
    lane = [
        LinePrimitive(
            type=LinePrimitiveLineType.LineStrip,
            thickness=0.05,
            points=[_pt(p) for p in edge],
            color=EDGE_COLOUR,
        )
        for edge in (geo.left_edge, geo.right_edge)
        if len(edge)
    ]
    cyls: list[CylinderPrimitive] = []
    cubes: list[CubePrimitive] = []
    for ob, z in zip(geo.obstacles, geo.obstacle_z_m, strict=True):
        c, b = _obstacle(ob, float(z))
        cyls += c
        cubes += b
    return SceneUpdate(
        entities=[
            SceneEntity(timestamp=ts, frame_id=ODOM, id='course/line', lines=[line]),
            SceneEntity(timestamp=ts, frame_id=ODOM, id='course/lane', lines=lane),
            SceneEntity(
                timestamp=ts, frame_id=ODOM, id='course/obstacles', cylinders=cyls, cubes=cubes
            ),
        ]
    )


def footprint_entity(half_length_m: float, half_width_m: float, stamp_ns: int) -> SceneEntity:
    """The cart body: a translucent slab and its outline on the ground, in base_link."""
    hl, hw = half_length_m, half_width_m
    corners = [(hl, hw, _LIFT_M), (hl, -hw, _LIFT_M), (-hl, -hw, _LIFT_M), (-hl, hw, _LIFT_M)]
    return SceneEntity(
        timestamp=timestamp(stamp_ns),
        frame_id=BASE,
        id='cart/footprint',
        frame_locked=True,
        cubes=[
            CubePrimitive(
                pose=_yaw_pose(0.0, 0.0, 0.25, 0.0),
                size=Vector3(x=2.0 * hl, y=2.0 * hw, z=0.5),
                color=BODY_COLOUR,
            )
        ],
        lines=[
            LinePrimitive(
                type=LinePrimitiveLineType.LineLoop,
                thickness=0.03,
                points=[_pt(c) for c in corners],
                color=OUTLINE_COLOUR,
            )
        ],
        # The heading: an arrow-like tick from the centre to the front.
        spheres=[
            SpherePrimitive(
                pose=_yaw_pose(hl, 0.0, _LIFT_M, 0.0),
                size=Vector3(x=0.1, y=0.1, z=0.1),
                color=OUTLINE_COLOUR,
            )
        ],
    )


def sonar_entity(cone: SonarCone, max_range_m: float, stamp_ns: int) -> SceneEntity:
    """A transducer's cone in its own frame (x along the beam), as long as the range it reads
    (``max_range_m``, faint, for no echo), with the range as text at its end."""
    echo = math.isfinite(cone.range_m) and cone.range_m > 0.0
    length = cone.range_m if echo else max_range_m
    diameter = 2.0 * length * math.tan(cone.fov_rad / 2.0)
    # The cylinder's axis is its z: turn it onto x (+90 deg about y); its bottom at the sensor.
    s = math.sqrt(0.5)
    pose = Pose(
        position=Vector3(x=length / 2.0, y=0.0, z=0.0),
        orientation=Quaternion(x=0.0, y=s, z=0.0, w=s),
    )
    text = f'{cone.name}: {cone.range_m:.2f} m' if echo else f'{cone.name}: no echo'
    return SceneEntity(
        timestamp=timestamp(stamp_ns),
        frame_id=f'sonar_{cone.name}_link',
        id=f'sonar/{cone.name}',
        frame_locked=True,
        cylinders=[
            CylinderPrimitive(
                pose=pose,
                size=Vector3(x=diameter, y=diameter, z=length),
                bottom_scale=0.0,
                top_scale=1.0,
                color=ECHO_COLOUR if echo else NO_ECHO_COLOUR,
            )
        ],
        texts=[
            TextPrimitive(
                pose=_yaw_pose(min(length, 2.0) if not echo else length, 0.0, 0.15, 0.0),
                billboard=True,
                font_size=12.0,
                scale_invariant=True,
                color=TEXT_COLOUR,
                text=text,
            )
        ],
    )


def tracker_entity(
    points: ArrayLike, fitted: ArrayLike, frame_id: str, stamp_ns: int
) -> SceneEntity:
    """The tracker's window ground points (spheres, and the chord from the nearest to the farthest:
    the controllers' default input) and its fitted line (``line/path``), in ``frame_id``."""
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    f = np.asarray(fitted, dtype=float).reshape(-1, 3)
    lines = []
    if len(p) >= 2:
        lines.append(
            LinePrimitive(
                type=LinePrimitiveLineType.LineStrip,
                thickness=0.03,
                points=[_pt(p[0]), _pt(p[-1])],
                color=CHORD_COLOUR,
            )
        )
    if len(f) >= 2:
        lines.append(
            LinePrimitive(
                type=LinePrimitiveLineType.LineStrip,
                thickness=0.04,
                points=[_pt(q) for q in f],
                color=FIT_COLOUR,
            )
        )
    return SceneEntity(
        timestamp=timestamp(stamp_ns),
        frame_id=frame_id or BASE,
        id='tracker',
        frame_locked=True,
        spheres=[
            SpherePrimitive(
                pose=_yaw_pose(float(q[0]), float(q[1]), float(q[2]) + _LIFT_M, 0.0),
                size=Vector3(x=0.12, y=0.12, z=0.12),
                color=POINT_COLOUR,
            )
            for q in p
        ],
        lines=lines,
    )


def cart_scene(
    half_length_m: float,
    half_width_m: float,
    cones: Sequence[SonarCone],
    max_range_m: float,
    tracker: tuple[ArrayLike, ArrayLike, str] | None,
    stamp_ns: int,
) -> SceneUpdate:
    """Everything that moves with the cart: footprint, every sonar cone, and the tracker's points
    and fit (``tracker`` = (points, fitted, frame_id); None: nothing seen lately, drawn empty)."""
    entities = [footprint_entity(half_length_m, half_width_m, stamp_ns)]
    entities += [sonar_entity(c, max_range_m, stamp_ns) for c in cones]
    pts, fit, frame = tracker if tracker is not None else ((), (), BASE)
    entities.append(tracker_entity(pts, fit, frame, stamp_ns))
    return SceneUpdate(entities=entities)
