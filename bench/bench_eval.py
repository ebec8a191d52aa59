"""Closed-loop evaluation: real-time factor in process (and held to one core) and with separate
processes, what each node's callbacks cost per simulated second, wall seconds per course, peak
memory per node process and for the whole graph, memory growth over a long run.

AGV_BENCH_EVAL_LONG_S sets the sim time of the memory-growth run (default 300 s; the issue's hour
is ``3600``). Separate processes use ``ros2 run`` when agv_eval is installed (scripts/bench after
the colcon build), else ``python -c`` on the source tree.
"""

from __future__ import annotations

import math
import os
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

from figures import Figure

ROOT = Path(__file__).resolve().parents[1]
for _p in sorted((ROOT / 'ros2_ws' / 'src').iterdir()):
    if (_p / 'package.xml').is_file() and str(_p) not in sys.path:
        sys.path.append(str(_p))
os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 100))
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

import yaml  # noqa: E402

from agv_eval.course import find_course, load_course  # noqa: E402
from agv_eval.runner import RunView, run_in_process, run_processes  # noqa: E402


def _rss_mb() -> float:
    for line in Path('/proc/self/status').read_text().splitlines():
        if line.startswith('VmRSS:'):
            return float(line.split()[1]) / 1024.0
    return math.nan


def _launcher() -> str:
    try:
        from ament_index_python.packages import get_package_prefix

        get_package_prefix('agv_eval')
    except (ImportError, LookupError, ValueError, OSError):
        return 'python'
    return 'ros2' if shutil.which('ros2') else 'python'


def _loop_course(tmp: Path, sim_s: float) -> Path:
    """One closed circle of 10 m radius, driven lap after lap for ``sim_s`` of sim time: with no
    end tolerance the end of the line is never reached (past the seam the projection restarts
    at arclength 0), so the run lasts its duration."""
    doc = {
        'name': 'loop',
        'line': {'segments': [{'arc': {'radius': 10.0, 'angle_deg': 360}}]},
        'speed_limit_mps': 1.8,
        'duration_s': sim_s,
        'lane': {'half_width_m': 1.5},
        'success': {'end_tolerance_m': 0.0},
    }
    path = tmp / 'loop.yaml'
    path.write_text(yaml.safe_dump(doc))
    return path


_ONE_CORE = """
import json, os, sys
os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
from agv_eval.course import find_course, load_course
from agv_eval.runner import run_in_process
course = load_course(find_course('curved'))
run_in_process(course, 'fuzzy', 0)  # the first run loads the compiled kernels
print(json.dumps(run_in_process(course, 'fuzzy', 0).real_time_factor))
"""


def _one_core_rtf() -> float:
    """The curved run's real-time factor in a process held to one core (DDS threads too)."""
    env = {**os.environ, 'PYTHONPATH': os.pathsep.join(sys.path)}
    out = subprocess.run(
        [sys.executable, '-c', _ONE_CORE], env=env, capture_output=True, text=True, check=True
    )
    return float(out.stdout.strip().splitlines()[-1])


