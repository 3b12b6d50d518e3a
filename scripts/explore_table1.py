#!/usr/bin/env python3
"""Scratch study for issue 3: which extra physics lets the steady-state curve meet Table 1 (the 1.48-1.55 A knee)?

For each candidate (one at a time, replacing rather than adding Table 1 shapers: at most four free parameters shape
the curve) a bounded ``scipy.optimize.least_squares`` fits Table 1 only, under the project's input-power bound
(<= ``MAX_INPUT_POWER_W`` at the Table 1 points) and the no-fold constraint of ``scripts/calibrate_plant.py`` (the
inverse load line ``I(T_E)`` falls by at least ``1 / MAX_SLOPE_K_PER_A`` per kelvin at 0 and 0.5 W), and reports the
worst row residual and the power.

The load line is evaluated vectorised (numpy) on a grid of cold-tip temperatures: for each ``T_E`` the stroke whose
net lift balances the leak, then eq 1 for the current, the hot tip iterated to its own balance; the same equations as
``cryocooler_ros.model`` (``cycle.gas_coefficients``, ``motor.stroke_response``, ``plant._core``). For the shipped
physics (candidate ``baseline``) it is checked against ``steady_state.steady_operating_point`` and
``current_for_cold_tip`` at start-up (``--check``). Candidate physics:

- ``baseline``: NTU regenerator (film conductance hA), linear leak h A_s (T_ab - T_E); shapers lambda, bore, A_s, hA.
- ``matrix_cr``: finite, temperature-dependent matrix heat capacity ratio ``C_r = C_m(T) / (n c_p)`` with a Debye
  ``c(T)`` (stainless, theta_D 470 K, profile mean), Kays & London's balanced-regenerator correction
  ``eps = eps_cf (1 - 1 / (9 C_r^1.93))``; C_m (at 300 K) replaces hA (``eps_cf`` = 0.98) or keeps the NTU at the
  shipped hA and replaces A_s... (variants below).
- ``film_t``: distributed regenerator (N segments on a linear profile), local film coefficient ~ helium conductivity
  ``(T/300)^0.7``; total NTU the sum of the segments' (balanced counterflow); hA at 300 K replaces hA.
- ``radiation``: leak ``sigma eps A (T_ab^4 - T_E^4)`` (eps A replaces A_s); ``cond_kt``: conduction through a
  stainless wall with ``k(T)`` (conductivity integral; G replaces A_s); ``rad_lin``: both linear and radiation with a
  constant 0.98 regenerator (eps A replaces hA).
- resonance route: the shipped shapers with other assumed values of the cold-volume fraction (compression gap,
  expansion gap), the displacer ratio or the phase, or with the compression gap as the fourth shaper instead of hA.
- ``rad_grej*``: hot-tip rejection conductance assumed lower (0.3-1 W/K) or fitted in place of bore / hA.
- ``rad_clip*`` / ``rad_clipv_*`` / ``lin_clipv_ha``: voltage-limited drive. The current command is produced by an
  amplifier whose output voltage clips at +-V_s; the coil needs ``I |R + i w L + (lambda B)^2 i w / Z_mech|`` and a
  clipped sine's fundamental is ``clipped_fundamental`` (soft saturation: slope 1 at the onset, -> 4/pi V_s), so the
  delivered current falls behind the command above the onset. V_s assumed (14 V half bridge / 28 V full bridge on a
  28 V bus, 20 V) or fitted in place of hA, bore or eps A.
- ``rad_dlim*``: displacer amplitude ``kappa X`` saturating at a limit (end stop; superellipse order 40 = hard,
  8 = soft), the reduced-form analysis's "hard kink"; the limit replaces hA, bore or eps A.

Reduced-form analysis of what the data need (issue 3; ``--reduced`` reruns the four main forms): four-constant load
lines ``I^2 = leak(T) * (1 + ((T - T_r)/w)^2) / (a (T - T0))`` (stroke following a resonance crossed at T_r with
width w = damping / (d Re Z / dT), lift ~ X^2 (T - T0)), minimax over the rows, no fold on 0.3-2.5 A: 0.43 K
(linear leak; T_r 126 K, w 41 K, T0 121 K; the 1000 K/A slope limit active), 0.40 K with any finite slope, 0.36 K
even with a fold allowed; radiation leak 0.47 K, an NTU-type lift ``1 - b (T_ab - T)/T^2`` 0.47 K, a squared
Lorentzian (displacer resonance on top) 0.48 K, no resonance 1.1-1.5 K. Clipped-sine soft saturation on top of a
three-constant lift: 0.45-0.49 K. Only a HARD kink -- the lift growing ~ I^2 up to I_k = 1.551 A and ~ I_k I above
(one factor of the lift saturating abruptly, between 1.55 and ~1.6 A) -- meets the target: 0.17 K with four
constants (lift a I^2 (T - 72.6 K) against a nearly constant load), 0.31 K with three (radiation leak); a
superellipse saturation of order 16 / 8 gives 1.10 / 1.32 K. The chord slopes (-114 / -47 / -37 K/A)
put a near-vertical tangent inside 1.48-1.55 A.

Usage: ``PYTHONPATH=. nice -n 5 python scripts/explore_table1.py [--check] [--only NAME ...] [--max-nfev N]``;
``--reduced`` runs the reduced-form analysis (:func:`reduced_forms`) instead.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from cryocooler_ros.model import validation  # noqa: E402
from cryocooler_ros.model.params import PlantParams  # noqa: E402
from cryocooler_ros.model.steady_state import current_for_cold_tip, steady_operating_point  # noqa: E402

TABLE1_I = np.array([r[0] for r in validation.TABLE1])
TABLE1_T = np.array([r[1] for r in validation.TABLE1])
MAX_INPUT_POWER_W = 15.0
MAX_SLOPE_K_PER_A = 1000.0
FOLD_LOADS_W = (0.0, 0.5)
SCALE_T1_K = 0.05
SCALE_POWER_W = 0.01
FOLD_WEIGHT = 20.0
N_GRID = 240
SIGMA = 5.670374419e-8
DEBYE_K = 470.0  # stainless steel
K_SS_300 = 15.0  # stainless conductivity at 300 K (W/m K), shape only


def debye_c(t_k: np.ndarray, theta_k: float = DEBYE_K) -> np.ndarray:
    """Debye heat capacity relative to 3R at ``t_k`` (vectorised, Gauss-Legendre on the Debye integral)."""
    x, w = np.polynomial.legendre.leggauss(48)
    t = np.atleast_1d(np.asarray(t_k, dtype=float))
    xd = theta_k / t
    u = 0.5 * (x[None, :] + 1.0) * xd[:, None]
    f = u**4 * np.exp(u) / np.expm1(u) ** 2
    return 3.0 * (1.0 / xd**3) * (0.5 * xd * (f * w[None, :]).sum(axis=1))


_T_TAB = np.linspace(1.0, 600.0, 1200)
_C_TAB = debye_c(_T_TAB) / float(debye_c(np.array([300.0]))[0])
#: cumulative integral of the relative matrix heat capacity (K): the mean over a linear profile is a difference.
_C_CUM = np.concatenate([[0.0], np.cumsum(0.5 * (_C_TAB[1:] + _C_TAB[:-1]) * np.diff(_T_TAB))])


def clipped_fundamental(k: np.ndarray) -> np.ndarray:
    """Fundamental of a sine of amplitude ``k`` clipped at +-1 (k <= 1: k itself; k -> inf: 4/pi)."""
    k = np.asarray(k, dtype=float)
    kk = np.maximum(k, 1.0)
    clipped = (2.0 / np.pi) * (kk * np.arcsin(1.0 / kk) + np.sqrt(np.maximum(1.0 - 1.0 / kk**2, 0.0)))
    return np.where(k <= 1.0, k, clipped)


_K_TAB = np.concatenate([np.linspace(0.0, 1.0, 50, endpoint=False), 1.0 + np.geomspace(1e-8, 1e4, 3000)])
_F_TAB = clipped_fundamental(_K_TAB)


def clip_command_a(delivered_a: np.ndarray, z_e_ohm: np.ndarray, supply_v: float) -> np.ndarray:
    """Commanded current (A) of a current-mode amplifier whose output voltage clips at +-``supply_v`` that delivers
    a fundamental ``delivered_a`` into the coil's impedance ``z_e_ohm`` (|R + i w L + motional|); nan if
    unreachable (above 4/pi of the supply)."""
    v1 = delivered_a * z_e_ohm / supply_v
    k = np.interp(v1, _F_TAB, _K_TAB, right=np.nan)
    return k * supply_v / z_e_ohm


def ss_conductivity_integral(t_lo: np.ndarray, t_hi: float) -> np.ndarray:
    """``int_{T_lo}^{T_hi} k(T) dT / k(300)`` (K) for 304 stainless: k ~ (T/300)^0.45 above ~40 K (NIST shape)."""
    a = 0.45
    return (t_hi ** (1 + a) - t_lo ** (1 + a)) / ((1 + a) * 300.0**a)


@dataclass
class Candidate:
    """A Table-1-only fit: physics switches, free shapers with bounds, and fixed overrides."""

    name: str
    free: tuple[str, ...]
    bounds: dict[str, tuple[float, float]]
    regen: str = "ntu"  # ntu | const | matrix_cr | matrix_cr_ntu | film_t
    leak: str = "linear"  # linear | radiation | cond_kt | rad_lin
    drive: str = "current"  # current | clip (voltage-limited amplifier: commanded current clipped at the supply)
    fixed: dict[str, float] = field(default_factory=dict)
    extra0: dict[str, float] = field(default_factory=dict)


class LoadLine:
    """Vectorised steady state of the model's equations for one parameter set (+ candidate extras)."""

    def __init__(self, p: PlantParams, cand: Candidate, extra: dict[str, float]) -> None:
        self.p, self.c, self.x = p, cand, extra
        a_c = math.pi * p.cycle__compressor_bore_m**2 / 4.0
        a_e = math.pi * p.cycle__expander_diameter_m**2 / 4.0
        self.a_c, self.a_e = a_c, a_e
        self.v_c0 = a_c * p.cycle__compression_gap_m
        self.v_r = p.regenerator__porosity * a_e * p.cycle__expander_length_m
        self.v_e0 = a_e * p.cycle__expansion_gap_m
        self.n_r = p.cycle__charge_pressure_pa * (self.v_c0 + self.v_r + self.v_e0) / p.cycle__charge_temperature_k
        self.w = 2.0 * math.pi * p.drive__frequency_hz
        phi = math.radians(p.cycle__phase_angle_deg)
        self.sin_phi, self.cos_phi = math.sin(phi), math.cos(phi)

    # --- pieces -----------------------------------------------------------------------------------------
    def kappa(self, x: np.ndarray | None) -> np.ndarray | float:
        """Displacer stroke ratio; with ``x.displacer_limit_m`` the displacer amplitude ``kappa X`` saturates at the
        limit (superellipse of order ``x.displacer_limit_order``, hard for large orders)."""
        kap = self.p.cycle__displacer_stroke_ratio
        lim = self.x.get("displacer_limit_m")
        if lim is None or x is None:
            return kap
        n = self.x.get("displacer_limit_order", 40.0)
        return kap / (1.0 + (kap * np.asarray(x) / lim) ** n) ** (1.0 / n)

    def coeffs(self, t_c: np.ndarray, t_e: np.ndarray, x: np.ndarray | None = None):
        p = self.p
        t_r = np.where(np.abs(t_c - t_e) < 1e-9 * t_c, 0.5 * (t_c + t_e), (t_c - t_e) / np.log(t_c / t_e))
        s = self.v_c0 / t_c + self.v_r / t_r + self.v_e0 / t_e
        p_m = self.n_r / s
        kap = self.kappa(x)
        cross = p_m * self.a_c * self.a_e * kap / s
        k_gas = p_m * self.a_c**2 / (t_c * s) + cross * self.cos_phi / t_e
        d_gas = cross * self.sin_phi / (t_e * self.w)
        lift = math.pi * cross * self.sin_phi / t_c
        shuttle = 2.0 * self.a_e * kap * p_m / (p.cycle__gas_constant_j_per_mol_k * t_e)
        return k_gas, d_gas, lift, shuttle

    def ineff(self, n: np.ndarray, t_c: np.ndarray, t_e: np.ndarray) -> np.ndarray:
        p, kind = self.p, self.c.regen
        f, cp = p.drive__frequency_hz, p.cycle__gas_cp_j_per_mol_k
        if kind == "const":
            return np.full_like(n, 1.0 - p.regenerator__effectiveness)
        if kind in ("ntu", "film_t", "matrix_cr_ntu"):
            ha = p.regenerator__film_conductance_w_per_k
            if kind == "film_t":
                frac = np.linspace(0.0, 1.0, 9)
                prof = t_e[..., None] + (t_c - t_e)[..., None] * frac
                ha = ha * ((prof / 300.0) ** self.x.get("film_exponent", 0.7)).mean(axis=-1)
            base = n / (n + ha / (2.0 * f * cp))
            if kind != "matrix_cr_ntu":
                return base
            eps_cf = 1.0 - base
        else:  # matrix_cr with a constant counterflow effectiveness
            eps_cf = np.full_like(n, p.regenerator__effectiveness)
        c_rel = (np.interp(t_c, _T_TAB, _C_CUM) - np.interp(t_e, _T_TAB, _C_CUM)) / np.maximum(t_c - t_e, 1e-9)
        c_r = np.maximum(self.x["matrix_c_j_per_k"] * c_rel / np.maximum(n * cp, 1e-30), 1e-6)
        eps = eps_cf * np.clip(1.0 - 1.0 / (9.0 * c_r**1.93), 0.0, 1.0)
        return 1.0 - eps

    def leak(self, t_e: np.ndarray) -> np.ndarray:
        p, kind = self.p, self.c.leak
        t_a = p.cold_tip__ambient_k
        lin = p.cold_tip__h_w_per_m2_k * p.cold_tip__leak_area_m2 * (t_a - t_e)
        if kind == "linear":
            return lin
        rad = SIGMA * self.x.get("rad_eps_area_m2", 0.0) * (t_a**4 - t_e**4)
        if kind == "radiation":
            return rad
        if kind == "rad_lin":
            return lin + rad
        if kind == "cond_kt":
            return self.x["cond_w_per_k"] * ss_conductivity_integral(t_e, t_a)
        raise ValueError(kind)

    def lift_w(self, x: np.ndarray, t_c: np.ndarray, t_e: np.ndarray) -> np.ndarray:
        p = self.p
        _, _, lift, shuttle = self.coeffs(t_c, t_e, x)
        n = shuttle * x
        f = p.drive__frequency_hz
        return f * lift * x * x - f * self.ineff(n, t_c, t_e) * n * p.cycle__gas_cp_j_per_mol_k * (t_c - t_e)

    # --- load line ----------------------------------------------------------------------------------------
    def current_for(self, t_e: np.ndarray, load_w: float = 0.0, iters: int = 6):
        """(current A, stroke m, input power W, hot tip K) for each cold-tip temperature (nan where unreachable)."""
        p = self.p
        t_a = p.cold_tip__ambient_k
        need = load_w + self.leak(t_e)
        t_c = np.full_like(t_e, t_a)
        xs = np.geomspace(1e-6, 2.9e-2, 160)
        for _ in range(iters):
            lifts = self.lift_w(xs[None, :], t_c[:, None], t_e[:, None])
            ok = lifts >= need[:, None]
            idx = np.where(ok.any(axis=1), ok.argmax(axis=1), -1)
            lo = np.where(idx > 0, xs[np.maximum(idx - 1, 0)], 0.0)
            hi = np.where(idx >= 0, xs[np.maximum(idx, 0)], np.nan)
            for _ in range(42):
                mid = 0.5 * (lo + hi)
                up = self.lift_w(mid, t_c, t_e) >= need
                hi = np.where(up, mid, hi)
                lo = np.where(up, lo, mid)
            x = 0.5 * (lo + hi)
            k_gas, d_gas, _, _ = self.coeffs(t_c, t_e, x)
            z = np.hypot(p.motor__spring_n_per_m + k_gas - p.motor__moving_mass_kg * self.w**2,
                         (p.motor__damping_n_s_per_m + d_gas) * self.w)
            cur = x * z / (p.motor__coil_length_m * p.motor__flux_density_t)
            p_in = 0.5 * cur**2 * p.motor__coil_resistance_ohm + 0.5 * (p.motor__damping_n_s_per_m + d_gas) * (
                self.w * x) ** 2
            rej = p_in + self.lift_w(x, t_c, t_e)
            t_c = t_a + rej / p.hot_tip__rejection_conductance_w_per_k
        if self.c.drive == "clip":
            z_m = (p.motor__spring_n_per_m + k_gas - p.motor__moving_mass_kg * self.w**2) + 1j * self.w * (
                p.motor__damping_n_s_per_m + d_gas)
            lb = p.motor__coil_length_m * p.motor__flux_density_t
            z_e = np.abs(p.motor__coil_resistance_ohm + 1j * self.w * self.x.get("coil_l_h", 0.0)
                         + lb * lb * 1j * self.w / z_m)
            cur = clip_command_a(cur, z_e, self.x["supply_v"])
        return cur, x, p_in, t_c

    def table1(self):
        """Model T at the Table 1 currents (inverse interpolation + Newton), powers, and the fold slopes."""
        t_a = self.p.cold_tip__ambient_k
        grid = np.linspace(100.0, t_a - 0.5, N_GRID)
        cur, _, _, _ = self.current_for(grid)
        good = np.isfinite(cur)
        folds = []
        for q in FOLD_LOADS_W:
            c_q = cur if q == 0.0 else self.current_for(grid, q)[0]
            m = np.isfinite(c_q) & (c_q <= self.p.drive__max_current_a)
            if m.sum() < 10:
                folds.append(np.full(N_GRID, 1.0))
                continue
            d = np.zeros(N_GRID)
            d[m] = np.gradient(c_q[m], grid[m])
            folds.append(d)
        # the coldest tip reachable in the grid: invert on the monotone part
        g, c = grid[good], cur[good]
        order = np.argsort(c)
        t_guess = np.interp(TABLE1_I, c[order], g[order])
        t = t_guess.copy()
        for _ in range(3):
            c0 = self.current_for(t)[0]
            c1 = self.current_for(t + 0.01)[0]
            t = t - (c0 - TABLE1_I) / ((c1 - c0) / 0.01)
        _, x_t, p_t, tc_t = self.current_for(t)
        return t, p_t, x_t, tc_t, np.concatenate(folds)


