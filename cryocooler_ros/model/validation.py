"""Paper versus model: Table 1, Table 2, the Figs 8-10 current steps and the Fig. 7 cool-down.

One parameter set serves every experiment; nothing here is special-cased per experiment. Protocol decisions
(where the paper is silent or inconsistent):

- Table 1: steady cold-tip temperature at each current with no detector load.
- Table 2: the three peaks are exactly linear in pulse power; the intercept of that line (about 138.9 K) is where
  the pulse tests started (not 151 K as the text says, nor the 139.47 K of 1.83 A). The model starts each pulse from
  its steady state at the current whose no-load steady state equals that intercept (computed from the paper's
  numbers, not fitted), applies the load for ``validation.pulse_duration_s`` and reports the peak of the
  *sensor-mount* temperature (what the diode reads).
- Fig. 7: constant current whose input power at the warm start (300 K) is ``validation.cooldown_input_power_w``;
  cool-down time = first time the cold tip is within ``validation.cooldown_band_k`` of its final steady state.
- Figs 8-10: from the steady state at the first current, a step to the second; the transient of the sensor reading.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq

from . import cycle
from .params import PlantParams
from .plant import _core, integrate
from .steady_state import steady_operating_point

__all__ = [
    "COOLDOWN_PAPER_MIN",
    "FIGS8_10",
    "TABLE1",
    "TABLE2",
    "cooldown",
    "current_step",
    "figs8_10",
    "run_all",
    "table1",
    "table2",
    "table2_baseline_k",
]

#: Paper Table 1: (current A, experimental K, paper's simulated K).
TABLE1: tuple[tuple[float, float, float], ...] = (
    (1.48, 159.23, 159.1), (1.55, 151.26, 151.3), (1.69, 144.66, 144.7), (1.83, 139.47, 139.5))
#: Paper Table 2: (load W, experimental peak K, paper's simulated peak K).
TABLE2: tuple[tuple[float, float, float], ...] = ((0.1188, 140.4, 140.30), (0.2205, 141.69, 141.61),
                                                  (0.330, 143.1, 142.90))
#: Paper Figs 8-10: open-loop current steps (A -> A).
FIGS8_10: tuple[tuple[str, float, float], ...] = (("fig8", 1.55, 1.69), ("fig9", 1.69, 1.83),
                                                  ("fig10", 1.55, 1.48))
#: Paper Fig. 7 cool-down time (min).
COOLDOWN_PAPER_MIN = 20.0

_PULSE_SAMPLE_S = 0.25
_PULSE_AFTER_S = 60.0
_STEP_DURATION_S = 900.0
_STEP_SAMPLE_S = 1.0
_COOLDOWN_CHUNK_S = 2.0
_COOLDOWN_MAX_S = 7200.0


def table2_baseline_k() -> tuple[float, float]:
    """Least-squares line through the paper's Table 2 peaks: (intercept K, slope K/W)."""
    q = np.array([r[0] for r in TABLE2])
    t = np.array([r[1] for r in TABLE2])
    slope, intercept = np.polyfit(q, t, 1)
    return float(intercept), float(slope)


def table1(p: PlantParams) -> list[dict[str, float]]:
    """Rows ``current_a, paper_k, model_k, error_k`` (error = model - paper)."""
    rows = []
    for current, exp_k, _ in TABLE1:
        model = steady_operating_point(p, current, 0.0).cold_tip_k
        rows.append({"current_a": current, "paper_k": exp_k, "model_k": model, "error_k": model - exp_k})
    return rows


def current_for_steady(p: PlantParams, target_k: float, load_w: float = 0.0) -> float:
    """The current (A) whose steady cold tip at ``load_w`` is ``target_k``."""
    lo, hi = 0.05, p.drive__max_current_a
    return float(brentq(lambda i: steady_operating_point(p, i, load_w).cold_tip_k - target_k, lo, hi, xtol=1e-7))


def _steady_state_tuple(p: PlantParams, current_a: float, load_w: float) -> tuple[float, float, float, float]:
    op = steady_operating_point(p, current_a, load_w)
    mount = op.cold_tip_k + (load_w / p.cold_tip__mount_conductance_w_per_k
                             if p.cold_tip__mount_heat_capacity_j_per_k > 0.0 else 0.0)
    return (op.cold_tip_k, op.hot_tip_k, mount, mount)


