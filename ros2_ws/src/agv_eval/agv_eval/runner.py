"""One closed-loop run of the whole graph on a course: in process, or as separate processes.

In-process mode builds every node in one rclpy Context and spins them on one executor; with
lockstep, cart_sim advances only when odom, cmd_vel and the camera have answered the last step,
so a course, controller and seed give the same run every time (sweeps use this mode). Process
mode starts each node with ``ros2 run`` (or, for a source tree that is not built, ``python -c``),
on sim time, and the ``run_logger`` node writes the log at the end.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from agv_eval.course import Course
from agv_eval.errors import RunError
from agv_eval.graph import (
    NodeLaunch,
    cli_overrides,
    cmd_vel_stamped,
    controller_values,
    plan_graph,
)
from agv_eval.metrics import compute_metrics
from agv_eval.registry import controller, node_class
from agv_eval.runlog import RunLog, load_runlog

__all__ = ['RunResult', 'RunView', 'launch_argv', 'run_in_process', 'run_processes']


@dataclass
class RunResult:
    log: RunLog
    metrics: dict[str, Any]
    wall_s: float
    real_time_factor: float  # sim seconds per wall second
    peak_rss_mb: dict[str, float] = field(default_factory=dict)  # per node process [MB]


def _import(path: str) -> Any:
    import importlib

    module, _, name = path.partition(':')
    return getattr(importlib.import_module(module), name)


def _meta(course: Course, name: str, seed: int, mode: str, lockstep: bool) -> dict[str, Any]:
    return {
        'course': course.name,
        'controller': name,
        'seed': seed,
        'mode': mode,
        'lockstep': lockstep,
    }


def _finish(log: RunLog, course: Course, wall_s: float, rss: dict[str, float]) -> RunResult:
    sim_s = float(log.truth[-1, 0]) if len(log.truth) else 0.0
    log.meta.update({'wall_s': round(wall_s, 3), 'sim_s': sim_s})
    run_s = float(log.meta.get('wall_run_s') or 0.0)
    if run_s > 0.0 and len(log.truth) > 1:
        log.meta['run_real_time_factor'] = round((sim_s - float(log.truth[0, 0])) / run_s, 3)
    crossed = sum(v for k, v in log.dropped.items() if k.endswith('_backwards'))
    if crossed > 10:
        msg = (
            f'{course.name}: {crossed} samples went back in time: another graph shares its DDS '
            f'domain; give each run its own'
        )
        raise RunError(msg)
    if len(log.truth) == 0:
        msg = f'{course.name}: the run recorded no ground truth (did cart_sim start?)'
        raise RunError(msg)
    return RunResult(log, compute_metrics(log, course), wall_s, sim_s / max(wall_s, 1e-9), rss)


@dataclass(frozen=True)
class RunView:
    """What ``run_in_process``'s monitor sees: the sim time and the graph's nodes by name."""

    sim_s: float
    nodes: dict[str, Any]
    executor: Any

    def kill(self, name: str) -> Any:
        """Stop running a node's callbacks, as if its process had died; returns the node."""
        node = self.nodes[name]
        if node in self.executor.get_nodes():
            self.executor.remove_node(node)
        return node


_STALL_SIM_S = 1.0  # sim time that must pass within stall_timeout_s of wall time