def params_with(base: PlantParams, cand: Candidate, values: dict[str, float]) -> tuple[PlantParams, dict]:
    plant = {k: v for k, v in {**cand.fixed, **values}.items() if not k.startswith("x.")}
    extra = {**cand.extra0, **{k[2:]: v for k, v in values.items() if k.startswith("x.")}}
    return base.replace_unchecked(**{k.replace(".", "__"): v for k, v in plant.items()}), extra


def residuals(xlog: np.ndarray, base: PlantParams, cand: Candidate) -> np.ndarray:
    vals = {k: float(math.exp(v)) for k, v in zip(cand.free, xlog, strict=True)}
    p, extra = params_with(base, cand, vals)
    n_res = 4 + 4 + N_GRID * len(FOLD_LOADS_W)
    try:
        with np.errstate(all="ignore"):
            t, pw, _, _, fold = LoadLine(p, cand, extra).table1()
    except (ValueError, ZeroDivisionError, FloatingPointError):
        return np.full(n_res, 100.0)
    r = np.concatenate([(t - TABLE1_T) / SCALE_T1_K, np.maximum(0.0, pw - MAX_INPUT_POWER_W) / SCALE_POWER_W,
                        FOLD_WEIGHT * np.maximum(0.0, fold * MAX_SLOPE_K_PER_A + 1.0)])
    r = np.where(np.isfinite(r), r, 100.0)
    return r


