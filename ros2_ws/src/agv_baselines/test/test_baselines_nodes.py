"""The three baseline nodes in process on sim time: signs, sonar stop, vision loss, diagnostics."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pytest
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, Twist, TwistStamped
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Range

from agv_baselines.pid_follower_node import PidFollowerNode
from agv_baselines.pure_pursuit_node import PurePursuitNode
from agv_baselines.stanley_node import StanleyNode
from agv_common.errors import ConfigError
from agv_common.ros import params_file_args
from agv_common.testing import ros_graph

NODES = {'pure_pursuit': PurePursuitNode, 'stanley': StanleyNode, 'pid_follower': PidFollowerNode}
CONFIG = Path(__file__).resolve().parents[1] / 'config'


class _Probe:
    """Drives sim time (/clock, 50 ms per tick) and publishes a scripted line pose and ranges."""

    def __init__(self, g: Any, names: list[str], stamped: bool = True) -> None:
        self.node = g.node('probe')
        self.now_ns = 1_000_000_000
        self.distance: float | None = 0.0
        self.ranges = dict.fromkeys(names, math.inf)
        self.cmds: list[Any] = []
        self.diag: list[DiagnosticArray] = []
        self._clock = self.node.create_publisher(Clock, '/clock', 10)
        self._pose = self.node.create_publisher(PoseStamped, 'line/pose', 10)
        self._sonar = {
            n: self.node.create_publisher(Range, f'sonar/{n}', qos_profile_sensor_data)
            for n in names
        }
        t = TwistStamped if stamped else Twist
        self.node.create_subscription(t, 'cmd_vel', self.cmds.append, 10)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self.diag.append, 10)
        self.node.create_timer(0.01, self._tick)  # wall timer: sim time runs 5x faster

    @property
    def sim_s(self) -> float:
        return self.now_ns * 1e-9

    def _tick(self) -> None:
        self.now_ns += 50_000_000
        stamp = Time(sec=self.now_ns // 10**9, nanosec=self.now_ns % 10**9)
        self._clock.publish(Clock(clock=stamp))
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


def _params(name: str, **kw: Any) -> dict[str, Any]:
    """The node's params file as ros2 run gives it, the probe's line input and ``kw`` on top."""
    over = {'use_sim_time': True, 'line_input': 'pose', **kw}  # the probe publishes line/pose
    return {
        'cli_args': params_file_args(CONFIG / f'{name}.yaml'),
        'parameter_overrides': [Parameter(k, value=v) for k, v in over.items()],
    }


@pytest.mark.parametrize('name', NODES)
def test_node_steers_toward_the_line_stops_for_obstacles_and_handles_vision_loss(
    name: str,
) -> None:
    with ros_graph() as g:
        ctl = g.add(
            NODES[name](
                context=g.context,
                **_params(name, lost_timeout_s=1.0, max_accel_mps2=5.0),
            )
        )
        assert ctl.get_name() == name
        p = _Probe(g, ctl.cfg.sonar_names)
        p.distance = 0.4  # line to the left
        assert g.spin_until(
            lambda: bool(p.cmds) and p.last().angular.z > 0.05 and p.last().linear.x > 0.5
        )
        p.distance = -0.4
        assert g.spin_until(lambda: p.last().angular.z < -0.05)
        p.distance = 0.0
        assert g.spin_until(lambda: p.last().linear.x > 2.0)  # clear road: near top speed
        p.ranges['center_left'] = 0.5  # inside the stop distance
        assert g.spin_until(lambda: p.last().linear.x == 0.0 and p.last().angular.z == 0.0)
        assert ctl.core.situation.value == 'emergency_stop'
        p.ranges['center_left'] = math.inf
        assert g.spin_until(lambda: p.last().linear.x > 1.0)
        p.distance = None  # vision lost: slow, hold the heading, then stop
        lost_at = p.sim_s
        assert g.spin_until(lambda: abs(p.last().linear.x - 0.2 * 2.2) < 1e-9)
        assert p.last().angular.z == 0.0
        assert ctl.core.situation.value == 'vision_lost'
        assert g.spin_until(lambda: p.last().linear.x == 0.0)
        assert ctl.core.situation.value == 'stopped'
        assert p.sim_s - lost_at >= 1.0  # not before lost_timeout_s of sim time


@pytest.mark.parametrize('stamped', [True, False])
def test_node_publishes_twist_stamped_or_twist_and_counts_nan_in_diagnostics(
    stamped: bool,
) -> None:
    with ros_graph() as g:
        ctl = g.add(
            PidFollowerNode(
                context=g.context,
                **_params('pid_follower', use_stamped=stamped, diagnostics_period_s=0.2),
            )
        )
        p = _Probe(g, ctl.cfg.sonar_names, stamped=stamped)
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


def test_node_refuses_a_parameter_out_of_range_and_inconsistent_timeouts() -> None:
    with ros_graph() as g:
        with pytest.raises(ConfigError, match='top_speed_mps'):
            StanleyNode(context=g.context, **_params('stanley', top_speed_mps=3.0))
        with pytest.raises(ConfigError, match='lost_timeout_s'):
            PurePursuitNode(
                context=g.context,
                **_params('pure_pursuit', lost_timeout_s=0.1),
            )


def test_live_parameters_apply_while_driving_and_bad_values_are_refused_with_a_reason() -> None:
    with ros_graph() as g:
        ctl = g.add(
            PidFollowerNode(context=g.context, **_params('pid_follower', max_accel_mps2=5.0))
        )
        p = _Probe(g, ctl.cfg.sonar_names, stamped=ctl.cfg.use_stamped)
        assert g.spin_until(lambda: bool(p.cmds) and p.last().linear.x > 2.0)
        ok = ctl.set_parameters(
            [Parameter('top_speed_mps', value=1.0), Parameter('kp_rps_per_m', value=2.0)]
        )
        assert all(r.successful for r in ok)
        assert ctl.core.cfg.top_speed_mps == 1.0 and ctl.core.law.pid.kp == 2.0
        n = len(p.cmds)
        assert g.spin_until(lambda: len(p.cmds) > n + 5)
        assert max(c.linear.x for c in map(_twist, p.cmds[n + 1 :])) <= 1.0
        assert ctl.core.situation.value == 'line_clear'  # it drove on, slower
        refused = {
            'top_speed_mps': ctl.set_parameters([Parameter('top_speed_mps', value=5.0)])[0],
            'rate_hz': ctl.set_parameters([Parameter('rate_hz', value=10.0)])[0],
            'kd_rps_per_mps': ctl.set_parameters([Parameter('kd_rps_per_mps', value=math.nan)])[0],
        }
        assert not any(r.successful for r in refused.values())
        assert 'read-only' in refused['rate_hz'].reason, refused['rate_hz'].reason
        assert 'out of range' in refused['kd_rps_per_mps'].reason
        assert ctl.core.cfg.top_speed_mps == 1.0 and ctl.cfg.rate_hz == 20.0


def _twist(c: Any) -> Twist:
    return c.twist if isinstance(c, TwistStamped) else c


def test_use_sim_time_still_changes_at_run_time() -> None:
    with ros_graph() as g:
        ctl = g.add(StanleyNode(context=g.context, **_params('stanley')))
        r = ctl.set_parameters([Parameter('use_sim_time', value=False)])[0]
        assert r.successful, r.reason
        assert not ctl.get_parameter('use_sim_time').value
