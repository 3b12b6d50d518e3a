"""Ideal (isothermal) Stirling cycle, eqs 2-10, for sinusoidal piston motion.

Three gas spaces hold a fixed charge ``n``: the compression space (volume ``V_c0 + A_c x``, at ``T_C``), the
regenerator void (``V_r``, at the log-mean of ``T_C`` and ``T_E``) and the expansion space (``V_e0 + A_e x_e``, at
``T_E``). The ideal gas law (eq 2) gives the common pressure ``P = n R / S`` with ``S = sum(V_i / T_i)``. The
expander (a free displacer driven by the pressure wave) moves with ``x_e = kappa X sin(w t + phi)``, leading the
compression piston by ``phi``.

To first order in the strokes (the swept volumes are a few % of the dead volume) the cycle integrals are closed
form:

- compression work per cycle (eq 2, isothermal so equal to the heat rejected at ``T_C``, eq 3):
  ``W_c = pi P_m A_c A_e kappa X^2 sin(phi) / (T_E S)``
- refrigeration per cycle (process 3-4, eq 7): ``Q_e = pi P_m A_c A_e kappa X^2 sin(phi) / (T_C S)``,
  so ``Q_e / W_c = T_E / T_C`` (Carnot for the reversible cycle)
- gas force on the compression piston ``-A dP`` of eq 1: a spring
  ``K_gas = P_m A_c^2 / (T_C S) + P_m A_c A_e kappa cos(phi) / (T_E S)`` and a damping
  ``D_gas = P_m A_c A_e kappa sin(phi) / (T_E S w)`` (``pi D_gas w X^2 = W_c``).

``K_gas`` is the gas spring that softens as the tip cools (``S`` grows), which detunes the 50 Hz drive (eq 1).
:func:`pv_loop` evaluates the exact (not linearised) isothermal pressure along one cycle for plots (Fig. 2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .params import PlantParams
from .regenerator import log_mean_k

__all__ = ["GasCoefficients", "Geometry", "gas_coefficients", "geometry", "pv_loop", "volume_sum"]


@dataclass(frozen=True)
class Geometry:
    """Derived constants: areas (m^2), mean volumes (m^3), charge ``n R`` (J/K), drive ``omega`` (rad/s)."""

    area_c_m2: float
    area_e_m2: float
    v_c0_m3: float
    v_r_m3: float
    v_e0_m3: float
    n_r_j_per_k: float
    n_mol: float
    omega_rad_s: float
    kappa: float
    sin_phi: float
    cos_phi: float
    phi_rad: float


def geometry(p: PlantParams) -> Geometry:
    """The derived geometry and gas charge of ``p``."""
    a_c = math.pi * p.cycle__compressor_bore_m**2 / 4.0
    a_e = math.pi * p.cycle__expander_diameter_m**2 / 4.0
    v_c0 = a_c * p.cycle__compression_gap_m
    v_r = p.regenerator__porosity * a_e * p.cycle__expander_length_m
    v_e0 = a_e * p.cycle__expansion_gap_m
    n_r = p.cycle__charge_pressure_pa * (v_c0 + v_r + v_e0) / p.cycle__charge_temperature_k
    phi = math.radians(p.cycle__phase_angle_deg)
    return Geometry(a_c, a_e, v_c0, v_r, v_e0, n_r, n_r / p.cycle__gas_constant_j_per_mol_k,
                    2.0 * math.pi * p.drive__frequency_hz, p.cycle__displacer_stroke_ratio, math.sin(phi),
                    math.cos(phi), phi)


def volume_sum(g: Geometry, t_c_k: float, t_e_k: float) -> float:
    """``S = V_c0/T_C + V_r/T_r + V_e0/T_E`` (m^3/K); the mean pressure is ``n R / S``."""
    return g.v_c0_m3 / t_c_k + g.v_r_m3 / log_mean_k(t_c_k, t_e_k) + g.v_e0_m3 / t_e_k


@dataclass(frozen=True)
class GasCoefficients:
    """Per-unit-stroke cycle coefficients at given ``T_C``, ``T_E``.

    ``mean_pressure_pa``; ``gas_spring_n_per_m`` and ``gas_damping_n_s_per_m`` (eq 1's ``-A dP``);
    ``work_j_per_m2`` and ``lift_j_per_m2`` (``W_c`` and ``Q_e`` per cycle divided by ``X^2``);
    ``pressure_amp_pa_per_m`` (first-harmonic pressure amplitude per metre of stroke);
    ``shuttle_mol_per_m`` (moles swept through the regenerator per cycle per metre of stroke).
    """

    mean_pressure_pa: float
    gas_spring_n_per_m: float
    gas_damping_n_s_per_m: float
    work_j_per_m2: float
    lift_j_per_m2: float
    pressure_amp_pa_per_m: float
    shuttle_mol_per_m: float


def gas_coefficients(g: Geometry, t_c_k: float, t_e_k: float) -> GasCoefficients:
    """The linearised cycle coefficients (see the module docstring) at ``t_c_k``, ``t_e_k``."""
    s = volume_sum(g, t_c_k, t_e_k)
    p_m = g.n_r_j_per_k / s
    cross = p_m * g.area_c_m2 * g.area_e_m2 * g.kappa / s
    k_gas = p_m * g.area_c_m2**2 / (t_c_k * s) + cross * g.cos_phi / t_e_k
    d_gas = cross * g.sin_phi / (t_e_k * g.omega_rad_s)
    work = math.pi * cross * g.sin_phi / t_e_k
    lift = math.pi * cross * g.sin_phi / t_c_k
    a = g.area_c_m2 / t_c_k + g.area_e_m2 * g.kappa * g.cos_phi / t_e_k
    b = g.area_e_m2 * g.kappa * g.sin_phi / t_e_k
    p_amp = p_m / s * math.hypot(a, b)
    shuttle = 2.0 * g.area_e_m2 * g.kappa * p_m / (g.n_r_j_per_k / g.n_mol * t_e_k)
    return GasCoefficients(p_m, k_gas, d_gas, work, lift, p_amp, shuttle)


def pv_loop(g: Geometry, stroke_m: float, t_c_k: float, t_e_k: float, n_points: int = 200
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """One cycle of the exact isothermal model: total volume (m^3), pressure (Pa), ``V_c`` and ``V_e`` (m^3).

    Phase runs over ``[0, 2 pi)`` in ``n_points`` samples; the loop is closed by the caller if needed.
    """
    theta = np.linspace(0.0, 2.0 * np.pi, int(n_points), endpoint=False)
    v_c = g.v_c0_m3 + g.area_c_m2 * stroke_m * np.sin(theta)
    v_e = g.v_e0_m3 + g.area_e_m2 * g.kappa * stroke_m * np.sin(theta + g.phi_rad)
    t_r = log_mean_k(t_c_k, t_e_k)
    pressure = g.n_r_j_per_k / (v_c / t_c_k + g.v_r_m3 / t_r + v_e / t_e_k)
    return v_c + g.v_r_m3 + v_e, pressure, v_c, v_e
