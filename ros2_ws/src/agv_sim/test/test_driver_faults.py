"""Faults between the driver and the controller, with the cart at 1.5 m/s: the safe outcome is a
cart that stops within 1.0 m of the last command that reached the controller, and drives again
once someone is in control."""

from __future__ import annotations

import math

import pytest
from drive_rig import Rig
from geometry_msgs.msg import Twist

from agv_common.testing import ros_graph

STOP_WITHIN_M = 1.0


def _stamp(m) -> float:
    return m.header.stamp.sec + m.header.stamp.nanosec * 1e-9


def _x_at(rig: Rig, t: float) -> float:
    return min(rig.history, key=lambda h: abs(_stamp(h) - t)).pose.pose.position.x


def _stopped(rig: Rig) -> bool:
    return rig.truth is not None and abs(rig.truth.twist.twist.linear.x) < 1e-3


def test_a_killed_driver_leaves_the_cart_to_the_controller_watchdog() -> None:
    with ros_graph() as g:
        rig = Rig(g)
        rig.drive(1.5, 0.0, 4.0)
        assert rig.truth.twist.twist.linear.x == pytest.approx(1.5, abs=0.02)
        # kill -9: the node stops running and its socket closes; nobody sends ST.
        g.executor.remove_node(rig.servo)
        servo = rig.servo.servo
        last_cmd_s = servo._last_cmd_s
        servo.client.transport.close()
        servo.client = None
        assert g.spin_until(lambda: _stopped(rig), timeout_s=60.0)
        x_last = _x_at(rig, last_cmd_s)
        assert rig.pose(rig.truth)[0] - x_last < STOP_WITHIN_M
        assert rig.sim.sim.controller.variables['trips'] == 1


def test_a_blackholed_link_stops_the_cart_and_the_driver_takes_over_again() -> None:
    with ros_graph() as g:
        rig = Rig(g, reconnect_min_s=0.2)
        rig.drive(1.5, 0.0, 4.0)
        server = rig.sim.sim.server
        server.stalled = True  # nothing more reaches the controller, and nothing comes back
        x0 = rig.pose(rig.truth)[0]
        assert g.spin_until(lambda: _stopped(rig), timeout_s=60.0)
        assert rig.pose(rig.truth)[0] - x0 < STOP_WITHIN_M
        assert rig.sim.sim.controller.variables['trips'] == 1
        assert g.spin_until(lambda: not rig.servo.servo.connected, timeout_s=60.0)
        server.stalled = False
        rig.drive(1.0, 0.0, 4.0)
        assert rig.servo.servo.connected
        assert rig.truth.twist.twist.linear.x == pytest.approx(1.0, abs=0.02)


def test_rogue_commands_are_dropped_or_limited() -> None:
    with ros_graph() as g:
        rig = Rig(g)
        rig.drive(1.5, 0.0, 4.0)
        x0 = rig.pose(rig.truth)[0]
        rig.cmd = Twist()
        rig.cmd.linear.x = math.nan
        end = rig.sim_time() + 2.0
        assert g.spin_until(lambda: rig.sim_time() >= end, timeout_s=60.0)
        assert _stopped(rig)  # NaN is no command: the timeout stops the cart
        assert rig.pose(rig.truth)[0] - x0 < STOP_WITHIN_M
        assert rig.servo.servo.counters['dropped_non_finite'] >= 15
        rig.drive(1.0, math.inf, 1.0)
        assert _stopped(rig)
        rig.drive(-1e308, 0.0, 3.0)  # the cart has no rear sensors: reverse is slow
        assert rig.truth.twist.twist.linear.x == pytest.approx(-0.3, abs=0.01)
        rig.drive(1e308, 1e308, 4.0)
        w = rig.truth.twist.twist.angular.z
        assert 0.0 < w <= 2.0 + 1e-3


def test_diagnostics_go_on_when_sim_time_stalls() -> None:
    with ros_graph() as g:
        rig = Rig(g)
        rig.drive(0.5, 0.0, 1.0)
        g.executor.remove_node(rig.sim)  # the simulator hangs: /clock stops
        rig.diag.clear()
        assert g.spin_until(
            lambda: sum(s.name.startswith('galil_servo') for d in rig.diag for s in d.status) >= 2,
            timeout_s=10.0,
        )
        status = next(s for d in rig.diag for s in d.status if s.name.startswith('galil_servo'))
        assert status.hardware_id == rig.servo.cfg.servo.url  # the device, not the node
        values = {kv.key: kv.value for kv in status.values}
        assert values['odometry_reanchors'] == '0' and values['watchdog_stops'] == '0'
        g.executor.add_node(rig.sim)
