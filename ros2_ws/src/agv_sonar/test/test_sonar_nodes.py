"""The sonar nodes in process: the driver over loop://, and the simulator feeding the driver."""

from __future__ import annotations

import dataclasses
import itertools
import math
import time
from collections import defaultdict
from pathlib import Path

import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import Range

from agv_common.config import params_file_view
from agv_common.errors import ConfigError
from agv_common.testing import ros_graph
from agv_sim.sonar_mcu import SonarSimConfig
from agv_sim.sonar_sim_node import SonarSimNode
from agv_sonar.driver import Level, SonarDriverConfig
from agv_sonar.protocol import Kind, encode_single
from agv_sonar.sonar_driver_node import SonarDriverNode

NAMES = SonarDriverConfig().names


def _listen(probe, names=NAMES):
    got: dict[str, list[Range]] = defaultdict(list)
    for name in names:
        probe.create_subscription(
            Range, f'sonar/{name}', lambda m, n=name: got[n].append(m), qos_profile_sensor_data
        )
    return got


def _diagnostics(probe):
    latest: dict[str, DiagnosticStatus] = {}

    def on_diag(msg: DiagnosticArray) -> None:
        for s in msg.status:
            latest[s.name] = s

    probe.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 10)
    return latest


def _level(latest, name):
    s = latest.get(f'sonar_driver: {name}')
    return None if s is None else Level(s.level[0])  # a uint8 field arrives as bytes


def test_driver_publishes_ranges_from_a_loop_port():
    with ros_graph() as g:
        driver = g.add(
            SonarDriverNode(
                context=g.context,
                parameter_overrides=[
                    Parameter('port_url', value='loop://'),
                    Parameter('diagnostics_period_s', value=0.1),
                    Parameter('stall_timeout_s', value=30.0),  # a silent loop is not a stall here
                ],
            )
        )
        probe = g.node('probe')
        got = _listen(probe)
        latest = _diagnostics(probe)
        assert g.spin_until(lambda: driver.port is not None, 5.0)
        assert g.spin_until(lambda: probe.count_publishers('sonar/center_left') == 1, 5.0)
        assert g.spin_until(lambda: driver.count_subscribers('sonar/center_left') == 1, 5.0)
        driver.port.write(
            b'noise'
            + encode_single(2, 0, Kind.DISTANCE, 2500)
            + encode_single(3, 1, Kind.NO_ECHO)
            + encode_single(3, 1, Kind.DISTANCE, 999)  # repeated sequence number: dropped
            + encode_single(1, 2, Kind.TOO_CLOSE)
        )
        assert g.spin_until(lambda: len(got) == 3, 5.0)
        (m,) = got['center_left']
        assert m.range == pytest.approx(2.5)
        assert m.header.frame_id == 'sonar_center_left_link'
        assert m.radiation_type == Range.ULTRASOUND
        assert m.field_of_view == pytest.approx(0.5236)
        assert (m.min_range, m.max_range) == pytest.approx((0.15, 10.7))
        assert [r.range for r in got['center_right']] == [math.inf]
        assert [r.range for r in got['left_front']] == [-math.inf]
        assert g.spin_until(lambda: _level(latest, 'frames') == Level.WARN, 5.0)
        frames = {kv.key: kv.value for kv in latest['sonar_driver: frames'].values}
        assert frames['garbage_bytes'] == '5'
        assert frames['repeated'] == '1'
        assert _level(latest, 'sonar center_left') == Level.OK
        assert _level(latest, 'sonar right_corner') == Level.STALE
        assert _level(latest, 'connection') == Level.OK


def test_driver_refuses_an_inconsistent_transducer_table():
    with ros_graph() as g, pytest.raises(ConfigError, match='ids has 2 entries'):
        SonarDriverNode(context=g.context, parameter_overrides=[Parameter('ids', value=[0, 1])])


def test_driver_keeps_retrying_a_port_that_does_not_open():
    with ros_graph() as g:
        driver = g.add(
            SonarDriverNode(
                context=g.context,
                parameter_overrides=[
                    Parameter('port_url', value='socket://127.0.0.1:1'),
                    Parameter('backoff_initial_s', value=0.01),
                    Parameter('backoff_max_s', value=0.04),
                ],
            )
        )
        assert g.spin_until(lambda: driver.link.counters['failures'] >= 4, 5.0)
        assert driver.port is None
        assert 'refused' in driver.link.last_error.lower()


