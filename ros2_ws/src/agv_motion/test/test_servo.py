"""The driver's logic against the simulated controller, in process and deterministic."""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from concurrent.futures import Executor, Future
from typing import Any

import pytest

from agv_motion.errors import TransportError
from agv_motion.servo import GalilServo, ServoConfig
from agv_sim.sim import SimConfig, Simulation
from agv_sim.world import world_from_dict

WORLD = world_from_dict({'line': {'points': [[0, 0], [50, 0]]}})


class SimLink:
    """The transport a DmcServer would give, without the socket: lines go to the controller."""

    def __init__(self, sim: Simulation, chunk: int = 0) -> None:
        self.sim = sim
        self.out = bytearray()
        self.buf = bytearray()
        self.chunk = chunk  # deliver replies this many bytes at a time (0: all)
        self.closed = False
        self.blackholed = False  # writes vanish, nothing comes back, and no error says so

    def write(self, data: bytes) -> None:
        if self.closed:
            raise TransportError('closed')
        if self.blackholed:
            return
        self.buf += data
        while b'\r' in self.buf:
            line, _, rest = bytes(self.buf).partition(b'\r')
            self.buf = bytearray(rest)
            self.out += self.sim.controller.execute(line.decode())

    def read_available(self) -> bytes:
        if self.closed:
            raise TransportError('closed')
        if self.blackholed:
            return b''
        n = len(self.out) if self.chunk == 0 else self.chunk
        data, self.out = bytes(self.out[:n]), self.out[n:]
        return data

    def close(self) -> None:
        self.closed = True


class InlineExecutor(Executor):
    """Runs a submitted call at once, so a reconnect lands at a definite tick."""

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future[Any]:
        f: Future[Any] = Future()
        try:
            f.set_result(fn(*args, **kwargs))
        except BaseException as err:
            f.set_exception(err)
        return f


def make(
    chunk: int = 0, log: Callable[[str], None] = lambda _m: None, **cfg: object
) -> tuple[GalilServo, Simulation, list[SimLink]]:
    sim = Simulation(SimConfig(), WORLD, serve=False)
    links: list[SimLink] = []

    def connect(_url: str, _baud: int) -> SimLink:
        if links and links[-1].blackholed:  # the network is down: connects time out
            raise TransportError('cannot open socket://127.0.0.1:23: timed out')
        links.append(SimLink(sim, chunk))
        return links[-1]

    servo = GalilServo(
        ServoConfig(**cfg),  # type: ignore[arg-type]
        connect=connect,  # type: ignore[arg-type]
        log=log,
        executor=InlineExecutor(),
    )
    return servo, sim, links


def run(servo: GalilServo, sim: Simulation, seconds: float, v: float | None, w: float = 0.0):
    """Drive at 50 Hz feedback and 10 Hz commands; returns the last feedback."""
    fb = None
    for _ in range(round(seconds * 50)):
        if v is not None and sim.steps % 100 == 0:
            servo.command(v, w, sim.time_s)
        fb = servo.tick(sim.time_s) or fb
        sim.advance(0.02)
    return fb


def test_a_forward_command_drives_the_cart_and_odometry_follows() -> None:
    servo, sim, _ = make()
    fb = run(servo, sim, 4.0, 1.0)
    assert servo.connected
    assert sim.state.v == pytest.approx(1.0, abs=0.02)
    assert fb is not None
    assert fb.pose.x == pytest.approx(sim.state.x, abs=0.05)
    assert fb.v_mps == pytest.approx(1.0, abs=0.03)
    assert abs(sim.state.y) < 1e-3


def test_feedback_survives_replies_arriving_three_bytes_at_a_time() -> None:
    servo, sim, _ = make(chunk=3)
    fb = run(servo, sim, 3.0, 0.5)
    assert fb is not None
    assert fb.v_mps == pytest.approx(0.5, abs=0.05)