def pulse_response(p: PlantParams, current_a: float, load_w: float, duration_s: float
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sensor-mount and cold-tip temperature (K) for a load pulse from the no-load steady state at ``current_a``."""
    g = cycle.geometry(p)
    y = _steady_state_tuple(p, current_a, 0.0)
    n = round((duration_s + _PULSE_AFTER_S) / _PULSE_SAMPLE_S)
    t = np.arange(n + 1) * _PULSE_SAMPLE_S
    mount = np.empty(n + 1)
    tip = np.empty(n + 1)
    mount[0], tip[0] = y[2], y[0]
    for k in range(1, n + 1):
        q = load_w if t[k - 1] < duration_s - 1e-9 else 0.0
        y = integrate(p, g, y, _PULSE_SAMPLE_S, current_a, q)
        mount[k], tip[k] = y[2], y[0]
    return t, mount, tip


def table2(p: PlantParams, baseline_current_a: float | None = None) -> list[dict[str, float]]:
    """Rows ``load_w, pulse_s, paper_peak_k, model_peak_k, error_k`` (+ baseline current and temperature)."""
    base_k, _ = table2_baseline_k()
    i_b = current_for_steady(p, base_k) if baseline_current_a is None else baseline_current_a
    dur = p.validation__pulse_duration_s
    rows = []
    for load, exp_k, _ in TABLE2:
        _, mount, _ = pulse_response(p, i_b, load, dur)
        peak = float(mount.max())
        rows.append({"load_w": load, "pulse_s": dur, "paper_peak_k": exp_k, "model_peak_k": peak,
                     "error_k": peak - exp_k, "baseline_current_a": i_b, "baseline_k": float(mount[0])})
    return rows


def cooldown_current_a(p: PlantParams) -> float:
    """The current (A) whose input power at the warm start (T_E = T_C = ambient) is the cool-down power."""
    g = cycle.geometry(p)
    t_a = p.cold_tip__ambient_k
    target = p.validation__cooldown_input_power_w
    f = lambda i: _core(p, g, i, t_a, t_a)[1] - target  # noqa: E731
    if f(p.drive__max_current_a) < 0.0:
        return p.drive__max_current_a
    return float(brentq(f, 1e-3, p.drive__max_current_a, xtol=1e-9))


def cooldown(p: PlantParams, with_trace: bool = False) -> dict:
    """Fig. 7: ``paper_min``, ``model_min``, ``input_power_w`` (+ current, final temperature, optional trace)."""
    g = cycle.geometry(p)
    i_c = cooldown_current_a(p)
    final = steady_operating_point(p, i_c, 0.0).cold_tip_k
    band = p.validation__cooldown_band_k
    t_a = p.cold_tip__ambient_k
    y = (t_a, t_a, t_a, t_a)
    t = 0.0
    times, temps = [0.0], [t_a]
    done = math.nan
    while t < _COOLDOWN_MAX_S:
        y_new = integrate(p, g, y, _COOLDOWN_CHUNK_S, i_c, 0.0)
        if y_new[0] - final <= band:  # refine the crossing inside the chunk
            lo, hi = 0.0, _COOLDOWN_CHUNK_S
            for _ in range(20):
                mid = 0.5 * (lo + hi)
                if integrate(p, g, y, mid, i_c, 0.0)[0] - final <= band:
                    hi = mid
                else:
                    lo = mid
            done = t + hi
            if not with_trace:
                break
        y, t = y_new, t + _COOLDOWN_CHUNK_S
        times.append(t)
        temps.append(y[0])
        if with_trace and not math.isnan(done) and t > done + 300.0:
            break
    out = {"paper_min": COOLDOWN_PAPER_MIN, "model_min": done / 60.0,
           "input_power_w": _core(p, g, i_c, t_a, t_a)[1], "current_a": i_c, "final_k": final, "band_k": band}
    if with_trace:
        out["time_s"] = times
        out["cold_tip_k"] = temps
    return out


def current_step(p: PlantParams, from_a: float, to_a: float, duration_s: float = _STEP_DURATION_S) -> dict:
    """Open-loop current step from the steady state at ``from_a``: sensor trace and its time constant."""
    g = cycle.geometry(p)
    y = _steady_state_tuple(p, from_a, 0.0)
    n = round(duration_s / _STEP_SAMPLE_S)
    temps = np.empty(n + 1)
    temps[0] = y[2]
    for k in range(1, n + 1):
        y = integrate(p, g, y, _STEP_SAMPLE_S, to_a, 0.0)
        temps[k] = y[2]
    final = steady_operating_point(p, to_a, 0.0).cold_tip_k
    frac = (temps - temps[0]) / (final - temps[0])
    i63 = int(np.argmax(frac >= 1.0 - math.exp(-1.0)))
    i95 = int(np.argmax(frac >= 0.95))
    return {"from_a": from_a, "to_a": to_a, "start_k": float(temps[0]), "final_k": final,
            "t63_s": i63 * _STEP_SAMPLE_S, "t95_s": i95 * _STEP_SAMPLE_S,
            "time_s": (np.arange(n + 1) * _STEP_SAMPLE_S).tolist(), "sensor_k": temps.tolist()}


def figs8_10(p: PlantParams) -> list[dict]:
    """The three open-loop current steps of Figs 8-10 with the paper's start/end values (Table 1)."""
    exp = {r[0]: r[1] for r in TABLE1}
    out = []
    for name, a, b in FIGS8_10:
        r = current_step(p, a, b)
        r.update({"figure": name, "paper_start_k": exp[a], "paper_final_k": exp[b],
                  "start_error_k": r["start_k"] - exp[a], "final_error_k": r["final_k"] - exp[b]})
        out.append(r)
    return out


def run_all(p: PlantParams) -> dict:
    """Every validation block: ``table1``, ``table2``, ``cooldown`` and ``figs8_10``."""
    return {"table1": table1(p), "table2": table2(p), "cooldown": cooldown(p), "figs8_10": figs8_10(p)}


