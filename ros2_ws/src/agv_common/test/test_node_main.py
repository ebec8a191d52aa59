"""Every node's entry point turns a bad params file into one line and exit status 2."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from agv_common.errors import ConfigError
from agv_common.ros import check_parameters

CASES = {
    'missing': (None, 'cannot read params file {path}: [Errno 2] No such file or directory'),
    'unparsable': ('a: [\n', 'cannot read params file {path}: while parsing a flow node'),
    'binary': (b'\xff\xfe\x00\x01garbage', 'cannot read params file {path}:'),
    'empty': ('', 'params file {path} is empty'),
    'not a mapping': ('- 1\n- 2\n', 'expected <node_name>: ros__parameters: ..., got a list'),
    'other node': (
        'other:\n  ros__parameters:\n    a: 1\n',
        "params file {path} has no section for node 'galil_servo' (it has ['other'])",
    ),
    'typo': (
        'galil_servo:\n  ros__parameters:\n    servo:\n      kpp: 3.0\n',
        "node 'galil_servo' has no parameter 'servo.kpp' (did you mean 'servo.kp'?)",
    ),
    'out of range': (
        'galil_servo:\n  ros__parameters:\n    servo:\n      kp: 5000.0\n',
        "parameter 'servo.kp' of node 'galil_servo'",
    ),
}


@pytest.mark.parametrize('case', sorted(CASES))
def test_a_bad_params_file_is_one_fatal_line_and_status_2(case: str, tmp_path: Path) -> None:
    text, expected = CASES[case]
    path = tmp_path / 'params.yaml'
    if isinstance(text, bytes):
        path.write_bytes(text)
    elif text is not None:
        path.write_text(text)
    code = 'from agv_motion.galil_servo_node import main; main()'
    args = ['--ros-args', '--params-file', str(path), '-p', 'servo.url:=socket://127.0.0.1:9']
    out = subprocess.run(
        [sys.executable, '-c', code, *args],
        capture_output=True,
        text=True,
        timeout=60,
        env={**os.environ, 'PYTHONPATH': os.pathsep.join(sys.path)},
    )
    fatal = [line for line in out.stderr.splitlines() if line.startswith('[FATAL]')]
    assert out.returncode == 2, out.stderr
    assert len(fatal) == 1 and expected.format(path=path) in fatal[0], out.stderr
    assert 'Traceback' not in out.stderr


def test_unknown_overrides_are_refused_but_qos_overrides_pass() -> None:
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node
    from rclpy.parameter import Parameter

    ctx = Context()
    rclpy.init(context=ctx)
    try:
        ok = Node(
            'n',
            context=ctx,
            parameter_overrides=[Parameter('qos_overrides./odom.publisher.depth', value=5)],
        )
        check_parameters(ok)
        ok.destroy_node()
        bad = Node('n', context=ctx, parameter_overrides=[Parameter('use_sim_tme', value=True)])
        with pytest.raises(ConfigError, match="'use_sim_tme' \\(did you mean 'use_sim_time'\\?\\)"):
            check_parameters(bad)
        bad.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)


_STUCK = """
import sys, time
from rclpy.node import Node
from agv_common.ros import node_main

class Stuck(Node):
    def __init__(self):
        super().__init__('stuck')
        self.create_timer(0.05, lambda: print('up', flush=True))

    def destroy_node(self):
{body}

sys.exit(node_main(Stuck))
"""


def _interrupt_stuck_node(destroy_body: str, timeout_s: float) -> tuple[int, bytes]:
    """A node whose destroy_node runs ``destroy_body``, run by node_main in its own process and
    sent SIGINT once it is up: its exit status and stderr."""
    code = _STUCK.format(body=textwrap.indent(textwrap.dedent(destroy_body), ' ' * 8))
    env = {**os.environ, 'PYTHONPATH': os.pathsep.join(sys.path)}
    p = subprocess.Popen(
        [sys.executable, '-c', code], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )
    try:
        assert p.stdout is not None and p.stdout.readline().strip() == b'up'
        p.send_signal(signal.SIGINT)
        status = p.wait(timeout=timeout_s)
        assert p.stderr is not None
        return status, p.stderr.read()
    finally:
        if p.poll() is None:
            p.kill()


def test_a_shutdown_that_hangs_holding_the_gil_still_ends_the_process() -> None:
    """As rclpy's destroy_when_not_in_use was seen to spin in C++: the GIL is never given up
    (emulated by a switch interval longer than the test), so no Python thread can end it."""
    status, err = _interrupt_stuck_node(
        """
        sys.setswitchinterval(1000.0)
        while True:
            pass
        """,
        60.0,
    )
    assert status == 1  # faulthandler's exit, after 10 s
    assert b'Timeout (0:00:10)!' in err and b'destroy_node' in err  # where it hung


def test_a_shutdown_that_hangs_in_rclpy_still_ends_the_process() -> None:
    # What rclpy's destroy_node was seen doing after a SIGINT; it ends within the 60 s.
    status, err = _interrupt_stuck_node('time.sleep(60)', 30.0)
    assert status == 0
    assert b'shutdown still waiting in rclpy after 5 s; exiting' in err
