"""Discrete-time task schedule in integer nanoseconds (pure; used by the lock-step clock and real-time nodes).

Integer nanoseconds keep periodic edges exact over long runs: a 1.2 s task fires at exactly k * 1.2 s.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from .errors import RangeError

NS_PER_S = 1_000_000_000

__all__ = ["NS_PER_S", "Schedule", "to_ns", "to_s"]


def to_ns(t_s: float) -> int:
    """Seconds to integer nanoseconds (rounded)."""
    return round(t_s * NS_PER_S)


def to_s(t_ns: int) -> float:
    """Integer nanoseconds to seconds."""
    return t_ns / NS_PER_S


@dataclass
class _Periodic:
    period_ns: int
    callback: Callable[[float], None]
    next_ns: int


@dataclass
class Schedule:
    """Periodic tasks plus dynamic wake sources; :meth:`run_due` fires what is due at a time.

    A wake source is ``f(t_ns) -> int | None``: the next time strictly after ``t_ns`` at which the owner wants to
    run (its callbacks run from :meth:`run_due` via the ``on_wake`` hooks).
    """

    periodic: list[_Periodic] = field(default_factory=list)
    wake_sources: list[tuple[Callable[[int], int | None], Callable[[float], None]]] = field(default_factory=list)

    def every(self, period_s: float, callback: Callable[[float], None], start_s: float = 0.0) -> None:
        """Run ``callback(t_s)`` at ``start_s + k * period_s``."""
        if not period_s > 0:
            raise RangeError(f"period_s: {period_s!r} must be > 0")
        self.periodic.append(_Periodic(to_ns(period_s), callback, to_ns(start_s)))

    def add_wake_source(self, next_wake: Callable[[int], int | None], on_wake: Callable[[float], None]) -> None:
        """Register a dynamic wake time source and the callback run when it is due."""
        self.wake_sources.append((next_wake, on_wake))

    def next_due_ns(self, after_ns: int) -> int | None:
        """The earliest time >= ``after_ns`` at which something is due (periodic) or > for wake sources."""
        times = [p.next_ns for p in self.periodic]
        for next_wake, _ in self.wake_sources:
            t = next_wake(after_ns - 1)
            if t is not None:
                times.append(t)
        return min(times) if times else None

    def run_due(self, t_ns: int) -> None:
        """Run every task due at or before ``t_ns`` (dynamic sources first, then periodic in order)."""
        for next_wake, on_wake in self.wake_sources:
            t = next_wake(t_ns - 1)
            if t is not None and t <= t_ns:
                on_wake(t_ns / NS_PER_S)
        for task in self.periodic:
            if task.next_ns <= t_ns:
                task.callback(t_ns / NS_PER_S)
                # skip missed periods but keep the grid
                missed = (t_ns - task.next_ns) // task.period_ns
                task.next_ns += (missed + 1) * task.period_ns
