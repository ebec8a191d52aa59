"""The player node in process: recorded spacing scaled by rate, remapping, /clock and loop."""

from __future__ import annotations

import time
from pathlib import Path

from geometry_msgs.msg import Twist
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock

from agv_bag.bagfile import BagWriter
from agv_bag.player_node import PlayerNode
from agv_bag.serde import encode
from agv_common.testing import ros_graph

SPACING_NS = 50_000_000
FIRST_NS = 7_000_000_000


def _twist_bag(path: Path, n: int = 10) -> Path:
    w = BagWriter(path)
    w.add_topic('cmd_vel', 'geometry_msgs/msg/Twist')
    for i in range(n):
        t = Twist()
        t.linear.x = float(i)
        w.write('cmd_vel', FIRST_NS + i * SPACING_NS, encode(t))
    w.close()
    return path


def _player(g, bag: Path, **kw: object) -> PlayerNode:  # type: ignore[no-untyped-def]
    params = {'bag': str(bag), 'wait_for_subscribers': True, 'start_delay_s': 0.2, **kw}
    overrides = [Parameter(k, value=v) for k, v in params.items()]
    return g.add(PlayerNode(context=g.context, parameter_overrides=overrides))


def test_player_keeps_spacing_scaled_by_rate_remaps_and_publishes_clock(tmp_path: Path) -> None:
    bag = _twist_bag(tmp_path / 'b')
    with ros_graph() as g:
        probe = g.node('probe')
        got: list[tuple[float, float]] = []
        clock_ns: list[int] = []
        probe.create_subscription(
            Twist, 'replay/cmd_vel', lambda m: got.append((time.monotonic(), m.linear.x)), 10
        )
        probe.create_subscription(
            Clock, '/clock', lambda m: clock_ns.append(m.clock.sec * 10**9 + m.clock.nanosec), 10
        )
        player = _player(g, bag, rate=2.0, remap=['cmd_vel:=replay/cmd_vel'])
        assert g.spin_until(lambda: player.finished and len(got) == 10, 20.0), player.counts
    assert [v for _, v in got] == [float(i) for i in range(10)]
    # Each arrival minus its planned offset (spacing / rate): equal up to delivery jitter. Played
    # at rate 1 the offsets would drift by 0.225 s over the bag; all at once, by -0.225 s.
    lag_s = [t - i * SPACING_NS * 1e-9 / 2.0 for i, (t, _) in enumerate(got)]
    assert max(lag_s) - min(lag_s) < 0.1, lag_s
    assert clock_ns == sorted(clock_ns) and len(clock_ns) >= 5
    assert clock_ns[0] >= FIRST_NS and clock_ns[-1] <= FIRST_NS + 9 * SPACING_NS


def test_player_loops_and_plays_a_selected_start_offset(tmp_path: Path) -> None:
    bag = _twist_bag(tmp_path / 'b', n=5)
    with ros_graph() as g:
        probe = g.node('probe')
        got: list[float] = []
        probe.create_subscription(Twist, 'cmd_vel', lambda m: got.append(m.linear.x), 10)
        player = _player(g, bag, loop=True, rate=4.0, start_offset_s=0.1, publish_clock=False)
        assert g.spin_until(lambda: len(got) >= 9, 20.0), player.counts
        assert not player.finished and player.playback.passes >= 3
    assert got[:9] == [2.0, 3.0, 4.0] * 3


def test_a_looping_bag_keeps_clock_monotonic_from_a_bag_that_starts_at_zero(tmp_path: Path) -> None:
    w = BagWriter(tmp_path / 'zero')
    w.add_topic('cmd_vel', 'geometry_msgs/msg/Twist')
    for i in range(4):  # sim time from 0, as a recorded lockstep run starts
        w.write('cmd_vel', i * SPACING_NS, encode(Twist()))
    w.close()
    with ros_graph() as g:
        probe = g.node('probe')
        clock_ns: list[int] = []
        probe.create_subscription(
            Clock, '/clock', lambda m: clock_ns.append(m.clock.sec * 10**9 + m.clock.nanosec), 10
        )
        got: list[float] = []
        probe.create_subscription(Twist, 'cmd_vel', lambda m: got.append(m.linear.x), 10)
        player = _player(g, tmp_path / 'zero', loop=True, rate=4.0)
        assert g.spin_until(lambda: player.playback.passes >= 4 and len(got) >= 12, 20.0)
    assert clock_ns == sorted(clock_ns) and clock_ns[0] >= 0
    assert clock_ns[-1] >= 3 * 3 * SPACING_NS  # three passes later the clock is past the bag


def test_waiting_for_subscribers_gives_up_after_its_timeout_and_plays(tmp_path: Path) -> None:
    bag = _twist_bag(tmp_path / 'b', n=3)
    with ros_graph() as g:
        player = _player(g, bag, wait_timeout_s=0.3, remap=['cmd_vel:=nobody/listens'])
        assert g.spin_until(lambda: player.finished, 20.0), player.counts
        assert player.counts['published'] == 3
