"""cart_sim and galil_servo in one process: a Twist drives the simulated cart via DMC over TCP."""

from __future__ import annotations

import math

import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from drive_rig import SIM_TIME, Rig
from geometry_msgs.msg import Twist
from rclpy.executors import ExternalShutdownException
from rclpy.parameter import Parameter
from tf2_msgs.msg import TFMessage

from agv_common.stamps import stamp_ns
from agv_common.testing import ros_graph
from agv_motion.galil_servo_node import GalilServoNode
from agv_sim.cart_sim_node import CartSimNode


def test_twist_drives_the_cart_straight_and_odometry_agrees_with_ground_truth() -> None:
    with ros_graph() as g:
        rig = Rig(g)
        rig.drive(0.0, 0.0, 0.5)  # the driver connects
        n0, o0 = len(rig.history), rig.odom_count
        rig.drive(1.0, 0.0, 5.0)
        assert len(rig.history) - n0 == pytest.approx(250, abs=2)  # 50 Hz ground truth
        assert rig.odom_count - o0 == pytest.approx(250, abs=2)  # 50 Hz odometry in lockstep
        x, y, yaw = rig.pose(rig.truth)
        # 1.09 s ramp at 4 rad/s^2 of wheel: about 0.54 m short of 5 m, less startup latency.
        assert 4.3 < x < 4.46
        assert abs(y) < 0.01 and abs(yaw) < 0.005
        ox, oy, oyaw = rig.pose(rig.odom)
        tx, _, _ = rig.pose(rig.truth_at(rig.odom))
        assert ox == pytest.approx(tx, abs=0.03)
        assert abs(oy) < 0.01 and abs(oyaw) < 0.005
        assert rig.truth.twist.twist.linear.x == pytest.approx(1.0, abs=0.02)


def test_galil_servo_publishes_odom_to_base_link_on_tf_with_each_odometry() -> None:
    with ros_graph() as g:
        rig = Rig(g)
        tf: list[TFMessage] = []
        rig.probe.create_subscription(TFMessage, '/tf', tf.append, 100)
        rig.drive(0.6, 0.3, 2.0)
        odom = rig.odom
        assert odom is not None and tf
        mine = [t for m in tf for t in m.transforms if t.child_frame_id == 'base_link']
        assert all(t.header.frame_id == 'odom' for t in mine)
        t = min(mine, key=lambda t: abs(stamp_ns(t.header.stamp) - stamp_ns(odom.header.stamp)))
        assert t.header.stamp == odom.header.stamp  # stamped as its odometry
        assert t.transform.translation.x == odom.pose.pose.position.x
        assert t.transform.translation.y == odom.pose.pose.position.y
        assert t.transform.rotation == odom.pose.pose.orientation
        assert t.transform.translation.x > 0.3  # it moved


def test_twist_pivots_the_cart_in_place() -> None:
    with ros_graph() as g:
        rig = Rig(g)
        rig.drive(0.0, 0.8, 3.0)
        x, y, yaw = rig.pose(rig.truth)
        assert math.hypot(x, y) < 0.01
        assert 1.7 < yaw < 2.4  # 0.8 rad/s for 3 s, less the ramp
        assert rig.truth.twist.twist.angular.z == pytest.approx(0.8, abs=0.02)


def test_cmd_vel_timeout_stops_the_cart() -> None:
    with ros_graph() as g:
        rig = Rig(g, cmd_timeout_s=0.5)
        rig.drive(1.0, 0.0, 2.0)
        rig.drive(None, 0.0, 2.5)
        assert abs(rig.truth.twist.twist.linear.x) < 0.01
        assert rig.servo.servo.counters['timeouts_stop'] == 1
        x_stopped = rig.pose(rig.truth)[0]
        rig.drive(None, 0.0, 1.0)
        assert rig.pose(rig.truth)[0] == pytest.approx(x_stopped, abs=1e-3)


def test_a_dropped_galil_connection_is_reported_and_survived() -> None:
    with ros_graph() as g:
        rig = Rig(g, reconnect_min_s=0.2)
        rig.drive(0.5, 0.0, 1.5)
        rig.sim.sim.server.drop_clients()
        assert g.spin_until(lambda: not rig.servo.servo.connected, timeout_s=30.0)
        rig.diag.clear()
        rig.servo.diag.publish()
        assert g.spin_until(
            lambda: any(
                s.level == DiagnosticStatus.ERROR and s.message.startswith('disconnected')
                for d in rig.diag
                for s in d.status
                if 'galil link' in s.name
            )
        )
        rig.drive(0.5, 0.0, 2.0)
        assert rig.servo.servo.connected
        assert rig.servo.servo.counters['connects'] == 2
        x, _, _ = rig.pose(rig.truth_at(rig.odom))
        ox, _, _ = rig.pose(rig.odom)
        assert ox == pytest.approx(x, abs=0.05)  # the gap is integrated, not lost
        stamp = rig.odom.header.stamp
        assert stamp.sec + stamp.nanosec * 1e-9 >= rig.sim_time() - 0.1  # odometry resumed


