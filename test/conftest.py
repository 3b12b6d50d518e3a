"""Test harness: nodes as real subprocesses on a private loopback-only network.

Run the suite through ``scripts/test.sh`` (README command 2); it enters the network namespace and sets
``ROS_DOMAIN_ID``/``ROS_AUTOMATIC_DISCOVERY_RANGE``. Tests marked ``ros`` refuse to run outside it.
"""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
from collections.abc import Iterator, Sequence
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent


def in_private_netns() -> bool:
    """True when the only network interface is ``lo`` and discovery is confined to localhost."""
    return interfaces() == ["lo"] and os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE") == "LOCALHOST"


def interfaces() -> list[str]:
    """Network interfaces of this process's network namespace (netlink; /sys may show the host's)."""
    return sorted(name for _, name in socket.if_nameindex())


def pytest_configure(config: pytest.Config) -> None:
    if os.environ.get("CRYOCOOLER_IN_NETNS") == "1" and not in_private_netns():
        raise pytest.UsageError("scripts/netns_exec.sh did not give a loopback-only namespace; refusing to run")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    if in_private_netns():
        return
    skip = pytest.mark.skip(reason="ROS test: run through scripts/test.sh (private network namespace)")
    for item in items:
        if "ros" in item.keywords:
            item.add_marker(skip)


def executable(name: str) -> str:
    """Path of an installed console script (``plant_simulator``, ``cryocooler``, ...)."""
    path = shutil.which(name) or str(Path(sys.executable).parent / name)
    if not Path(path).exists():
        pytest.fail(f"executable {name!r} not installed (run scripts/setup_env.sh)")
    return path


def fastdds_shm_clean() -> None:
    """Remove Fast DDS shared-memory leftovers of killed processes."""
    tool = shutil.which("fastdds") or str(Path(sys.executable).parent / "fastdds")
    if Path(tool).exists():
        subprocess.run([tool, "shm", "clean"], capture_output=True, timeout=30, check=False)


class NodeProcess:
    """A node started as a subprocess; output captured to a file for failure messages."""

    def __init__(self, name: str, argv: Sequence[str], env: dict[str, str] | None = None) -> None:
        self.name = name
        self.log = tempfile.NamedTemporaryFile(prefix=f"{name}-", suffix=".log", delete=False)  # noqa: SIM115
        self.proc = subprocess.Popen(
            list(argv),
            stdout=self.log,
            stderr=subprocess.STDOUT,
            env={**os.environ, **(env or {})},
            start_new_session=True,
        )
        self.killed = False

    def output(self) -> str:
        self.log.flush()
        return Path(self.log.name).read_text(errors="replace")

    def alive(self) -> bool:
        return self.proc.poll() is None

    def stop(self, timeout_s: float = 10.0) -> int:
        """SIGINT, then SIGKILL after ``timeout_s``; returns the exit status."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=timeout_s)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
                self.killed = True
        return self.proc.returncode

    def kill9(self) -> None:
        self.proc.kill()
        self.proc.wait()
        self.killed = True

    def close(self) -> None:
        self.log.close()
        Path(self.log.name).unlink(missing_ok=True)


def node_argv(executable_name: str, params_file: str | Path | None = None, params: dict | None = None,
              ros_args: Sequence[str] = ()) -> list[str]:
    """Command line of a node with a params file and ``-p name:=value`` overrides."""
    argv = [executable(executable_name), "--ros-args"]
    if params_file:
        argv += ["--params-file", str(params_file)]
    for key, value in (params or {}).items():
        if isinstance(value, bool):
            value = "true" if value else "false"
        argv += ["-p", f"{key}:={value}"]
    return argv + list(ros_args)


@pytest.fixture
def ros_nodes(request: pytest.FixtureRequest) -> Iterator:
    """Factory fixture: ``start(name, executable, params_file=None, params=None, wait_topic=None)``.

    Waits until the node is discoverable (its node name appears in the graph, or ``wait_topic`` has a
    publisher), and always tears every node down at the end; a failed test shows each node's output.
    """
    from cryocooler_ros.testing import graph_probe

    started: list[NodeProcess] = []

    def start(name: str, exe: str, params_file=None, params=None, ros_args=(), wait: bool = True,
              timeout_s: float = 20.0) -> NodeProcess:
        proc = NodeProcess(name, node_argv(exe, params_file, params, ros_args))
        started.append(proc)
        if wait and not graph_probe.wait_for_node(name, timeout_s, alive=proc.alive):
            pytest.fail(f"node {name} not discoverable after {timeout_s} s:\n{proc.output()}")
        return proc

    yield start
    failed = getattr(request.node, "rep_call", None) is not None and request.node.rep_call.failed
    any_killed = False
    for proc in started:
        proc.stop()
        any_killed |= proc.killed
        if failed:
            print(f"----- output of {proc.name} (exit {proc.proc.returncode}) -----\n{proc.output()}")
        proc.close()
    if any_killed:
        fastdds_shm_clean()


@pytest.hookimpl(tryfirst=True, hookwrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo):
    outcome = yield
    rep = outcome.get_result()
    setattr(item, "rep_" + rep.when, rep)
