"""Wall time spent in each node's callbacks during an in-process run, per simulated second.

While the context is open, every subscription and timer a node creates gets its callback timed
(``time.perf_counter`` around it, about a microsecond of overhead per call). What the callbacks
do not account for is the executor and DDS: taking, deserialising and dispatching messages.
"""

from __future__ import annotations

import functools
import time
from collections import defaultdict
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

from rclpy.node import Node


class Costs:
    def __init__(self) -> None:
        self.durations: defaultdict[str, list[float]] = defaultdict(list)  # per call [s]
        self.nodes: dict[str, Node] = {}  # every node that made a timer or subscription

    def per_node(self) -> dict[str, tuple[float, int]]:
        """node -> (seconds, calls), summed over its callbacks."""
        out: dict[str, tuple[float, int]] = {}
        for key, d in self.durations.items():
            node = key.split(':', 1)[0]
            t, n = out.get(node, (0.0, 0))
            out[node] = (t + sum(d), n + len(d))
        return out


@contextmanager
def timed_callbacks() -> Iterator[Costs]:
    costs = Costs()
    sub, timer = Node.create_subscription, Node.create_timer

    def wrap(node: Node, what: str, cb: Callable[..., Any]) -> Callable[..., Any]:
        key = f'{node.get_name()}:{what}'
        costs.nodes[node.get_name()] = node

        @functools.wraps(cb)
        def timed(*args: Any) -> Any:
            t0 = time.perf_counter()
            try:
                return cb(*args)
            finally:
                costs.durations[key].append(time.perf_counter() - t0)

        return timed

    def create_subscription(self: Node, msg_type: Any, topic: str, cb: Any, *a: Any, **k: Any):
        return sub(self, msg_type, topic, wrap(self, topic, cb), *a, **k)

    def create_timer(self: Node, period: float, cb: Any, *a: Any, **k: Any):
        return timer(self, period, wrap(self, f'timer {period:g}', cb), *a, **k)

    Node.create_subscription = create_subscription  # type: ignore[method-assign]
    Node.create_timer = create_timer  # type: ignore[method-assign]
    try:
        yield costs
    finally:
        Node.create_subscription = sub  # type: ignore[method-assign]
        Node.create_timer = timer  # type: ignore[method-assign]
