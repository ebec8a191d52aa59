from __future__ import annotations

import pytest

from agv_common.errors import ConfigError
from agv_sim.lockstep import LockstepGate, parse_lockstep

TOPICS = parse_lockstep(['odom nav_msgs/msg/Odometry 0.02', 'cmd_vel geometry_msgs/msg/Twist 0.05'])


def test_parse_lockstep_entries_and_refuse_bad_ones() -> None:
    assert [(t.topic, t.period_s) for t in TOPICS] == [('odom', 0.02), ('cmd_vel', 0.05)]
    with pytest.raises(ConfigError, match='expected'):
        parse_lockstep(['odom 0.02'])
    with pytest.raises(ConfigError, match='positive'):
        parse_lockstep(['odom nav_msgs/msg/Odometry -1'])


def test_gate_waits_for_each_due_participant() -> None:
    gate = LockstepGate(TOPICS, timeout_s=1.0)
    gate.heard('odom', 0.0)
    gate.heard('cmd_vel', 0.0)
    assert gate.ready(0.0, 0.0)
    assert not gate.ready(0.02, 0.0)  # odom due at 0.02, cmd_vel not before 0.05
    gate.heard('odom', 0.02)
    assert gate.ready(0.02, 0.0)
    gate.heard('odom', 0.06)
    assert not gate.ready(0.06, 0.0)  # cmd_vel due since 0.05
    gate.heard('cmd_vel', 0.06)
    assert gate.ready(0.06, 0.0)


def test_a_silent_participant_is_stepped_past_after_the_timeout_and_counted() -> None:
    gate = LockstepGate(TOPICS, timeout_s=0.5)
    assert not gate.ready(0.1, 10.0)
    assert not gate.ready(0.1, 10.4)
    assert gate.ready(0.1, 10.6)
    assert gate.timeouts == {'odom': 1, 'cmd_vel': 1}
    assert gate.timed_out == ['odom', 'cmd_vel']  # what cart_sim warns about, once
    assert gate.waits == 1
    assert gate.ready(0.2, 10.6) and gate.timed_out == []


def test_an_absent_participant_is_not_waited_for_until_it_speaks_again() -> None:
    gate = LockstepGate(TOPICS, timeout_s=0.5)
    assert not gate.ready(0.1, 0.0)
    assert gate.ready(0.1, 1.0)
    assert gate.ready(0.2, 1.0)  # both absent now: no wait
    gate.heard('odom', 0.2)
    assert not gate.ready(0.22, 1.0)  # odom is back and due again
    assert gate.absent == {'cmd_vel'}
