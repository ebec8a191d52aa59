"""The thin ROS layer every node shares: typed parameters, diagnostics and the entry point."""

from __future__ import annotations

import dataclasses
import difflib
import faulthandler
import math
import os
import sys
import threading
from collections.abc import Callable, Mapping, Sequence
from typing import Any, TypeVar

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

from agv_common.config import DataclassInstance, replace_dotted, spec_of, validate
from agv_common.errors import ConfigError

__all__ = [
    'DiagnosticsPublisher',
    'accept_live_changes',
    'check_parameters',
    'declare_config',
    'make_executor',
    'node_main',
    'params_file_args',
    'read_params_file',
]

C = TypeVar('C', bound=DataclassInstance)
N = TypeVar('N', bound=Node)

_TYPES = {
    'float': Parameter.Type.DOUBLE,
    'int': Parameter.Type.INTEGER,
    'bool': Parameter.Type.BOOL,
    'str': Parameter.Type.STRING,
    'list[float]': Parameter.Type.DOUBLE_ARRAY,
    'list[int]': Parameter.Type.INTEGER_ARRAY,
    'list[str]': Parameter.Type.STRING_ARRAY,
}
_BIG = 2**62


def _descriptor(f: dataclasses.Field[Any], ptype: Parameter.Type) -> ParameterDescriptor:
    spec = spec_of(f)
    d = ParameterDescriptor(description=spec.description, type=ptype.value, read_only=not spec.live)
    if spec.lo is None and spec.hi is None:
        return d
    if ptype in (Parameter.Type.DOUBLE, Parameter.Type.DOUBLE_ARRAY):
        lo = -math.inf if spec.lo is None else float(spec.lo)
        hi = math.inf if spec.hi is None else float(spec.hi)
        fp = FloatingPointRange(from_value=lo, to_value=hi, step=0.0)
        d.floating_point_range = [fp]
    elif ptype in (Parameter.Type.INTEGER, Parameter.Type.INTEGER_ARRAY):
        lo_i = -_BIG if spec.lo is None else int(spec.lo)
        hi_i = _BIG if spec.hi is None else int(spec.hi)
        ir = IntegerRange(from_value=lo_i, to_value=hi_i, step=1)
        d.integer_range = [ir]
    return d


def _widen_integer_override(node: Node, name: str, ptype: Parameter.Type) -> None:
    """Accept ``-p speed:=2`` (or ``2`` in YAML) for a float parameter, as a user would expect.

    rclpy refuses an INTEGER value for a DOUBLE parameter; the override is converted before the
    declaration sees it.
    """
    overrides = getattr(node, '_parameter_overrides', None)
    if not isinstance(overrides, dict) or name not in overrides:
        return
    given = overrides[name]
    if ptype == Parameter.Type.DOUBLE and given.type_ == Parameter.Type.INTEGER:
        overrides[name] = Parameter(name, Parameter.Type.DOUBLE, float(given.value))
    elif ptype == Parameter.Type.DOUBLE_ARRAY and given.type_ == Parameter.Type.INTEGER_ARRAY:
        widened = [float(v) for v in given.value]
        overrides[name] = Parameter(name, Parameter.Type.DOUBLE_ARRAY, widened)


def declare_config(node: Node, cls: type[C], prefix: str = '') -> C:
    """Declare one parameter per field of the dataclass ``cls`` and return the filled record.

    Nested dataclass fields become dotted names (``kinematics.wheel_radius_m``). Values from a
    params file are checked against the declared ranges by rclpy and for finiteness here; a bad
    value raises ``ConfigError`` naming the parameter, before the node does anything.
    """
    values: dict[str, Any] = {}
    defaults = cls()
    for f in dataclasses.fields(cls):
        default = getattr(defaults, f.name)
        name = f'{prefix}{f.name}'
        if dataclasses.is_dataclass(default) and not isinstance(default, type):  # a nested record
            values[f.name] = declare_config(node, type(default), f'{name}.')
            continue
        ptype = _TYPES.get(str(f.type).replace(' ', ''))
        if ptype is None:
            msg = f'{cls.__name__}.{f.name}: unsupported parameter type {f.type!r}'
            raise ConfigError(msg)
        _widen_integer_override(node, name, ptype)
        try:
            # An empty list says nothing of its element type: declare by type, default after.
            initial = ptype if default == [] else default
            value = node.declare_parameter(name, initial, _descriptor(f, ptype)).value
            if value is None:
                value = default
        except ParameterException as err:
            msg = f'parameter {name!r} of node {node.get_name()!r}: {err}'
            raise ConfigError(msg) from None
        if ptype == Parameter.Type.DOUBLE and isinstance(value, int):
            value = float(value)
        values[f.name] = list(value) if isinstance(value, list | tuple) else value
    return validate(cls(**values))


