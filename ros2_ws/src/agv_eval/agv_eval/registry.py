"""Controllers by name: which package, executable, params file and node class make each one.

Every controller subscribes ``line/pose`` (and optionally ``sonar/<name>``) and publishes
``cmd_vel``, so the rest of the graph is the same for all of them. The registry is data; a
controller whose package is not importable (not written or not built yet) is reported as
unavailable instead of failing a sweep.
"""

from __future__ import annotations

import importlib
import inspect
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from agv_common.share import share_path
from agv_eval.errors import UnknownControllerError

__all__ = [
    'CONTROLLERS',
    'ControllerSpec',
    'available',
    'controller',
    'node_class',
    'params_file',
]


@dataclass(frozen=True)
class ControllerSpec:
    name: str
    package: str
    executable: str
    node_class: str  # 'module:Class' for the in-process mode
    speed_param: str  # the parameter the course's speed limit is written to [m/s]

    @property
    def node_name(self) -> str:
        """The node's name, which is also the params-file section and the file's stem."""
        return self.executable


CONTROLLERS: dict[str, ControllerSpec] = {
    s.name: s
    for s in (
        ControllerSpec(
            'fuzzy',
            'agv_fuzzy',
            'fuzzy_controller',
            'agv_fuzzy.fuzzy_controller_node:FuzzyControllerNode',
            'top_speed_mps',
        ),
        ControllerSpec(
            'pure_pursuit',
            'agv_baselines',
            'pure_pursuit',
            'agv_baselines.pure_pursuit_node:PurePursuitNode',
            'top_speed_mps',
        ),
        ControllerSpec(
            'stanley',
            'agv_baselines',
            'stanley',
            'agv_baselines.stanley_node:StanleyNode',
            'top_speed_mps',
        ),
        ControllerSpec(
            'pid',
            'agv_baselines',
            'pid_follower',
            'agv_baselines.pid_follower_node:PidFollowerNode',
            'top_speed_mps',
        ),
    )
}


def controller(name: str) -> ControllerSpec:
    try:
        return CONTROLLERS[name]
    except KeyError:
        msg = f'unknown controller {name!r}; known: {", ".join(sorted(CONTROLLERS))}'
        raise UnknownControllerError(msg) from None


def params_file(package: str, executable: str) -> Path:
    """``share/<pkg>/config/<exe>.yaml`` when installed, else the source tree's config file."""
    return share_path(package, 'config', f'{executable}.yaml')


def node_class(spec: ControllerSpec) -> Any:
    """The node class; when the named class is absent, the module's single Node subclass."""
    module_name, _, cls_name = spec.node_class.partition(':')
    try:
        mod = importlib.import_module(module_name)
    except ImportError as err:
        msg = f'controller {spec.name!r}: cannot import {module_name}: {err}'
        raise UnknownControllerError(msg) from None
    cls = getattr(mod, cls_name, None)
    if cls is None:
        from rclpy.node import Node

        found = [
            c
            for c in vars(mod).values()
            if inspect.isclass(c) and issubclass(c, Node) and c.__module__ == mod.__name__
        ]
        if len(found) != 1:
            msg = f'controller {spec.name!r}: {module_name} has no class {cls_name}'
            raise UnknownControllerError(msg)
        cls = found[0]
    return cls


def available(name: str) -> str | None:
    """None if the controller can run here, else why not."""
    try:
        spec = controller(name)
        node_class(spec)
        if not params_file(spec.package, spec.executable).is_file():
            return f'no params file config/{spec.executable}.yaml in {spec.package}'
    except UnknownControllerError as err:
        return str(err)
    return None