def test_a_pivot_turns_in_place() -> None:
    servo, sim, _ = make()
    run(servo, sim, 3.0, 0.0, 0.5)
    assert sim.state.w == pytest.approx(0.5, abs=0.02)
    assert math.hypot(sim.state.x, sim.state.y) < 0.01


def cruise(servo: GalilServo, sim: Simulation, v: float = 1.5) -> float:
    """Reach ``v`` and send one last good command; the cart's x then."""
    run(servo, sim, 4.0, v)
    assert sim.state.v == pytest.approx(v, abs=0.02)
    servo.command(v, 0.0, sim.time_s)
    return sim.state.x


def stopping_distance(sim: Simulation, each: Callable[[], object] = lambda: None) -> float:
    """Advance until the cart stands, calling ``each`` every 20 ms; the distance it ran."""
    x0 = sim.state.x
    for _ in range(250):
        each()
        sim.advance(0.02)
        if abs(sim.state.v) < 1e-3:
            return sim.state.x - x0
    raise AssertionError('the cart did not stop within 5 s')


def test_cmd_vel_timeout_stops_hard_within_a_metre_of_the_last_command() -> None:
    servo, sim, _ = make()
    cruise(servo, sim)
    # 0.25 s of timeout at 1.5 m/s, then 12 rad/s^2 of wheel (2.8 m/s^2): 0.375 + 0.41 m.
    d = stopping_distance(sim, lambda: servo.tick(sim.time_s))
    assert 0.7 < d < 0.85
    assert servo.counters['timeouts_stop'] == 1
    assert sim.controller.execute('MG trips') == b' 0\r\n:'  # the driver stopped, not the watchdog


def test_a_dead_driver_is_stopped_by_the_controller_watchdog_within_a_metre() -> None:
    servo, sim, _ = make()
    cruise(servo, sim)
    d = stopping_distance(sim)  # kill -9: no tick, no command, no ST ever again
    assert 0.65 < d < 0.85
    assert sim.controller.execute('MG trips') == b' 1\r\n:'


def test_a_blackholed_link_is_stopped_by_the_watchdog_and_the_driver_drives_again() -> None:
    servo, sim, links = make(reconnect_min_s=0.2)
    cruise(servo, sim)
    links[-1].blackholed = True
    d = stopping_distance(
        sim, lambda: (servo.command(1.5, 0.0, sim.time_s), servo.tick(sim.time_s))
    )
    assert d < 1.0
    assert sim.controller.execute('MG trips') == b' 1\r\n:'
    assert servo.counters['disconnects'] == 1  # no reply within 0.5 s
    assert servo.counters['connect_failures'] >= 1
    links[-1].blackholed = False  # the network is back
    run(servo, sim, 4.0, 1.0)
    assert servo.connected and len(links) == 2
    assert sim.state.v == pytest.approx(1.0, abs=0.02)


def test_after_a_watchdog_stop_the_driver_begins_again_with_its_next_command() -> None:
    servo, sim, _ = make()
    cruise(servo, sim, 1.0)
    sim.advance(0.5)  # the host stalls for 0.5 s: the watchdog stops the wheels
    assert sim.controller.execute('MG trips') == b' 1\r\n:'
    run(servo, sim, 4.0, 1.0)
    assert servo.counters['watchdog_stops'] == 1
    assert sim.state.v == pytest.approx(1.0, abs=0.02)
    assert servo.counters['rejected'] == 0


def test_a_zero_twist_stops_on_the_jog_profile_after_a_timeout_restored_it() -> None:
    servo, sim, _ = make()
    cruise(servo, sim)
    stopping_distance(sim, lambda: servo.tick(sim.time_s))  # a timeout: the hard DC
    run(servo, sim, 4.0, 1.5)  # the next command restores the jog DC
    jog = servo.cfg.kinematics.to_counts(servo.cfg.limits.max_accel_rps2)
    assert sim.controller.axes['A'].dc == pytest.approx(jog, abs=1)
    d = stopping_distance(
        sim, lambda: (servo.command(0.0, 0.0, sim.time_s), servo.tick(sim.time_s))
    )
    assert 1.1 < d < 1.35  # 1.5^2 / (2 x 0.92 m/s^2) = 1.22 m: a controller's own stop


