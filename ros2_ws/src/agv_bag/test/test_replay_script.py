"""scripts/record then scripts/replay, as a user runs them: the replayed controller, started with
the run's parameters from the bag, commands what the recorded one did.

Tolerance (docs/bags.md): after the first 2 s of sim time the replayed cmd_vel matches the
recorded one to 0.02 m/s and 0.02 rad/s RMS; over the start-up the speed ramp may lead or lag by
a control period or two, because which camera frame and sonar ranges reach a freshly started
controller first depends on process start-up, not on the bag.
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
    nearest = np.abs(liv[:, None, 0] - rec[None, :, 0]).argmin(axis=0)
    err = liv[nearest, 1:] - rec[:, 1:]
    settled = rec[:, 0] >= 2.0
    rms = np.sqrt((err[settled] ** 2).mean(axis=0))
    bad = [
        (round(t, 2), round(e[0], 3))
        for t, e in zip(rec[:, 0], err, strict=True)
        if abs(e[0]) > 0.02
    ]
    assert rms[0] <= 0.02 and rms[1] <= 0.02, (rms, bad[:40])
    # The course's limit, from the bag: a controller on its defaults drives at up to 2.2 m/s.
    assert liv[:, 1].max() <= 1.8 + 1e-6