def fit(base: PlantParams, cand: Candidate, starts: list[dict[str, float]], max_nfev: int) -> dict:
    lo = np.log([cand.bounds[k][0] for k in cand.free])
    hi = np.log([cand.bounds[k][1] for k in cand.free])
    best = None
    for s in starts:
        x0 = np.clip(np.log([s[k] for k in cand.free]), lo + 1e-9, hi - 1e-9)
        res = least_squares(residuals, x0, args=(base, cand), bounds=(lo, hi), diff_step=1e-4, max_nfev=max_nfev,
                            x_scale=1.0)
        if best is None or res.cost < best.cost:
            best = res
    vals = {k: float(math.exp(v)) for k, v in zip(cand.free, best.x, strict=True)}
    p, extra = params_with(base, cand, vals)
    with np.errstate(all="ignore"):
        t, pw, x, tc, fold = LoadLine(p, cand, extra).table1()
    return {"values": vals, "t": t, "err": t - TABLE1_T, "power": pw, "stroke": x, "hot": tc,
            "fold_max": float(np.nanmax(fold)), "cost": float(best.cost), "nfev": best.nfev}


def check_baseline(base: PlantParams) -> None:
    """The vectorised load line against the model's own steady-state functions (shipped physics)."""
    cand = CANDIDATES["baseline"]
    ll = LoadLine(base, cand, {})
    t, pw, _, _, _ = ll.table1()
    for i, ti, pi in zip(TABLE1_I, t, pw, strict=True):
        op = steady_operating_point(base, float(i))
        print(f"  check {i:.2f} A: vectorised {ti:.5f} K {pi:.4f} W, model {op.cold_tip_k:.5f} K "
              f"{op.input_power_w:.4f} W")
    for te in (150.0, 200.0, 280.0):
        print(f"  check I({te:g} K): vectorised {ll.current_for(np.array([te]))[0][0]:.6f} A, model "
              f"{current_for_cold_tip(base, te):.6f} A")


