"""Regenerator exchange per cycle, eqs 4-6 and 8-10.

In process 2-3 the gas shuttled from the compression to the expansion space (``n`` mol, molar heat capacity
``c_p``) is cooled from ``T_C`` towards ``T_E`` and stores ``Q_c = eps * n c_p (T_C - T_E)`` in the matrix (eqs 4, 6
with the effectiveness applied), warming the matrix from ``T_R2`` to ``T_R1`` (eq 5: ``Q_c = M_r C_pr (T_R1 -
T_R2)``). In process 4-1 the matrix gives the same heat back (eqs 8-10: ``Q'_c = Q_c``), so over a cycle the matrix
is balanced. The fraction ``1 - eps`` that the matrix does not take is carried to the cold end as an enthalpy
flux: ``Q_loss = (1 - eps) n c_p (T_C - T_E)`` per cycle, a loss of refrigeration.

Effectiveness from the matrix-gas heat transfer (``regenerator.effectiveness_model: ntu``): a fixed effectiveness
is only right at one operating point. The matrix-gas film conductance ``hA`` (W/K) is a property of the matrix; the
number of transfer units of a blow is ``NTU = hA / (2 f n c_p)`` (the ``n`` moles pass in half a period), and the
balanced counterflow relation gives ``eps = NTU / (1 + NTU)``, i.e. ``1 - eps = 1 / (1 + NTU)``. The shuttled charge
``n`` grows with the stroke and with the cold gas's density (``~ 1/T_E``), so the ineffectiveness — and with it the
loss ``(1 - eps) n c_p (T_C - T_E)`` — grows as the tip cools: the loss rises faster than linearly with the
temperature span. ``constant`` keeps the paper's fixed ``eps``.

The paper writes eq 6 with the full ``M_he C_phe (T_C - T_E)``; we apply ``eps`` as eq 4 does (the paper's eqs 4
and 6 are only consistent for ``eps = 1``). The matrix mean temperature is the logarithmic mean of the two ends
(linear gradient of ``1/T`` is not assumed; a linear temperature profile gives the log mean for the gas density).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["RegeneratorExchange", "exchange", "ineffectiveness", "log_mean_k"]


@dataclass(frozen=True)
class RegeneratorExchange:
    """Heats per cycle (J) and matrix temperatures (K) of one regenerator pass pair."""

    stored_j: float
    released_j: float
    loss_j: float
    matrix_hot_k: float
    matrix_cold_k: float


def log_mean_k(t_hot_k: float, t_cold_k: float) -> float:
    """Logarithmic mean temperature ``(T_h - T_c) / ln(T_h / T_c)`` (the mean of 1/T along a linear profile)."""
    if abs(t_hot_k - t_cold_k) < 1e-9 * t_hot_k:
        return 0.5 * (t_hot_k + t_cold_k)
    return (t_hot_k - t_cold_k) / math.log(t_hot_k / t_cold_k)


def ineffectiveness(film_conductance_w_per_k: float, frequency_hz: float, cp_j_per_mol_k: float,
                    shuttle_mol: float) -> float:
    """``1 - eps = 1 / (1 + NTU)`` with ``NTU = hA / (2 f n c_p)`` (dimensionless, in (0, 1]); 0 for no flow."""
    if shuttle_mol <= 0.0:
        return 0.0
    return shuttle_mol / (shuttle_mol + film_conductance_w_per_k / (2.0 * frequency_hz * cp_j_per_mol_k))


def exchange(
    effectiveness: float, shuttle_mol: float, cp_j_per_mol_k: float, t_c_k: float, t_e_k: float,
    matrix_heat_capacity_j_per_k: float,
) -> RegeneratorExchange:
    """One cycle's regenerator exchange for ``shuttle_mol`` moles moved between spaces at ``t_c_k`` and ``t_e_k``."""
    gas = shuttle_mol * cp_j_per_mol_k * (t_c_k - t_e_k)
    stored = effectiveness * gas
    swing = stored / matrix_heat_capacity_j_per_k
    mean = log_mean_k(t_c_k, t_e_k)
    return RegeneratorExchange(stored, stored, (1.0 - effectiveness) * gas, mean + 0.5 * swing, mean - 0.5 * swing)
