"""The recorder as a process: SIGTERM/SIGINT close the bag cleanly, SIGKILL leaves it repairable."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from geometry_msgs.msg import Twist

from agv_bag.bagfile import BagWriter, bag_info, read_bag
from agv_bag.errors import BagError
from agv_bag.repair import repair
from agv_bag.serde import decode, encode
from agv_common.testing import ros_graph

ROOT = Path(__file__).resolve().parents[4]
SRC = ROOT / 'ros2_ws' / 'src'


def _env() -> dict[str, str]:
    """This environment with the sources of the recorder and what it imports first."""
    env = dict(os.environ)
    paths = [str(SRC / p) for p in ('agv_common', 'agv_description', 'agv_bag')]
    env['PYTHONPATH'] = os.pathsep.join([*paths, env.get('PYTHONPATH', '')])
    return env


def _start(bag: Path) -> subprocess.Popen[bytes]:
    env = _env()
    cmd = [
        sys.executable,
        '-m',
        'agv_bag.recorder_node',
        '--ros-args',
        '-p',
        f'output:={bag}',
        '-p',
        'topics:=[cmd_vel]',
        '-p',
        'flush_period_s:=0.1',
    ]
    return subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)


def _feed_until_flushed(bag: Path, proc: subprocess.Popen[bytes]) -> int:
    """Publish numbered Twists until the recorder has flushed a chunk holding some of them."""
    mcap = bag / f'{bag.name}.mcap'
    with ros_graph() as g:
        node = g.node('feeder')
        pub = node.create_publisher(Twist, 'cmd_vel', 10)
        assert g.spin_until(lambda: pub.get_subscription_count() > 0, 20.0)
        sent = 0
        deadline = time.monotonic() + 20.0
        while time.monotonic() < deadline and proc.poll() is None:
            msg = Twist()
            msg.linear.x = float(sent)
            pub.publish(msg)
            sent += 1
            g.spin_until(lambda: False, 0.01)  # pace at about 100 Hz, spinning meanwhile
            if sent > 20 and mcap.exists() and mcap.stat().st_size > 2000:
                return sent
    pytest.fail('the recorder never flushed a chunk')


@pytest.mark.parametrize('sig', [signal.SIGTERM, signal.SIGINT])
def test_signal_closes_the_bag_cleanly(tmp_path: Path, sig: signal.Signals) -> None:
    bag = tmp_path / 'run'
    proc = _start(bag)
    try:
        sent = _feed_until_flushed(bag, proc)
        proc.send_signal(sig)
        out, _ = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, out.decode()
    assert b'closed' in out
    info = bag_info(bag)
    values = [decode(r.data, r.msgtype).linear.x for r in read_bag(bag)]
    assert 0 < info.count == len(values) <= sent
    assert values == [float(i) for i in range(int(values[0]), int(values[0]) + len(values))]


def test_hard_kill_loses_at_most_the_last_chunk_and_repair_rebuilds(tmp_path: Path) -> None:
    bag = tmp_path / 'run'
    proc = _start(bag)
    try:
        _feed_until_flushed(bag, proc)
        proc.kill()
        proc.wait(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
    with pytest.raises(BagError):
        bag_info(bag)
    report = repair(bag)
    values = [decode(r.data, r.msgtype).linear.x for r in read_bag(report.output)]
    assert report.messages == len(values) > 0
    assert values == sorted(values)


def test_player_process_with_its_params_file_plays_the_bag_and_exits(tmp_path: Path) -> None:
    bag = tmp_path / 'b'
    w = BagWriter(bag)
    w.add_topic('cmd_vel', 'geometry_msgs/msg/Twist')
    for i in range(5):
        w.write('cmd_vel', i * 10_000_000, encode(Twist()))
    w.close()
    env = _env()
    params = SRC / 'agv_bag' / 'config' / 'player.yaml'
    cmd = [
        sys.executable,
        '-m',
        'agv_bag.player_node',
        '--ros-args',
        '--params-file',
        str(params),
        '-p',
        f'bag:={bag}',
        '-p',
        'start_delay_s:=0.0',
    ]
    done = subprocess.run(cmd, env=env, capture_output=True, timeout=30, check=False)
    assert done.returncode == 0, done.stderr.decode()
    assert b'finished: 5 published, 0 corrupt' in done.stderr + done.stdout


def test_recorder_process_refuses_a_bad_storage_with_status_2(tmp_path: Path) -> None:
    env = _env()
    params = SRC / 'agv_bag' / 'config' / 'recorder.yaml'
    cmd = [
        sys.executable,
        '-m',
        'agv_bag.recorder_node',
        '--ros-args',
        '--params-file',
        str(params),
        '-p',
        f'output:={tmp_path / "b"}',
        '-p',
        'storage:=csv',
    ]
    done = subprocess.run(cmd, env=env, capture_output=True, timeout=30, check=False)
    assert done.returncode == 2
    assert b"parameter 'storage'" in done.stderr
    assert not (tmp_path / 'b').exists()