def test_the_twist_stamped_option_subscribes_twist_stamped() -> None:
    from geometry_msgs.msg import TwistStamped

    with ros_graph() as g:
        sim = g.add(CartSimNode(context=g.context))
        servo = g.add(
            GalilServoNode(
                context=g.context,
                parameter_overrides=[
                    Parameter('use_stamped', value=True),
                    Parameter('servo.url', value=f'socket://127.0.0.1:{sim.port}'),
                    *SIM_TIME,
                ],
            )
        )
        probe = g.node('probe', parameter_overrides=SIM_TIME)
        pub = probe.create_publisher(TwistStamped, 'cmd_vel', 10)
        msg = TwistStamped()
        msg.twist.linear.x = 0.5
        probe.create_timer(0.1, lambda: pub.publish(msg))
        assert g.spin_until(lambda: sim.sim.state.v > 0.4)
        assert servo.servo.counters['dropped_non_finite'] == 0


def test_drive_monitor_scripts_twists_and_writes_the_path(tmp_path) -> None:
    import json

    from agv_sim.drive_monitor_node import DriveMonitorNode

    with ros_graph() as g:
        rig = Rig(g)
        mon = g.add(
            DriveMonitorNode(
                context=g.context,
                parameter_overrides=[
                    Parameter('script', value=[1.0, 0.8, 0.0]),
                    Parameter('duration_s', value=2.0),
                    Parameter('out_dir', value=str(tmp_path)),
                    *SIM_TIME,
                ],
            )
        )
        # The monitor ends its run by shutting its context down, as its process exits.
        with pytest.raises(ExternalShutdownException):
            g.spin_until(lambda: False, timeout_s=60.0)
        assert mon.done
        summary = json.loads((tmp_path / 'run.json').read_text())
        assert (tmp_path / 'path.png').stat().st_size > 1000
        assert summary['final_pose']['x'] > 0.3  # one second at 0.8 m/s, less the ramp
        assert rig.truth is not None


def test_a_command_of_the_drivers_own_instant_goes_out_at_its_next_tick(monkeypatch) -> None:
    """On sim time a TwistStamped stamped at galil_servo's own instant may arrive before or after
    its tick; it goes out at the next tick either way, ahead of that tick's TP/TV queries (so
    the simulator's step, which waits for the odometry they bring, has it). An older stamp, as
    on hardware, goes out on arrival; a NaN one is never held."""
    with ros_graph() as g:
        sim = g.add(CartSimNode(context=g.context))
        url = Parameter('servo.url', value=f'socket://127.0.0.1:{sim.port}')
        servo = g.add(GalilServoNode(context=g.context, parameter_overrides=[url, *SIM_TIME]))
        assert g.spin_until(lambda: servo.servo.client is not None)
        client = servo.servo.client
        assert g.spin_until(lambda: client.outstanding < 28)  # room for this tick's queries
        t0 = servo._now_ns()  # the sim's time: the replies outstanding are not overdue
        tick = round(1e9 / servo.cfg.servo.feedback_rate_hz)
        now = {'ns': t0}
        monkeypatch.setattr(servo, '_now_ns', lambda: now['ns'])

        def twist(v: float) -> Twist:
            tw = Twist()
            tw.linear.x = v
            return tw

        def queued() -> list[str]:
            return [p.command for p in client._pending]

        sent = client.sent
        servo._on_cmd(twist(0.5), t0)  # stamped at the driver's instant: held
        assert client.sent == sent and servo._held == (0.5, 0.0, t0)
        servo._on_cmd(twist(0.6), t0 + tick // 2)  # a newer one of that tick replaces it
        servo._on_cmd(twist(0.4), t0)  # an older one does not
        servo._on_cmd(twist(math.nan), t0)  # counted and dropped by the servo, never held
        assert client.sent == sent and servo._held == (0.6, 0.0, t0 + tick // 2)
        assert servo.servo.counters['dropped_non_finite'] == 1
        now['ns'] = t0 + tick
        servo._tick()
        cmds = queued()
        jog = max(i for i, c in enumerate(cmds) if c.startswith('JG'))
        assert jog < max(i for i, c in enumerate(cmds) if c == 'TP AB')  # this tick's query
        assert servo._held is None
        sent = client.sent
        servo._on_cmd(twist(0.5), t0)  # stamped before the driver's instant: at once
        assert client.sent > sent and queued()[-1].startswith('JG')

        def left(jg: str) -> int:
            return abs(int(jg.split()[1].split(',')[0]))

        assert left(cmds[jog]) / left(queued()[-1]) == pytest.approx(0.6 / 0.5, rel=0.01)
        servo._on_cmd(twist(0.5), now['ns'])
        now['ns'] = t0 - 10 * tick  # the clock went back: the held command is stale
        servo._tick()
        assert servo._held is None and not queued()[-1].startswith('JG')