def test_reverse_is_held_to_its_own_limit() -> None:
    servo, sim, _ = make()
    run(servo, sim, 3.0, -1e308)
    assert sim.state.v == pytest.approx(-servo.cfg.limits.max_reverse_mps, abs=0.01)


def test_non_finite_commands_are_dropped_and_counted() -> None:
    servo, sim, _ = make()
    run(servo, sim, 0.5, 0.0)
    assert not servo.command(math.nan, 0.0, sim.time_s)
    assert not servo.command(1.0, math.inf, sim.time_s)
    assert servo.counters['dropped_non_finite'] == 2


def test_a_lost_link_is_reconnected_with_backoff_and_odometry_resumes() -> None:
    servo, sim, links = make(reconnect_min_s=0.2)
    run(servo, sim, 1.0, 0.5)
    links[-1].close()
    run(servo, sim, 0.1, 0.5)
    assert not servo.connected
    assert servo.counters['disconnects'] == 1
    fb = run(servo, sim, 2.0, 0.5)
    assert servo.connected and len(links) == 2
    assert fb is not None
    assert fb.pose.x == pytest.approx(sim.state.x, abs=0.1)


def test_reconnects_run_in_the_background_and_failures_are_counted_and_logged() -> None:
    sim = Simulation(SimConfig(), WORLD, serve=False)
    gate = threading.Event()
    attempts: list[float] = []
    logs: list[str] = []

    def connect(_url: str, _baud: int) -> SimLink:
        attempts.append(time.monotonic())
        if len(attempts) == 1:
            raise TransportError('cannot open socket://10.0.0.9:23: refused')
        gate.wait(10.0)  # the second attempt hangs like a connect to an unreachable host
        if len(attempts) < 4:
            raise TransportError('cannot open socket://10.0.0.9:23: timed out')
        return SimLink(sim)

    servo = GalilServo(ServoConfig(reconnect_min_s=0.05), connect=connect, log=logs.append)  # type: ignore[arg-type]
    try:
        servo.tick(0.0)  # the first attempt is made on the caller's thread
        assert servo.counters['connect_failures'] == 1 and logs == [
            'cannot open socket://10.0.0.9:23: refused (attempt 1; next in 0.05 s)'
        ]
        for i in range(1, 50):
            servo.tick(i * 0.02)  # the second attempt hangs in its thread; ticks do not wait
        # Every tick returned while the connect still hangs: the gate was never opened.
        assert servo._connecting is not None and servo._connecting.running()
        assert len(attempts) == 2 and not servo.connected
        gate.set()
        deadline = time.monotonic() + 10.0
        k = 50
        while not servo.connected and time.monotonic() < deadline:
            servo.tick(k * 0.02)
            k += 1
            time.sleep(0.001)
        assert servo.connected and servo.counters['connect_failures'] == 3
        # The same error twice within log_throttle_s is logged once.
        assert sum('timed out' in m for m in logs) == 1
        assert logs[-1] == 'connected to socket://127.0.0.1:23'
        # Stamped when it completed, the connect batch is answered in time: no spurious drop.
        for _ in range(10):
            servo.tick(k * 0.02)
            sim.advance(0.02)
            k += 1
        assert servo.connected and servo.counters['disconnects'] == 0
    finally:
        servo.close(0.0)


def test_a_rejected_command_is_logged_with_its_tc1_text() -> None:
    servo, sim, _ = make()
    run(servo, sim, 0.2, None)
    assert servo.client is not None
    servo.client.send('XX', sim.time_s)
    run(servo, sim, 0.2, None)
    assert servo.counters['rejected'] == 1
    assert 'Unrecognized command' in servo.last_error