class SimClock:
    """Publishes /clock and the ground truth of a cart driving along +x at ``v`` [m/s]."""

    def __init__(self, probe, v_mps: float, rate: float = 2.0, step_s: float = 0.005) -> None:
        self.t_ns = 0
        self.v = v_mps
        self.paused = False
        self._dt_ns = round(rate * step_s * 1e9)
        self._clock = probe.create_publisher(ClockMsg, '/clock', 10)
        self._truth = probe.create_publisher(Odometry, 'sim/ground_truth', 10)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        probe.create_timer(step_s, self._tick, clock=steady)

    def x(self, t_s: float) -> float:
        return self.v * t_s

    def _tick(self) -> None:
        if self.paused:
            return
        self.t_ns += self._dt_ns
        clk = ClockMsg()
        clk.clock.sec, clk.clock.nanosec = divmod(self.t_ns, 10**9)
        self._clock.publish(clk)
        odom = Odometry()
        odom.header.stamp = clk.clock
        odom.header.frame_id = 'odom'
        odom.child_frame_id = 'base_link'
        odom.pose.pose.position.x = self.x(self.t_ns * 1e-9)
        odom.pose.pose.orientation.w = 1.0
        odom.twist.twist.linear.x = self.v
        self._truth.publish(odom)


WORLD = """\
line: {points: [[0, 0], [40, 0]]}
obstacles:
  - {type: cylinder, x: 8.0, y: 0.12, radius: 0.3}
  - {type: box, x: 3.0, y: 4.0, length: 20.0, width: 0.4}
"""


def _sim_and_driver(g, tmp_path, sim_params=(), driver_params=()):
    world = tmp_path / 'sonar.world.yaml'
    world.write_text(WORLD)
    sim = g.add(
        SonarSimNode(
            context=g.context,
            parameter_overrides=[
                Parameter('use_sim_time', value=True),
                Parameter('world', value=str(world)),
                Parameter('port', value=0),
                Parameter('miss_prob', value=0.0),
                *sim_params,
            ],
        )
    )
    port = sim.get_parameter('bound_port').value
    assert port == sim.server.port > 0
    url = f'socket://127.0.0.1:{port}'
    if sim.server.pty_path:
        url = sim.server.pty_path
    driver = g.add(
        SonarDriverNode(
            context=g.context,
            parameter_overrides=[
                Parameter('use_sim_time', value=True),
                Parameter('port_url', value=url),
                Parameter('diagnostics_period_s', value=0.1),
                *driver_params,
            ],
        )
    )
    return sim, driver


def _expected(name: str, x_cart: float) -> float:
    """Nearest obstacle of WORLD inside each 30-degree cone, cart at (x_cart, 0) heading +x."""
    if name == 'center_left':  # on the barrel's axis: its near face
        return 8.0 - 0.3 - 1.2 - x_cart
    if name == 'center_right':  # the barrel 0.24 m to the side
        return math.hypot(8.0 - 1.2 - x_cart, 0.24) - 0.3
    if name == 'left_front':  # the wall at y = 3.8 along the cone's left edge, 20 + 15 degrees
        return (3.8 - 0.35) / math.sin(math.radians(35.0))
    if name == 'left_corner':  # 60 + 15 degrees
        return (3.8 - 0.58) / math.sin(math.radians(75.0))
    return math.inf


def test_simulator_to_driver_ranges_match_the_geometry(tmp_path):
    with ros_graph() as g:
        probe = g.node('probe')
        clock = SimClock(probe, v_mps=1.0)
        got = _listen(probe)
        _sim_and_driver(g, tmp_path)
        assert g.spin_until(lambda: min(len(got[n]) for n in NAMES) >= 5, 15.0)
        for name in NAMES:
            for m in got[name]:
                t = m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
                want = _expected(name, clock.x(t - 0.03))  # fired about 30 ms before receipt
                if math.isinf(want):
                    assert m.range == want, name
                else:
                    assert m.range == pytest.approx(want, rel=0.04, abs=0.06), name
        rates = {n: len(got[n]) for n in NAMES}
        assert max(rates.values()) - min(rates.values()) <= 2  # one firing each per cycle


