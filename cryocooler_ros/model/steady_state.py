"""Steady operating point of the plant for a constant current and load (the cooler's load line)."""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq

from ..errors import RangeError
from . import cycle
from .params import PlantParams
from .plant import (
    OperatingPoint,
    _core,
    base_load_w,
    check_inputs,
    operating_point,
    regen_ineffectiveness,
    undriven_tip_k,
)

__all__ = ["current_for_cold_tip", "hot_tip_for", "load_line_fold", "steady_operating_point", "steady_state"]

_T_LOW_K = 2.0
_SCAN_POINTS = 120
_HOT_TIP_ITERATIONS = 30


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
    return load_w + base_load_w(p, t_e) - lift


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
            "lift_w": op.lift_w, "leak_w": op.leak_w, "mount_k": _mount_k(p, op)}


def _mount_k(p: PlantParams, op: OperatingPoint) -> float:
    """The steady mount-node (detector) temperature: the tip plus ``Q_ab / G_m`` with a two-node cold finger."""
    if p.cold_tip__mount_heat_capacity_j_per_k > 0.0:
        return op.cold_tip_k + op.load_w / p.cold_tip__mount_conductance_w_per_k
    return op.cold_tip_k


def _stroke_for_lift(p: PlantParams, gc: cycle.GasCoefficients, t_c: float, t_e: float, need_w: float) -> float:
    """The smallest stroke (m) whose net lift at (``t_c``, ``t_e``) is ``need_w`` (W).

    Gross lift ``a X^2``; regenerator loss ``c (1 - eps) n`` with ``n = s X``: a constant ``1 - eps`` gives a
    quadratic, the NTU model (``1 - eps = n / (n + H)``) a cubic ``a s X^3 + (a H - c s^2) X^2 - need s X - need H``.
    """
    f = p.drive__frequency_hz
    a = f * gc.lift_j_per_m2
    s_n = gc.shuttle_mol_per_m
    c = f * p.cycle__gas_cp_j_per_mol_k * (t_c - t_e)
    if p.regenerator__effectiveness_model != "ntu":
        b = regen_ineffectiveness(p, 1.0) * s_n * c
        return (b + math.sqrt(b * b + 4.0 * a * need_w)) / (2.0 * a)
    h = p.regenerator__film_conductance_w_per_k / (2.0 * f * p.cycle__gas_cp_j_per_mol_k)
    x0 = math.sqrt(need_w / a)  # scale: the stroke without loss; the cubic in u = X / x0 is well conditioned
    roots = np.roots([a * s_n * x0**3, (a * h - c * s_n * s_n) * x0**2, -need_w * s_n * x0, -need_w * h])
    real = roots.real[(np.abs(roots.imag) <= 1e-6 * np.abs(roots)) & (roots.real > 0.0)]
    if real.size == 0:
        return math.inf
    x = float(real.min()) * x0
    for _ in range(3):  # Newton polish on the exact balance a X^2 - c n^2 / (n + H) - need
        n = s_n * x
        g = a * x * x - c * n * n / (n + h) - need_w
        dg = 2.0 * a * x - c * s_n * (n * n + 2.0 * n * h) / (n + h) ** 2
        if dg == 0.0:
            break
        x -= g / dg
    return x


def current_for_cold_tip(p: PlantParams, cold_tip_k: float, load_w: float = 0.0,
                         g: cycle.Geometry | None = None) -> float:
    """The inverse load line: the coil current (A) whose steady state at ``load_w`` has the cold tip at
    ``cold_tip_k`` (below the undriven tip, where the base load alone balances ``load_w``).

    For a given ``T_E`` the cold-tip balance is a quadratic in the stroke (gross lift ``a X^2`` minus the
    regenerator loss ``b X`` equals load plus leak); eq 1 then gives the current for that stroke. The hot tip is
    iterated to its own balance. The load line has no fold exactly when this function decreases monotonically in
    ``cold_tip_k`` (one steady state per current).
    """
    g = cycle.geometry(p) if g is None else g
    t_a = p.cold_tip__ambient_k
    need = load_w + base_load_w(p, cold_tip_k) if math.isfinite(cold_tip_k) else math.nan
    if not cold_tip_k >= _T_LOW_K or not need > 0.0:
        t_top = undriven_tip_k(p, load_w)
        raise RangeError(f"cold_tip_k: {cold_tip_k!r} is outside [{_T_LOW_K:g}, {t_top:g}) K (the tip with no drive)")
    w = g.omega_rad_s
    force_per_a = p.motor__coil_length_m * p.motor__flux_density_t
    t_c = t_a
    current = 0.0
    for _ in range(_HOT_TIP_ITERATIONS):
        gc = cycle.gas_coefficients(g, t_c, cold_tip_k)
        stroke = _stroke_for_lift(p, gc, t_c, cold_tip_k, need)
        z = math.hypot(p.motor__spring_n_per_m + gc.gas_spring_n_per_m - p.motor__moving_mass_kg * w * w,
                       (p.motor__damping_n_s_per_m + gc.gas_damping_n_s_per_m) * w)
        current = stroke * z / force_per_a
        t_c = t_a + _core(p, g, current, cold_tip_k, t_c)[5] / p.hot_tip__rejection_conductance_w_per_k
    return current


def load_line_fold(p: PlantParams, load_w: float = 0.0, n_points: int = 400) -> np.ndarray:
    """``dI/dT_E`` (A/K) of the inverse load line on a grid from the coldest reachable tip to just below ambient.

    The grid spans the tips reached with currents up to ``drive.max_current_a``; any value >= 0 is a fold
    (two or three steady states for one current). Used by the calibration's constraint and the tests.
    """
    g = cycle.geometry(p)
    t_a = p.cold_tip__ambient_k
    t_cold = steady_operating_point(p, p.drive__max_current_a, load_w).cold_tip_k
    temps = np.linspace(max(t_cold, _T_LOW_K), t_a - 0.5, int(n_points))
    currents = np.array([current_for_cold_tip(p, float(t), load_w, g) for t in temps])
    return np.gradient(currents, temps)
