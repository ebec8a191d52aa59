"""The wheel-velocity servo driver's logic, free of ROS: connection life cycle, commands, feedback.

The node calls ``tick(now)`` at the feedback rate and ``command(v, w, now)`` for each cmd_vel; all
time is passed in, so the same code runs on wall time, sim time and in tests. The controller is
driven in jog mode (``JG`` wheel speeds, ``BG`` once) and read back with ``TP``/``TV`` every tick.

Stopping with nobody in control is not the jog profile: a cmd_vel timeout and the controller-side
watchdog (``agv_motion.watchdog``, whose heartbeat every tick refreshes) stop with ``ST`` at
``limits.estop_decel_rps2``, the deceleration the amplifiers can deliver; the next command
restores the gentler ``DC``. A zero twist is a command like any other (the jog profile): the
controllers are tuned on it (see docs/architecture.md). Only the first connect runs on the
caller's thread (the node makes it before it spins); every later one runs in a background
thread, so a controller that does not answer never stalls the executor.
"""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Callable
from concurrent.futures import Executor, Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import NamedTuple

from agv_common.backoff import Backoff
from agv_common.config import param
from agv_common.transforms import Pose2D
from agv_motion.dmc import DmcClient, Reply, SerialUrlTransport, Transport, parse_numbers
from agv_motion.errors import DmcError, TransportError
from agv_motion.kinematics import DiffDriveKinematics, Limits, Odometry, limit_twist
from agv_motion.watchdog import WATCHDOG_PROGRAM, setup_commands

__all__ = ['Feedback', 'GalilServo', 'ServoConfig']


@dataclass(frozen=True)
class ServoConfig:
    url: str = param(
        'socket://127.0.0.1:23',
        'Controller link for pyserial serial_for_url: socket://HOST:PORT (Ethernet), /dev/ttyS0',
    )
    baudrate: int = param(
        115200, 'Serial baud rate (ignored for socket://) [bit/s]', 300, 4_000_000
    )
    invert_left: bool = param(False, 'Left motor mounted mirrored: negate its counts')
    invert_right: bool = param(False, 'Right motor mounted mirrored: negate its counts')
    kp: float = param(100.0, 'Galil KP, both axes [DMC units]', 0.0, 1023.875)
    ki: float = param(0.5, 'Galil KI, both axes [DMC units]', 0.0, 255.999)
    kd: float = param(1600.0, 'Galil KD, both axes [DMC units]', 0.0, 4095.875)
    torque_limit_v: float = param(9.998, 'Galil TL: output voltage limit [V]', 0.0, 9.998)
    cmd_timeout_s: float = param(
        0.25,
        'Emergency stop when no cmd_vel came for this long; also the controller-side watchdog '
        'timeout on the heartbeat [s]',
        0.02,
        60.0,
    )
    feedback_rate_hz: float = param(50.0, 'TP/TV polling and odometry rate [Hz]', 1.0, 1000.0)
    reply_timeout_s: float = param(0.5, 'A reply later than this drops the link [s]', 0.01, 30.0)
    reconnect_min_s: float = param(
        0.25, 'First reconnect delay; doubles per failure [s]', 0.01, 60.0
    )
    reconnect_max_s: float = param(8.0, 'Longest reconnect delay [s]', 0.01, 600.0)
    log_throttle_s: float = param(
        10.0, 'A repeated connect failure is logged at most this often [s]', 0.0, 3600.0
    )
    kinematics: DiffDriveKinematics = field(default_factory=DiffDriveKinematics)
    limits: Limits = field(default_factory=Limits)


class Feedback(NamedTuple):
    stamp_s: float  # when TP was asked [s]
    left_counts: int
    right_counts: int
    left_rad: float  # wheel angles [rad] and rates [rad/s], signs as mounted on the cart
    right_rad: float
    left_rad_s: float
    right_rad_s: float
    pose: Pose2D  # dead-reckoned odom -> base_link
    v_mps: float  # body twist from TV [m/s], [rad/s]
    w_rps: float


def _close_transport(f: Future[Transport]) -> None:
    if not f.cancelled() and f.exception() is None:
        f.result().close()


