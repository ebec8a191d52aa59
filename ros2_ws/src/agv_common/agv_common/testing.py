"""Test support shared by every package's tests: DDS isolation and in-process node graphs with
their own rclpy context, domain and executor. It imports rclpy, so it is no part of any core."""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import rclpy
from rclpy.context import Context
from rclpy.node import Node

from agv_common.domains import TEST_DOMAINS, lease
from agv_common.ros import make_executor


class Graph:
    """Nodes spun together by one executor; ``spin_until`` replaces sleeps in tests."""

    def __init__(self, context: Context) -> None:
        self.context = context
        self.executor = make_executor(context, 'events')
        self.nodes: list[Node] = []

    def add(self, node: Node) -> Any:
        self.nodes.append(node)
        self.executor.add_node(node)
        return node

    def node(self, name: str, **kwargs: Any) -> Node:
        return self.add(Node(name, context=self.context, **kwargs))

    def spin_until(
        self, predicate: Callable[[], bool], timeout_s: float = 20.0, step_s: float = 0.01
    ) -> bool:
        """Spin until ``predicate()`` holds; the wall timeout only guards against a hang."""
        deadline = time.monotonic() + timeout_s
        while not predicate():
            if time.monotonic() > deadline:
                return False
            self.executor.spin_once(timeout_sec=step_s)
        return True


def isolate_dds() -> None:
    """Keep this test process off every other one: discovery on this host only, and a domain of
    its own, leased from 1-100 for the process's life (its lock's descriptor is never closed),
    unless the caller chose one. A domain another test process leased and this one inherited
    (pytest-xdist's workers inherit the controller's environment) is not a choice: each worker
    leases its own."""
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    mine = str(os.getpid())
    owner = os.environ.get('AGV_TEST_DOMAIN_PID')
    if 'ROS_DOMAIN_ID' in os.environ and owner in (None, mine):
        return  # the caller's choice, or leased here already
    domain, _fd = lease(TEST_DOMAINS)  # held until the process ends
    os.environ['ROS_DOMAIN_ID'] = str(domain)
    os.environ['AGV_TEST_DOMAIN_PID'] = mine


@contextmanager
def ros_graph() -> Iterator[Graph]:
    ctx = Context()
    rclpy.init(context=ctx, domain_id=int(os.environ['ROS_DOMAIN_ID']))
    graph = Graph(ctx)
    try:
        yield graph
    finally:
        for n in graph.nodes:
            graph.executor.remove_node(n)
            n.destroy_node()
        graph.executor.shutdown()
        rclpy.try_shutdown(context=ctx)
