"""Test processes lease DDS domains of their own (agv_common.testing.isolate_dds)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

# Leases a domain as a test process does, prints it, and holds it until its stdin closes.
_WORKER = (
    'import os, sys; from agv_common.testing import isolate_dds; isolate_dds(); '
    "print(os.environ['ROS_DOMAIN_ID'], flush=True); sys.stdin.read()"
)


def _start(env: dict[str, str]) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, '-c', _WORKER],
        env=env,
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )


def _domain(p: subprocess.Popen[str]) -> int:
    assert p.stdout is not None
    return int(p.stdout.readline())


def test_workers_that_inherit_a_leased_domain_lease_their_own(tmp_path: Path) -> None:
    # pytest-xdist's workers start with the controller's environment, its domain included.
    inherited = {
        **os.environ,
        'AGV_DOMAIN_LOCK_DIR': str(tmp_path),
        'ROS_DOMAIN_ID': '1',
        'AGV_TEST_DOMAIN_PID': '1',  # leased by another process
    }
    workers = [_start(inherited) for _ in range(3)]
    try:
        domains = [_domain(w) for w in workers]
    finally:
        for w in workers:
            w.communicate('')
    assert len(set(domains)) == 3 and all(1 <= d <= 100 for d in domains)
    # Let go when they end: the next one gets the first again.
    again = _start(inherited)
    assert _domain(again) == min(domains)
    again.communicate('')


def test_a_domain_the_caller_chose_is_kept(tmp_path: Path) -> None:
    env = {**os.environ, 'AGV_DOMAIN_LOCK_DIR': str(tmp_path), 'ROS_DOMAIN_ID': '42'}
    env.pop('AGV_TEST_DOMAIN_PID', None)
    chosen = _start(env)
    assert _domain(chosen) == 42
    chosen.communicate('')
