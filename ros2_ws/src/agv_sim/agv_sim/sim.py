"""The simulation loop without ROS: cart physics, the Galil controller and its TCP port, stepped
together at the servo rate so that a command's effect lands at a definite simulated time."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from agv_common.config import param
from agv_sim.cart import CartModel, CartParams, CartState
from agv_sim.dmc_server import DmcServer
from agv_sim.galil_sim import GalilController
from agv_sim.world import World

__all__ = ['SimConfig', 'Simulation']


@dataclass(frozen=True)
class SimConfig:
    servo_rate_hz: float = param(1000.0, 'Galil servo sample rate (TM) [Hz]', 100.0, 10_000.0)
    galil_port: int = param(
        0, 'TCP port of the simulated Galil on 127.0.0.1; 0 picks one', 0, 65535
    )
    cart: CartParams = field(default_factory=CartParams)


class Simulation:
    def __init__(self, cfg: SimConfig, world: World, serve: bool = True) -> None:
        self.cfg = cfg
        self.world = world
        self.model = CartModel(cfg.cart, world.terrain)
        x, y, yaw = world.start
        self.state = CartState(x=x, y=y, yaw=yaw)
        self.controller = GalilController()
        self.server = DmcServer(self.controller, cfg.galil_port) if serve else None
        self.dt = 1.0 / cfg.servo_rate_hz
        self.steps = 0

    @property
    def time_s(self) -> float:
        return self.steps * self.dt

    def answer(self) -> None:
        """Serve the TCP port: accept, read commands, reply. No time passes (cart_sim answers
        this way before lockstep starts, and while a paced run is ahead of the wall clock)."""
        if self.server is not None:
            self.server.poll()

    def step(self) -> None:
        """One servo sample: answer the port, run both axes' filters, integrate the physics."""
        self.answer()
        s = self.state
        ul, ur = self.controller.servo(self.model.encoder_counts(s), self.dt)
        self.model.step(s, ul, ur, self.dt)
        self.steps += 1

    def advance(self, duration_s: float) -> None:
        for _ in range(max(0, round(duration_s / self.dt))):
            self.step()

    def pose3d(self) -> tuple[float, float, float, float, float, float]:
        """(x, y, z, roll, pitch, yaw) of base_link: z and tilt from the terrain under it."""
        s = self.state
        z = float(self.world.terrain.height(s.x, s.y))
        gx, gy = self.world.terrain.gradient(s.x, s.y)
        c, sn = math.cos(s.yaw), math.sin(s.yaw)
        pitch = -math.atan(gx * c + gy * sn)  # nose up on an uphill slope: negative pitch (REP-103)
        roll = math.atan(-gx * sn + gy * c)
        return s.x, s.y, z, roll, pitch, s.yaw

    def close(self) -> None:
        if self.server is not None:
            self.server.close()