def _b(*pairs: tuple[str, float, float]) -> dict[str, tuple[float, float]]:
    return {k: (lo, hi) for k, lo, hi in pairs}


SHIP = _b(("motor.coil_length_m", 5.0, 2000.0), ("cycle.compressor_bore_m", 0.005, 0.2),
          ("cold_tip.leak_area_m2", 1e-6, 5e-3), ("regenerator.film_conductance_w_per_k", 0.1, 1e4))
SHAPERS = ("motor.coil_length_m", "cycle.compressor_bore_m", "cold_tip.leak_area_m2",
           "regenerator.film_conductance_w_per_k")
LIN3 = SHAPERS[:3]
CANDIDATES: dict[str, Candidate] = {
    "baseline": Candidate("baseline", SHAPERS, SHIP),
    "const_eps": Candidate("const_eps (paper eps 0.98, 3 shapers)", LIN3, SHIP, regen="const"),
    "matrix_cr": Candidate("matrix_cr (C_m replaces hA, eps_cf 0.98)", (*LIN3, "x.matrix_c_j_per_k"),
                           {**SHIP, "x.matrix_c_j_per_k": (1e-4, 100.0)}, regen="matrix_cr",
                           extra0={"matrix_c_j_per_k": 20.0}),
    "matrix_cr_plaus": Candidate("matrix_cr plausible (C_m 2-50 J/K)", (*LIN3, "x.matrix_c_j_per_k"),
                                 {**SHIP, "x.matrix_c_j_per_k": (2.0, 50.0)}, regen="matrix_cr"),
    "matrix_cr_ntu": Candidate("matrix_cr on NTU (hA fixed shipped, C_m replaces bore)",
                               ("motor.coil_length_m", "cold_tip.leak_area_m2", "regenerator.film_conductance_w_per_k",
                                "x.matrix_c_j_per_k"), {**SHIP, "x.matrix_c_j_per_k": (1e-4, 100.0)},
                               regen="matrix_cr_ntu"),
    "film_t": Candidate("film_t (distributed NTU, h ~ k_He(T))", SHAPERS, SHIP, regen="film_t"),
    "radiation": Candidate("radiation leak (eps A replaces A_s)",
                           ("motor.coil_length_m", "cycle.compressor_bore_m", "x.rad_eps_area_m2",
                            "regenerator.film_conductance_w_per_k"), {**SHIP, "x.rad_eps_area_m2": (1e-6, 0.05)},
                           leak="radiation"),
    "cond_kt": Candidate("conduction k(T) leak (G replaces A_s)",
                         ("motor.coil_length_m", "cycle.compressor_bore_m", "x.cond_w_per_k",
                          "regenerator.film_conductance_w_per_k"), {**SHIP, "x.cond_w_per_k": (1e-5, 0.1)},
                         leak="cond_kt"),
    "rad_lin": Candidate("radiation + linear leak, const eps (eps A replaces hA)", (*LIN3, "x.rad_eps_area_m2"),
                         {**SHIP, "x.rad_eps_area_m2": (1e-6, 0.05)}, regen="const", leak="rad_lin"),
    "gap_c": Candidate("compression gap replaces hA (const eps 0.98)", (*LIN3, "cycle.compression_gap_m"),
                       {**SHIP, "cycle.compression_gap_m": (1e-4, 0.05)}, regen="const"),
    "gap_c_ntu": Candidate("compression gap replaces bore (NTU)",
                           ("motor.coil_length_m", "cycle.compression_gap_m", "cold_tip.leak_area_m2",
                            "regenerator.film_conductance_w_per_k"), {**SHIP, "cycle.compression_gap_m": (1e-4, 0.05)}),
    "gap_e_ntu": Candidate("expansion gap replaces bore (NTU)",
                           ("motor.coil_length_m", "cycle.expansion_gap_m", "cold_tip.leak_area_m2",
                            "regenerator.film_conductance_w_per_k"), {**SHIP, "cycle.expansion_gap_m": (1e-4, 0.1)}),
    "spring_k": Candidate("mechanical K replaces bore (NTU; paper 40000)",
                          ("motor.coil_length_m", "motor.spring_n_per_m", "cold_tip.leak_area_m2",
                           "regenerator.film_conductance_w_per_k"), {**SHIP, "motor.spring_n_per_m": (1e3, 2e5)}),
}
CANDIDATES["phase_ntu"] = Candidate("phase angle replaces bore (NTU; textbook 90 deg)",
                                   ("motor.coil_length_m", "cycle.phase_angle_deg", "cold_tip.leak_area_m2",
                                    "regenerator.film_conductance_w_per_k"),
                                   {**SHIP, "cycle.phase_angle_deg": (30.0, 150.0)})
