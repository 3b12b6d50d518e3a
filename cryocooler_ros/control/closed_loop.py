"""Pure-Python closed-loop simulation: a plant, a :class:`CryoController`, a set-point and a load schedule.

The controller runs at its sample period and its current is held between samples (sample-and-hold, as on the
digital rig); the plant may be advanced in several sub-steps per period so load edges and the tip response are
resolved more finely than the controller period.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any, Protocol

import numpy as np

from ..errors import RangeError
from .controller import CryoController

__all__ = ["Plant", "Schedule", "piecewise", "simulate"]


class Plant(Protocol):
    """What the simulation needs of a plant."""

    def advance(self, dt_s: float, current_a: float, load_w: float) -> Any: ...

    def telemetry(self) -> Mapping[str, float]: ...


Schedule = float | Callable[[float], float] | Sequence[tuple[float, float]]
"""A constant, a function of time (s), or ``[(t_s, value), ...]``: the value from each time on (piecewise)."""


def piecewise(steps: Sequence[tuple[float, float]]) -> Callable[[float], float]:
    """Piecewise-constant schedule: ``[(t0, v0), (t1, v1), ...]`` gives ``v_i`` for ``t_i <= t < t_{i+1}``.

    Before the first time the first value applies.
    """
    if not steps:
        raise RangeError("a piecewise schedule needs at least one (t_s, value) pair")
    times = np.array([float(s[0]) for s in steps])
    values = [float(s[1]) for s in steps]
    if np.any(np.diff(times) <= 0):
        raise RangeError("piecewise schedule times must be strictly increasing")

    def value(t_s: float) -> float:
        i = int(np.searchsorted(times, t_s, side="right")) - 1
        return values[max(i, 0)]

    return value


def _as_function(schedule: Schedule) -> Callable[[float], float]:
    if callable(schedule):
        return schedule
    if isinstance(schedule, (int, float)):
        constant = float(schedule)
        return lambda _t: constant
    return piecewise(schedule)


_STATE_SERIES = ("setpoint_k", "filtered_setpoint_k", "error_k", "p_term", "i_term", "saturated",
                 "antiwindup_active", "stale")


def simulate(
    plant: Plant,
    controller: CryoController,
    *,
    duration_s: float,
    setpoint_k: Schedule | None = None,
    load_w: Schedule = 0.0,
    substeps: int = 1,
    sensor_key: str = "sensor_mount_k",
) -> dict[str, np.ndarray]:
    """Run the loop for ``duration_s`` seconds from the plant's and controller's present state.

    Parameters
    ----------
    plant : Plant
        Has ``advance(dt_s, current_a, load_w)`` and ``telemetry()`` with ``cold_tip_k`` (and, if present,
        ``sensor_key``: what the sensor reads; otherwise the tip temperature is measured).
    controller : CryoController
        Its mode is left as the caller set it; a ``setpoint_k`` schedule calls ``set_setpoint`` when it changes.
    duration_s : float
        Simulated time (s); rounded down to whole controller periods.
    setpoint_k, load_w : Schedule
        Set-point (K; None leaves it alone) and cold-tip heat load (W) against time.
    substeps : int
        Plant steps per controller period (≥ 1); the current is held, the load is evaluated at each sub-step.
    sensor_key : str
        Telemetry key the controller measures.

    Returns
    -------
    dict of numpy arrays, one entry per plant sub-step start
        ``t_s``, ``cold_tip_k``, ``sensor_k``, ``current_a``, ``load_w`` and the controller's ``setpoint_k``,
        ``filtered_setpoint_k``, ``error_k``, ``p_term``, ``i_term``, ``saturated``, ``antiwindup_active``,
        ``stale`` (held between controller samples).
    """
    ts = controller.sample_period_s
    if not (math.isfinite(duration_s) and duration_s > 0):
        raise RangeError(f"duration_s: {duration_s!r} is outside (0, inf) s")
    if isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1:
        raise RangeError(f"substeps: {substeps!r} is not an integer >= 1")
    periods = math.floor(duration_s / ts + 1e-9)
    load_fn = _as_function(load_w)
    sp_fn = None if setpoint_k is None else _as_function(setpoint_k)
    h = ts / substeps
    out: dict[str, list[float]] = {k: [] for k in ("t_s", "cold_tip_k", "sensor_k", "current_a", "load_w",
                                                   *_STATE_SERIES)}
    for k in range(periods):
        t_k = k * ts
        tel = plant.telemetry()
        y = float(tel.get(sensor_key, tel["cold_tip_k"]))
        if sp_fn is not None:
            r = sp_fn(t_k)
            if r != controller.state()["setpoint_k"]:
                controller.set_setpoint(r)
        current = controller.update(y, ts)
        st = controller.state()
        for j in range(substeps):
            t = t_k + j * h
            if j:
                tel = plant.telemetry()
            q = float(load_fn(t))
            out["t_s"].append(t)
            out["cold_tip_k"].append(float(tel["cold_tip_k"]))
            out["sensor_k"].append(float(tel.get(sensor_key, tel["cold_tip_k"])))
            out["current_a"].append(current)
            out["load_w"].append(q)
            for name in _STATE_SERIES:
                out[name].append(float(st[name]))
            plant.advance(h, current, q)
    return {k: np.asarray(v, dtype=float) for k, v in out.items()}
