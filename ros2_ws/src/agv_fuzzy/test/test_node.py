"""The fuzzy_controller node in process: signs, obstacles (and passing one), vision loss, stop,
diagnostics."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, Twist, TwistStamped
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Range

from agv_common.testing import ros_graph
from agv_common.transforms import Pose2D
from agv_description.cart import default_description
from agv_fuzzy.fuzzy_controller_node import FuzzyControllerNode
from agv_sim.sonar_mcu import SonarMcu, SonarSimConfig
from agv_sim.world import world_from_dict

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


SHIPPED = yaml.safe_load((Path(__file__).parents[1] / 'config/fuzzy_controller.yaml').read_text())[
    'fuzzy_controller'
]['ros__parameters']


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


def _body_clearance(x: float, y: float, yaw: float, bx: float, by: float, r: float) -> float:
    """Gap [m] between the cart body (the URDF's box about base_link) and a round barrel
    (agv_eval.metrics measures it too, but agv_eval depends on this package)."""
    body = default_description()
    c, s = math.cos(yaw), math.sin(yaw)
    u, v = c * (bx - x) + s * (by - y), -s * (bx - x) + c * (by - y)  # barrel in base_link
    du = max(abs(u) - body.body_half_length_m, 0.0)
    dv = max(abs(v) - body.body_half_width_m, 0.0)
    return math.hypot(du, dv) - r


def test_node_steers_round_a_barrel_that_stays_put_as_the_cart_drives_past() -> None:
    """On sim time, with the shipped parameters: a kinematic cart driven by the node's own
    commands, the line along x and a barrel 1.0 m left of it, which the six sonars range
    through agv_sim's beam cones (no noise)."""
    world = world_from_dict(
        {
            'line': {'segments': [{'straight': 20.0}]},
            'obstacles': [{'type': 'cylinder', 'x': 8.0, 'y': 1.0, 'radius': 0.3}],
        }
    )
    sonar_cfg = SonarSimConfig()
    sonar = SonarMcu(sonar_cfg, world)
    with ros_graph() as g:
        ctl = g.add(
            FuzzyControllerNode(
                context=g.context,
                parameter_overrides=_params(  # the probe sends line/pose, not the shipped chord
                    **{**SHIPPED, 'line_input': 'pose', 'use_sim_time': True}
                ),
            )
        )
        node = g.node('cart')
        clock = node.create_publisher(Clock, '/clock', 10)
        pose_pub = node.create_publisher(PoseStamped, 'line/pose', 10)
        ranges = {
            n: node.create_publisher(Range, f'sonar/{n}', qos_profile_sensor_data) for n in NAMES
        }
        cmds: list[TwistStamped] = []
        node.create_subscription(TwistStamped, 'cmd_vel', cmds.append, 10)
        assert g.spin_until(lambda: pose_pub.get_subscription_count() > 0, 10.0)
        x = y = yaw = 0.0
        track, situations = [], set()
        for k in range(1, 400):
            t = 0.05 * k
            stamp = Clock().clock
            stamp.sec, stamp.nanosec = int(t), round((t % 1) * 1e9)
            clock.publish(Clock(clock=stamp))
            line = PoseStamped()  # the line's nearest point and direction, in base_link
            line.header.stamp, line.header.frame_id = stamp, 'base_link'
            line.pose.position.x, line.pose.position.y = -y * math.sin(yaw), -y * math.cos(yaw)
            line.pose.orientation.z, line.pose.orientation.w = math.sin(-yaw / 2), math.cos(yaw / 2)
            pose_pub.publish(line)
            for i, n in enumerate(NAMES):
                r = sonar.true_range(Pose2D(x, y, yaw), i)
                m = Range(range=r if r <= sonar_cfg.max_range_m else math.inf)
                m.header.stamp, m.radiation_type = stamp, Range.ULTRASOUND
                ranges[n].publish(m)
            before = len(cmds)
            assert g.spin_until(lambda before=before: len(cmds) > before)
            situations.add(ctl.core.situation.value)
            v, w = cmds[-1].twist.linear.x, cmds[-1].twist.angular.z
            x, y, yaw = x + v * math.cos(yaw) * 0.05, y + v * math.sin(yaw) * 0.05, yaw + w * 0.05
            track.append((x, y, _body_clearance(x, y, yaw, 8.0, 1.0, 0.3), v))
            if x > 12.0:
                break
        assert x > 12.0  # past the barrel within 20 s
        assert 'obstacle' in situations and 'emergency_stop' not in situations
        assert min(c for *_, c, _ in track) >= 0.3  # the pass's body clearance
        assert min(y for _, y, *_ in track) < -0.1  # it moved right of the line to pass
        assert abs(track[-1][1]) < 0.3  # and came back to it