CANDIDATES["phase_const"] = Candidate("phase angle replaces hA (const eps 0.98)", (*LIN3, "cycle.phase_angle_deg"),
                                     {**SHIP, "cycle.phase_angle_deg": (30.0, 150.0)}, regen="const")
_RAD = CANDIDATES["radiation"]
for _key, _fix in (("rad_gape20mm", {"cycle.expansion_gap_m": 0.02}), ("rad_gape10mm", {"cycle.expansion_gap_m": 0.01}),
                   ("rad_phi120", {"cycle.phase_angle_deg": 120.0})):
    CANDIDATES[_key] = Candidate(f"radiation leak, {_key[4:]}", _RAD.free, _RAD.bounds, leak="radiation", fixed=_fix)
for _gap in (0.0005, 0.001, 0.004):
    CANDIDATES[f"ship_gapc{_gap * 1e3:g}mm"] = Candidate(f"shipped shapers, compression gap {_gap * 1e3:g} mm",
                                                          SHAPERS, SHIP, fixed={"cycle.compression_gap_m": _gap})
for _gap in (0.002, 0.01, 0.02):
    CANDIDATES[f"ship_gape{_gap * 1e3:g}mm"] = Candidate(f"shipped shapers, expansion gap {_gap * 1e3:g} mm",
                                                          SHAPERS, SHIP, fixed={"cycle.expansion_gap_m": _gap})
