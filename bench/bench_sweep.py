"""Sweep throughput on Ray: runs per minute of the same small sweep at jobs 1 and jobs 2.

One local Ray (every core) serves both; a first sweep of two runs starts its worker processes, so
neither figure pays for them. The sweep is the curved path x three controllers x two seeds, six
runs of about the same length (a last run alone would leave a core idle at jobs 2).
"""

from __future__ import annotations

import logging
import os
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

from figures import Figure

ROOT = Path(__file__).resolve().parents[1]
for _p in sorted((ROOT / 'ros2_ws' / 'src').iterdir()):
    if (_p / 'package.xml').is_file() and str(_p) not in sys.path:
        sys.path.append(str(_p))

from agv_eval.course import find_course, load_course  # noqa: E402
from agv_eval.sweep import sweep  # noqa: E402

CONTROLLERS = ['fuzzy', 'pure_pursuit', 'stanley']
SEEDS = [0, 1]


def run() -> Iterator[Figure]:
    import ray

    t0 = time.monotonic()
    ray.init(
        address='local',  # this benchmark's own, whatever `ray start` runs here
        num_cpus=os.cpu_count() or 1,
        include_dashboard=False,
        log_to_driver=False,
        logging_level=logging.WARNING,
    )
    yield Figure('sweep.ray_start', time.monotonic() - t0, 's')
    curved = load_course(find_course('curved'))
    straight = load_course(find_course('straight'))
    try:
        with tempfile.TemporaryDirectory(prefix='bench_sweep_') as tmp:
            sweep([straight], ['fuzzy'], [0, 1], Path(tmp) / 'warm', jobs=2, progress=False)
            rate = {}
            for jobs in (1, 2):
                t0 = time.monotonic()
                rows = sweep(
                    [curved], CONTROLLERS, SEEDS, Path(tmp) / f'j{jobs}', jobs=jobs, progress=False
                )
                wall = time.monotonic() - t0
                failed = sum('error' in r for r in rows)
                rate[jobs] = len(rows) / wall * 60.0
                yield Figure(f'sweep.runs_per_min.jobs{jobs}', rate[jobs], 'runs/min')
                yield Figure(f'sweep.failed_runs.jobs{jobs}', failed, 'runs')
            yield Figure('sweep.speedup_jobs2_over_jobs1', rate[2] / rate[1], 'x')
    finally:
        ray.shutdown()
