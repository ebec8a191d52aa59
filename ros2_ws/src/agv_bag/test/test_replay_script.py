"""scripts/record then scripts/replay, as a user runs them: the replayed controller, started with
the run's parameters from the bag, commands what the recorded one did, tick by tick, start-up
included.

The replay feeds the controller the recorded line and sonar ranges on the recorded /clock, in
lockstep with its cmd_vel (docs/bags.md). Tolerance: every command within 0.03 m/s and
0.05 rad/s of the recorded one, 0.01 RMS over the run (measured: 0.003 m/s and 0.006 rad/s at
most, 0.0004 and 0.0009 RMS). What remains is which of two inputs recorded at the same 0.02 s sim
step reached the recorded controller before its tick: the bag stamps receipt by the recorder, at
the step's resolution. A start-up shifted by one control period, which the replay made before
(its speed ramp then led by 0.05 m/s for 1.8 s, or by the whole ramp when the recorded controller
waited for its first line), or a long control period after the replay was descheduled, fail.
"""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import numpy as np
import pytest
import rclpy
from geometry_msgs.msg import TwistStamped
from rclpy.context import Context
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from agv_bag.runinfo import replay_launches
from agv_eval.domains import lease_domain

ROOT = Path(__file__).resolve().parents[4]


@pytest.mark.slow
def test_a_recorded_run_replays_through_the_scripts_with_its_own_parameters(
    tmp_path: Path,
) -> None:
    with lease_domain() as domain:  # its own DDS domain: nothing else in the suite talks on it
        _record_and_replay(tmp_path, domain)


def _record_and_replay(tmp_path: Path, domain: int) -> None:
    bag = tmp_path / 'bag'
    env = {**os.environ, 'AGV_REPLAY_LOGS': str(tmp_path / 'logs'), 'ROS_DOMAIN_ID': str(domain)}
    out = subprocess.run(
        [str(ROOT / 'scripts/record'), 'curved', '--duration', '6', '--out', str(bag)],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert (bag / 'metadata.yaml').is_file(), out.stdout[-2000:] + out.stderr[-2000:]
    launches = {n['executable']: n['overrides'] for n in replay_launches(bag)}
    assert launches['fuzzy_controller']['top_speed_mps'] == 1.8  # the course's limit

    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain)
    try:
        node = Node('probe', context=ctx)
        now = [0.0]
        live: list[tuple[float, float, float]] = []
        recorded: list[tuple[float, float, float]] = []

        def on_clock(m: Clock) -> None:
            now[0] = m.clock.sec + m.clock.nanosec * 1e-9

        node.create_subscription(Clock, '/clock', on_clock, 100)
        for topic, sink in (('cmd_vel', live), ('recorded/cmd_vel', recorded)):
            node.create_subscription(
                TwistStamped,
                topic,
                lambda m, s=sink: s.append((now[0], m.twist.linear.x, m.twist.angular.z)),
                100,
            )
        executor = rclpy.executors.SingleThreadedExecutor(context=ctx)
        executor.add_node(node)
        proc = subprocess.Popen(
            [str(ROOT / 'scripts/replay'), str(bag)],
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        try:
            while proc.poll() is None:
                executor.spin_once(timeout_sec=0.01)
        finally:
            if proc.poll() is None:
                proc.kill()
            log = proc.communicate(timeout=30)[0]
        executor.shutdown()
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
    assert proc.returncode == 0, log[-2000:]
    assert len(recorded) > 100 and len(live) > 100, log[-2000:]
    rec, liv = np.array(recorded), np.array(live)
    # Tick by tick: the k-th replayed command answers the k-th recorded tick. The recorded
    # command is stamped when the recorder got it (up to two sim steps after its tick), so
    # pairing by time would be ambiguous; a recorder that missed the first command or two shifts
    # the pairing, hence the best of a few shifts.
    err, shift = _paired(rec, liv)
    rms = np.sqrt((err**2).mean(axis=0))
    worst = np.abs(err).max(axis=0)
    bad = [
        (round(t, 2), round(r, 3), round(e[0], 3), round(e[1], 3))
        for t, r, e in zip(rec[:, 0], rec[:, 1], err, strict=False)
        if abs(e[0]) > 0.03 or abs(e[1]) > 0.05
    ]
    assert len(err) >= len(rec) - 3, (len(rec), len(liv), shift)
    assert worst[0] <= 0.03 and worst[1] <= 0.05, (worst, shift, bad[:40])
    assert rms[0] <= 0.01 and rms[1] <= 0.01, (rms, shift, bad[:40])
    # The course's limit, from the bag: a controller on its defaults drives at up to 2.2 m/s.
    assert liv[:, 1].max() <= 1.8 + 1e-6


def _paired(rec: np.ndarray, liv: np.ndarray) -> tuple[np.ndarray, int]:
    """(live - recorded) of (speed, yaw rate) per tick, at the shift of up to 3 commands either
    way that fits best, and that shift."""
    best: tuple[float, np.ndarray, int] | None = None
    for shift in range(-3, 4):
        r = rec[max(0, -shift) :]
        v = liv[max(0, shift) :]
        n = min(len(r), len(v))
        err = v[:n, 1:] - r[:n, 1:]
        score = float(np.abs(err).sum(axis=1).mean())
        if best is None or score < best[0]:
            best = (score, err, shift)
    assert best is not None
    return best[1], best[2]