def run_in_process(
    course: Course,
    controller_name: str = 'fuzzy',
    seed: int = 0,
    *,
    lockstep: bool = True,
    duration_s: float = 0.0,
    wall_timeout_s: float = 3600.0,
    stall_timeout_s: float = 60.0,
    extra: dict[str, dict[str, Any]] | None = None,
    monitor: Callable[[RunView], None] | None = None,
    domain_id: int | None = None,
) -> RunResult:
    """Run the graph in this process; ``extra`` adds overrides per node name (e.g. camera),
    ``monitor`` is called with a ``RunView`` at least every 0.25 s of wall time (benchmarks watch
    the sim time, fault tests kill nodes), and ``domain_id`` is the DDS domain (default:
    ROS_DOMAIN_ID). A graph whose sim time moves on less than 1 s in ``stall_timeout_s`` of wall
    time raises RunError."""
    import rclpy
    from rclpy.clock import Clock, ClockType
    from rclpy.context import Context
    from rclpy.parameter import Parameter
    from rclpy.task import Future

    from agv_common.ros import check_parameters, make_executor, params_file_args, read_params_file
    from agv_eval.run_logger_node import RunLoggerNode

    spec = controller(controller_name)
    node_class(spec)  # fails early, naming the controller, if its package is missing
    values = controller_values(spec, (extra or {}).get(spec.node_name))
    stamped = cmd_vel_stamped(values)
    plan = plan_graph(course, spec, seed, lockstep=lockstep, controller=values)
    ctx = Context()
    if domain_id is None:
        domain_id = int(os.environ.get('ROS_DOMAIN_ID', '0'))
    rclpy.init(context=ctx, domain_id=domain_id)
    executor = make_executor(ctx, 'events')
    nodes: list[Any] = []
    wall0 = time.monotonic()
    try:
        sim_node: Any = None

        def build(launch: NodeLaunch, late: dict[str, Any], spin: bool = True) -> Any:
            over = {**launch.overrides, **late, **(extra or {}).get(launch.node_name, {})}
            path = str(launch.params_file)
            node = _import(launch.node_class)(
                context=ctx,
                cli_args=params_file_args(path),  # read by rcl, as ros2 run's --params-file is
                parameter_overrides=[Parameter(k, value=v) for k, v in over.items()],
            )
            nodes.append(node)
            # A typo in the params file fails here as it does in a process.
            check_parameters(node, {path: read_params_file(path)})
            if spin:
                executor.add_node(node)
            return node

        sim_node = build(plan[0], {}, spin=False)
        sim = sim_node.sim
        logger = RunLoggerNode(
            time_source=lambda: sim.time_s,
            context=ctx,
            parameter_overrides=[
                Parameter('course', value=str(course.path)),
                Parameter('duration_s', value=float(duration_s)),
                Parameter('exit_when_done', value=False),
                Parameter('use_stamped', value=stamped),
                Parameter(
                    'meta_json',
                    value=json.dumps(_meta(course, controller_name, seed, 'in_process', lockstep)),
                ),
            ],
        )
        nodes.append(logger)
        executor.add_node(logger)
        sonar_port = 0
        for launch in plan[1:]:
            late: dict[str, Any] = {}
            if launch.executable == 'sonar_driver':
                late['port_url'] = f'socket://127.0.0.1:{sonar_port}'
            if launch.executable == 'galil_servo':
                late['servo.url'] = f'socket://127.0.0.1:{sim_node.port}'
            node = build(launch, late)
            if launch.executable == 'sonar_sim':
                sonar_port = node.get_parameter('bound_port').value
        _wait_for_graph(executor, nodes, wall0 + min(wall_timeout_s, 60.0))
        # Only now does the simulator start, with the whole graph connected.
        executor.add_node(sim_node)
        progress = (time.monotonic(), sim.time_s)  # last wall instant sim time moved on
        # The executor spins in C++ for a turn, which ends when the log is done or a steady
        # timer says 0.25 s have passed (a spin's own timeout counts only while idle): a Python
        # turn per callback cost 7 % of a run.
        turn = [Future()]

        def end_turn(*_: Any) -> None:
            if not turn[0].done():
                turn[0].set_result(None)

        logger.finished.add_done_callback(end_turn)
        logger.create_timer(0.25, end_turn, clock=Clock(clock_type=ClockType.STEADY_TIME))
        while not logger.done:
            now = time.monotonic()
            if now - wall0 > wall_timeout_s:
                logger.finish()
                break
            if sim.time_s - progress[1] >= _STALL_SIM_S:
                progress = (now, sim.time_s)
            elif now - progress[0] > stall_timeout_s:
                # A graph that has stopped answering (seen once: the events executor's timers
                # fell behind) would otherwise hold a sweep for wall_timeout_s.
                msg = (
                    f'{course.name}: sim time advanced less than {_STALL_SIM_S} s in '
                    f'{stall_timeout_s:.0f} s of wall time (at {sim.time_s:.2f} s; lockstep '
                    f'timeouts {sim_node.gate.timeouts})'
                )
                raise RunError(msg)
            executor.spin_until_future_complete(turn[0], timeout_sec=0.25)
            turn[0] = Future()
            if monitor is not None:
                monitor(RunView(sim.time_s, {n.get_name(): n for n in nodes}, executor))
        log = logger.finish()
    finally:
        for n in nodes:
            if n in executor.get_nodes():
                executor.remove_node(n)
            n.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown(context=ctx)
    return _finish(log, course, time.monotonic() - wall0, {})