for _k in (0.5, 2.0):
    CANDIDATES[f"ship_kappa{_k:g}"] = Candidate(f"shipped shapers, displacer ratio {_k:g}", SHAPERS, SHIP,
                                                fixed={"cycle.displacer_stroke_ratio": _k})
for _ph in (60.0, 120.0):
    CANDIDATES[f"ship_phi{_ph:g}"] = Candidate(f"shipped shapers, phase {_ph:g} deg", SHAPERS, SHIP,
                                               fixed={"cycle.phase_angle_deg": _ph})

for _g in (0.3, 0.5, 1.0):
    CANDIDATES[f"rad_grej{_g:g}"] = Candidate(f"radiation leak, hot-tip rejection {_g:g} W/K (assumed 2)", _RAD.free,
                                             _RAD.bounds, leak="radiation",
                                             fixed={"hot_tip.rejection_conductance_w_per_k": _g})
CANDIDATES["rad_grej_bore"] = Candidate("radiation leak, hot-tip rejection G replaces bore",
                                        ("motor.coil_length_m", "hot_tip.rejection_conductance_w_per_k",
                                         "x.rad_eps_area_m2", "regenerator.film_conductance_w_per_k"),
                                        {**_RAD.bounds, "hot_tip.rejection_conductance_w_per_k": (0.05, 20.0)},
                                        leak="radiation")
CANDIDATES["rad_grej_ha"] = Candidate("radiation leak, hot-tip rejection G replaces hA",
                                      ("motor.coil_length_m", "cycle.compressor_bore_m", "x.rad_eps_area_m2",
                                       "hot_tip.rejection_conductance_w_per_k"),
                                      {**_RAD.bounds, "hot_tip.rejection_conductance_w_per_k": (0.05, 20.0)},
                                      leak="radiation")

# voltage-limited drive: the amplifier's output voltage clips at +-V_s (current command -> clipped sine voltage,
# fundamental per clipped_fundamental); V_s either assumed (14 V: half bridge on a 28 V bus; 28 V: full bridge) or
# fitted in place of one of the four shapers. Coil inductance assumed 0 unless stated.
_CLIP_B = {**_RAD.bounds, "x.supply_v": (5.0, 60.0)}
for _v in (14.0, 20.0, 28.0):
    CANDIDATES[f"rad_clip{_v:g}v"] = Candidate(f"radiation leak, supply clip {_v:g} V (assumed)", _RAD.free,
                                               _RAD.bounds, leak="radiation", drive="clip",
                                               extra0={"supply_v": _v})
