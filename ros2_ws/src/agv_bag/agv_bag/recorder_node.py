"""``recorder``: the chosen topics -> one rosbag2 bag (MCAP by default), closed on shutdown.

Subscriptions are raw (the CDR bytes go to the bag untouched), keep a deep history
(``history_depth``) and only enqueue: a writer thread (``agv_bag.recorder.QueuedWriter``) does the
disk work, so a slow write never makes the executor miss messages, and a queue that overflows
counts its drops per topic in diagnostics. A message is stamped with the node clock at receipt
(sim time with ``use_sim_time``). A topic is added to the bag at its first message, under its
fully qualified name, with the QoS its publishers offer. Topics of unknown type are retried on a
timer until a publisher shows its type. SIGINT and SIGTERM end the spin through rclpy's signal
handlers and ``node_main`` calls ``close``, which drains the queue and closes the bag, before
the shutdown grace period starts;
``flush_period_s`` bounds what a hard kill loses (``bag_repair`` rebuilds such a bag).
"""

from __future__ import annotations

import functools
import sys
from pathlib import Path
from typing import Any

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

from agv_bag.bagfile import BagWriter
from agv_bag.errors import BagError
from agv_bag.recorder import (
    QueuedWriter,
    RecorderConfig,
    bag_path,
    is_sensor_topic,
    resolve_types,
)
from agv_bag.serde import message_class, qos_from_rclpy
from agv_common.errors import ConfigError
from agv_common.ros import DiagnosticsPublisher, declare_config, node_main

__all__ = ['RecorderNode', 'main']


class RecorderNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__('recorder', **kwargs)
        self.cfg = declare_config(self, RecorderConfig)
        try:
            self.cfg.check()
        except BagError as err:
            raise ConfigError(str(err)) from None
        self.path = bag_path(self.cfg, Path.cwd())

        def open_writer() -> BagWriter:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            writer = BagWriter(self.path, self.cfg.storage)
            for key, value in self.cfg.custom().items():
                writer.set_custom_data(key, value)
            return writer

        try:
            self.writer = QueuedWriter(open_writer, self.cfg.queue_size)
        except (BagError, OSError) as err:
            raise ConfigError(f'recorder: {err}') from None
        self.received: dict[str, int] = {}
        self.errors: dict[str, str] = {}
        self._subs: dict[str, Any] = {}
        self._added: set[str] = set()
        self._types: dict[str, str] = {}
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._subscribe_known()
        self._discovery = self.create_timer(
            self.cfg.discovery_period_s, self._subscribe_known, clock=self._steady
        )
        self._flush = self.create_timer(self.cfg.flush_period_s, self._on_flush, clock=self._steady)
        self._diag = DiagnosticsPublisher(self, self._collect, self.cfg.diagnostics_period_s)
        self.get_logger().info(f'recording {len(self.cfg.topics)} topics to {self.path}')

    def _subscribe_known(self) -> None:
        pending = [t for t in self.cfg.topics if t and t not in self._subs]
        if not pending:
            return
        types = resolve_types(self.cfg, self.get_topic_names_and_types())
        for topic in pending:
            msgtype = types.get(topic)
            if msgtype is None:
                continue
            try:
                self._subscribe(topic, msgtype)
            except BagError as err:
                self.errors[topic] = str(err)
                self.get_logger().error(f'{topic}: {err}', throttle_duration_sec=10.0)

    def _subscribe(self, topic: str, msgtype: str) -> None:
        cls = message_class(msgtype)
        sensor = is_sensor_topic(self.cfg, topic)
        qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=self.cfg.sensor_history_depth if sensor else self.cfg.history_depth,
            reliability=ReliabilityPolicy.BEST_EFFORT if sensor else ReliabilityPolicy.RELIABLE,
        )
        sub = self.create_subscription(
            cls, topic, functools.partial(self._on_message, topic), qos, raw=True
        )
        self._subs[topic] = sub
        self._types[topic] = msgtype
        self.received[topic] = 0

    def _on_message(self, topic: str, data: bytes) -> None:
        name = self._subs[topic].topic_name  # fully qualified, as rosbag2 stores it
        if topic not in self._added:
            # Registered at the first message, when its publishers are known: their QoS is what
            # a player must offer again (this subscription's own profile says nothing of it).
            offered = [
                qos_from_rclpy(p.qos_profile) for p in self.get_publishers_info_by_topic(name)
            ]
            self.writer.add_topic(name, self._types[topic], offered[:1])
            self._added.add(topic)
        self.received[topic] += 1
        self.writer.put(name, self.get_clock().now().nanoseconds, data)

    def _on_flush(self) -> None:
        self.writer.flush()

    def _collect(self) -> list[tuple[str, int, str, dict[str, Any]]]:
        w = self.writer
        values: dict[str, Any] = {f'count {t}': n for t, n in w.counts.items()}
        values.update({f'dropped {t}': n for t, n in w.dropped.items()})
        values['dropped'] = sum(w.dropped.values())
        values['queue_high_water'] = w.high_water
        values['bytes'] = w.bytes_written
        values['path'] = str(self.path)
        missing = [t for t in self.cfg.topics if t and t not in self._subs]
        if self.errors or w.errors:
            text = '; '.join([*self.errors.values(), *w.errors[-1:]])
            return [('bag', DiagnosticsPublisher.ERROR, text, values)]
        if w.dropped:
            text = f'{values["dropped"]} messages dropped (writer queue full)'
            return [('bag', DiagnosticsPublisher.WARN, text, values)]
        if missing:
            return [('bag', DiagnosticsPublisher.WARN, f'type unknown: {missing}', values)]
        return [('bag', DiagnosticsPublisher.OK, 'recording', values)]

    def close(self) -> None:
        """Write what is queued, then the bag's index and metadata; safe to call twice."""
        if self.writer.closed:
            return
        self.writer.close()
        total = sum(self.writer.counts.values())
        dropped = sum(self.writer.dropped.values())
        text = f'closed {self.path}: {total} messages, {dropped} dropped'
        if self.context.ok():
            self.get_logger().info(text)
        else:  # after SIGINT/SIGTERM /rosout is gone; say it on stderr only
            print(f'[INFO] [recorder]: {text}', file=sys.stderr)

    def destroy_node(self) -> None:
        self.close()
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    sys.exit(node_main(RecorderNode, args))


if __name__ == '__main__':
    main()
