"""Steady operating point of the plant for a constant current and load (the cooler's load line)."""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq

from ..errors import RangeError
from . import cycle
from .params import PlantParams
from .plant import OperatingPoint, _core, check_inputs, operating_point

__all__ = ["hot_tip_for", "steady_operating_point", "steady_state"]

_T_LOW_K = 2.0
_SCAN_POINTS = 120


def hot_tip_for(p: PlantParams, g: cycle.Geometry, current_a: float, t_e_k: float) -> float:
    """The steady hot-tip temperature for a cold-tip temperature (fixed point of the hot-end balance, K)."""
    t_c = p.cold_tip__ambient_k
    for _ in range(50):
        rej = _core(p, g, current_a, t_e_k, t_c)[5]
        t_new = p.cold_tip__ambient_k + rej / p.hot_tip__rejection_conductance_w_per_k
        if abs(t_new - t_c) < 1e-10:
            return t_new
        t_c = t_new
    return t_c


def _imbalance(p: PlantParams, g: cycle.Geometry, current_a: float, load_w: float, t_e: float) -> float:
    t_c = hot_tip_for(p, g, current_a, t_e)
    lift = _core(p, g, current_a, t_e, t_c)[2]
    return load_w + p.cold_tip__h_w_per_m2_k * p.cold_tip__leak_area_m2 * (p.cold_tip__ambient_k - t_e) - lift


def steady_operating_point(p: PlantParams, current_a: float, load_w: float = 0.0) -> OperatingPoint:
    """The steady :class:`OperatingPoint` reached from a warm start (the highest root of the cold-tip balance).

    Raises :class:`RangeError` for inputs out of range.
    """
    check_inputs(p, current_a, load_w)
    g = cycle.geometry(p)
    t_hi = p.cold_tip__ambient_k
    f_hi = _imbalance(p, g, current_a, load_w, t_hi)
    if f_hi >= 0.0:  # no net cooling even at ambient: the tip sits at or above ambient
        t_top = 2.0 * p.cold_tip__ambient_k
        t_e = brentq(lambda t: _imbalance(p, g, current_a, load_w, t), t_hi, t_top, xtol=1e-10) if (
            _imbalance(p, g, current_a, load_w, t_top) < 0.0) else t_hi
    else:
        grid = np.linspace(t_hi, _T_LOW_K, _SCAN_POINTS)
        t_e = _T_LOW_K
        prev_t, prev_f = t_hi, f_hi
        for t in grid[1:]:
            f = _imbalance(p, g, current_a, load_w, float(t))
            if f >= 0.0:
                t_e = brentq(lambda x: _imbalance(p, g, current_a, load_w, x), float(t), prev_t, xtol=1e-10)
                break
            prev_t, prev_f = float(t), f
        del prev_f
    if not math.isfinite(t_e):
        raise RangeError(f"no steady state for current_a={current_a} A, load_w={load_w} W")
    return operating_point(p, current_a, load_w, t_e, hot_tip_for(p, g, current_a, t_e), g)


def steady_state(p: PlantParams, current_a: float, load_w: float = 0.0) -> dict[str, float]:
    """Steady operating point as a dict: current_a, load_w, cold_tip_k, input_power_w, stroke_m (+ extras)."""
    op = steady_operating_point(p, current_a, load_w)
    return {"current_a": float(current_a), "load_w": float(load_w), "cold_tip_k": op.cold_tip_k,
            "input_power_w": op.input_power_w, "stroke_m": op.stroke_m, "hot_tip_k": op.hot_tip_k,
            "lift_w": op.lift_w, "leak_w": op.leak_w}
