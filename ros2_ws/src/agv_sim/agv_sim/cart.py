"""Physics of the golf cart: two brushless servo motors behind current-mode amplifiers, gearboxes,
wheels, and a differential-drive body with zero turning radius, on terrain.

Each motor: the amplifier turns the controller's command voltage into current
(``amp_gain_a_per_v``), limited by its peak current and by what the bus voltage can push against
the back-EMF; torque is ``kt * i`` less viscous and Coulomb friction. Rolling without slip, the
body has two degrees of freedom, forward speed v and yaw rate w, with the wheels' and rotors'
inertia reflected into them:

    m_eff = m + 2 J / r^2,   I_eff = I + J b^2 / (2 r^2),   J = J_wheel + G^2 J_rotor

driven by the wheel torques (sum over r, difference times b/(2r)), rolling resistance, yaw scrub and
the slope of the terrain along the heading. Integrated by semi-implicit Euler at the servo rate.
Defaults are estimates for a 300 kg golf cart converted to differential drive (docs/simulator.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from agv_common.config import param
from agv_description.cart import default_description
from agv_sim.world import Terrain

_CART = default_description()  # the wheel geometry's defaults

__all__ = ['CartModel', 'CartParams', 'CartState', 'MotorParams']

G = 9.81  # [m/s^2]


@dataclass(frozen=True)
class MotorParams:
    kt_nm_per_a: float = param(0.1, 'Torque constant (= back-EMF constant) [N m/A]', 1e-4, 10.0)
    resistance_ohm: float = param(0.05, 'Winding resistance [ohm]', 1e-4, 100.0)
    bus_voltage_v: float = param(48.0, 'Amplifier bus voltage [V]', 1.0, 1000.0)
    amp_gain_a_per_v: float = param(6.0, 'Current-mode amplifier gain [A/V]', 0.01, 1000.0)
    peak_current_a: float = param(60.0, 'Amplifier peak current limit [A]', 0.1, 2000.0)
    rotor_inertia_kgm2: float = param(5e-4, 'Rotor inertia [kg m^2]', 1e-7, 10.0)
    viscous_nms: float = param(1e-4, 'Motor viscous friction [N m s/rad]', 0.0, 10.0)
    coulomb_nm: float = param(0.05, 'Motor and gearbox Coulomb friction [N m]', 0.0, 100.0)


@dataclass(frozen=True)
class CartParams:
    mass_kg: float = param(300.0, 'Cart mass with payload [kg]', 1.0, 10_000.0)
    yaw_inertia_kgm2: float = param(
        180.0, 'Yaw moment of inertia about base_link [kg m^2]', 0.1, 1e5
    )
    track_m: float = param(
        _CART.track_m, 'Wheel separation [m]; default: the URDF', 0.1, 5.0, urdf=True
    )
    wheel_radius_m: float = param(
        _CART.wheel_radius_m, 'Drive wheel radius [m]; default: the URDF', 0.01, 2.0, urdf=True
    )
    wheel_inertia_kgm2: float = param(0.26, 'One drive wheel with tyre [kg m^2]', 0.0, 100.0)
    gear_ratio: float = param(20.0, 'Motor revolutions per wheel revolution [-]', 0.01, 1000.0)
    gear_efficiency: float = param(0.95, 'Gearbox efficiency [-]', 0.1, 1.0)
    encoder_counts_per_rev: int = param(4000, 'Quadrature counts per motor revolution', 1, 10**7)
    rolling_resistance: float = param(0.015, 'Rolling resistance coefficient [-]', 0.0, 1.0)
    yaw_scrub_nms: float = param(60.0, 'Yaw damping from tyre scrub [N m s/rad]', 0.0, 1e5)
    motor: MotorParams = field(default_factory=MotorParams)


@dataclass
class CartState:
    x: float = 0.0  # [m] world (odom) frame
    y: float = 0.0
    yaw: float = 0.0  # [rad]
    v: float = 0.0  # forward speed [m/s]
    w: float = 0.0  # yaw rate [rad/s]
    motor_left_rad: float = 0.0  # motor shaft angles [rad]
    motor_right_rad: float = 0.0
    current_left_a: float = 0.0
    current_right_a: float = 0.0


class CartModel:
    """Advances CartState by one step from the two command voltages."""

    def __init__(self, params: CartParams, terrain: Terrain | None = None) -> None:
        self.p = params
        self.terrain = terrain or Terrain()
        p = params
        j = p.wheel_inertia_kgm2 + p.gear_ratio**2 * p.motor.rotor_inertia_kgm2
        r = p.wheel_radius_m
        self.m_eff = p.mass_kg + 2.0 * j / r**2
        self.i_eff = p.yaw_inertia_kgm2 + j * p.track_m**2 / (2.0 * r**2)
        self.counts_per_rad = p.encoder_counts_per_rev / (2.0 * math.pi)

    def motor_rates(self, s: CartState) -> tuple[float, float]:
        """Motor shaft rates [rad/s] implied by the body twist (rolling without slip)."""
        p = self.p
        half = 0.5 * p.track_m
        k = p.gear_ratio / p.wheel_radius_m
        return (s.v - s.w * half) * k, (s.v + s.w * half) * k

    def _torque(self, volts: float, rate: float) -> tuple[float, float]:
        m = self.p.motor
        i = m.amp_gain_a_per_v * volts
        # The bus can only drive so much current against the back-EMF.
        hi = (m.bus_voltage_v - m.kt_nm_per_a * rate) / m.resistance_ohm
        lo = (-m.bus_voltage_v - m.kt_nm_per_a * rate) / m.resistance_ohm
        i = min(max(i, -m.peak_current_a), m.peak_current_a)
        i = min(max(i, lo), hi)
        friction = m.viscous_nms * rate + m.coulomb_nm * math.tanh(rate / 0.5)
        return m.kt_nm_per_a * i - friction, i

    def step(self, s: CartState, volts_left: float, volts_right: float, dt: float) -> None:
        p = self.p
        rate_l, rate_r = self.motor_rates(s)
        tau_l, s.current_left_a = self._torque(volts_left, rate_l)
        tau_r, s.current_right_a = self._torque(volts_right, rate_r)
        k = p.gear_ratio * p.gear_efficiency / p.wheel_radius_m  # motor torque -> wheel force
        f_l, f_r = tau_l * k, tau_r * k
        gx, gy = self.terrain.gradient(s.x, s.y)
        slope = gx * math.cos(s.yaw) + gy * math.sin(s.yaw)
        cos_pitch = 1.0 / math.sqrt(1.0 + slope * slope)
        f_grav = -p.mass_kg * G * slope * cos_pitch
        f_roll = p.rolling_resistance * p.mass_kg * G * cos_pitch * math.tanh(s.v / 0.05)
        s.v += (f_l + f_r + f_grav - f_roll) / self.m_eff * dt
        torque_yaw = (f_r - f_l) * 0.5 * p.track_m - p.yaw_scrub_nms * s.w
        s.w += torque_yaw / self.i_eff * dt
        s.yaw = math.remainder(s.yaw + s.w * dt, 2.0 * math.pi)
        # Horizontal speed is the along-slope speed times cos(pitch).
        s.x += s.v * cos_pitch * math.cos(s.yaw) * dt
        s.y += s.v * cos_pitch * math.sin(s.yaw) * dt
        rate_l, rate_r = self.motor_rates(s)
        s.motor_left_rad += rate_l * dt
        s.motor_right_rad += rate_r * dt

    def encoder_counts(self, s: CartState) -> tuple[int, int]:
        return (
            math.floor(s.motor_left_rad * self.counts_per_rad),
            math.floor(s.motor_right_rad * self.counts_per_rad),
        )
