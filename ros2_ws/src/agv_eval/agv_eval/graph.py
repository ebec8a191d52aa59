"""The graph of one run as data: which nodes, from which package, with which parameters.

Both run modes start the same plan: the process mode as ``ros2 run <pkg> <exe> --ros-args
--params-file <params> -p name:=value``, the in-process mode as node classes with the params file
and the same overrides. Course noise and the run seed land here on the simulators' parameters.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from agv_common.cmd_vel import TYPE_NAMES
from agv_eval.course import Course
from agv_eval.registry import ControllerSpec, params_file
from agv_sonar.layout import NAMES as SONAR_NAMES

__all__ = [
    'CAMERA_PERIOD_S',
    'NodeLaunch',
    'cli_overrides',
    'cmd_vel_stamped',
    'controller_params',
    'controller_period_s',
    'controller_values',
    'plan_graph',
]

CAMERA_PERIOD_S = 1.0 / 30.0  # camera_sim rate [s]
ODOM_PERIOD_S = 0.02  # galil_servo feedback rate [s]


@dataclass(frozen=True)
class NodeLaunch:
    package: str
    executable: str
    node_class: str  # 'module:Class'
    overrides: dict[str, Any] = field(default_factory=dict)

    @property
    def node_name(self) -> str:
        return self.executable

    @property
    def params_file(self) -> Path:
        return params_file(self.package, self.executable)


def controller_params(spec: ControllerSpec) -> dict[str, Any]:
    """The controller's ``ros__parameters`` as its params file sets them ({} if unreadable)."""
    try:
        doc = yaml.safe_load(params_file(spec.package, spec.executable).read_text()) or {}
        return dict(doc[spec.node_name]['ros__parameters'] or {})
    except (OSError, yaml.YAMLError, KeyError, TypeError, AttributeError, ValueError):
        return {}


def controller_values(
    spec: ControllerSpec, overrides: dict[str, Any] | None = None
) -> dict[str, Any]:
    """The controller's parameters in a run: its params file's, then the run's own overrides.
    Read once per run; ``plan_graph`` and the runner take their answers from it."""
    return {**controller_params(spec), **(overrides or {})}


def cmd_vel_stamped(values: dict[str, Any]) -> bool:
    """The run's cmd_vel type from ``controller_values``: TwistStamped unless ``use_stamped`` is
    false; every node of the run gets the one answer."""
    return bool(values.get('use_stamped', True))


def controller_period_s(values: dict[str, Any]) -> float:
    """The controller's cmd_vel period from ``controller_values``' ``rate_hz`` (20 Hz if absent)."""
    try:
        rate = float(values.get('rate_hz', 20.0))
    except (TypeError, ValueError):
        rate = 20.0
    return 1.0 / rate if rate > 0.0 else 0.05


