"""One-call helpers over :class:`cryocooler_ros.ros.client.GraphClient`."""

from __future__ import annotations

from collections.abc import Callable

from ..ros.client import GraphClient


def wait_for_node(name: str, timeout_s: float = 20.0, alive: Callable[[], bool] | None = None) -> bool:
    """True once a node called ``name`` is discoverable; False on timeout or if ``alive()`` turns false."""
    with GraphClient("probe") as client:
        return client.wait_for_node(name, timeout_s, alive)
