"""``player``: a bag's messages published with their recorded timing, and ``/clock``.

A steady timer asks ``agv_bag.playback.Playback`` which records are due; each is deserialised
first, so a corrupt record is counted, reported and skipped while the rest still plays. Topics
keep their recorded QoS; ``/clock`` carries the bag time when ``publish_clock`` is set (the
recorded ``/clock`` is then not replayed, so there is one time source).
"""

from __future__ import annotations

import functools
import sys
from collections import Counter
from typing import Any

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rosgraph_msgs.msg import Clock as ClockMsg

from agv_bag.bagfile import BagInfo, bag_info, qualified
from agv_bag.errors import BagError, CorruptRecordError, UnknownTypeError
from agv_bag.playback import Lockstep, Playback, PlayerConfig, parse_lockstep
from agv_bag.serde import decode, message_class, qos_to_rclpy
from agv_common.errors import ConfigError
from agv_common.ros import DiagnosticsPublisher, declare_config, node_main

__all__ = ['PlayerNode', 'main']


class PlayerNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__('player', **kwargs)
        self.cfg = declare_config(self, PlayerConfig)
        if not self.cfg.bag:
            raise ConfigError("parameter 'bag': the bag to play is required")
        try:
            self.info: BagInfo = bag_info(self.cfg.bag)
            self.playback = Playback(self.cfg, self.info.start_ns)
            participants = parse_lockstep(self.cfg.lockstep_topics)
        except BagError as err:
            raise ConfigError(f'player: {err}') from None
        self.counts: Counter[str] = Counter()
        self.last_corrupt = ''
        self._pubs: dict[str, Any] = {}
        self._types: dict[str, str] = {}
        self._wanted = {qualified(t) for t in self.playback.topics}
        for t in self.info.topics:
            if self.playback.topics and qualified(t.name) not in self._wanted:
                continue
            if self.cfg.publish_clock and qualified(t.name) == '/clock':
                continue
            try:
                cls = message_class(t.msgtype)
            except UnknownTypeError as err:
                self.get_logger().error(f'{t.name}: {err}; not played')
                continue
            qos: QoSProfile = qos_to_rclpy(t.qos[0] if t.qos else None)
            self._pubs[t.name] = self.create_publisher(cls, self.playback.topic_out(t.name), qos)
            self._types[t.name] = t.msgtype
        self._clock_pub = (
            self.create_publisher(ClockMsg, '/clock', 10) if self.cfg.publish_clock else None
        )
        self._next_clock_ns = self.playback.start_ns
        self._clock_now_ns = self.playback.start_ns  # the last /clock published
        self.lockstep: Lockstep | None = None
        self._answer_subs: dict[str, Any] = {}
        if participants:
            if self._clock_pub is None and '/clock' not in map(qualified, self._pubs):
                raise ConfigError("parameter 'lockstep_topics': no /clock (publish_clock false)")
            if self._clock_pub is None and self.cfg.loop:
                raise ConfigError("parameter 'lockstep_topics': the recorded /clock cannot loop")
            self.lockstep = Lockstep(
                {t: p for t, (_, p) in participants.items()},
                round(self.cfg.lockstep_timeout_s * 1e9),
                self.playback.start_ns,
            )
            for topic, (msgtype, _) in participants.items():
                try:
                    cls = message_class(msgtype)
                except UnknownTypeError as err:
                    raise ConfigError(f"parameter 'lockstep_topics': {err}") from None
                self._answer_subs[topic] = self.create_subscription(
                    cls, topic, functools.partial(self._on_answer, topic), 100
                )
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._start_at_ns = self._steady.now().nanoseconds + round(self.cfg.start_delay_s * 1e9)
        self._waiting = self.cfg.wait_for_subscribers
        self._wait_from_ns = self._steady.now().nanoseconds
        self._timer = self.create_timer(self.cfg.poll_period_s, self._on_timer, clock=self._steady)
        self._diag = DiagnosticsPublisher(self, self._collect, self.cfg.diagnostics_period_s)
        self.get_logger().info(
            f'playing {self.cfg.bag}: {self.info.count} messages, {len(self._pubs)} topics, '
            f'rate {self.cfg.rate}'
        )

    @property
    def finished(self) -> bool:
        return self.playback.finished

    def _on_answer(self, topic: str, _msg: Any) -> None:
        if self.lockstep is not None:
            self.lockstep.heard(topic, self._clock_now_ns)

    def _publish_clock(self, t_ns: int, force: bool = False) -> None:
        """``/clock`` at ``t_ns``, at most every clock_period_s unless ``force`` (a lockstep
        limit: the participants' next tick is due exactly there)."""
        if self._clock_pub is None:
            return
        t_ns = max(0, t_ns)
        if t_ns < self._next_clock_ns and not (force and t_ns > self._clock_now_ns):
            return
        msg = ClockMsg()
        msg.clock.sec, msg.clock.nanosec = divmod(t_ns, 1_000_000_000)
        self._clock_pub.publish(msg)
        self._clock_now_ns = t_ns
        self._next_clock_ns = t_ns + round(self.cfg.clock_period_s * 1e9)

    def _on_timer(self) -> None:
        now_ns = self._steady.now().nanoseconds
        if self._waiting:
            wanted = {qualified(t) for t in self.cfg.wait_topics if t}
            lonely = [
                t
                for t, p in self._pubs.items()
                if (not wanted or qualified(t) in wanted) and p.get_subscription_count() == 0
            ]
            # Publishers of the lockstep topics too: a participant unheard because its
            # publisher is not matched yet would cost a timeout and its first ticks.
            lonely += [t for t, sub in self._answer_subs.items() if sub.get_publisher_count() == 0]
            waited = now_ns - self._wait_from_ns >= round(self.cfg.wait_timeout_s * 1e9)
            if lonely and not waited:
                self.get_logger().info(
                    f'waiting for subscribers of {lonely}', throttle_duration_sec=5.0
                )
                return
            if lonely:
                self.get_logger().warning(
                    f'starting after {self.cfg.wait_timeout_s:g} s without subscribers of {lonely}'
                )
            self._waiting = False
            self._start_at_ns = now_ns + round(self.cfg.start_delay_s * 1e9)
        if now_ns < self._start_at_ns or self.playback.finished:
            return
        limit: int | None = None
        if self.lockstep is not None:
            if self.playback.origin_ns is None:
                self.playback.start(now_ns)
            limit = self.lockstep.limit(self._clock_now_ns, now_ns)
            if limit is not None and self._clock_now_ns >= limit:
                # At the tick, unanswered: wait there (the wall time waited is not made up).
                held = self.playback.last_bag_ns
                if self._clock_pub is not None:
                    held = limit - self.playback.loop_offset_ns
                self.playback.hold(now_ns, held)
                return
            if limit is not None and self._clock_pub is not None:
                self.playback.hold(now_ns, limit - self.playback.loop_offset_ns)
        recorded_limit = limit if self._clock_pub is None else None
        for rec, clock_ns in self.playback.due_clocked(now_ns, recorded_limit):
            pub = self._pubs.get(rec.topic)
            if pub is None:
                continue
            self._publish_clock(clock_ns)  # the clock never lags a message it stamps
            try:
                msg = decode(rec.data, self._types[rec.topic])
            except CorruptRecordError as err:
                self.counts['corrupt'] += 1
                self.last_corrupt = f'{rec.topic} at {rec.t_ns} ns: {err}'
                self.get_logger().warning(f'corrupt record skipped: {self.last_corrupt}')
                continue
            pub.publish(msg)
            if qualified(rec.topic) == '/clock':  # the recorded clock (publish_clock false)
                self._clock_now_ns = msg.clock.sec * 1_000_000_000 + msg.clock.nanosec
            self.counts['published'] += 1
        if not self.playback.finished:
            clock_ns = self.playback.clock_ns(self.playback.bag_time(now_ns))
            if limit is not None and clock_ns >= limit:
                self._publish_clock(limit, force=True)
            else:
                self._publish_clock(clock_ns)
        elif self.counts['done'] == 0:
            self.counts['done'] = 1
            for err in self.playback.storage_errors:
                self.get_logger().error(err)
            self.get_logger().info(
                f'finished: {self.counts["published"]} published, {self.counts["corrupt"]} corrupt'
            )
            if self.cfg.exit_when_done:
                self.context.try_shutdown()  # ends node_main's spin, which then cleans up

    def _collect(self) -> list[tuple[str, int, str, dict[str, Any]]]:
        values: dict[str, Any] = {
            'published': self.counts['published'],
            'corrupt': self.counts['corrupt'],
            'passes': self.playback.passes,
            'last_corrupt': self.last_corrupt,
        }
        if self.lockstep is not None:
            values['lockstep_waits'] = self.lockstep.waits
            for t, n in self.lockstep.timeouts.items():
                values[f'lockstep_timeouts {t}'] = n
        if self.playback.storage_errors:
            msg = self.playback.storage_errors[-1]
            return [('playback', DiagnosticsPublisher.ERROR, msg, values)]
        if self.counts['corrupt']:
            return [('playback', DiagnosticsPublisher.WARN, 'corrupt records skipped', values)]
        state = 'finished' if self.playback.finished else 'playing'
        return [('playback', DiagnosticsPublisher.OK, state, values)]


def main(args: list[str] | None = None) -> None:
    sys.exit(node_main(PlayerNode, args))


if __name__ == '__main__':
    main()