def plan_graph(
    course: Course,
    spec: ControllerSpec,
    seed: int,
    *,
    lockstep: bool = True,
    sonar_port: int = 0,
    galil_port_file: str = '',
    real_time_factor: float = 0.0,
    controller: dict[str, Any] | None = None,
) -> list[NodeLaunch]:
    """The nodes of a closed-loop run, cart_sim first. Ports not known yet are 0 / filled later.

    ``controller`` is ``controller_values`` (read here where None): its cmd_vel type goes to the
    controller, galil_servo and cart_sim's lockstep (the caller gives ``cmd_vel_stamped`` of the
    same values to the run logger), its period to the lockstep, and its ``line_input`` names the
    line topic whose subscription the first lockstep step waits for."""
    world = str(course.path)
    nz = course.noise
    values = controller_values(spec) if controller is None else controller
    stamped = cmd_vel_stamped(values)
    line_topic = 'line/pose' if values.get('line_input') == 'pose' else 'line/points'
    # In lockstep the camera's frames go reliably to the tracker (rclpy's QoS override
    # parameters): a frame lost on a best-effort link is a frame the tracker never answers, and
    # the gate then waits out its timeout (seen for the first frame of a run in processes).
    image_qos = 'qos_overrides./camera/image_raw.{}.reliability'
    camera_qos = {image_qos.format('publisher'): 'reliable'} if lockstep else {}
    tracker_qos = {image_qos.format('subscription'): 'reliable'} if lockstep else {}
    st = {'use_sim_time': True}
    lock = (
        [
            f'odom nav_msgs/msg/Odometry {ODOM_PERIOD_S}',
            f'cmd_vel {TYPE_NAMES[stamped]} {controller_period_s(values):.9g}',
            f'camera/image_raw sensor_msgs/msg/Image {CAMERA_PERIOD_S:.9g}',
            # The tracker answers every frame here (empty when the line is lost): without it the
            # controller's step would race the tracker's line of the same instant.
            f'line/points geometry_msgs/msg/PolygonStamped {CAMERA_PERIOD_S:.9g}',
        ]
        if lockstep
        else []
    )
    return [
        NodeLaunch(
            'agv_sim',
            'cart_sim',
            'agv_sim.cart_sim_node:CartSimNode',
            {
                'world': world,
                'real_time_factor': real_time_factor,
                'lockstep_topics': lock,
                # Not participants (they answer events, not instants), but the run starts with
                # them: in a graph of processes the sonar driver may otherwise come up late.
                'lockstep_start_topics': ([f'sonar/{n}' for n in SONAR_NAMES] if lockstep else []),
                # What the participants read: a first frame sent before the tracker's
                # subscription matched would be lost, and the gate would wait it out.
                'lockstep_start_inputs': (
                    [
                        'sim/ground_truth camera_sim',
                        'sim/ground_truth sonar_sim',
                        'camera/image_raw line_tracker',
                        'odom line_tracker',
                        f'{line_topic} {spec.node_name}',
                        'cmd_vel galil_servo',
                    ]
                    if lockstep
                    else []
                ),
                'port_file': galil_port_file,
            },
        ),
        NodeLaunch(
            'agv_sim',
            'camera_sim',
            'agv_sim.camera_sim_node:CameraSimNode',
            {
                **st,
                'world': world,
                'loss_script': nz.camera_loss_script,
                'noise_std': nz.camera_noise_std,
                'seed': nz.camera_seed + seed,
                **camera_qos,
            },
        ),
        NodeLaunch(
            'agv_sim',
            'sonar_sim',
            'agv_sim.sonar_sim_node:SonarSimNode',
            {
                **st,
                'world': world,
                'port': sonar_port,
                'noise_frac': nz.sonar_noise_frac,
                'miss_prob': nz.sonar_miss_prob,
                'seed': nz.sonar_seed + seed,
            },
        ),
        NodeLaunch(
            'agv_sonar',
            'sonar_driver',
            'agv_sonar.sonar_driver_node:SonarDriverNode',
            {**st, 'port_url': f'socket://127.0.0.1:{sonar_port}'},
        ),
        NodeLaunch(
            'agv_vision',
            'line_tracker',
            'agv_vision.line_tracker_node:LineTrackerNode',
            {  # the course's paint: its polarity and width
                **st,
                'style': 'bright' if course.world.line.bright else 'dark',
                'line_width_m': course.world.line.width_m,
                **tracker_qos,
            },
        ),
        NodeLaunch(
            spec.package,
            spec.executable,
            spec.node_class,
            {**st, spec.speed_param: course.speed_limit_mps, 'use_stamped': stamped},
        ),
        NodeLaunch(
            'agv_motion',
            'galil_servo',
            'agv_motion.galil_servo_node:GalilServoNode',
            {**st, 'servo.url': 'socket://127.0.0.1:0', 'use_stamped': stamped},
        ),
        # The cart's URDF on /robot_description and /tf_static, the wheels on /tf: what a viewer
        # or a TF consumer of the run needs (galil_servo adds odom -> base_link).
        NodeLaunch(
            'agv_description',
            'description_publisher',
            'agv_description.description_publisher_node:DescriptionPublisherNode',
            dict(st),
        ),
    ]


def cli_overrides(overrides: dict[str, Any]) -> list[str]:
    """``-p name:=value`` arguments; values in JSON, which the ROS 2 argument parser reads as YAML
    (so strings with spaces, empty strings and lists arrive with their types)."""
    out: list[str] = []
    for k, v in overrides.items():
        out += ['-p', f'{k}:={json.dumps(v)}']
    return out