def _node_costs() -> Iterator[Figure]:
    """Each node's callbacks per simulated second on the curved path, and what is left over."""
    from callback_costs import timed_callbacks

    course = load_course(find_course('curved'))
    with timed_callbacks() as costs:
        r = run_in_process(course, 'fuzzy', 0)
    sim = r.log.meta['sim_s']
    total = 0.0
    for node, (s, n) in sorted(costs.per_node().items(), key=lambda kv: -kv[1][0]):
        total += s
        yield Figure(f'eval.node_cost.{node}', s / sim * 1e3, 'ms/sim-s')
        yield Figure(f'eval.node_calls.{node}', n / sim, 'calls/sim-s')
    # The controller core's step (what fuzzy.node_step_median_us times in an idle node), and
    # its whole timer callback (the step, the Twist and its publication), in the closed loop.
    core = sorted(getattr(costs.nodes.get('fuzzy_controller'), 'step_times_s', []))
    yield Figure(
        'eval.in_process.curved.fuzzy_step_median',
        core[len(core) // 2] * 1e6 if core else math.nan,
        'us',
    )
    steps = sorted(costs.durations['fuzzy_controller:timer 0.05'])
    median = steps[len(steps) // 2] * 1e6 if steps else math.nan
    yield Figure('eval.in_process.curved.fuzzy_callback_median', median, 'us')
    yield Figure('eval.node_cost.all_callbacks', total / sim * 1e3, 'ms/sim-s')
    yield Figure('eval.node_cost.executor_dds_startup', (r.wall_s - total) / sim * 1e3, 'ms/sim-s')
    yield Figure('eval.node_cost.wall', r.wall_s / sim * 1e3, 'ms/sim-s')


def run() -> Iterator[Figure]:
    from agv_eval.agreement import disagreements

    in_process = {}
    for name in ('curved', 'extreme'):
        r = in_process[name] = run_in_process(load_course(find_course(name)), 'fuzzy', 0)
        yield Figure(f'eval.in_process.{name}.real_time_factor', r.real_time_factor, 'x')
        yield Figure(f'eval.in_process.{name}.wall', r.wall_s, 's')
        yield Figure(f'eval.in_process.{name}.sim', r.log.meta['sim_s'], 's')
    yield Figure('eval.in_process.curved.real_time_factor_one_core', _one_core_rtf(), 'x')
    yield from _node_costs()
    launcher = _launcher()
    with tempfile.TemporaryDirectory(prefix='bench_eval_') as tmp:
        course = load_course(find_course('curved'))
        r = run_processes(course, 'fuzzy', 0, out_dir=Path(tmp) / 'proc', launcher=launcher)
        yield Figure(f'eval.processes_{launcher}.curved.real_time_factor', r.real_time_factor, 'x')
        rtf = r.log.meta.get('run_real_time_factor', math.nan)
        yield Figure(f'eval.processes_{launcher}.curved.run_real_time_factor', rtf, 'x')
        yield Figure(f'eval.processes_{launcher}.curved.wall', r.wall_s, 's')
        # The same run in process and in processes: metrics beyond agv_eval.agreement's
        # tolerance (0 is the target), and how far the RMS cross-track differs.
        ref = in_process['curved'].metrics
        out = disagreements(ref, r.metrics)
        yield Figure('eval.processes_vs_in_process.curved.disagreements', len(out), 'metrics')
        rms = abs(r.metrics['rms_cross_track_m'] - ref['rms_cross_track_m'])
        yield Figure('eval.processes_vs_in_process.curved.rms_cross_track_diff', rms * 1e3, 'mm')
        for node, mb in sorted(r.peak_rss_mb.items()):
            yield Figure(f'eval.processes.peak_rss.{node}', mb, 'MB')
        yield Figure('eval.processes.peak_rss.graph', sum(r.peak_rss_mb.values()), 'MB')
        yield Figure('eval.processes.peak_rss.max_node', max(r.peak_rss_mb.values()), 'MB')
        long_s = float(os.environ.get('AGV_BENCH_EVAL_LONG_S', '300'))
        samples: list[tuple[float, float]] = []

        def monitor(view: RunView) -> None:
            if not samples or view.sim_s - samples[-1][0] >= 10.0:
                samples.append((view.sim_s, _rss_mb()))

        loop = load_course(_loop_course(Path(tmp), long_s))
        r = run_in_process(loop, 'fuzzy', 0, monitor=monitor)
        warm = [m for t, m in samples if t >= min(60.0, long_s / 4)]
        yield Figure('eval.long_run.sim', r.log.meta['sim_s'], 's')
        yield Figure('eval.long_run.real_time_factor', r.real_time_factor, 'x')
        yield Figure('eval.long_run.rss_after_warmup', warm[0] if warm else math.nan, 'MB')
        yield Figure('eval.long_run.rss_end', samples[-1][1] if samples else math.nan, 'MB')
        growth = warm[-1] - warm[0] if len(warm) > 1 else math.nan
        yield Figure('eval.long_run.rss_growth_after_warmup', growth, 'MB')
        # The run logger keeps every sample in memory until the end (8 bytes a value): that part
        # of the growth is the recording, not the nodes.
        kept = _recorder_mb(r.log) * (1.0 - min(60.0, long_s / 4) / max(long_s, 1e-9))
        yield Figure('eval.long_run.recorder_growth_estimate', kept, 'MB')
        yield Figure('eval.long_run.rss_growth_minus_recorder', growth - kept, 'MB')


def _recorder_mb(log: object) -> float:
    """Memory of the Recorder's samples: one 8-byte double per value (agv_eval.runlog)."""
    return sum(getattr(log, name).size * 8 for name in ('truth', 'cmd', 'wheels', 'line')) / 2**20
