"""Fuzzy engine against skfuzzy ControlSystemSimulation in the same run, and the node step time
(the controller node fed window points and echoes as the tracker and the sonar driver send them).

Rule base: the shipped line-following base (2 inputs x 7 sets, 49 rules, 101-point universes),
the case issue 4 measured at about 49 ms per ``compute()``.
"""

from __future__ import annotations

import os
import sys
import time
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
from figures import Figure

ROOT = Path(__file__).resolve().parents[1]
for pkg in ('agv_common', 'agv_follower', 'agv_fuzzy', 'agv_baselines'):
    p = str(ROOT / 'ros2_ws/src' / pkg)
    if p not in sys.path:
        sys.path.insert(0, p)

from agv_fuzzy.engine import Engine  # noqa: E402
from agv_fuzzy.reference import reference_compute, reference_system  # noqa: E402
from agv_fuzzy.rulebase import load_rulebase  # noqa: E402

RULES = ROOT / 'ros2_ws/src/agv_fuzzy/config/line_following.rules.yaml'
N_REF = 60  # the reference is slow
N_BATCH = 400_000


def _best(fn, repeats: int) -> float:  # type: ignore[no-untyped-def]
    best = float('inf')
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def _engine_figures() -> Iterator[Figure]:
    from skfuzzy import control as ctrl

    rb = load_rulebase(RULES)
    eng = Engine(rb)
    sim = ctrl.ControlSystemSimulation(reference_system(rb))  # its defaults
    rng = np.random.default_rng(42)
    x = rng.uniform([-1.5, -1.5], [1.5, 1.5], size=(N_REF, 2))
    dicts = [dict(zip(eng.input_names, r, strict=True)) for r in x]
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', DeprecationWarning)
        t0 = time.perf_counter()
        ref = np.array([[reference_compute(sim, d)[n] for n in eng.output_names] for d in dicts])
        t_ref = (time.perf_counter() - t0) / N_REF
    single = np.array([[eng.evaluate(d).outputs[n] for n in eng.output_names] for d in dicts])
    t_one = _best(lambda: [eng.evaluate(d) for d in dicts], 5) / N_REF
    batch_err = np.abs(eng.evaluate_batch(x).outputs - ref).max()
    eng.evaluate_batch(x[:2])  # numba compiles (or loads its cache) outside the timing
    big = rng.uniform([-1.5, -1.5], [1.5, 1.5], size=(N_BATCH, 2))
    t_b1 = _best(lambda: eng.evaluate_batch(big), 3)
    t_b2 = _best(lambda: eng.evaluate_batch(big, workers=2), 3)
    yield Figure('fuzzy.reference_eval_ms', t_ref * 1e3, 'ms')
    yield Figure('fuzzy.single_eval_us', t_one * 1e6, 'us')
    yield Figure('fuzzy.single_speedup_vs_skfuzzy', t_ref / t_one, 'x')
    yield Figure('fuzzy.single_max_abs_error', float(np.abs(single - ref).max()), 'output units')
    yield Figure('fuzzy.batch_evals_per_s', N_BATCH / t_b1, '1/s')
    yield Figure('fuzzy.batch_evals_per_s_2_threads', N_BATCH / t_b2, '1/s')
    yield Figure('fuzzy.batch_target_ratio', N_BATCH / min(t_b1, t_b2) / 1e6, 'x of 1M/s target')
    numpy_eng = Engine(rb, compiled=False)
    t_np = _best(lambda: numpy_eng.evaluate_batch(big), 1)
    yield Figure('fuzzy.batch_evals_per_s_numpy_path', N_BATCH / t_np, '1/s')
    yield Figure('fuzzy.batch_max_abs_error', float(batch_err), 'output units')


def _node_figures(prefix: str = 'fuzzy', law: str = 'fuzzy') -> Iterator[Figure]:
    """The step of a node fed three window points and six ranges every 50 ms (echoes half the
    time), at its own rate: each step wakes the process after 50 ms asleep, so it runs with cold
    caches. ``law`` 'pure_pursuit' gives the same figure for the pure pursuit law, a few lines of
    arithmetic: what waking costs on this machine."""
    import math

    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    import rclpy
    from geometry_msgs.msg import Point32, PolygonStamped
    from rclpy.context import Context
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import Range

    from agv_baselines.pure_pursuit_node import PurePursuitNode
    from agv_common.ros import make_executor
    from agv_fuzzy.fuzzy_controller_node import FuzzyControllerNode

    ctx = Context()
    rclpy.init(context=ctx, domain_id=int(os.environ.get('ROS_DOMAIN_ID', 1 + os.getpid() % 100)))
    ex = make_executor(ctx)
    node = {'fuzzy': FuzzyControllerNode, 'pure_pursuit': PurePursuitNode}[law](context=ctx)
    probe = rclpy.create_node('bench_probe', context=ctx)
    # The tracker's three window points (line_input chord, the default): the law runs each step.
    points = probe.create_publisher(PolygonStamped, 'line/points', 10)
    sonars = [
        probe.create_publisher(Range, f'sonar/{n}', qos_profile_sensor_data)
        for n in node.cfg.sonar_names
    ]
    k = [0]

    def tick() -> None:
        k[0] += 1
        stamp = probe.get_clock().now().to_msg()
        m = PolygonStamped()
        m.header.stamp = stamp
        y = 0.3 * math.sin(k[0] / 10.0)
        m.polygon.points = [Point32(x=x, y=y + 0.05 * x) for x in (1.0, 1.6, 2.2)]
        points.publish(m)
        for i, pub in enumerate(sonars):
            r = Range()
            r.header.stamp = stamp
            r.range = 2.0 + i * 0.5 if k[0] % 40 < 20 else math.inf
            pub.publish(r)

    steered = [0]
    law_steer = node.core.law.steer

    def counted(*args: Any) -> Any:
        steered[0] += 1
        return law_steer(*args)

    node.core.law.steer = counted  # type: ignore[method-assign]
    probe.create_timer(0.05, tick)
    ex.add_node(node)
    ex.add_node(probe)
    try:
        deadline = time.monotonic() + 4.0
        while time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.01)
        times = sorted(node.step_times_s)
    finally:
        ex.remove_node(node)
        ex.remove_node(probe)
        node.destroy_node()
        probe.destroy_node()
        ex.shutdown()
        rclpy.try_shutdown(context=ctx)
    yield Figure(f'{prefix}.node_step_median_us', times[len(times) // 2] * 1e6, 'us')
    yield Figure(f'{prefix}.node_step_p95_us', times[int(0.95 * (len(times) - 1))] * 1e6, 'us')
    yield Figure(f'{prefix}.node_steps_measured', float(len(times)), 'steps')
    yield Figure(f'{prefix}.node_steps_steered', float(steered[0]), 'steps')  # the law ran


def run() -> Iterator[Figure]:
    yield from _engine_figures()
    yield from _node_figures()
    yield from _node_figures('baselines.pure_pursuit', 'pure_pursuit')