for _drop, _label in (("regenerator.film_conductance_w_per_k", "hA"), ("cycle.compressor_bore_m", "bore"),
                      ("x.rad_eps_area_m2", "epsA")):
    _free = tuple("x.supply_v" if k == _drop else k for k in _RAD.free)
    CANDIDATES[f"rad_clipv_{_label}"] = Candidate(f"radiation leak, supply voltage V_s replaces {_label}", _free,
                                                  _CLIP_B, leak="radiation", drive="clip",
                                                  extra0={"rad_eps_area_m2": 2.15e-3})
_LIN_CLIP = {**SHIP, "x.supply_v": (5.0, 60.0)}
CANDIDATES["lin_clipv_ha"] = Candidate("linear leak, supply voltage V_s replaces hA",
                                       (*LIN3, "x.supply_v"), _LIN_CLIP, drive="clip")

# hard kink (reduced-form finding): the displacer amplitude kappa*X saturating at a limit (an end stop), so that the
# lift grows ~ X^2 below and ~ X above; the limit replaces one shaper. Order 40 ~ hard, 8 soft (diagnostic).
_DL_B = {**_RAD.bounds, "x.displacer_limit_m": (2e-4, 3e-3)}
for _drop, _label in (("regenerator.film_conductance_w_per_k", "hA"), ("cycle.compressor_bore_m", "bore"),
                      ("x.rad_eps_area_m2", "epsA")):
    _free = tuple("x.displacer_limit_m" if k == _drop else k for k in _RAD.free)
    for _n in (40.0, 8.0):
        CANDIDATES[f"rad_dlim{_n:g}_{_label}"] = Candidate(
            f"radiation leak, displacer amplitude limit (order {_n:g}) replaces {_label}", _free, _DL_B,
            leak="radiation", extra0={"rad_eps_area_m2": 2.15e-3, "displacer_limit_order": _n})


def starts_for(base: PlantParams, cand: Candidate) -> list[dict[str, float]]:
    d = base.to_dict()
    s0 = {k: d[k] for k in cand.free if not k.startswith("x.")}
    defaults = {"x.matrix_c_j_per_k": 0.05, "x.rad_eps_area_m2": 2e-3, "x.cond_w_per_k": 2.5e-3, "x.supply_v": 17.0,
                "x.displacer_limit_m": 8.5e-4}
    for k in cand.free:
        if k.startswith("x."):
            s0[k] = defaults[k] if cand.bounds[k][0] <= defaults[k] <= cand.bounds[k][1] else math.sqrt(
                cand.bounds[k][0] * cand.bounds[k][1])
    s1 = dict(s0)
    for k in s1:
        s1[k] *= 1.3 if k != "cycle.compressor_bore_m" else 1.1
    s2 = dict(s0)
    for k in s2:
        s2[k] /= 1.3 if k != "cycle.compressor_bore_m" else 1.1
    return [s0, s1, s2]


# --- reduced-form analysis (what shape of load line the four rows need) ---------------------------------------------
_RF_GRID = np.linspace(80.0, 299.5, 3000)


