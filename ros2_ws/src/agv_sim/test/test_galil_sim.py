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


def _download(c: GalilController, lines: list[str]) -> bytes:
    """DL as the driver sends it: the DL line gets no reply, the closing backslash gets one."""
    assert c.execute('DL') == b''
    assert all(c.execute(line) == b'' for line in lines)
    return c.execute('\\')


def test_expressions_apply_left_to_right_with_parentheses_grouping() -> None:
    c = GalilController()
    assert c.execute('x=3;y=x*2+1') == b'::'
    assert c.execute('MG y') == b' 7\r\n:'
    assert c.execute('MG 1+2*3') == b' 9\r\n:'  # no precedence in DMC: (1+2)*3
    assert c.execute('MG 1+(2*3)') == b' 7\r\n:'
    assert c.execute('MG (x>2)&(y<>7)') == b' 0\r\n:'
    assert c.execute('MG (x>2)|(y<>7)') == b' 1\r\n:'
    assert c.execute('MG -x/2') == b' -1.5000\r\n:'
    assert c.execute('MG nope') == b'?'
    assert c.execute('TC1') == b'9 Variable error\r\n:'
    assert c.execute('MG (1+2') == b'?'
    assert c.execute('TC1') == b'4 Operand error\r\n:'
    assert c.execute('KP x,x;KP ?') == b':3\r\n:'  # variables as command arguments


def test_program_flow_runs_in_a_thread_on_the_controller_clock() -> None:
    c = GalilController()
    program = [
        '#MAIN',
        'n=0',
        '#LOOP',
        'n=n+1',
        'IF (n<3)',
        'k=1',
        'ELSE',
        'IF (n=3)',
        'k=2',
        'ENDIF',
        'ENDIF',
        'WT 10',
        'JP #LOOP,(n<5)',
        'done=TIME',
        'EN',
    ]
    assert _download(c, program) == b':'
    assert c.execute('XQ #MAIN,2') == b':'
    c.servo((0, 0), 0.001)
    assert c.execute('MG n;MG k') == b' 1\r\n: 1\r\n:'
    for _ in range(25):
        c.servo((0, 0), 0.001)
    assert c.execute('MG n;MG k') == b' 3\r\n: 2\r\n:'
    for _ in range(30):
        c.servo((0, 0), 0.001)
    assert c.execute('MG n;MG done') == b' 5\r\n: 51\r\n:'  # five WT 10 from TIME 1
    assert c.threads == {}  # EN ended the thread


def test_program_rules_as_galil_enforces_them() -> None:
    c = GalilController()
    assert c.execute('JP #A') == b'?'
    assert c.execute('TC1') == b'2 Command only valid from program\r\n:'
    assert _download(c, ['#A', 'JP #B']) == b'?'
    assert c.execute('TC1') == b'10 Empty program line or undefined label\r\n:'
    assert _download(c, ['#A', 'IF (1)', 'x=1']) == b'?'  # IF without ENDIF
    assert _download(c, ['#A', 'x=1', 'WT 100', 'JP #A']) == b':'
    assert c.execute('XQ #Q') == b'?'
    assert c.execute('XQ #A,1') == b':'
    assert c.execute('DL') == b'?'  # not while a program runs
    assert c.execute('TC1') == b'17 ED, BN and DL not valid while program running\r\n:'
    assert c.execute('HX 1;DL') == b':'  # halted, the download opens (and answers at its end)
    assert c.execute('#B\\') == b':'


def test_an_error_in_a_program_stops_its_thread_and_tells_tc1() -> None:
    c = GalilController()
    assert _download(c, ['#A', 'WT 5', 'KP 5000', 'x=1']) == b':'
    c.execute('XQ #A')
    for _ in range(10):
        c.servo((0, 0), 0.001)
    assert c.threads == {}
    assert c.program_errors == 1
    assert c.execute('TC1') == b'6 Number out of range\r\n:'
    assert c.execute('MG x') == b'?'  # the line after the error never ran


def test_the_driver_watchdog_stops_a_jog_once_the_heartbeat_is_late() -> None:
    from agv_motion.watchdog import WATCHDOG_PROGRAM, setup_commands

    c = GalilController()
    assert _download(c, list(WATCHDOG_PROGRAM)) == b':'
    assert c.execute(';'.join(setup_commands(0.1, 1_000_000))) == b'::::::'
    assert c.execute('SH AB;AC 1000000,1000000;JG 20000,20000;BG AB') == b'::::'
    for _ in range(300):  # a host refreshing the heartbeat every 20 ms keeps the jog going
        if c.time_ms % 20 == 0:
            c.execute('hb=TIME')
            silent = c.time_ms
        c.servo((0, 0), 0.001)
    assert c.axes['A'].ref_v == pytest.approx(20000) and c.execute('MG trips') == b' 0\r\n:'
    stopped = None
    for _ in range(200):
        c.servo((0, 0), 0.001)
        if stopped is None and c.axes['A'].ref_v < 20000:
            stopped = c.time_ms
    assert stopped is not None and 100 < stopped - silent <= 111  # tmo, then the 10 ms poll
    assert c.execute('MG _BGA;MG _BGB;MG trips;DC ?') == b' 0\r\n: 0\r\n: 1\r\n:1000000\r\n:'