def _wait_for_graph(executor: Any, nodes: list[Any], deadline: float) -> None:
    """Spin until every subscription with a publisher somewhere in the graph has discovered it,
    so the run starts the same way each time instead of whenever discovery happens to finish."""
    published = {
        t
        for n in nodes
        for t, _ in n.get_publisher_names_and_types_by_node(n.get_name(), n.get_namespace())
    }
    wanted = [
        (n, s.topic_name) for n in nodes for s in n.subscriptions if s.topic_name in published
    ]
    while any(n.count_publishers(t) == 0 for n, t in wanted):
        if time.monotonic() > deadline:
            missing = sorted({t for n, t in wanted if n.count_publishers(t) == 0})
            msg = f'the graph did not connect: no publisher discovered for {missing}'
            raise RunError(msg)
        executor.spin_once(timeout_sec=0.01)


def _source_paths() -> list[str]:
    src = Path(__file__).resolve().parents[2]
    return [str(p) for p in sorted(src.iterdir()) if (p / 'package.xml').is_file()]


def launch_argv(launch: NodeLaunch, launcher: str, overrides: dict[str, Any]) -> list[str]:
    """The command that starts one node: ``ros2 run`` with its params file, or ``python -c``."""
    ros_args = ['--ros-args', '--params-file', str(launch.params_file), *cli_overrides(overrides)]
    if launcher == 'ros2':
        return ['ros2', 'run', launch.package, launch.executable, *ros_args]
    module = launch.node_class.partition(':')[0]
    code = f'import sys; sys.argv[0] = {launch.executable!r}; from {module} import main; main()'
    return [sys.executable, '-c', code, *ros_args]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return int(s.getsockname()[1])


def _tree_rss_mb(pid: int) -> float:
    """Peak resident memory (VmHWM) of a process and its descendants [MB]."""
    total = 0.0
    todo = [pid]
    while todo:
        p = todo.pop()
        try:
            for line in Path(f'/proc/{p}/status').read_text().splitlines():
                if line.startswith('VmHWM:'):
                    total += float(line.split()[1]) / 1024.0
            for task in Path(f'/proc/{p}/task').iterdir():
                todo += [int(c) for c in (task / 'children').read_text().split()]
        except OSError:
            continue
    return total