class GalilServo:
    """Owns the link to one two-axis Galil controller (A = left wheel, B = right wheel)."""

    def __init__(
        self,
        cfg: ServoConfig,
        connect: Callable[[str, int], Transport] = SerialUrlTransport,
        log: Callable[[str], None] = lambda _msg: None,
        executor: Executor | None = None,
    ) -> None:
        self.cfg = cfg
        self._connect = connect
        self._log = log
        self._executor = executor  # connects after the first; a thread of our own unless given
        self._owns_executor = executor is None
        self._connecting: Future[Transport] | None = None
        self._attempted = False
        self.client: DmcClient | None = None
        self.odometry = Odometry(cfg.kinematics, 2.0 * cfg.limits.max_wheel_rps)
        self.feedback: Feedback | None = None
        self._jogging = False
        self._hard_dc = False  # the controller's DC is the emergency one since the last stop
        self._trips_seen = 0
        self._last_cmd_s = -math.inf
        self._next_attempt_s = -math.inf
        self._backoff = Backoff(cfg.reconnect_min_s, cfg.reconnect_max_s)
        self._last_failure_log = -math.inf  # wall time: throttling holds however time is kept
        self._tp: list[float] | None = None
        self._tv: list[float] | None = None
        kin = cfg.kinematics
        self._jog_accel = round(kin.to_counts(cfg.limits.max_accel_rps2))
        self._estop_decel = round(kin.to_counts(cfg.limits.estop_decel_rps2))
        self.counters = {
            'connects': 0,
            'connect_failures': 0,
            'disconnects': 0,
            'rejected': 0,
            'dropped_non_finite': 0,
            'timeouts_stop': 0,
            'watchdog_stops': 0,
            'protocol_errors': 0,
        }
        self.last_error = ''

    # -- link -------------------------------------------------------------------------------
    @property
    def connected(self) -> bool:
        return self.client is not None

    def _signs(self) -> tuple[int, int]:
        return (-1 if self.cfg.invert_left else 1, -1 if self.cfg.invert_right else 1)

    def _open(self) -> Transport:
        return self._connect(self.cfg.url, self.cfg.baudrate)

    def _service_connect(self, now_s: float) -> None:
        """Start, or collect, a connect attempt; the first is made here, the rest in the
        background."""
        if self._connecting is None:
            if now_s < self._next_attempt_s:
                return
            if not self._attempted:
                self._attempted = True
                future: Future[Transport] = Future()
                try:
                    future.set_result(self._open())
                except TransportError as err:
                    future.set_exception(err)
                self._connecting = future
            else:
                if self._executor is None:
                    self._executor = ThreadPoolExecutor(1, thread_name_prefix='galil-connect')
                self._connecting = self._executor.submit(self._open)
        if not self._connecting.done():
            return
        future, self._connecting = self._connecting, None
        try:
            transport = future.result()
        except TransportError as err:
            self._connect_failed(now_s, str(err))
            return
        self._connected(transport, now_s)

    def _connect_failed(self, now_s: float, error: str) -> None:
        self.counters['connect_failures'] += 1
        wall = time.monotonic()
        if error != self.last_error or wall - self._last_failure_log >= self.cfg.log_throttle_s:
            n = self.counters['connect_failures']
            self._log(f'{error} (attempt {n}; next in {self._backoff.upcoming_s:g} s)')
            self._last_failure_log = wall
        self.last_error = error
        self._next_attempt_s = now_s + self._backoff.next_delay()

    def _connected(self, transport: Transport, now_s: float) -> None:
        self.client = DmcClient(transport, on_error=self._on_rejected)
        self.counters['connects'] += 1
        self._backoff.reset()
        self._jogging = self._hard_dc = False
        self._trips_seen = 0
        c = self.cfg
        acc = self._jog_accel
        # Stop first, then replace whatever program runs (DL is refused while one does) with the
        # watchdog, and start it before anything can move.
        self.client.send('ST AB', now_s)
        self.client.send('HX', now_s)
        self.client.download(WATCHDOG_PROGRAM, now_s)
        for cmd in setup_commands(c.cmd_timeout_s, self._estop_decel):
            self.client.send(cmd, now_s)
        for cmd in (
            f'AC {acc},{acc}',
            f'DC {acc},{acc}',
            f'KP {c.kp:g},{c.kp:g}',
            f'KI {c.ki:g},{c.ki:g}',
            f'KD {c.kd:g},{c.kd:g}',
            f'TL {c.torque_limit_v:g},{c.torque_limit_v:g}',
            'SH AB',
        ):
            self.client.send(cmd, now_s)
        self._log(f'connected to {self.cfg.url}')

    def disconnect(self, now_s: float, reason: str) -> None:
        if self.client is None:
            return
        self.client.transport.close()
        self.client = None
        self.feedback = None
        self._tp = self._tv = None
        self.counters['disconnects'] += 1
        self.last_error = reason
        self._next_attempt_s = now_s + self._backoff.upcoming_s
        self._log(f'link lost ({reason}); reconnecting')

    def _on_rejected(self, command: str, tc1: str) -> None:
        if command.startswith('BG'):
            self._jogging = False  # retry BG with the next command
            if tc1.startswith('22 '):
                return  # still stopping from a safety stop: expected, not an error
        self.counters['rejected'] += 1
        self.last_error = f'{command!r} rejected: {tc1}'
        self._log(self.last_error)

    def close(self, now_s: float) -> None:
        """Stop the wheels and close the link (node shutdown)."""
        if self.client is not None:
            with contextlib.suppress(TransportError):
                self.client.send('ST AB', now_s)
            self.client.transport.close()
            self.client = None
        pending, self._connecting = self._connecting, None
        if pending is not None and not pending.cancel():
            pending.add_done_callback(_close_transport)  # a connect still running: close it
        if self._owns_executor and self._executor is not None:
            self._executor.shutdown(wait=False, cancel_futures=True)

    # -- commands ---------------------------------------------------------------------------
    def command(self, v_mps: float, w_rps: float, now_s: float) -> bool:
        """Send a body twist as wheel jog speeds; False if dropped (non-finite or no link)."""
        if not (math.isfinite(v_mps) and math.isfinite(w_rps)):
            self.counters['dropped_non_finite'] += 1
            return False
        self._last_cmd_s = now_s
        if self.client is None:
            return False
        kin = self.cfg.kinematics
        left, right = limit_twist(kin, self.cfg.limits, v_mps, w_rps)
        sl, sr = self._signs()
        jl, jr = round(sl * kin.to_counts(left)), round(sr * kin.to_counts(right))
        try:
            if self._hard_dc:
                acc = self._jog_accel
                self.client.send(f'DC {acc},{acc}', now_s)
                self._hard_dc = False
            self.client.send(f'JG {jl},{jr}', now_s)
            if not self._jogging:
                self.client.send('BG AB', now_s)
                self._jogging = True
        except TransportError as err:
            self.disconnect(now_s, str(err))
            return False
        return True

    def _safety_stop(self, client: DmcClient, now_s: float) -> None:
        d = self._estop_decel
        client.send(f'DC {d},{d}', now_s)
        client.send('ST AB', now_s)
        self._jogging = False
        self._hard_dc = True

    # -- periodic ---------------------------------------------------------------------------
    def tick(self, now_s: float) -> Feedback | None:
        """Service the link, refresh the watchdog's heartbeat and ask for feedback (TP, TV),
        connecting first if need be; returns new feedback when a TP/TV pair completed since it
        was last returned."""
        if self.client is None:
            self._service_connect(now_s)
            if self.client is None:
                return None
        client = self.client
        before = self.feedback
        try:
            client.poll(now_s)
            if client.oldest_age(now_s) > self.cfg.reply_timeout_s:
                self.disconnect(now_s, f'no reply within {self.cfg.reply_timeout_s} s')
                return None
            if self._jogging and now_s - self._last_cmd_s > self.cfg.cmd_timeout_s:
                self._safety_stop(client, now_s)
                self.counters['timeouts_stop'] += 1
            # Never let a slow link queue up requests; the connect batch is 23 commands, so the
            # first heartbeat and TP/TV go out with it.
            if client.outstanding < 32:
                client.send('hb=TIME', now_s)
                client.send('MG trips', now_s, self._on_trips)
                client.send('TP AB', now_s, self._on_tp(now_s))
                client.send('TV AB', now_s, self._on_tv)
        except DmcError as err:
            self.counters['protocol_errors'] += 1
            self.disconnect(now_s, f'protocol error: {err}')
            return None
        except TransportError as err:
            self.disconnect(now_s, str(err))
            return None
        return self.feedback if self.feedback is not before else None

    def _on_trips(self, reply: Reply) -> None:
        if not reply.ok:
            return
        trips = int(parse_numbers(reply.text, 1)[0])
        if trips > self._trips_seen:
            self.counters['watchdog_stops'] += trips - self._trips_seen
            self._jogging = False  # the controller stopped the axes: BG again with the next JG
            self._hard_dc = True
            self._log('the controller watchdog stopped the wheels (heartbeat late)')
        self._trips_seen = trips

    def _on_tp(self, asked_s: float) -> Callable[[Reply], None]:
        def handle(reply: Reply) -> None:
            if reply.ok:
                self._tp = parse_numbers(reply.text, 2)
                self._tp_stamp = asked_s

        return handle

    def _on_tv(self, reply: Reply) -> None:
        if not reply.ok or self._tp is None:
            return
        self._tv = parse_numbers(reply.text, 2)
        kin = self.cfg.kinematics
        sl, sr = self._signs()
        lc, rc = int(sl * self._tp[0]), int(sr * self._tp[1])
        lv, rv = kin.to_rad(sl * self._tv[0]), kin.to_rad(sr * self._tv[1])
        pose = self.odometry.update(lc, rc, self._tp_stamp)
        v, w = kin.twist(lv, rv)
        self.feedback = Feedback(
            self._tp_stamp, lc, rc, kin.to_rad(lc), kin.to_rad(rc), lv, rv, pose, v, w
        )
        self._tp = None
