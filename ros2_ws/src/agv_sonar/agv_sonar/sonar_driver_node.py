"""``sonar_driver``: the microcontroller's serial frames -> ``sonar/<name>`` Range messages.

The port is any pyserial URL (a tty, ``socket://``, ``loop://``), read without blocking on a
timer so a silent device never holds the executor. The timer and the stall watchdog run on the
steady clock, or on sim time when ``use_sim_time`` is set: a simulated device's stream follows sim
time, so a paused or slow simulation is not taken for a stalled device, and when each reading is
published depends on sim time alone (reproducible runs). All parsing and bookkeeping lives in
``agv_sonar.driver``.
"""

from __future__ import annotations

import sys
from typing import Any

import serial
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import Range

from agv_common.ros import DiagnosticsPublisher, declare_config, node_main
from agv_common.serial_port import close_port, open_port
from agv_sonar.driver import Link, SonarDriver, SonarDriverConfig

__all__ = ['SonarDriverNode', 'main']

_READ_MAX = 4096  # bytes per poll; 9600 baud brings about 10 per 10 ms


class SonarDriverNode(Node):
    """Opens the port, polls it, publishes one Range per transducer reading."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('sonar_driver', **kwargs)
        self.cfg = declare_config(self, SonarDriverConfig)
        self.core = SonarDriver(self.cfg)
        self.link = Link(self.cfg)
        self.port: serial.SerialBase | None = None
        self._pubs = {
            name: self.create_publisher(Range, f'sonar/{name}', qos_profile_sensor_data)
            for name in self.cfg.names
        }
        sim = self.get_parameter('use_sim_time').value
        self._link_clock = self.get_clock() if sim else Clock(clock_type=ClockType.STEADY_TIME)
        self._timer = self.create_timer(self.cfg.poll_period_s, self._poll, clock=self._link_clock)
        self._diag = DiagnosticsPublisher(
            self, self._collect, self.cfg.diagnostics_period_s, hardware_id=self.cfg.port_url
        )

    def _open(self, now_s: float) -> None:
        try:
            port = open_port(self.cfg.port_url, baudrate=self.cfg.baud, timeout=0)
        except (serial.SerialException, OSError, ValueError) as err:
            delay = self.link.failed(now_s, str(err))
            self.get_logger().warning(
                f'cannot open {self.cfg.port_url}: {err}; retry in {delay:.2f} s',
                throttle_duration_sec=5.0,
            )
            return
        self.port = port
        self.core.reset_stream()
        self.link.opened(now_s)
        self.get_logger().info(f'opened {self.cfg.port_url}')

    def _close(self, now_s: float, reason: str) -> None:
        if self.port is not None:
            close_port(self.port)
            self.port = None
        delay = self.link.failed(now_s, reason)
        self.get_logger().warning(
            f'{self.cfg.port_url}: {reason}; reconnecting in {delay:.2f} s',
            throttle_duration_sec=5.0,
        )

    def _link_now(self) -> float:
        return self._link_clock.now().nanoseconds * 1e-9

    def _poll(self) -> None:
        now_s = self._link_now()
        if self.port is None:
            if self.link.due(now_s):
                self._open(now_s)
            return
        try:
            data = self.port.read(_READ_MAX)
        except (serial.SerialException, OSError) as err:
            self._close(now_s, f'read failed: {err}')
            return
        if not data:
            if self.link.stalled(now_s):
                self._close(now_s, f'stalled, no byte for {self.cfg.stall_timeout_s} s')
            return
        stamp = self.get_clock().now()
        measurements = self.core.on_bytes(data, stamp.nanoseconds * 1e-9)
        self.link.received(now_s, len(data), bool(measurements))
        header_stamp = stamp.to_msg()
        for m in measurements:
            msg = Range()
            msg.header.stamp = header_stamp
            msg.header.frame_id = f'sonar_{m.name}_link'
            msg.radiation_type = Range.ULTRASOUND
            msg.field_of_view = self.cfg.field_of_view_rad
            msg.min_range = self.cfg.min_range_m
            msg.max_range = self.cfg.max_range_m
            msg.range = m.range_m
            self._pubs[m.name].publish(msg)

    def _collect(self) -> list[tuple[str, int, str, dict[str, Any]]]:
        now_s = self.get_clock().now().nanoseconds * 1e-9
        return self.core.diagnostics(now_s, self.link, self._link_now())

    def destroy_node(self) -> None:
        if self.port is not None:
            close_port(self.port)
            self.port = None
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    sys.exit(node_main(SonarDriverNode, args))
