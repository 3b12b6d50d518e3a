"""A small in-process ROS 2 client for the command-line tools and the tests.

It owns its own rclpy context and an EventsExecutor (``spin_until_future_complete`` on the default executor
slows down with every call), and offers blocking helpers: wait for a node, collect messages from a topic,
call a service, set another node's parameters.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Callable
from typing import Any

import rclpy
import rclpy.experimental
from rclpy.context import Context
from rclpy.node import Node

from .qos import STREAM

_ids = itertools.count()


class GraphClient:
    """Use as ``with GraphClient() as c: ...``; every wait has a timeout and returns rather than hangs."""

    def __init__(self, name: str = "cryocooler_client", *, use_sim_time: bool = False) -> None:
        self.context = Context()
        rclpy.init(context=self.context, args=[])
        self.node = Node(
            f"{name}_{next(_ids)}_{int(time.monotonic_ns() % 1_000_000)}",
            context=self.context,
            parameter_overrides=[rclpy.parameter.Parameter("use_sim_time", value=use_sim_time)],
        )
        self.executor = rclpy.experimental.EventsExecutor(context=self.context)
        self.executor.add_node(self.node)

    def __enter__(self) -> GraphClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        try:
            self.executor.shutdown()
            self.node.destroy_node()
        finally:
            rclpy.try_shutdown(context=self.context)

    def spin_for(self, seconds: float) -> None:
        """Process callbacks for ``seconds`` of wall time."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=min(0.05, max(0.0, end - time.monotonic())))

    def spin_until(self, predicate: Callable[[], bool], timeout_s: float) -> bool:
        """Spin until ``predicate()`` is true or ``timeout_s`` passed; returns the predicate's last value."""
        end = time.monotonic() + timeout_s
        while not predicate():
            if time.monotonic() >= end:
                return predicate()
            self.executor.spin_once(timeout_sec=0.05)
        return True

    def node_names(self) -> list[str]:
        return [n for n, _ in self.node.get_node_names_and_namespaces()]

    def wait_for_node(self, name: str, timeout_s: float = 20.0, alive: Callable[[], bool] | None = None) -> bool:
        """Wait until a node called ``name`` is in the graph (and, if given, ``alive()`` stays true)."""
        return self.spin_until(lambda: name in self.node_names() or (alive is not None and not alive()),
                               timeout_s) and name in self.node_names()

    def subscribe(self, msg_type: Any, topic: str, qos: Any = STREAM) -> list[Any]:
        """Start collecting messages of ``topic`` into the returned list."""
        box: list[Any] = []
        self.node.create_subscription(msg_type, topic, box.append, qos)
        return box

    def wait_for_publisher(self, topic: str, timeout_s: float = 20.0) -> bool:
        return self.spin_until(lambda: self.node.count_publishers(topic) > 0, timeout_s)

    def call(self, srv_type: Any, name: str, request: Any, timeout_s: float = 10.0) -> Any:
        """Call a service and return its response; raises TimeoutError if it is unavailable or silent."""
        client = self.node.create_client(srv_type, name)
        try:
            if not self.spin_until(client.service_is_ready, timeout_s):
                raise TimeoutError(f"service {name} not available after {timeout_s} s")
            future = client.call_async(request)
            if not self.spin_until(future.done, timeout_s):
                raise TimeoutError(f"service {name} did not answer within {timeout_s} s")
            return future.result()
        finally:
            self.node.destroy_client(client)

    def set_parameters(self, node_name: str, values: dict[str, Any], timeout_s: float = 10.0) -> list[Any]:
        """Set parameters of another node; returns the ``SetParametersResult`` list."""
        from rcl_interfaces.srv import SetParameters

        req = SetParameters.Request(
            parameters=[rclpy.parameter.Parameter(k, value=v).to_parameter_msg() for k, v in values.items()]
        )
        return list(self.call(SetParameters, f"/{node_name.lstrip('/')}/set_parameters", req, timeout_s).results)

    def get_parameters(self, node_name: str, names: list[str], timeout_s: float = 10.0) -> dict[str, Any]:
        from rcl_interfaces.srv import GetParameters
        from rclpy.parameter import parameter_value_to_python

        resp = self.call(GetParameters, f"/{node_name.lstrip('/')}/get_parameters",
                         GetParameters.Request(names=names), timeout_s)
        return {n: parameter_value_to_python(v) for n, v in zip(names, resp.values, strict=True)}
