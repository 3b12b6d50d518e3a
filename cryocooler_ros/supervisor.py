"""A thin process supervisor for the node graph (the project's stand-in for ``ros2 launch``).

Starts each node as its own process with its params files and overrides, captures its output to a log file,
reports a child that dies unexpectedly with its exit status and log tail, optionally restarts it, and shuts
every child down on request (SIGINT, then SIGKILL after a timeout, then ``fastdds shm clean``).
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

PACKAGE = "cryocooler_ros"


def resolve_executable(name: str) -> str:
    """Find a node executable as ``ros2 run`` would (``<prefix>/lib/cryocooler_ros/<name>``), else on PATH or
    beside the running interpreter (a venv's ``bin/``)."""
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_prefix

        try:
            candidate = Path(get_package_prefix(PACKAGE)) / "lib" / PACKAGE / name
            if candidate.is_file() and os.access(candidate, os.X_OK):
                return str(candidate)
        except PackageNotFoundError:
            pass
    except ImportError:  # pragma: no cover
        pass
    found = shutil.which(name)
    if found:
        return found
    beside = Path(sys.executable).parent / name
    if beside.is_file():
        return str(beside)
    raise FileNotFoundError(f"executable {name!r} not found (is cryocooler_ros installed?)")


def format_value(value: Any) -> str:
    """A ``-p name:=value`` value in ROS YAML syntax."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(format_value(v) for v in value) + "]"
    if isinstance(value, str):  # always quoted: a bare nan/true/1e3 would be read as a number or bool
        return "'" + value.replace("'", "''") + "'"
    return repr(value)


@dataclass
class Child:
    """One supervised node process."""

    name: str
    executable: str
    params_files: Sequence[Path] = ()
    overrides: Mapping[str, Any] = field(default_factory=dict)
    restart: bool = False
    proc: subprocess.Popen | None = None
    log_path: Path | None = None
    restarts: int = 0
    interrupted: bool = False  # SIGINT sent (Supervisor.signal_all)
    _log: Any = None

    def argv(self) -> list[str]:
        argv = [resolve_executable(self.executable), "--ros-args"]
        for f in self.params_files:
            argv += ["--params-file", str(f)]
        for key, value in self.overrides.items():
            argv += ["-p", f"{key}:={format_value(value)}"]
        return argv

    def log_tail(self, lines: int = 20) -> str:
        if self._log:
            self._log.flush()
        if not self.log_path or not self.log_path.exists():
            return ""
        return "\n".join(self.log_path.read_text(errors="replace").splitlines()[-lines:])


class Supervisor:
    """Start, watch and stop a set of :class:`Child` processes; logs go to ``log_dir/<name>.log``."""

    def __init__(self, children: Sequence[Child], log_dir: Path, *, out=sys.stderr) -> None:
        self.children = list(children)
        self.log_dir = Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.out = out
        self.failures: list[str] = []

    def start(self, child: Child) -> None:
        if child._log:  # a restart: the previous life's log handle
            child._log.close()
        child.log_path = self.log_dir / f"{child.name}.log"
        child._log = open(child.log_path, "ab")  # noqa: SIM115 - closed in stop()
        child.interrupted = False
        child.proc = subprocess.Popen(child.argv(), stdout=child._log, stderr=subprocess.STDOUT,
                                      stdin=subprocess.DEVNULL, start_new_session=True)

    def start_all(self) -> None:
        for child in self.children:
            self.start(child)

    def poll(self) -> list[Child]:
        """Children that died since the last poll (reported; restarted when configured)."""
        dead = []
        for child in self.children:
            if child.proc is None or child.proc.poll() is None:
                continue
            code = child.proc.returncode
            msg = f"node {child.name} exited unexpectedly with status {code}; last log lines:\n{child.log_tail()}"
            print(msg, file=self.out)
            self.failures.append(msg)
            dead.append(child)
            if child.restart:
                child.restarts += 1
                print(f"restarting {child.name} (restart {child.restarts})", file=self.out)
                self.start(child)
            else:
                child.proc = None
        return dead

    def signal_all(self) -> None:
        """SIGINT every running child without waiting (:meth:`stop_all` waits), so they shut down while the caller
        finishes its own work."""
        for child in self.children:
            if child.proc is not None and child.proc.poll() is None and not child.interrupted:
                child.proc.send_signal(signal.SIGINT)
                child.interrupted = True

    def stop_all(self, timeout_s: float = 10.0) -> dict[str, int | None]:
        """SIGINT every child (unless :meth:`signal_all` did), SIGKILL what is left after ``timeout_s``; returns exit
        statuses."""
        self.signal_all()
        deadline = time.monotonic() + timeout_s
        killed = False
        codes: dict[str, int | None] = {}
        for child in self.children:
            if child.proc is None:
                codes[child.name] = None
                continue
            try:
                child.proc.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                child.proc.kill()
                child.proc.wait()
                killed = True
            codes[child.name] = child.proc.returncode
            if child._log:
                child._log.close()
                child._log = None
        if killed:
            shm_clean()
        return codes

    def kill(self, name: str) -> None:
        """``kill -9`` one child (fault injection)."""
        for child in self.children:
            if child.name == name and child.proc is not None:
                child.proc.kill()
                child.proc.wait()


def shm_clean() -> None:
    """Remove Fast DDS shared-memory leftovers of killed processes."""
    tool = shutil.which("fastdds") or str(Path(sys.executable).parent / "fastdds")
    if Path(tool).exists():
        subprocess.run([tool, "shm", "clean"], capture_output=True, timeout=30, check=False)