def accept_live_changes(
    node: Node, current: Callable[[], C], apply: Callable[[C], None], prefix: str = ''
) -> None:
    """Apply ``set_parameters`` on the node's live parameters (``param(live=True)``) while it runs.

    rclpy has already refused read-only names, wrong types and values outside the declared
    ranges; here the changed record is built from ``current()``, validated (finite, in range, and
    whatever the record's own checks say) and handed to ``apply``, which may refuse it by raising
    ConfigError. A refusal leaves every value as it was and tells the caller why.
    """
    from rcl_interfaces.msg import SetParametersResult

    fields = {f.name for f in dataclasses.fields(current())}

    def on_set(params: list[Parameter]) -> SetParametersResult:
        # Only the record's own names: use_sim_time, qos_overrides and a node's other parameters
        # (declared later, or rclpy's) are not this callback's to judge.
        mine = {
            p.name[len(prefix) :]: p.value
            for p in params
            if p.name.startswith(prefix) and p.name[len(prefix) :].split('.')[0] in fields
        }
        if not mine:
            return SetParametersResult(successful=True)
        try:
            apply(replace_dotted(current(), mine))
        except ConfigError as err:
            return SetParametersResult(successful=False, reason=str(err))
        node.get_logger().info(
            'parameters changed: ' + ', '.join(f'{k}={v!r}' for k, v in mine.items())
        )
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(on_set)


def params_file_args(*paths: str | os.PathLike[str]) -> list[str]:
    """``cli_args`` that give an in-process node its params files as ``ros2 run`` gives a
    process its own: rcl reads them (``<node_name>:`` or ``/**:`` sections, nested names), so a
    graph in one process is configured exactly as the same nodes started apart."""
    args = ['--ros-args']
    for path in paths:
        args += ['--params-file', str(path)]
    return args


class DiagnosticsPublisher:
    """Publishes one node's DiagnosticStatus entries on ``/diagnostics`` at a fixed rate of wall
    time (a steady timer): a driver whose simulator stalled or died still says so, where a
    sim-time timer would fall silent with the clock. The stamp is the node's clock."""

    OK = DiagnosticStatus.OK
    WARN = DiagnosticStatus.WARN
    ERROR = DiagnosticStatus.ERROR
    STALE = DiagnosticStatus.STALE

    def __init__(
        self,
        node: Node,
        collect: Callable[[], Sequence[tuple[str, int, str, Mapping[str, Any]]]],
        period_s: float = 1.0,
        hardware_id: str = '',
    ) -> None:
        self._node = node
        self._collect = collect
        self.hardware_id = hardware_id or node.get_fully_qualified_name()  # the device, if any
        self._pub = node.create_publisher(DiagnosticArray, '/diagnostics', 10)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._timer = node.create_timer(period_s, self.publish, clock=steady)

    def publish(self) -> None:
        msg = DiagnosticArray()
        msg.header.stamp = self._node.get_clock().now().to_msg()
        for name, level, message, values in self._collect():
            msg.status.append(
                DiagnosticStatus(
                    level=bytes([level]) if isinstance(level, int) else level,
                    name=f'{self._node.get_name()}: {name}',
                    message=message,
                    hardware_id=self.hardware_id,
                    values=[KeyValue(key=k, value=str(v)) for k, v in values.items()],
                )
            )
        self._pub.publish(msg)


def make_executor(
    context: rclpy.context.Context | None = None, kind: str | None = None
) -> rclpy.executors.Executor:
    """``single`` (rclpy's default) or ``events`` (about 4x the callbacks per second here).

    Node processes use ``single``: the experimental events executor ignores SIGINT and SIGTERM
    (seen with Jazzy's rclpy 7.1), so a process on it cannot be stopped cleanly. In-process graphs
    (tests, benchmarks), which are shut down through their context, use ``events``. The
    AGV_EXECUTOR environment variable overrides both.
    """
    kind = os.environ.get('AGV_EXECUTOR', kind or 'single')
    if kind == 'events':
        from rclpy.experimental import EventsExecutor

        return EventsExecutor(context=context)
    return SingleThreadedExecutor(context=context)


def _params_files(argv: Sequence[str]) -> list[str]:
    """The ``--params-file`` arguments among the ROS arguments."""
    out = []
    for i, arg in enumerate(argv[:-1]):
        if arg == '--params-file':
            out.append(argv[i + 1])
    return out