def test_a_stalled_stream_is_reported_and_recovered(tmp_path):
    with ros_graph() as g:
        probe = g.node('probe')
        SimClock(probe, v_mps=0.0)
        got = _listen(probe, ['center_left'])
        latest = _diagnostics(probe)
        sim, driver = _sim_and_driver(
            g,
            tmp_path,
            driver_params=[
                Parameter('stall_timeout_s', value=0.3),
                Parameter('stale_after_s', value=0.8),
                Parameter('backoff_initial_s', value=0.05),
                Parameter('backoff_max_s', value=0.2),
            ],
        )
        assert g.spin_until(lambda: len(got['center_left']) >= 2, 10.0)
        assert _level(latest, 'connection') in (None, Level.OK)
        sim.set_parameters([Parameter('fault_stall', value=True)])
        assert sim.cfg.fault_stall
        assert g.spin_until(lambda: _level(latest, 'connection') in (Level.WARN, Level.ERROR), 10.0)
        assert g.spin_until(lambda: _level(latest, 'sonar center_left') == Level.STALE, 10.0)
        assert driver.link.counters['failures'] >= 1
        before = len(got['center_left'])
        sim.set_parameters([Parameter('fault_stall', value=False)])
        assert g.spin_until(lambda: len(got['center_left']) >= before + 2, 10.0)
        assert g.spin_until(lambda: _level(latest, 'sonar center_left') == Level.OK, 10.0)
        assert g.spin_until(lambda: _level(latest, 'connection') == Level.OK, 10.0)
        assert driver.link.counters['connects'] >= 2


def test_on_sim_time_a_paused_simulation_is_not_a_stalled_device(tmp_path):
    with ros_graph() as g:
        probe = g.node('probe')
        clock = SimClock(probe, v_mps=0.0)
        got = _listen(probe, ['center_left'])
        _, driver = _sim_and_driver(
            g, tmp_path, driver_params=[Parameter('stall_timeout_s', value=0.3)]
        )
        assert g.spin_until(lambda: len(got['center_left']) >= 2, 10.0)
        clock.paused = True  # a lockstep simulator waiting for a slow node: no sim time passes
        t_end = time.monotonic() + 1.0  # over three stall timeouts of wall time
        g.spin_until(lambda: time.monotonic() > t_end, 5.0)
        assert driver.link.counters['failures'] == 0
        before = len(got['center_left'])
        clock.paused = False
        assert g.spin_until(lambda: len(got['center_left']) >= before + 2, 10.0)
        assert driver.link.counters['failures'] == 0
        # Readings are stamped in sim time at the first poll after their frame left the device.
        stamps = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in got['center_left']]
        assert all(b > a for a, b in itertools.pairwise(stamps))


def test_simulator_refuses_run_time_changes_except_the_fault_switch(tmp_path):
    with ros_graph() as g:
        sim, _ = _sim_and_driver(g, tmp_path)
        (res,) = sim.set_parameters([Parameter('noise_frac', value=0.5)])
        assert not res.successful
        assert 'read-only' in res.reason


def test_simulator_to_driver_over_a_pty(tmp_path):
    with ros_graph() as g:
        probe = g.node('probe')
        SimClock(probe, v_mps=0.0)
        got = _listen(probe, ['center_left'])
        sim, driver = _sim_and_driver(g, tmp_path, sim_params=[Parameter('pty', value=True)])
        if not sim.server.pty_path:
            pytest.skip('no pseudo-terminals here')
        assert driver.cfg.port_url.startswith('/dev/')
        assert g.spin_until(lambda: len(got['center_left']) >= 2, 10.0)
        assert got['center_left'][-1].range == pytest.approx(6.5, rel=0.04)


SRC = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize(
    ('node_cls', 'params_file', 'cfg_cls'),
    [
        (SonarDriverNode, SRC / 'agv_sonar' / 'config' / 'sonar_driver.yaml', SonarDriverConfig),
        (SonarSimNode, SRC / 'agv_sim' / 'config' / 'sonar_sim.yaml', SonarSimConfig),
    ],
)
def test_the_shipped_params_files_load_and_match_the_defaults(node_cls, params_file, cfg_cls):
    doc = yaml.safe_load(params_file.read_text())
    (values,) = (v['ros__parameters'] for v in doc.values())
    values.pop('use_sim_time', None)
    assert values == params_file_view(cfg_cls())
    with ros_graph() as g:
        node = g.add(
            node_cls(
                context=g.context,
                cli_args=['--ros-args', '--params-file', str(params_file)],
                parameter_overrides=[Parameter('port', value=0)]
                if node_cls is SonarSimNode
                else [],
            )
        )
        want = cfg_cls()
        if node_cls is SonarSimNode:
            want = dataclasses.replace(want, port=0)
        assert node.cfg == want
