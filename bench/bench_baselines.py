"""Baseline controllers: core step time per baseline (fuzzy core alongside for scale), and the peak
cross-track error each reaches on the curve course with an ideal kinematic cart (no ROS)."""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
from figures import Figure

ROOT = Path(__file__).resolve().parents[1]
for pkg in ('agv_common', 'agv_follower', 'agv_sonar', 'agv_fuzzy', 'agv_sim', 'agv_baselines'):
    p = str(ROOT / 'ros2_ws/src' / pkg)
    if p not in sys.path:
        sys.path.insert(0, p)
sys.path.insert(0, str(ROOT / 'ros2_ws/src/agv_baselines/test'))

from baselines_sim import curve_line, drive  # noqa: E402

from agv_baselines import (  # noqa: E402
    PidFollower,
    PidFollowerConfig,
    PurePursuit,
    PurePursuitConfig,
    Stanley,
    StanleyConfig,
)
from agv_common.transforms import Pose2D  # noqa: E402
from agv_follower import Follower  # noqa: E402
from agv_fuzzy.controller import ControllerConfig, FuzzyLaw, load_engines  # noqa: E402

N_STEPS = 5000
REPEATS = 5


def _cores() -> dict[str, object]:
    fuzzy_cfg = ControllerConfig()
    return {
        'pure_pursuit': Follower(PurePursuitConfig(), PurePursuit(PurePursuitConfig())),
        'stanley': Follower(StanleyConfig(), Stanley(StanleyConfig())),
        'pid_follower': Follower(PidFollowerConfig(), PidFollower(PidFollowerConfig())),
        'fuzzy_controller': Follower(fuzzy_cfg, FuzzyLaw(fuzzy_cfg, *load_engines(fuzzy_cfg))),
    }


def _step_time_s(core: object) -> float:
    """Best over REPEATS of the mean time of one cycle: a pose, six ranges, one step."""
    names = core.cfg.sonar_names  # type: ignore[attr-defined]
    rng = np.random.default_rng(7)
    d = rng.uniform(-0.5, 0.5, N_STEPS)
    a = rng.uniform(-0.3, 0.3, N_STEPS)
    best = math.inf
    for r in range(REPEATS):
        t_base = r * N_STEPS * 0.05
        t0 = time.perf_counter()
        for i in range(N_STEPS):
            t = t_base + i * 0.05
            core.on_pose(float(d[i]), float(a[i]), t)  # type: ignore[attr-defined]
            for n in names:
                core.on_range(n, 4.0, t)  # type: ignore[attr-defined]
            core.step(t)  # type: ignore[attr-defined]
        best = min(best, (time.perf_counter() - t0) / N_STEPS)
    return best


def run() -> Iterator[Figure]:
    for name, core in _cores().items():
        yield Figure(f'baselines.{name}.cycle_us', _step_time_s(core) * 1e6, 'us')
    line = curve_line()
    end = float(line.arclength[-1])
    for name, cls, cfg_cls in (
        ('pure_pursuit', PurePursuit, PurePursuitConfig),
        ('stanley', Stanley, StanleyConfig),
        ('pid_follower', PidFollower, PidFollowerConfig),
    ):
        cfg = cfg_cls(sonar_names=[])
        log = drive(Follower(cfg, cls(cfg)), line, Pose2D(0.0, 0.0, 0.0), 25.0)
        arc = np.asarray(log['arc'])
        x = np.abs(np.asarray(log['xtrack']))[arc < end - 1.0]
        yield Figure(f'baselines.{name}.kinematic_curve_peak_xtrack_m', float(x.max()), 'm')
        done = np.asarray(log['t'])[np.argmax(arc > end - 1.0)]
        yield Figure(f'baselines.{name}.kinematic_curve_time_s', float(done), 's')
