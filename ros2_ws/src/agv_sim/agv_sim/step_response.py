"""Step response of the simulated wheel servos, in the terms of the paper's Table 2 and Figs. 11-12.

Both axes are stepped from rest to a jog speed through the DMC language (``KP``, ``KI``, ``KD``,
``AC``, ``SH``, ``JG``, ``BG``), exactly as the driver does, with the cart's full inertia on the
wheels. Reported per motor: rise time (10 % to 90 %), peak time and overshoot, settling time (within
2 % of the final value for good). ``--tune`` searches KP and KD on a grid for the fastest settling
with at most 5 % overshoot, which is how the driver's default gains were chosen.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from agv_motion.kinematics import Limits
from agv_motion.servo import ServoConfig
from agv_sim.sim import SimConfig, Simulation
from agv_sim.world import world_from_dict

__all__ = ['StepMetrics', 'run_step', 'step_metrics']

_FLAT = {'line': {'points': [[0.0, 0.0], [1.0, 0.0]]}}


class StepMetrics(NamedTuple):
    rise_time_s: float
    peak_time_s: float
    peak: float
    overshoot_pct: float
    settling_time_s: float
    final: float


def step_metrics(t: ArrayLike, y: ArrayLike, target: float, band: float = 0.02) -> StepMetrics:
    """Classic step-response figures of ``y(t)`` for a step to ``target`` at t = 0."""
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if target == 0.0:
        msg = 'step target must be non-zero'
        raise ValueError(msg)
    yn = y / target
    t10 = t[np.argmax(yn >= 0.1)] if (yn >= 0.1).any() else math.nan
    t90 = t[np.argmax(yn >= 0.9)] if (yn >= 0.9).any() else math.nan
    k = int(np.argmax(yn))
    outside = np.nonzero(np.abs(yn - 1.0) > band)[0]
    settle = t[outside[-1] + 1] if len(outside) and outside[-1] + 1 < len(t) else t[0]
    if len(outside) and outside[-1] + 1 >= len(t):
        settle = math.nan
    return StepMetrics(
        rise_time_s=float(t90 - t10),
        peak_time_s=float(t[k]),
        peak=float(y[k]),
        overshoot_pct=float(max(0.0, yn[k] - 1.0) * 100.0),
        settling_time_s=float(settle),
        final=float(y[-1]),
    )


def run_step(
    speed_mps: float = 1.0,
    kp: float = ServoConfig.kp,
    ki: float = ServoConfig.ki,
    kd: float = ServoConfig.kd,
    accel_rps2: float = Limits.max_accel_rps2,
    duration_s: float = 6.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Step both wheels to ``speed_mps``: t [s], left and right wheel rates [rad/s], target."""
    cfg = SimConfig()
    sim = Simulation(cfg, world_from_dict(_FLAT), serve=False)
    cart = cfg.cart
    counts_per_wheel_rad = cart.encoder_counts_per_rev * cart.gear_ratio / (2.0 * math.pi)
    target = speed_mps / cart.wheel_radius_m
    jg = round(target * counts_per_wheel_rad)
    acc = round(accel_rps2 * counts_per_wheel_rad)
    reply = sim.controller.execute(
        f'KP {kp:g},{kp:g};KI {ki:g},{ki:g};KD {kd:g},{kd:g};AC {acc},{acc};DC {acc},{acc};'
        f'SH AB;JG {jg},{jg};BG AB'
    )
    if b'?' in reply:
        msg = f'the simulated controller rejected the set-up: {reply!r}'
        raise ValueError(msg)
    n = round(duration_s / sim.dt)
    t = np.empty(n)
    left = np.empty(n)
    right = np.empty(n)
    rates = sim.model.motor_rates
    for i in range(n):
        sim.step()
        ml, mr = rates(sim.state)
        t[i], left[i], right[i] = sim.time_s, ml / cart.gear_ratio, mr / cart.gear_ratio
    return t, left, right, target


def tune(speed_mps: float, accel_rps2: float) -> tuple[float, float, StepMetrics]:
    best: tuple[float, float, StepMetrics] | None = None
    for kp in (10.0, 20.0, 40.0, 60.0, 100.0, 160.0):
        for kd in (100.0, 200.0, 400.0, 800.0, 1200.0, 1600.0):  # higher KD amplifies encoder steps
            t, left, _right, target = run_step(speed_mps, kp, 0.5, kd, accel_rps2, 4.0)
            m = step_metrics(t, left, target)
            if (
                m.overshoot_pct <= 5.0
                and math.isfinite(m.settling_time_s)
                and (best is None or m.settling_time_s < best[2].settling_time_s)
            ):
                best = (kp, kd, m)
    if best is None:
        msg = 'no gains on the grid settle with at most 5 % overshoot'
        raise RuntimeError(msg)
    return best


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--speed', type=float, default=1.0, help='step size as cart speed [m/s]')
    ap.add_argument('--kp', type=float, default=ServoConfig.kp, help="default: the driver's")
    ap.add_argument('--ki', type=float, default=ServoConfig.ki)
    ap.add_argument('--kd', type=float, default=ServoConfig.kd)
    ap.add_argument(
        '--accel',
        type=float,
        default=Limits.max_accel_rps2,
        help="AC/DC as wheel rate [rad/s^2]; the driver's default",
    )
    ap.add_argument('--duration', type=float, default=6.0, help='[s]')
    ap.add_argument('--png', type=Path, default=None, help='write a plot like Figs. 11-12')
    ap.add_argument('--tune', action='store_true', help='grid-search KP and KD first')
    args = ap.parse_args(argv)
    if args.tune:
        args.kp, args.kd, m = tune(args.speed, args.accel)
        print(f'tuned: KP {args.kp:g} KD {args.kd:g} (settling {m.settling_time_s:.3f} s)')
    t, left, right, target = run_step(
        args.speed, args.kp, args.ki, args.kd, args.accel, args.duration
    )
    print(
        f'step: both wheels 0 -> {target:.3f} rad/s ({args.speed:g} m/s), AC {args.accel:g}'
        f' rad/s^2, KP {args.kp:g} KI {args.ki:g} KD {args.kd:g}'
    )
    print(
        f'{"motor":<12}{"rise s":>8}{"peak s":>8}{"peak rad/s":>12}{"overshoot %":>13}'
        f'{"settling s":>12}'
    )
    for name, y in (('right motor', right), ('left motor', left)):
        m = step_metrics(t, y, target)
        print(
            f'{name:<12}{m.rise_time_s:>8.3f}{m.peak_time_s:>8.3f}{m.peak:>12.3f}'
            f'{m.overshoot_pct:>13.2f}{m.settling_time_s:>12.3f}'
        )
    if args.png is not None:
        import matplotlib

        matplotlib.use('Agg')
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(1, 2, figsize=(10, 3.6), sharey=True)
        for ax, (name, y) in zip(axes, (('Right motor', right), ('Left motor', left)), strict=True):
            ax.plot(t, y, label='wheel rate')
            ax.axhline(target, color='k', lw=0.8, ls='--', label='jog target')
            ax.set_title(f'{name} speed (Fig. {11 if name.startswith("R") else 12} style)')
            ax.set_xlabel('time [s]')
            ax.grid(alpha=0.3)
        axes[0].set_ylabel('wheel rate [rad/s]')
        axes[0].legend(loc='lower right')
        fig.tight_layout()
        args.png.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(args.png, dpi=110)
        print(f'plot: {args.png}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