def _rf_current_sq(name: str, q: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Squared current (A^2) of a reduced load line at tip temperatures ``t``: lift = leak, ambient 300 K.

    ``resonance_linear`` / ``resonance_radiation``: ``I^2 = leak(T) (1 + ((T - T_r)/w)^2) / (a (T - T0))`` (stroke
    per ampere following a resonance crossed at T_r, width w; lift ~ X^2 (T - T0)); q = (a, T0, T_r, w).
    ``kink_linear``: lift ~ I^2 (T - T0) below I_k and ~ I_k I (T - T0) above, leak ``1 + |b| (300 - T)``;
    q = (a, T0, b, I_k). ``kink_radiation``: the same with a radiative leak and no b; q = (a, T0, I_k).
    """
    t_a = 300.0
    if name.startswith("resonance"):
        a, t0, t_r, w = q
        leak = (t_a - t) if name.endswith("linear") else (t_a**4 - t**4) / 1e8
        return leak * (1.0 + ((t - t_r) / w) ** 2) / (a * (t - t0))
    if name == "kink_linear":
        a, t0, b, i_k = q
        nat = (1.0 + abs(b) * (t_a - t)) / (a * (t - t0))  # a leak that grows as the tip cools
    elif name == "kink_radiation":
        a, t0, i_k = q
        nat = (t_a**4 - t**4) / 1e8 / (a * (t - t0))
    else:
        raise KeyError(name)
    i_n = np.sqrt(np.maximum(nat, 0.0))
    return np.where(i_n <= i_k, i_n, i_n**2 / i_k) ** 2


def _rf_table1(name: str, q: np.ndarray) -> tuple[np.ndarray, float] | None:
    """(residuals K at the Table 1 currents on the warm-start branch, largest dI/dT A/K on 0.3-2.5 A) or None."""
    with np.errstate(all="ignore"):
        cur = np.sqrt(np.where(_rf_current_sq(name, q, _RF_GRID) > 0.0, _rf_current_sq(name, q, _RF_GRID), np.nan))
    ok = np.isfinite(cur) & (cur < 50.0)
    temps = []
    for ic in TABLE1_I:
        idx = np.where(ok & (cur >= ic))[0]
        if idx.size == 0 or idx.max() + 1 >= _RF_GRID.size:
            return None
        j = idx.max()
        temps.append(np.interp(ic, [cur[j + 1], cur[j]], [_RF_GRID[j + 1], _RF_GRID[j]]))
    temps = np.array(temps)
    slope = np.gradient(cur, _RF_GRID)
    band = ok & (cur > 0.3) & (cur < 2.5) & (temps[-1] - 30.0 < _RF_GRID)
    with np.errstate(all="ignore"):
        fold = float(np.nanmax(slope[band])) if band.any() else 1.0
    return temps - TABLE1_T, fold


def reduced_forms(n_starts: int = 60, seed: int = 3) -> None:
    """Minimax (p-norm 12 then 40, Nelder-Mead, ``n_starts`` random starts) of the reduced load lines; the fold
    constraint is the calibration's (``-dT/dI`` at most ``MAX_SLOPE_K_PER_A`` on the warm-start branch)."""
    from scipy.optimize import minimize

    boxes = {"resonance_linear": [(0.05, 10.0), (0.0, 135.0), (60.0, 200.0), (5.0, 100.0)],
             "resonance_radiation": [(0.05, 10.0), (0.0, 135.0), (60.0, 200.0), (5.0, 100.0)],
             "kink_linear": [(1e-3, 100.0), (0.0, 135.0), (0.0, 0.05), (1.3, 1.8)],
             "kink_radiation": [(1e-3, 100.0), (0.0, 135.0), (1.3, 1.8)]}
    rng = np.random.default_rng(seed)

    def obj(q: np.ndarray, name: str, norm: float) -> float:
        r = _rf_table1(name, q)
        if r is None:
            return 1e3
        err, fold = r
        return float(np.sum(np.abs(err) ** norm) ** (1.0 / norm)) + 1e3 * max(0.0, fold + 1.0 / MAX_SLOPE_K_PER_A)

    for name, box in boxes.items():
        best = None
        for _ in range(n_starts):
            q0 = np.array([rng.uniform(lo, hi) for lo, hi in box])
            q0[0] = math.exp(rng.uniform(math.log(box[0][0]), math.log(box[0][1])))
            if obj(q0, name, 12.0) > 100.0:
                continue
            res = minimize(obj, q0, args=(name, 12.0), method="Nelder-Mead", options={"maxiter": 1500})
            res = minimize(obj, res.x, args=(name, 40.0), method="Nelder-Mead", options={"maxiter": 1500})
            if best is None or res.fun < best.fun:
                best = res
        if best is None:
            print(f"reduced {name}: no feasible start")
            continue
        err, fold = _rf_table1(name, best.x)
        print(f"reduced {name}: worst {np.max(np.abs(err)):.3f} K  residuals "
              f"{' / '.join(f'{e:+.3f}' for e in err)} K  q {np.array2string(best.x, precision=4)}  "
              f"max dI/dT {fold:+.2e} A/K", flush=True)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="compare the vectorised load line with the model")
    ap.add_argument("--only", nargs="*", default=None, help="candidate keys to run")
    ap.add_argument("--max-nfev", type=int, default=40)
    ap.add_argument("--starts", type=int, default=3)
    ap.add_argument("--max-power", type=float, default=15.0, help="power bound (W), diagnostics")
    ap.add_argument("--max-slope", type=float, default=1000.0, help="steepest -dT/dI (K/A), diagnostics")
    ap.add_argument("--reduced", action="store_true", help="run the reduced-form analysis only (about a minute)")
    args = ap.parse_args(argv)
    globals().update(MAX_INPUT_POWER_W=args.max_power, MAX_SLOPE_K_PER_A=args.max_slope)
    if args.reduced:
        reduced_forms()
        return 0
    base = PlantParams.load()
    if args.check:
        check_baseline(base)
    for key in args.only if args.only is not None else list(CANDIDATES):
        cand = CANDIDATES[key]
        t0 = time.perf_counter()
        r = fit(base, cand, starts_for(base, cand)[: args.starts], args.max_nfev)
        worst = float(np.max(np.abs(r["err"])))
        vals = ", ".join(f"{k.split('.')[-1]}={v:.4g}" for k, v in r["values"].items())
        print(f"{key}: worst {worst:.3f} K  residuals {' / '.join(f'{e:+.3f}' for e in r['err'])} K  power "
              f"{' / '.join(f'{w:.2f}' for w in r['power'])} W  stroke {r['stroke'][0] * 1e3:.3f}-"
              f"{r['stroke'][-1] * 1e3:.3f} mm  fold max dI/dT {r['fold_max']:+.2e} A/K  [{vals}]  "
              f"({time.perf_counter() - t0:.0f} s, nfev {r['nfev']})", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