def read_params_file(path: str) -> dict[str, Any]:
    """A params file parsed, or ConfigError saying in one line why it cannot be used."""
    import yaml

    try:
        with open(path, encoding='utf-8') as f:
            doc = yaml.load(f, Loader=getattr(yaml, 'CSafeLoader', yaml.SafeLoader))
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as err:
        msg = f'cannot read params file {path}: {" ".join(str(err).split())}'
        raise ConfigError(msg) from None
    if not doc:
        msg = f'params file {path} is empty'
        raise ConfigError(msg)
    if not isinstance(doc, dict):
        kind = type(doc).__name__
        msg = f'params file {path}: expected <node_name>: ros__parameters: ..., got a {kind}'
        raise ConfigError(msg)
    return doc


def check_parameters(
    node: Node, params_files: Mapping[str, Mapping[str, Any]] | None = None
) -> None:
    """Refuse what a node would otherwise silently ignore: a params file with no section for it
    (``params_files``: path -> its parsed document), and a parameter it does not declare (a typo
    such as ``servo.kpp`` leaves the default in force). ``qos_overrides.*`` are rclpy's own and
    pass."""
    name = node.get_name()
    fqn = node.get_fully_qualified_name()
    for path, doc in (params_files or {}).items():
        keys = {str(k) for k in doc}
        if not keys & {name, fqn, fqn.lstrip('/'), '/**', '**'}:
            msg = f'params file {path} has no section for node {name!r} (it has {sorted(keys)})'
            raise ConfigError(msg)
    overrides = getattr(node, '_parameter_overrides', {}) or {}
    unknown = sorted(
        k for k in overrides if not node.has_parameter(k) and not k.startswith('qos_overrides.')
    )
    if unknown:
        declared = [p for p in node._parameters if not p.startswith('qos_overrides.')]
        hints = []
        for k in unknown:
            close = difflib.get_close_matches(k, declared, n=1)
            hints.append(f'{k!r}' + (f' (did you mean {close[0]!r}?)' if close else ''))
        msg = f'node {name!r} has no parameter {", ".join(hints)}'
        raise ConfigError(msg)


def node_main(factory: Callable[[], N], args: list[str] | None = None) -> int:
    """Entry point shared by every node: init, build, spin, and shut down cleanly.

    A ``ConfigError`` while building the node (a bad params file, a broken calibration) is reported
    in one line and exits with status 2 instead of a traceback.
    """
    from rclpy.impl.implementation_singleton import rclpy_implementation as _impl

    argv = sys.argv if args is None else args
    try:
        files = {path: read_params_file(path) for path in _params_files(argv)}
        rclpy.init(args=args)
    except ConfigError as err:
        print(f'[FATAL] {err}', file=sys.stderr)
        return 2
    except _impl.RCLError as err:  # what rcl itself refuses in the arguments
        print(f'[FATAL] {str(err).splitlines()[0]}', file=sys.stderr)
        return 2
    node: Node | None = None
    status = 0
    try:
        node = factory()
        check_parameters(node, files)
        executor = make_executor()
        executor.add_node(node)
        executor.spin()
    except ConfigError as err:
        print(f'[FATAL] {err}', file=sys.stderr)
        status = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        # A callback racing the shutdown (a timer publishing after SIGTERM invalidated the
        # context) raises RCLError; that is the shutdown, not a fault.
        if rclpy.ok():
            raise
    finally:
        # A node's own ``close()`` (the recorder's: drain its queue, write the bag's index and
        # metadata) runs before the grace period: on a loaded host it took more than 5 s, and
        # the bag was left without metadata.yaml (seen twice in eight recordings).
        try:
            close = getattr(node, 'close', None)
            if callable(close):
                close()
        finally:
            # rclpy's destroy_node can wait for ever on handles a wait interrupted by the
            # signal still holds (seen about once in five CI runs, in galil_servo and
            # cart_sim). The nodes do their own closing first (ST to the Galil, the bag's
            # index), so past a grace period the process ends anyway: a node that ignores
            # Ctrl-C is worse than a skipped free().
            guard = threading.Timer(_SHUTDOWN_GRACE_S, _exit_now, args=(status,))
            guard.daemon = True
            guard.start()
            # A wait that holds the GIL starves that timer: rclpy's destroy_when_not_in_use
            # spinning in C++ kept a cart_sim at full CPU for 20 minutes after a test's SIGINT.
            # faulthandler's watchdog is a C thread: it prints every thread's stack and ends
            # the process (status 1).
            faulthandler.dump_traceback_later(2 * _SHUTDOWN_GRACE_S, exit=True)
            try:
                if node is not None:
                    node.destroy_node()
                rclpy.try_shutdown()
            finally:
                guard.cancel()
                faulthandler.cancel_dump_traceback_later()
    return status


_SHUTDOWN_GRACE_S = 5.0


def _exit_now(status: int) -> None:
    print(
        f'[WARN] shutdown still waiting in rclpy after {_SHUTDOWN_GRACE_S:g} s; exiting',
        file=sys.stderr,
        flush=True,
    )
    os._exit(status)
