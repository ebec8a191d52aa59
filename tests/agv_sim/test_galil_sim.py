from __future__ import annotations

import pytest

from agv_motion.kinematics import DiffDriveKinematics, Limits
from agv_motion.servo import ServoConfig
from agv_sim.galil_sim import GalilController
from agv_sim.sim import SimConfig, Simulation
from agv_sim.step_response import run_step, step_metrics
from agv_sim.world import world_from_dict


def test_commands_reply_with_galil_framing() -> None:
    c = GalilController()
    assert c.execute('KP 12.5,7') == b':'
    assert c.execute('KP ?,?') == b'12.5, 7\r\n:'
    assert c.execute('KPB=3;KP ,?') == b':3\r\n:'
    assert c.execute('TP AB') == b'0, 0\r\n:'
    assert c.execute('MG _BGA') == b' 0\r\n:'


def test_rejections_set_tc1() -> None:
    c = GalilController()
    assert c.execute('XY') == b'?'
    assert c.execute('TC1') == b'1 Unrecognized command\r\n:'
    assert c.execute('BG AB') == b'?'
    assert c.execute('TC1') == b'20 Begin not valid with motor off\r\n:'
    assert c.execute('KP 5000') == b'?'
    assert c.execute('TC1') == b'6 Number out of range\r\n:'
    assert c.execute('SH AB;BG AB;BG A') == b'::?'
    assert c.execute('TC1') == b'22 Begin not valid while running\r\n:'
    assert c.execute('ST Q') == b'?'


def test_jog_profile_ramps_at_ac_and_stops_at_dc() -> None:
    c = GalilController()
    c.execute('SH AB;AC 1000000,1000000;DC 500000,500000;JG 10000,-10000;BG AB')
    for _ in range(20):  # 20 ms: the profile reaches 10000 counts/s after 10 ms at AC
        c.servo((0, 0), 0.001)
    assert c.axes['A'].ref_v == pytest.approx(10000)
    assert c.axes['B'].ref_v == pytest.approx(-10000)
    assert c.execute('ST AB') == b':'
    for _ in range(10):
        c.servo((0, 0), 0.001)
    assert c.axes['A'].ref_v == pytest.approx(5000)
    for _ in range(15):
        c.servo((0, 0), 0.001)
    assert c.execute('MG _BGA') == b' 0\r\n:'


def test_filter_output_follows_the_dmc_2x00_form_and_torque_limit() -> None:
    c = GalilController()
    c.execute('SH A;KP 10;KD 0;KI 0;TL 2')
    ax = c.axes['A']
    ax.ref = 100.0
    u = ax.servo(0, 0.001)
    assert u == pytest.approx(4 * 10 * 100 * 10 / 32768)
    ax.ref = 1e6
    assert ax.servo(0, 0.001) == pytest.approx(2.0)


def test_wheel_step_response_settles_with_the_driver_gains() -> None:
    t, left, right, target = run_step(speed_mps=1.0, duration_s=3.0)
    m = step_metrics(t, left, target)
    assert m.overshoot_pct < 5.0
    assert m.settling_time_s < 1.5
    assert 0.7 < m.rise_time_s < 1.1  # the 4 rad/s^2 profile takes 0.87 s from 10 % to 90 %
    assert right[-1] == pytest.approx(target, rel=0.01)
    assert abs(m.final - target) / target < 0.01


def test_step_metrics_of_a_first_order_response() -> None:
    import numpy as np

    t = np.linspace(0, 10, 10001)
    y = 1 - np.exp(-t)
    m = step_metrics(t, y, 1.0)
    assert m.rise_time_s == pytest.approx(np.log(9), abs=2e-3)
    assert m.settling_time_s == pytest.approx(-np.log(0.02), abs=2e-3)
    assert m.overshoot_pct == 0.0


def _yaw_rate_after_reversal(accel_rps2: float) -> tuple[float, float]:
    """Spin in place at +1.2 rad/s, command -1.2: (largest overshoot past -1.2, rate 3 s later)."""
    kin, servo = DiffDriveKinematics(), ServoConfig()
    sim = Simulation(SimConfig(), world_from_dict({'line': {'points': [[0, 0], [1, 0]]}}), False)
    acc = round(kin.to_counts(accel_rps2))
    gains = (
        f'KP {servo.kp:g},{servo.kp:g};KI {servo.ki:g},{servo.ki:g};KD {servo.kd:g},{servo.kd:g}'
    )
    assert b'?' not in sim.controller.execute(f'{gains};AC {acc},{acc};DC {acc},{acc};SH AB')

    def jog(w: float) -> None:
        left, right = (round(kin.to_counts(r)) for r in kin.wheel_rates(0.0, w))
        assert sim.controller.execute(f'JG {left},{right}') == b':'

    jog(1.2)
    sim.controller.execute('BG AB')
    sim.advance(2.0)
    jog(-1.2)
    overshoot = 0.0
    for _ in range(3000):
        sim.step()
        overshoot = max(overshoot, -1.2 - sim.state.w)
    return overshoot, sim.state.w


def test_the_driver_acceleration_is_one_the_cart_can_follow_when_reversing_a_turn() -> None:
    # Braking one wheel while the other speeds up takes the most force; past what the amplifiers
    # give, the position error piles up and comes out as an overshoot when the profile ends.
    overshoot, final = _yaw_rate_after_reversal(Limits.max_accel_rps2)
    assert overshoot < 0.1  # [rad/s]
    assert final == pytest.approx(-1.2, abs=0.02)
    too_fast, _ = _yaw_rate_after_reversal(6.0)
    assert too_fast > 0.4  # what the earlier 6 rad/s^2 did
