"""The simulated sonar microcontroller (the paper's Intel 80C196 board) and its byte stream.

``SonarMcu`` fires one transducer per slot at ``pulses_per_s`` (the paper: 16 per second) in an
order that never fires two neighbours one after the other, so a neighbour's late echo cannot be
taken for its own. A slot of 1/16 s is just longer than the round trip to the 10.7 m maximum
range (2 x 10.7 m / 343 m/s = 62.4 ms), which is why 16 Hz is the rate. Each reading is the first
echo inside the beam cone (the nearest of several rays against ``World.raycast``) with about 1 %
noise and some missed echoes; a frame leaves when the echo is back, plus processing and the
serial transmission time at the configured baud, so a reading's age is that of a real device.

``StreamServer`` serves the frames on loopback TCP and, where available, a pseudo-terminal.
Nothing here imports rclpy; time is passed in.
"""

from __future__ import annotations

import contextlib
import math
import os
import tty
from collections import Counter, deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from agv_common.config import param
from agv_common.errors import ConfigError
from agv_common.transforms import Pose2D
from agv_sim.loopback import LoopbackServer
from agv_sim.world import World
from agv_sonar.layout import MOUNT_X_M, MOUNT_Y_M, MOUNT_YAW_RAD
from agv_sonar.protocol import N_TRANSDUCERS, Kind, encode_all, encode_single

__all__ = [
    'Echo',
    'SonarMcu',
    'SonarSimConfig',
    'StreamServer',
    'extrapolate',
]


@dataclass(frozen=True)
class SonarSimConfig:
    """Parameters of the ``sonar_sim`` node (defaults: config/sonar_sim.yaml)."""

    world: str = param('', 'world YAML with the obstacles; empty: no obstacles')
    port: int = param(5760, 'loopback TCP port of the byte stream; 0 picks a free one', 0, 65535)
    pty: bool = param(False, 'also serve the stream on a pseudo-terminal (see pty_path)')
    frame_mode: str = param('single', "'single': a frame per firing; 'all': one per cycle")
    report: str = param('distance', "'distance' [mm] or 'time_of_flight' [us]")
    pulses_per_s: float = param(16.0, 'firings per second, all transducers together [1/s]', 1, 100)
    firing_order: list[int] = param(
        [0, 3, 1, 4, 2, 5], 'transducer index fired in each slot of a cycle', 0, N_TRANSDUCERS - 1
    )
    mount_x_m: list[float] = param(
        MOUNT_X_M, 'mounting x of each transducer in base_link [m]', -5, 5, urdf=True
    )
    mount_y_m: list[float] = param(MOUNT_Y_M, 'mounting y in base_link [m]', -5, 5, urdf=True)
    mount_yaw_rad: list[float] = param(
        MOUNT_YAW_RAD,
        'axis direction of each transducer in base_link [rad]',
        -math.pi,
        math.pi,
        urdf=True,
    )
    field_of_view_rad: float = param(0.5236, 'full beam cone angle [rad]', 0.0, 3.0)
    rays_per_beam: int = param(9, 'rays spread evenly across the cone [1]', 1, 201)
    min_range_m: float = param(0.15, 'echoes closer than this are reported too close [m]', 0, 5)
    max_range_m: float = param(10.7, 'no echo beyond this [m]', 0.1, 50.0)
    noise_frac: float = param(0.01, 'standard deviation of the range noise / range [1]', 0.0, 0.5)
    miss_prob: float = param(0.02, 'probability that an echo is missed [1]', 0.0, 1.0)
    temperature_c: float = param(20.0, 'air temperature [degC]', -40.0, 60.0)
    processing_s: float = param(0.002, 'microcontroller time from echo to first byte [s]', 0, 1)
    baud: int = param(
        9600, 'serial rate whose transmission time delays each frame [bit/s]', 0, 921600
    )
    seed: int = param(1, 'seed of the noise and missed-echo generator', 0, 2**31 - 1)
    max_extrapolation_s: float = param(
        0.5, 'longest ground-truth extrapolation before firing stops [s]', 0.0, 10.0
    )
    fault_stall: bool = param(
        False, 'fault injection: keep the link open but send nothing', live=True
    )

    def __post_init__(self) -> None:
        n = len(self.mount_x_m)
        if not 1 <= n <= N_TRANSDUCERS or len(self.mount_y_m) != n or len(self.mount_yaw_rad) != n:
            msg = 'SonarSimConfig: mount_x_m, mount_y_m, mount_yaw_rad need 1..6 equal lengths'
            raise ConfigError(msg)
        if sorted(self.firing_order) != list(range(n)):
            msg = f'SonarSimConfig.firing_order {self.firing_order} must list 0..{n - 1} once'
            raise ConfigError(msg)
        if self.frame_mode not in ('single', 'all'):
            msg = f"SonarSimConfig.frame_mode: 'single' or 'all', got {self.frame_mode!r}"
            raise ConfigError(msg)
        if self.frame_mode == 'all' and n != N_TRANSDUCERS:
            msg = f'SonarSimConfig.frame_mode all needs {N_TRANSDUCERS} transducers'
            raise ConfigError(msg)
        if self.report not in ('distance', 'time_of_flight'):
            msg = f"SonarSimConfig.report: 'distance' or 'time_of_flight', got {self.report!r}"
            raise ConfigError(msg)
        if self.min_range_m >= self.max_range_m:
            msg = 'SonarSimConfig: min_range_m must be below max_range_m'
            raise ConfigError(msg)


