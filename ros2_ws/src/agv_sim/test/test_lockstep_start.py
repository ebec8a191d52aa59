"""cart_sim in lockstep: it starts when every participant's publisher is matched with its
subscription and, while it waits for an answer, repeats /clock so a late subscriber learns the
time it has to answer."""

from __future__ import annotations

import time

import pytest
from nav_msgs.msg import Odometry
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Empty

from agv_common.errors import ConfigError
from agv_common.testing import ros_graph
from agv_sim.cart_sim_node import CartSimNode


def test_lockstep_waits_for_the_graph_then_repeats_clock_until_answered() -> None:
    with ros_graph() as g:
        sim = g.add(
            CartSimNode(
                context=g.context,
                parameter_overrides=[
                    Parameter('lockstep_topics', value=['answer std_msgs/msg/Empty 0.02']),
                    Parameter('lockstep_timeout_s', value=60.0),
                ],
            )
        )
        probe = g.node('probe')
        clocks: list[float] = []
        probe.create_subscription(
            Clock, '/clock', lambda m: clocks.append(m.clock.sec + m.clock.nanosec * 1e-9), 10
        )
        t_end = time.monotonic() + 0.5  # nobody publishes `answer` yet: no step may happen
        g.spin_until(lambda: time.monotonic() > t_end, 5.0)
        assert sim.sim.time_s == 0.0 and not clocks
        answer = probe.create_publisher(Empty, 'answer', 10)
        assert g.spin_until(lambda: sim.sim.time_s > 0.0, 10.0)  # connected: it starts at once
        assert sim._gate_subs[0].get_publisher_count() == 1  # matched, so no answer is lost
        assert time.monotonic() - t_end < 5.0
        # Answered t = 0 by starting; due again at 0.02 s, which nobody answers: /clock repeats.
        assert g.spin_until(lambda: clocks.count(sim.sim.time_s) >= 3, 5.0)
        waiting_at = sim.sim.time_s
        answer.publish(Empty())
        assert g.spin_until(lambda: sim.sim.time_s > waiting_at, 5.0)


def test_lockstep_waits_for_each_participants_reader_then_the_settle_time() -> None:
    """A first frame sent before its reader's subscription matched is lost: the first step also
    waits until every 'TOPIC NODE' of lockstep_start_inputs is subscribed by that node, and then
    ``lockstep_start_settle_s`` more; a malformed entry stops the node at start-up."""
    with ros_graph() as g:
        with pytest.raises(ConfigError, match=r"lockstep_start_inputs\[0\].*'TOPIC NODE'"):
            CartSimNode(
                context=g.context,
                parameter_overrides=[Parameter('lockstep_start_inputs', value=['odom'])],
            )
        sim = g.add(
            CartSimNode(
                context=g.context,
                parameter_overrides=[
                    Parameter('lockstep_topics', value=['odom nav_msgs/msg/Odometry 0.02']),
                    Parameter('lockstep_start_inputs', value=['sim/ground_truth reader']),
                    Parameter('lockstep_start_settle_s', value=0.3),
                ],
            )
        )
        probe = g.node('probe')
        probe.create_publisher(Odometry, 'odom', 10)  # the participant is there
        probe.create_subscription(Odometry, 'sim/ground_truth', lambda _: None, 10)  # not it

        def readers() -> set[str]:
            return {i.node_name for i in sim.get_subscriptions_info_by_topic('sim/ground_truth')}

        # Once the probe's reader and the participant are seen, the settle time passes twice:
        # a reader of the wrong name still does not start it.
        matched = sim._gate_subs[0].get_publisher_count
        assert g.spin_until(lambda: 'probe' in readers() and matched() > 0, 10.0)
        t_end = time.monotonic() + 0.6
        g.spin_until(lambda: time.monotonic() > t_end, 5.0)
        assert not sim._started
        reader = g.node('reader')
        reader.create_subscription(Odometry, 'sim/ground_truth', lambda _: None, 10)
        assert g.spin_until(lambda: 'reader' in readers(), 10.0)
        seen = time.monotonic()
        assert g.spin_until(lambda: sim._started, 10.0)
        assert time.monotonic() - seen >= 0.3 - 0.05  # then the settle time
