"""`drive_monitor`: watches a run (ground truth, odometry, the line) and writes its path plot.

Optionally it drives, too: ``script`` is a flat list of ``duration_s, v_mps, w_rps`` triples
published as ``cmd_vel`` at 10 Hz, for exercising the motion stack without a controller. After
``duration_s`` of sim time it writes ``<out_dir>/path.png`` and ``<out_dir>/run.json`` and exits.
"""

from __future__ import annotations

import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from nav_msgs.msg import Odometry
from rclpy.node import Node

from agv_common.cmd_vel import cmd_vel_message, cmd_vel_type
from agv_common.config import param
from agv_common.errors import ConfigError
from agv_common.ros import declare_config, node_main
from agv_common.stamps import stamp_s
from agv_common.transforms import yaw_of
from agv_sim.cart_sim_node import default_world
from agv_sim.world import load_world

__all__ = ['DriveMonitorConfig', 'DriveMonitorNode', 'main']


@dataclass(frozen=True)
class DriveMonitorConfig:
    world: str = param('', 'World YAML, to draw the line; empty: the packaged default')
    script: list[float] = param([0.0], 'cmd_vel script: duration_s, v_mps, w_rps, ... ([0]: none)')
    duration_s: float = param(20.0, 'Sim time to watch before writing the results [s]', 0.1, 1e6)
    out_dir: str = param('out/demo', 'Where path.png and run.json go')
    use_stamped: bool = param(True, 'cmd_vel is geometry_msgs/TwistStamped; false: Twist')


class DriveMonitorNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__('drive_monitor', **kwargs)
        self.cfg = declare_config(self, DriveMonitorConfig)
        s = self.cfg.script
        if s != [0.0] and (len(s) % 3 or any(not math.isfinite(v) for v in s)):
            msg = f'script must be finite (duration_s, v_mps, w_rps) triples, got {s}'
            raise ConfigError(msg)
        self.segments = [] if s == [0.0] else [tuple(s[i : i + 3]) for i in range(0, len(s), 3)]
        self.world = load_world(self.cfg.world or default_world())
        self.truth: list[tuple[float, float, float, float]] = []
        self.odom: list[tuple[float, float, float]] = []
        self.create_subscription(Odometry, 'sim/ground_truth', self._on_truth, 10)
        self.create_subscription(Odometry, 'odom', self._on_odom, 10)
        self.pub = self.create_publisher(cmd_vel_type(self.cfg.use_stamped), 'cmd_vel', 10)
        self.create_timer(0.1, self._tick)
        self.t0: float | None = None
        self.done = False

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_truth(self, m: Odometry) -> None:
        t = stamp_s(m.header.stamp)
        p = m.pose.pose
        yaw = yaw_of(p.orientation)
        self.truth.append((t, p.position.x, p.position.y, yaw))

    def _on_odom(self, m: Odometry) -> None:
        t = stamp_s(m.header.stamp)
        self.odom.append((t, m.pose.pose.position.x, m.pose.pose.position.y))

    def _tick(self) -> None:
        now = self._now()
        if now <= 0.0 or self.done:
            return
        if self.t0 is None:
            self.t0 = now
        t = now - self.t0
        elapsed = 0.0
        for dur, v, w in self.segments:
            if t < elapsed + dur:
                stamp = self.get_clock().now().to_msg()
                self.pub.publish(cmd_vel_message(self.cfg.use_stamped, v, w, stamp))
                break
            elapsed += dur
        if t >= self.cfg.duration_s:
            self.done = True
            self.write()
            self.context.try_shutdown()  # ends the spin: the run is over

    def write(self) -> None:
        out = Path(self.cfg.out_dir)
        out.mkdir(parents=True, exist_ok=True)
        import matplotlib

        matplotlib.use('Agg')
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(7, 5))
        line = self.world.line.points
        ax.plot(line[:, 0], line[:, 1], color='0.6', lw=3, label='painted line')
        for ob in self.world.obstacles:
            ax.add_patch(
                plt.Circle(
                    (ob.x, ob.y),
                    ob.radius if ob.kind == 'cylinder' else 0.5,
                    color='tab:red',
                    alpha=0.5,
                )
            )
        if self.truth:
            ax.plot([p[1] for p in self.truth], [p[2] for p in self.truth], label='ground truth')
        if self.odom:
            ax.plot([p[1] for p in self.odom], [p[2] for p in self.odom], '--', label='odom')
        ax.set_aspect('equal', adjustable='datalim')
        ax.set_xlabel('x [m]')
        ax.set_ylabel('y [m]')
        ax.grid(alpha=0.3)
        ax.legend()
        fig.tight_layout()
        fig.savefig(out / 'path.png', dpi=110)
        end = self.truth[-1] if self.truth else (0.0, 0.0, 0.0, 0.0)
        summary = {
            'sim_time_s': self.cfg.duration_s,
            'final_pose': {'x': end[1], 'y': end[2], 'yaw': end[3]},
            'odom_final': ({'x': self.odom[-1][1], 'y': self.odom[-1][2]} if self.odom else None),
            'ground_truth_samples': len(self.truth),
            'odom_samples': len(self.odom),
        }
        (out / 'run.json').write_text(json.dumps(summary, indent=2) + '\n')
        self.get_logger().info(f'wrote {out / "path.png"} and {out / "run.json"}')


def main(args: list[str] | None = None) -> None:
    sys.exit(node_main(lambda: DriveMonitorNode(), args))