def extrapolate(pose: Pose2D, v_mps: float, omega_radps: float, dt_s: float) -> Pose2D:
    """Move a pose along the unicycle arc of body-frame speed ``v`` and yaw rate ``omega``."""
    if abs(omega_radps) < 1e-9:
        return Pose2D(
            pose.x + v_mps * dt_s * math.cos(pose.yaw),
            pose.y + v_mps * dt_s * math.sin(pose.yaw),
            pose.yaw,
        )
    yaw = pose.yaw + omega_radps * dt_s
    r = v_mps / omega_radps
    return Pose2D(
        pose.x + r * (math.sin(yaw) - math.sin(pose.yaw)),
        pose.y - r * (math.cos(yaw) - math.cos(pose.yaw)),
        yaw,
    )


class Echo(NamedTuple):
    """One firing's outcome, kept for tests and benchmarks."""

    transducer: int
    t_fire_s: float
    t_emit_s: float  # when the frame's last byte is on the wire
    true_range_m: float  # nearest obstacle in the cone, inf for none
    kind: Kind
    value: int
    seq: int = -1  # assigned when the frame is sent


class SonarMcu:
    """Firing sequencer, beam-cone ranging and framing of the simulated microcontroller."""

    def __init__(self, cfg: SonarSimConfig, world: World | None) -> None:
        self.cfg = cfg
        self.world = world
        self._rng = np.random.default_rng(cfg.seed)
        self._c = 331.3 + 0.606 * cfg.temperature_c  # speed of sound [m/s]
        self._slot_s = 1.0 / cfg.pulses_per_s
        self._next_slot: int | None = None
        self._t0 = 0.0
        self._seq = 0
        self._pending: list[Echo] = []
        self._cycle: dict[int, Echo] = {}
        half = 0.5 * cfg.field_of_view_rad
        self._offsets = (
            np.linspace(-half, half, cfg.rays_per_beam) if cfg.rays_per_beam > 1 else (np.zeros(1))
        )
        frame_bytes = 15 if cfg.frame_mode == 'single' else 45
        self._tx_s = 10.0 * frame_bytes / cfg.baud if cfg.baud > 0 else 0.0  # 8N1
        self.log: deque[Echo] = deque(maxlen=4096)
        self.counters: Counter[str] = Counter()

    def true_range(self, pose: Pose2D, index: int) -> float:
        """Nearest obstacle [m] inside transducer ``index``'s cone at ``pose``, inf for none."""
        if self.world is None or not self.world.obstacles:
            return math.inf
        c, s = math.cos(pose.yaw), math.sin(pose.yaw)
        mx, my = self.cfg.mount_x_m[index], self.cfg.mount_y_m[index]
        origin = (pose.x + c * mx - s * my, pose.y + s * mx + c * my)
        angles = pose.yaw + self.cfg.mount_yaw_rad[index] + self._offsets
        dirs = np.column_stack([np.cos(angles), np.sin(angles)])
        return float(np.min(self.world.raycast(origin, dirs)))

    def _fire(self, index: int, t_fire: float, pose: Pose2D) -> Echo:
        cfg = self.cfg
        true_r = self.true_range(pose, index)
        r = true_r
        if math.isfinite(r):
            r *= 1.0 + cfg.noise_frac * float(self._rng.standard_normal())
            if self._rng.random() < cfg.miss_prob:
                r = math.inf
                self.counters['missed'] += 1
        window_s = 2.0 * cfg.max_range_m / self._c
        if r > cfg.max_range_m:
            kind, value, t_echo = Kind.NO_ECHO, 0, t_fire + window_s
        elif r < cfg.min_range_m:
            kind, value, t_echo = Kind.TOO_CLOSE, 0, t_fire + 2.0 * cfg.min_range_m / self._c
        else:
            tof = 2.0 * r / self._c
            t_echo = t_fire + tof
            if cfg.report == 'distance':
                kind, value = Kind.DISTANCE, round(r * 1000.0)
            else:
                kind, value = Kind.TIME_OF_FLIGHT, round(tof * 1e6)
        return Echo(index, t_fire, t_echo + cfg.processing_s + self._tx_s, true_r, kind, value)

    def advance(self, now_s: float, pose_at: Callable[[float], Pose2D | None]) -> bytes:
        """Fire every slot due by ``now_s`` and return the bytes of the frames sent by then."""
        if self._next_slot is None or now_s < self._t0 + (self._next_slot - 1) * self._slot_s:
            self._t0, self._next_slot = now_s, 0  # start, or the sim clock went back
            self._pending.clear()
            self._cycle.clear()
        behind = now_s - (self._t0 + self._next_slot * self._slot_s)
        if behind > 1.0:  # the clock jumped: do not replay a second of firings
            skip = int(behind / self._slot_s)
            self.counters['skipped_slots'] += skip
            self._next_slot += skip
        order = self.cfg.firing_order
        while (t_fire := self._t0 + self._next_slot * self._slot_s) <= now_s:
            index = order[self._next_slot % len(order)]
            self._next_slot += 1
            pose = pose_at(t_fire)
            if pose is None:
                self.counters['no_pose'] += 1
                continue
            self.counters['fired'] += 1
            self._pending.append(self._fire(index, t_fire, pose))
        self._pending.sort(key=lambda e: e.t_emit_s)
        out = bytearray()
        while self._pending and self._pending[0].t_emit_s <= now_s:
            out += self._send(self._pending.pop(0))
        return bytes(out)

    def _send(self, echo: Echo) -> bytes:
        if self.cfg.frame_mode == 'single':
            echo = echo._replace(seq=self._seq)
            self.log.append(echo)
            self._seq = (self._seq + 1) % 256
            return encode_single(echo.transducer, echo.seq, echo.kind, echo.value)
        self._cycle[echo.transducer] = echo
        if len(self._cycle) < N_TRANSDUCERS:
            return b''
        readings = [(self._cycle[i].kind, self._cycle[i].value) for i in range(N_TRANSDUCERS)]
        for i in range(N_TRANSDUCERS):
            self.log.append(self._cycle[i]._replace(seq=self._seq))
        self._cycle.clear()
        frame = encode_all(self._seq, readings)
        self._seq = (self._seq + 1) % 256
        return frame


