"""The fuzzy_controller node in process: signs, obstacles, vision loss, stop, diagnostics."""

from __future__ import annotations

import math
from typing import Any

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, Twist, TwistStamped
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Range

from agv_common.testing import ros_graph
from agv_fuzzy.fuzzy_controller_node import FuzzyControllerNode

NAMES = [
    'left_corner',
    'left_front',
    'center_left',
    'center_right',
    'right_front',
    'right_corner',
]


class _Probe:
    """Publishes a scripted line pose and sonar ranges at 20 Hz; records what comes back."""

    def __init__(self, g: Any, stamped: bool = True) -> None:
        self.node = g.node('probe')
        self.distance: float | None = 0.0
        self.ranges = dict.fromkeys(NAMES, math.inf)
        self.cmds: list[Any] = []
        self.diag: list[DiagnosticArray] = []
        self._pose = self.node.create_publisher(PoseStamped, 'line/pose', 10)
        self._sonar = {
            n: self.node.create_publisher(Range, f'sonar/{n}', qos_profile_sensor_data)
            for n in NAMES
        }
        t = TwistStamped if stamped else Twist
        self.node.create_subscription(t, 'cmd_vel', self.cmds.append, 10)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self.diag.append, 10)
        self.node.create_timer(0.05, self._tick)

    def _tick(self) -> None:
        stamp = self.node.get_clock().now().to_msg()
        if self.distance is not None:
            msg = PoseStamped()
            msg.header.stamp = stamp
            msg.header.frame_id = 'base_link'
            msg.pose.position.y = self.distance
            msg.pose.orientation.w = 1.0
            self._pose.publish(msg)
        for n, r in self.ranges.items():
            m = Range()
            m.header.stamp = stamp
            m.radiation_type = Range.ULTRASOUND
            m.range = r
            self._sonar[n].publish(m)

    def last(self) -> Twist:
        c = self.cmds[-1]
        return c.twist if isinstance(c, TwistStamped) else c


def _params(**kw: Any) -> list[Parameter]:
    """The probe publishes line/pose: the controller reads it (``line_input: pose``)."""
    return [Parameter(k, value=v) for k, v in {'line_input': 'pose', **kw}.items()]


def test_node_turns_toward_the_line_slows_for_a_barrel_stops_and_handles_vision_loss() -> None:
    with ros_graph() as g:
        ctl = g.add(
            FuzzyControllerNode(
                context=g.context,
                parameter_overrides=_params(lost_timeout_s=0.6, max_accel_mps2=5.0),
            )
        )
        p = _Probe(g)
        p.distance = 0.4  # line to the left
        assert g.spin_until(
            lambda: bool(p.cmds) and p.last().angular.z > 0.1 and p.last().linear.x > 0.3
        )
        assert ctl.core.situation.value == 'line_clear'
        p.distance = -0.4
        assert g.spin_until(lambda: p.last().angular.z < -0.1)
        p.distance = 0.0
        assert g.spin_until(lambda: p.last().linear.x > 1.5)  # clear road: near top speed
        before = p.last().linear.x  # and still rising
        p.ranges.update(center_left=1.8, center_right=2.2, left_front=2.0)
        # A barrel ahead: slow down (the law's tests and the course runs check the passing; an
        # echo that stays put while the cart drives on is no obstacle the fit can place).
        assert g.spin_until(
            lambda: p.last().linear.x < before and ctl.core.situation.value == 'obstacle'
        )
        p.ranges['right_front'] = 0.5  # inside the stop distance
        assert g.spin_until(lambda: p.last().linear.x == 0.0 and p.last().angular.z == 0.0)
        assert ctl.core.situation.value == 'emergency_stop'
        p.ranges = dict.fromkeys(NAMES, math.inf)
        assert g.spin_until(lambda: p.last().linear.x > 0.3)
        p.distance = None  # vision lost
        assert g.spin_until(lambda: ctl.core.situation.value == 'vision_lost')
        assert g.spin_until(lambda: abs(p.last().linear.x - 0.2 * 2.2) < 1e-9)
        assert p.last().angular.z == 0.0
        assert g.spin_until(
            lambda: ctl.core.situation.value == 'stopped' and p.last().linear.x == 0.0
        )


