"""Cold-tip, hot-tip and sensor-mount energy balances (eqs 3 and 7 with lumped heat capacities).

Cold tip (eq 7, with the cold finger's and detector's effective heat capacity ``C_E`` in place of the helium's
``M_he C_phe``, which is far too small to give the measured time constants):

``C_E dT_E/dt = Q_ab + Q_bl(T_E) - Q_lift``, where ``Q_lift`` is the net refrigeration (gross ideal-cycle
refrigeration minus the regenerator loss) and ``Q_bl`` the base load (``cold_tip.leak_model``):

- ``linear`` (the paper's eq 7): ``Q_bl = h A_s (T_ab - T_E)`` with an effective area ``A_s``;
- ``radiation``: ``Q_bl = sigma (eps A) (T_ab^4 - T_E^4)``, the thermal radiation from the 300 K dewar onto the cold
  finger, cold tip and detector mount in vacuum (``eps A`` = ``cold_tip.radiation_emissivity_area_m2``, the
  effective emissivity times the cold area, calibrated). A cryocooler on test sits in a vacuum dewar, where free
  convection (the paper's ``h``) cannot act and radiation is the dominant parasitic; unlike a conductance it is
  almost independent of the tip temperature at 140-160 K (``dQ/dT_E = -4 sigma eps A T_E^3``, a quarter of
  ``Q_bl / T_E`` there), which is what shapes the load line's knee (docs/plant_model.md).

Hot tip (eq 3, lumped with the motor and the compressor housing): ``C_H dT_C/dt = Q_rej - G_rej (T_C - T_ab)``,
with ``Q_rej`` everything the machine dumps at the warm end (input power plus net lift).

Two-node cold finger (``cold_tip.mount_heat_capacity_j_per_k`` > 0): the expansion-space tip node (``C_E``: the
cold-end heat exchanger, the gas and the cold end of the finger wall, which takes the base load) and the
cold-finger / detector-mount node (``C_M``: the mount mass, the detector and the diode) are linked by a conductance
``G_m`` (the cold-end cap and the mount interface):

``C_E dT_E/dt = G_m (T_M - T_E) + h A_s (T_ab - T_E) - Q_lift``, ``C_M dT_M/dt = Q_ab - G_m (T_M - T_E)``.

In steady state with no detector load the mount is at the tip temperature (Table 1 does not depend on ``G_m``);
a detector load warms the mount by ``Q_ab / G_m``. The pair adds the second thermal lag a real cold finger has
(distributed mass) between the refrigeration and the diode.

Sensor: the diode sits on a mount coupled to the tip: ``tau_m dT_m/dt = T_M - T_m`` (``T_M`` the mount node, or the tip
with a single node; ``tau_m = 0`` means the diode reads it directly).
"""

from __future__ import annotations

import math

__all__ = ["STEFAN_BOLTZMANN_W_PER_M2_K4", "cold_tip_rate_k_s", "hot_tip_rate_k_s", "leak_w", "link_w",
           "mount_node_rate_k_s", "mount_rate_k_s", "radiation_leak_w", "radiation_undriven_k"]

#: Stefan-Boltzmann constant (W m^-2 K^-4, CODATA 2018).
STEFAN_BOLTZMANN_W_PER_M2_K4 = 5.670374419e-8


def leak_w(conductance_w_per_k: float, ambient_k: float, t_e_k: float) -> float:
    """Base load ``Q_bl = h A_s (T_ab - T_E)`` (W)."""
    return conductance_w_per_k * (ambient_k - t_e_k)


def radiation_leak_w(emissivity_area_m2: float, ambient_k: float, t_e_k: float) -> float:
    """Radiative base load ``Q_bl = sigma (eps A) (T_ab^4 - T_E^4)`` (W)."""
    return STEFAN_BOLTZMANN_W_PER_M2_K4 * emissivity_area_m2 * (ambient_k**4 - t_e_k**4)


def radiation_undriven_k(emissivity_area_m2: float, ambient_k: float, load_w: float) -> float:
    """The tip temperature (K) at which the radiative base load balances a detector load with no refrigeration
    (``T_ab`` itself for no load; infinite without radiative coupling)."""
    if emissivity_area_m2 <= 0.0:
        return math.inf if load_w > 0.0 else ambient_k
    return (ambient_k**4 + load_w / (STEFAN_BOLTZMANN_W_PER_M2_K4 * emissivity_area_m2)) ** 0.25


def cold_tip_rate_k_s(heat_capacity_j_per_k: float, load_w: float, leak: float, lift_w: float) -> float:
    """``dT_E/dt`` (K/s) of the cold-tip balance."""
    return (load_w + leak - lift_w) / heat_capacity_j_per_k


def hot_tip_rate_k_s(heat_capacity_j_per_k: float, rejected_w: float, conductance_w_per_k: float,
                     t_c_k: float, ambient_k: float) -> float:
    """``dT_C/dt`` (K/s) of the hot-tip balance."""
    return (rejected_w - conductance_w_per_k * (t_c_k - ambient_k)) / heat_capacity_j_per_k


def link_w(conductance_w_per_k: float, t_mount_k: float, t_e_k: float) -> float:
    """Heat from the mount node into the tip node ``G_m (T_M - T_E)`` (W)."""
    return conductance_w_per_k * (t_mount_k - t_e_k)


def mount_node_rate_k_s(heat_capacity_j_per_k: float, load_w: float, link: float) -> float:
    """``dT_M/dt`` (K/s) of the mount node: detector load in, link to the tip out."""
    return (load_w - link) / heat_capacity_j_per_k


def mount_rate_k_s(time_constant_s: float, t_e_k: float, t_m_k: float) -> float:
    """``dT_m/dt`` (K/s) of the sensor mount (first-order lag)."""
    return (t_e_k - t_m_k) / time_constant_s