class StreamServer:
    """Broadcasts bytes to every client of a loopback TCP port and to an optional pty."""

    def __init__(self, port: int, use_pty: bool = False) -> None:
        self._server = LoopbackServer(port, 'sonar_sim')
        self.port: int = self._server.port
        self.counters = self._server.counters
        self.pty_path = ''
        self._master: int | None = None
        self._slave: int | None = None
        if use_pty:
            try:
                self._master, self._slave = os.openpty()
            except OSError:
                self.counters['pty_unavailable'] += 1
            else:
                tty.setraw(self._slave)  # no newline translation, no echo
                os.set_blocking(self._master, False)
                self.pty_path = os.ttyname(self._slave)

    @property
    def n_clients(self) -> int:
        return self._server.n_clients

    def poll(self) -> None:
        """Accept new clients, drop those that hung up; the device ignores what they send."""
        self._server.poll()

    def send(self, data: bytes) -> None:
        self._server.broadcast(data)
        if self._master is not None and data:
            try:
                os.write(self._master, data)
            except (BlockingIOError, InterruptedError):
                self.counters['pty_dropped'] += len(data)
            except OSError:
                self.counters['pty_errors'] += 1

    def close(self) -> None:
        self._server.close()
        for fd in (self._master, self._slave):
            if fd is not None:
                with contextlib.suppress(OSError):
                    os.close(fd)
        self._master = self._slave = None