@pytest.mark.parametrize('stamped', [True, False])
def test_node_publishes_twist_stamped_or_twist_and_counts_nan_in_diagnostics(
    stamped: bool,
) -> None:
    with ros_graph() as g:
        ctl = g.add(
            FuzzyControllerNode(
                context=g.context,
                parameter_overrides=_params(use_stamped=stamped, diagnostics_period_s=0.2),
            )
        )
        p = _Probe(g, stamped=stamped)
        p.distance = 0.3
        assert g.spin_until(lambda: bool(p.cmds) and p.last().angular.z > 0.05)
        if stamped:
            assert p.cmds[-1].header.frame_id == 'base_link'
            assert p.cmds[-1].header.stamp.sec > 0
        else:
            assert isinstance(p.cmds[-1], Twist)
        p.distance = math.nan
        assert g.spin_until(lambda: ctl.core.counters['nan_pose'] >= 3)

        def reported() -> bool:
            for arr in p.diag:
                for st in arr.status:
                    kv = {v.key: v.value for v in st.values}
                    if int(kv.get('nan_pose', '0')) >= 3 and 'step_time_median_us' in kv:
                        return True
            return False

        assert g.spin_until(reported)


def test_an_input_stamped_at_the_steps_own_instant_waits_for_the_next_step() -> None:
    """On sim time an instant holds many events: a line of the step's own instant may arrive
    before or after the timer fires, so it reaches the core at the next step either way."""
    with ros_graph() as g:
        ctl = g.add(
            FuzzyControllerNode(
                context=g.context,
                parameter_overrides=[*_params(), Parameter('use_sim_time', value=True)],
            )
        )
        node = g.node('stepper')
        clock = node.create_publisher(Clock, '/clock', 10)
        pose_pub = node.create_publisher(PoseStamped, 'line/pose', 10)
        assert g.spin_until(lambda: pose_pub.get_subscription_count() > 0, 10.0)

        def at(t_s: float) -> None:
            c = Clock()
            c.clock.sec, c.clock.nanosec = int(t_s), round((t_s % 1) * 1e9)
            clock.publish(c)
            assert g.spin_until(lambda: ctl.get_clock().now().nanoseconds == round(t_s * 1e9))

        def line(t_s: float, y: float) -> None:
            msg = PoseStamped()
            msg.header.stamp.sec, msg.header.stamp.nanosec = int(t_s), round((t_s % 1) * 1e9)
            msg.pose.position.y, msg.pose.orientation.w = y, 1.0
            before = ctl.received
            pose_pub.publish(msg)
            assert g.spin_until(lambda: ctl.received > before)

        steps = ctl.core.steps
        at(1.0)
        assert g.spin_until(lambda: ctl.core.steps > steps)  # the first step: nothing yet
        line(1.0, 0.2)  # stamped at that step's own instant, arriving after it
        line(0.99, 0.1)  # older, arriving later: stamp order, not arrival order
        assert ctl.core.perception._line is None
        steps = ctl.core.steps
        at(1.05)
        assert g.spin_until(lambda: ctl.core.steps > steps)
        held = ctl.core.perception._line
        assert held is not None and (held.stamp_s, held.y_m) == (1.0, 0.2)
        line(1.2, 0.4)  # ahead of the node's clock (another host's): not held back
        line(1.05, 0.3)
        steps = ctl.core.steps
        at(1.1)
        assert g.spin_until(lambda: ctl.core.steps > steps)
        assert ctl.core.perception._line.y_m == 0.4  # both went, in stamp order
        assert ctl.inbox_dropped == 0
