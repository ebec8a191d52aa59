"""PID line follower: the paper's earlier controller, a classical feedback loop on the line error.

The paper's AGV first used "a classical linear control system with feedback, and a PID controller"
before the fuzzy one. Here its error is the fuzzy controller's: ``distance + lookahead_m * angle``
(the line's lateral offset at the lookahead point) and its output is the yaw rate [rad/s].

``Pid`` is a plain discrete PID with the time passed in: the derivative of the error is low-pass
filtered (first order, ``derivative_tau_s``), the integral is clamped to ``integral_limit`` and
frozen while the output saturates in the error's direction (conditional integration, a standard
anti-windup; Astrom & Hagglund, "Advanced PID Control", 2006, ch. 3). A gap between samples longer
than ``max_gap_s`` restarts the derivative and is not integrated, so a vision loss or a stop does
not kick the output when the line comes back.
"""

from __future__ import annotations

import dataclasses

from agv_common.config import param
from agv_follower import FollowerConfig, LineSample, Memberships, Percept, Steer

__all__ = ['Pid', 'PidFollower', 'PidFollowerConfig']


@dataclasses.dataclass(frozen=True)
class PidFollowerConfig(FollowerConfig):
    """Parameters of the ``pid_follower`` node (see config/pid_follower.yaml)."""

    lookahead_m: float = param(
        1.5, 'error = distance + lookahead * angle [m]', 0.0, 10.0, live=True
    )
    kp_rps_per_m: float = param(0.8, 'proportional gain [rad/s per m]', 0.0, 50.0, live=True)
    ki_rps_per_m_s: float = param(0.05, 'integral gain [rad/s per m s]', 0.0, 50.0, live=True)
    kd_rps_per_mps: float = param(0.3, 'derivative gain [rad/s per m/s]', 0.0, 50.0, live=True)
    derivative_tau_s: float = param(0.2, 'low-pass time constant of d(error)/dt [s]', 0.0, 5.0)
    integral_limit_m_s: float = param(2.0, 'clamp of the integral of the error [m s]', 0.0, 100.0)


class Pid:
    """Discrete PID on samples ``(error, t)``; output limited to +-``limit``."""

    def __init__(
        self,
        kp: float,
        ki: float,
        kd: float,
        *,
        tau_s: float,
        limit: float,
        integral_limit: float,
        max_gap_s: float,
    ) -> None:
        self.kp, self.ki, self.kd = kp, ki, kd
        self.tau_s, self.limit = tau_s, limit
        self.integral_limit, self.max_gap_s = integral_limit, max_gap_s
        self.reset()

    def reset(self) -> None:
        self.integral = 0.0
        self.derivative = 0.0
        self.output = 0.0
        self._last: tuple[float, float] | None = None  # (error, t)

    def update(self, error: float, t_s: float) -> float:
        """The output for a new sample; a sample not newer than the last returns the last output."""
        last = self._last
        if last is not None and t_s <= last[1]:
            return self.output
        self._last = (error, t_s)
        dt = 0.0 if last is None else t_s - last[1]
        if last is not None and dt <= self.max_gap_s:
            raw = (error - last[0]) / dt
            alpha = dt / (self.tau_s + dt)
            self.derivative += alpha * (raw - self.derivative)
            held = self.kp * error + self.ki * self.integral + self.kd * self.derivative
            # Conditional integration: not while saturated and the error pushes further out.
            if abs(held) < self.limit or held * error < 0.0:
                lim = self.integral_limit
                self.integral = max(-lim, min(lim, self.integral + error * dt))
        else:
            self.derivative = 0.0  # first sample or after a gap: no rate known
        u = self.kp * error + self.ki * self.integral + self.kd * self.derivative
        self.output = max(-self.limit, min(self.limit, u))
        return self.output


class PidFollower:
    """The ``pid_follower`` steering law: the PID runs once per new line pose, on its stamps."""

    warn_counters: tuple[str, ...] = ()

    def __init__(self, cfg: PidFollowerConfig) -> None:
        self.cfg = cfg
        self.counters: dict[str, int] = {}
        self.pid = Pid(
            cfg.kp_rps_per_m,
            cfg.ki_rps_per_m_s,
            cfg.kd_rps_per_mps,
            tau_s=cfg.derivative_tau_s,
            limit=cfg.max_yaw_rate_rps,
            integral_limit=cfg.integral_limit_m_s,
            max_gap_s=cfg.pose_timeout_s,
        )

    def reconfigure(self, cfg: PidFollowerConfig) -> None:
        """New gains from the next sample on; the integral and the filtered rate are kept."""
        self.cfg = cfg
        self.pid.kp, self.pid.ki, self.pid.kd = (
            cfg.kp_rps_per_m,
            cfg.ki_rps_per_m_s,
            cfg.kd_rps_per_mps,
        )
        self.pid.limit = cfg.max_yaw_rate_rps

    def steer(
        self, line: LineSample, p: Percept, m: Memberships, speed_mps: float, dt_s: float
    ) -> Steer:
        error = line.y_m + self.cfg.lookahead_m * line.angle_rad
        return Steer(self.pid.update(error, line.stamp_s), False, error)