def run_processes(
    course: Course,
    controller_name: str = 'fuzzy',
    seed: int = 0,
    *,
    out_dir: Path,
    lockstep: bool = True,
    launcher: str = 'ros2',
    duration_s: float = 0.0,
    wall_timeout_s: float = 3600.0,
    bag: str = '',
    storage: str = '',
) -> RunResult:
    """Run every node as its own process; logs of each node go to ``out_dir/<node>.log``.
    With ``bag``, agv_bag's recorder records the run into that rosbag2 directory too (``storage``
    mcap or sqlite3; '' = the recorder's default), with the run in its ``custom_data``."""
    spec = controller(controller_name)
    out_dir.mkdir(parents=True, exist_ok=True)
    port_file = out_dir / 'galil.port'
    port_file.unlink(missing_ok=True)
    log_file = out_dir / 'runlog.json'
    log_file.unlink(missing_ok=True)
    sonar_port = _free_port()
    values = controller_values(spec)
    stamped = cmd_vel_stamped(values)
    plan = plan_graph(
        course,
        spec,
        seed,
        lockstep=lockstep,
        sonar_port=sonar_port,
        galil_port_file=str(port_file),
        controller=values,
    )
    env = dict(os.environ)
    if launcher == 'python':
        env['PYTHONPATH'] = os.pathsep.join([*_source_paths(), env.get('PYTHONPATH', '')])
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    procs: dict[str, subprocess.Popen[bytes]] = {}
    rss: dict[str, float] = {}
    files = []

    def start(launch: NodeLaunch, over: dict[str, Any]) -> None:
        f = open(out_dir / f'{launch.node_name}.log', 'wb')  # noqa: SIM115 closed below
        files.append(f)
        argv = launch_argv(launch, launcher, over)
        procs[launch.node_name] = subprocess.Popen(
            argv, stdout=f, stderr=subprocess.STDOUT, env=env
        )

    logger = NodeLaunch('agv_eval', 'run_logger', 'agv_eval.run_logger_node:RunLoggerNode')
    meta = _meta(course, controller_name, seed, f'processes ({launcher})', lockstep)
    wall0 = time.monotonic()
    try:
        start(
            logger,
            {
                'use_sim_time': True,
                'course': str(course.path),
                'out_file': str(log_file),
                'duration_s': float(duration_s),
                'meta_json': json.dumps(meta),
                'use_stamped': stamped,
            },
        )
        if bag:
            recorder = NodeLaunch('agv_bag', 'recorder', 'agv_bag.recorder_node:RecorderNode')
            # What scripts/replay needs to start the same perception and control again: the
            # nodes that turn the recorded inputs into line/pose and cmd_vel, with the run's
            # overrides (the course's speed limit among them).
            replay = [
                {'package': n.package, 'executable': n.executable, 'overrides': n.overrides}
                for n in plan
                if n.executable in ('line_tracker', spec.executable)
            ]
            custom = [f'agv.run={json.dumps(meta)}', f'agv.replay={json.dumps(replay)}']
            over: dict[str, Any] = {'use_sim_time': True, 'output': bag, 'custom_data': custom}
            if storage:
                over['storage'] = storage
            start(recorder, over)
        # cart_sim's first step waits for the other processes' publishers and subscriptions
        # (which exist once their nodes have loaded, compiled kernels included), and then a
        # little more: seeing a subscription in the graph is not yet its publisher's match, and
        # a first frame sent before it would be lost. After that a participant silent this long
        # is left out.
        start(
            plan[0],
            {**plan[0].overrides, 'lockstep_timeout_s': 5.0, 'lockstep_start_settle_s': 2.0},
        )
        deadline = time.monotonic() + 60.0
        while not (port_file.is_file() and port_file.read_text().strip()):
            if time.monotonic() > deadline or procs['cart_sim'].poll() is not None:
                msg = f'cart_sim did not start (see {out_dir / "cart_sim.log"})'
                raise RunError(msg)
            time.sleep(0.1)
        galil = int(port_file.read_text())
        for launch in plan[1:]:
            over = dict(launch.overrides)
            if launch.executable == 'galil_servo':
                over['servo.url'] = f'socket://127.0.0.1:{galil}'
            start(launch, over)
        while procs['run_logger'].poll() is None:
            if time.monotonic() - wall0 > wall_timeout_s:
                msg = f'{course.name}: no result within {wall_timeout_s} s of wall time'
                raise RunError(msg)
            for name, p in procs.items():
                if p.poll() not in (None, 0) and name != 'run_logger':
                    msg = f'{name} exited with status {p.returncode} (see {out_dir}/{name}.log)'
                    raise RunError(msg)
                rss[name] = max(rss.get(name, 0.0), _tree_rss_mb(p.pid))
            time.sleep(0.2)
        wall = time.monotonic() - wall0
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        for name, p in procs.items():
            try:
                # The recorder drains its queue and writes the bag's index on SIGINT.
                p.wait(timeout=60.0 if name == 'recorder' else 10.0)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        for f in files:
            f.close()
    if not log_file.is_file():
        msg = f'run_logger wrote no log (see {out_dir / "run_logger.log"})'
        raise RunError(msg)
    return _finish(load_runlog(log_file), course, wall, rss)
