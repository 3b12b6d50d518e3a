"""The cryocooler plant: a per-cycle 50 Hz model (:meth:`Plant.advance_cycles`) and a fast path for long runs
(:meth:`Plant.advance`) integrating the same slow states.

Slow states: cold tip ``T_E``, hot tip ``T_C``, diode mount ``T_m``. Fast (per-cycle) quantities follow from them
and the coil current through eq 1 (:mod:`.motor`) and the cycle (:mod:`.cycle`, :mod:`.regenerator`):
:func:`operating_point`.

- Per-cycle model: one explicit update per drive cycle (``dt = 1/f``), as the paper's S-function, recording stroke,
  pressure swing, swept volume, cycle work, rejected heat, tip temperatures and input power for every cycle.
- Fast path: exponential time differencing (ETDRK4, :func:`integrate`) on the same right-hand side: the constant
  linear part (tip-mount link, diode lag, hot-tip rejection: :func:`linear_matrix`) exactly, the nonlinear rest to
  fourth order, in sub-steps of at most ``simulation.max_step_s`` (:func:`max_substep_s`), whatever the stiffness of
  the linear modes; the same result for any ``dt_s`` from 1 ms to minutes (the step only splits, never grows).
  Checked against the per-cycle model and ``solve_ivp`` in the tests.
- Scalar kernel (:class:`_Kernel`): :func:`rates`, :func:`operating_point` and :meth:`Plant.telemetry` run the
  formulas of :mod:`.cycle`, :mod:`.motor`, :mod:`.regenerator` and :mod:`.coldtip` inlined on plain floats, with the
  parameter-only sub-expressions hoisted, operation for operation (bit-identical to ``_rates_reference`` and
  ``_operating_point_reference``, which compose the module functions and are what the tests compare against).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass, fields

import numpy as np

from ..errors import RangeError
from . import coldtip, cycle, motor, regenerator
from .params import PlantParams

__all__ = ["CycleHistory", "OperatingPoint", "Plant", "applied_current_a", "base_load_w", "check_inputs",
           "cooldown_solve_ivp", "expm", "integrate", "linear_matrix", "max_substep_s", "operating_point",
           "phi_functions", "undriven_tip_k"]

_MIN_K = 1.0
#: How many (linear part, step size) pairs of fast-path matrix functions are kept (:func:`_etd_coefficients`).
_PHI_CACHE_SIZE = 64
#: :func:`expm` halves ``A`` until its 1-norm is at most this, then sums at most this many Taylor terms (the terms of a
#: norm-0.5 matrix fall below rounding after ~18).
_EXPM_SCALED_NORM = 0.5
_EXPM_MAX_TERMS = 30


@dataclass(frozen=True)
class OperatingPoint:
    """Everything the cycle gives at one (current, T_E, T_C): SI units, powers as cycle means (W)."""

    current_a: float
    load_w: float
    cold_tip_k: float
    hot_tip_k: float
    stroke_m: float
    phase_rad: float
    gas_spring_n_per_m: float
    gas_damping_n_s_per_m: float
    mean_pressure_pa: float
    pressure_swing_pa: float
    swept_volume_m3: float
    cycle_work_j: float
    net_cycle_work_j: float
    gross_lift_w: float
    regen_loss_w: float
    lift_w: float
    leak_w: float
    input_power_w: float
    copper_loss_w: float
    rejected_heat_w: float
    regen_matrix_hot_k: float
    regen_matrix_cold_k: float

    @property
    def cold_balance_w(self) -> float:
        """Net heat into the cold tip (W): load + leak - lift (zero in steady state)."""
        return self.load_w + self.leak_w - self.lift_w


def base_load_w(p: PlantParams, t_e_k: float) -> float:
    """The base load ``Q_bl`` (W) on the tip at ``t_e_k``: ``cold_tip.leak_model`` linear (``h A_s (T_ab - T_E)``,
    the paper's eq 7) or radiation (``sigma eps A (T_ab^4 - T_E^4)``); see :mod:`.coldtip`."""
    if p.cold_tip__leak_model == "radiation":
        return coldtip.radiation_leak_w(p.cold_tip__radiation_emissivity_area_m2, p.cold_tip__ambient_k, t_e_k)
    return coldtip.leak_w(p.cold_tip__h_w_per_m2_k * p.cold_tip__leak_area_m2, p.cold_tip__ambient_k, t_e_k)


def undriven_tip_k(p: PlantParams, load_w: float) -> float:
    """The tip temperature (K) with no refrigeration: where the base load balances ``load_w`` (ambient for none)."""
    t_a = p.cold_tip__ambient_k
    if p.cold_tip__leak_model == "radiation":
        return coldtip.radiation_undriven_k(p.cold_tip__radiation_emissivity_area_m2, t_a, load_w)
    conductance = p.cold_tip__h_w_per_m2_k * p.cold_tip__leak_area_m2
    if conductance <= 0.0:
        return math.inf if load_w > 0.0 else t_a
    return t_a + load_w / conductance


def regen_ineffectiveness(p: PlantParams, shuttle_mol: float) -> float:
    """``1 - eps`` for one cycle's shuttled charge (mol): fixed, or from the NTU (:mod:`.regenerator`)."""
    if p.regenerator__effectiveness_model == "ntu":
        return regenerator.ineffectiveness(p.regenerator__film_conductance_w_per_k, p.drive__frequency_hz,
                                           p.cycle__gas_cp_j_per_mol_k, shuttle_mol)
    return 1.0 - p.regenerator__effectiveness


def _core(p: PlantParams, g: cycle.Geometry, current_a: float, t_e: float, t_c: float
          ) -> tuple[float, float, float, float, float, float, cycle.GasCoefficients, motor.MotorResponse]:
    """(stroke, input power, net lift, gross lift, regen loss, rejected, coefficients, motor) at one state."""
    gc = cycle.gas_coefficients(g, t_c, t_e)
    mr = motor.stroke_response(current_a, g.omega_rad_s, p.motor__moving_mass_kg, p.motor__damping_n_s_per_m,
                               p.motor__spring_n_per_m, p.motor__coil_length_m * p.motor__flux_density_t,
                               gc.gas_spring_n_per_m, gc.gas_damping_n_s_per_m)
    x = mr.stroke_m
    f = p.drive__frequency_hz
    p_in = motor.electrical_power_w(current_a, p.motor__coil_resistance_ohm, x, g.omega_rad_s,
                                    p.motor__damping_n_s_per_m + gc.gas_damping_n_s_per_m)
    gross = f * gc.lift_j_per_m2 * x * x
    n = gc.shuttle_mol_per_m * x
    loss = f * regen_ineffectiveness(p, n) * n * p.cycle__gas_cp_j_per_mol_k * (t_c - t_e)
    lift = gross - loss
    return x, p_in, lift, gross, loss, p_in + lift, gc, mr


def applied_current_a(p: PlantParams, g: cycle.Geometry, current_a: float, t_e_k: float, t_c_k: float) -> float:
    """The drive's over-stroke protection: the coil current (A) applied for a command of ``current_a`` at tip
    temperatures ``t_e_k``, ``t_c_k`` (K). The stroke is proportional to the current at a given state (eq 1), so a
    command whose stroke would exceed ``drive.max_stroke_m`` is scaled down to give exactly that stroke."""
    return _kernel(p, g).applied_current_a(current_a, t_e_k, t_c_k)


def _driven_core(p: PlantParams, g: cycle.Geometry, current_a: float, t_e: float, t_c: float
                 ) -> tuple[float, tuple[float, float, float, float, float, float, cycle.GasCoefficients,
                                        motor.MotorResponse]]:
    """(applied current, :func:`_core` at it): the over-stroke protection, one :func:`_core` when it does not bind."""
    core = _core(p, g, current_a, t_e, t_c)
    limit = p.drive__max_stroke_m
    if core[0] <= limit:
        return current_a, core
    applied = current_a * limit / core[0]
    return applied, _core(p, g, applied, t_e, t_c)


def operating_point(p: PlantParams, current_a: float, load_w: float, t_e_k: float, t_c_k: float,
                    g: cycle.Geometry | None = None) -> OperatingPoint:
    """The full :class:`OperatingPoint` at the given current (A), load (W) and tip temperatures (K)."""
    k = _Kernel(p, cycle.geometry(p)) if g is None else _kernel(p, g)
    return OperatingPoint(*k.point(current_a, load_w, t_e_k, t_c_k))


def _operating_point_reference(p: PlantParams, current_a: float, load_w: float, t_e_k: float, t_c_k: float,
                               g: cycle.Geometry | None = None) -> OperatingPoint:
    """:func:`operating_point` composed from the model modules (the readable form :class:`_Kernel` inlines)."""
    g = cycle.geometry(p) if g is None else g
    x, p_in, lift, gross, loss, rej, gc, mr = _core(p, g, current_a, t_e_k, t_c_k)
    n = gc.shuttle_mol_per_m * x
    rx = regenerator.exchange(1.0 - regen_ineffectiveness(p, n), n, p.cycle__gas_cp_j_per_mol_k,
                              t_c_k, t_e_k, p.regenerator__matrix_heat_capacity_j_per_k)
    return OperatingPoint(
        current_a=current_a, load_w=load_w, cold_tip_k=t_e_k, hot_tip_k=t_c_k, stroke_m=x, phase_rad=mr.phase_rad,
        gas_spring_n_per_m=gc.gas_spring_n_per_m, gas_damping_n_s_per_m=gc.gas_damping_n_s_per_m,
        mean_pressure_pa=gc.mean_pressure_pa, pressure_swing_pa=2.0 * gc.pressure_amp_pa_per_m * x,
        swept_volume_m3=2.0 * g.area_c_m2 * x, cycle_work_j=gc.work_j_per_m2 * x * x,
        net_cycle_work_j=(gc.work_j_per_m2 - gc.lift_j_per_m2) * x * x, gross_lift_w=gross, regen_loss_w=loss,
        lift_w=lift, leak_w=base_load_w(p, t_e_k), input_power_w=p_in,
        copper_loss_w=0.5 * current_a**2 * p.motor__coil_resistance_ohm, rejected_heat_w=rej,
        regen_matrix_hot_k=rx.matrix_hot_k, regen_matrix_cold_k=rx.matrix_cold_k,
    )


def check_inputs(p: PlantParams, current_a: float, load_w: float, dt_s: float | None = None) -> None:
    """Raise :class:`RangeError` naming the quantity if an input is non-finite or out of range."""
    if (type(current_a) is float and 0.0 <= current_a <= p.drive__max_current_a and current_a - current_a == 0.0
            and type(load_w) is float and 0.0 <= load_w <= p.drive__max_load_w and load_w - load_w == 0.0
            and (dt_s is None or (type(dt_s) is float and 0.0 <= dt_s <= p.simulation__max_dt_s
                                  and dt_s - dt_s == 0.0))):
        return  # the common case: finite floats in range (the checks below in full otherwise)
    checks = [("current_a", current_a, 0.0, p.drive__max_current_a, "A"),
              ("load_w", load_w, 0.0, p.drive__max_load_w, "W")]
    if dt_s is not None:
        checks.append(("dt_s", dt_s, 0.0, p.simulation__max_dt_s, "s"))
    for name, value, lo, hi, unit in checks:
        if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
            raise RangeError(f"{name}: expected a number, got {value!r}")
        if not math.isfinite(value) or value < lo or value > hi:
            raise RangeError(f"{name}: {value!r} is outside [{lo:g}, {hi:g}] {unit}")


State = tuple[float, float, float, float]
"""Slow states ``(T_E, T_C, T_s, T_M)`` (K): expansion-space tip, hot tip, diode reading, cold-finger mount."""


def _two_node(p: PlantParams) -> bool:
    return p.cold_tip__mount_heat_capacity_j_per_k > 0.0


def rates(p: PlantParams, g: cycle.Geometry, state: State, current_a: float, load_w: float
          ) -> tuple[float, float, float, float]:
    """``(dT_E/dt, dT_C/dt, dT_s/dt, dT_M/dt)`` (K/s) for state ``(T_E, T_C, T_s, T_M)``.

    Two-node cold finger (``cold_tip.mount_heat_capacity_j_per_k`` > 0): the detector load enters the mount node,
    which exchanges ``G_m (T_M - T_E)`` with the tip node; the base load and the refrigeration act on the tip node;
    the diode lags the mount. With a zero mount capacity the mount is the tip (single node, load on the tip).
    """
    return _kernel(p, g).rates(state, current_a, load_w)


def _rates_reference(p: PlantParams, g: cycle.Geometry, state: State, current_a: float, load_w: float
                     ) -> tuple[float, float, float, float]:
    """:func:`rates` composed from the model modules (:func:`_driven_core`, :mod:`.coldtip`): the readable form that
    :class:`_Kernel` inlines; kept for the tests, which require the two to agree bit for bit."""
    t_e, t_c, t_s, t_m = state
    t_e = max(t_e, _MIN_K)
    _, (_, _, lift, _, _, rej, _, _) = _driven_core(p, g, current_a, t_e, t_c)  # with the over-stroke protection
    leak = base_load_w(p, t_e)
    if _two_node(p):
        link = coldtip.link_w(p.cold_tip__mount_conductance_w_per_k, t_m, t_e)
        d_e = coldtip.cold_tip_rate_k_s(p.cold_tip__heat_capacity_j_per_k, link, leak, lift)
        d_m = coldtip.mount_node_rate_k_s(p.cold_tip__mount_heat_capacity_j_per_k, load_w, link)
    else:
        d_e = coldtip.cold_tip_rate_k_s(p.cold_tip__heat_capacity_j_per_k, load_w, leak, lift)
        d_m = d_e
    d_c = coldtip.hot_tip_rate_k_s(p.hot_tip__heat_capacity_j_per_k, rej, p.hot_tip__rejection_conductance_w_per_k,
                                   t_c, p.cold_tip__ambient_k)
    tau = p.sensor__mount_time_constant_s
    d_s = coldtip.mount_rate_k_s(tau, t_m, t_s) if tau > 0 else d_m
    return d_e, d_c, d_s, d_m


class _Kernel:
    """Scalar fast path of :func:`rates` and :func:`operating_point` for one ``(p, g)``.

    The per-call work of :func:`_core` (:func:`.cycle.gas_coefficients`, :func:`.motor.stroke_response`,
    :func:`regen_ineffectiveness`, :func:`base_load_w`, :mod:`.coldtip`) inlined on plain floats, with the
    sub-expressions that depend only on the parameters computed once here, *as the same floating-point operations in
    the same order*: the results are bit-identical to the composed functions (checked in
    ``test/test_model_fastpath_scalar.py``). No dataclasses are built per call. Change the physics in the model
    modules and here together.
    """

    def __init__(self, p: PlantParams, g: cycle.Geometry) -> None:
        self.p, self.g = p, g
        self.linear_key = _linear_key(p)
        self.max_step_s = max_substep_s(p)
        self.rates, self.applied_current_a, self.point = self._make(p, g)

    def __reduce__(self) -> tuple[type[_Kernel], tuple[PlantParams, cycle.Geometry]]:
        return _Kernel, (self.p, self.g)  # closures do not pickle: rebuild from the parameters

    @staticmethod
    def _make(p: PlantParams, g: cycle.Geometry) -> tuple[Callable[..., tuple[float, float, float, float]],
                                                       Callable[..., float], Callable[..., tuple[float, ...]]]:
        """``(rates, applied_current_a, point)``: :func:`rates` without ``p, g``; the applied current of
        :func:`applied_current_a`; the :class:`OperatingPoint` fields of :func:`operating_point`, in field order."""
        log, hypot, pi, min_k = math.log, math.hypot, math.pi, _MIN_K
        v_c0, v_r, v_e0, n_r = g.v_c0_m3, g.v_r_m3, g.v_e0_m3, g.n_r_j_per_k
        a_c, a_e, kappa, omega = g.area_c_m2, g.area_e_m2, g.kappa, g.omega_rad_s
        cos_phi, sin_phi = g.cos_phi, g.sin_phi
        a_c2 = g.area_c_m2**2
        shuttle_num = 2.0 * g.area_e_m2 * g.kappa
        n_r_per_mol = g.n_r_j_per_k / g.n_mol
        spring, damping = p.motor__spring_n_per_m, p.motor__damping_n_s_per_m
        m_w2 = p.motor__moving_mass_kg * g.omega_rad_s**2
        force_constant = p.motor__coil_length_m * p.motor__flux_density_t
        limit, resistance, f, cp = p.drive__max_stroke_m, p.motor__coil_resistance_ohm, p.drive__frequency_hz, \
            p.cycle__gas_cp_j_per_mol_k
        ntu = p.regenerator__effectiveness_model == "ntu"
        ntu_flow = p.regenerator__film_conductance_w_per_k / (2.0 * p.drive__frequency_hz * p.cycle__gas_cp_j_per_mol_k)
        fixed_ineff = 1.0 - p.regenerator__effectiveness
        radiation = p.cold_tip__leak_model == "radiation"
        t_a = p.cold_tip__ambient_k
        sigma_ea = coldtip.STEFAN_BOLTZMANN_W_PER_M2_K4 * p.cold_tip__radiation_emissivity_area_m2
        t_a4 = p.cold_tip__ambient_k**4
        conductance = p.cold_tip__h_w_per_m2_k * p.cold_tip__leak_area_m2
        two_node = _two_node(p)
        g_m, c_e, c_m = p.cold_tip__mount_conductance_w_per_k, p.cold_tip__heat_capacity_j_per_k, \
            p.cold_tip__mount_heat_capacity_j_per_k
        c_h, g_rej = p.hot_tip__heat_capacity_j_per_k, p.hot_tip__rejection_conductance_w_per_k
        tau = p.sensor__mount_time_constant_s
        lagged = tau > 0

        def rates(state: State, current_a: float, load_w: float) -> tuple[float, float, float, float]:
            t_e, t_c, t_s, t_m = state
            t_e = max(t_e, min_k)
            # cycle.gas_coefficients (with regenerator.log_mean_k)
            t_r = 0.5 * (t_c + t_e) if abs(t_c - t_e) < 1e-9 * t_c else (t_c - t_e) / log(t_c / t_e)
            s = v_c0 / t_c + v_r / t_r + v_e0 / t_e
            p_m = n_r / s
            cross = p_m * a_c * a_e * kappa / s
            k_gas = p_m * a_c2 / (t_c * s) + cross * cos_phi / t_e
            d_gas = cross * sin_phi / (t_e * omega)
            lift_coef = pi * cross * sin_phi / t_c
            shuttle = shuttle_num * p_m / (n_r_per_mol * t_e)
            # motor.stroke_response with the over-stroke protection (_driven_core)
            imag = (damping + d_gas) * omega
            hyp = hypot(spring + k_gas - m_w2, imag)
            x = force_constant * current_a / hyp
            if not x <= limit:
                current_a = current_a * limit / x
                x = force_constant * current_a / hyp
            # _core: input power, lift, regenerator loss
            p_in = 0.5 * current_a**2 * resistance + 0.5 * (damping + d_gas) * (omega * x) ** 2
            gross = f * lift_coef * x * x
            n = shuttle * x
            ineff = (0.0 if n <= 0.0 else n / (n + ntu_flow)) if ntu else fixed_ineff
            lift = gross - f * ineff * n * cp * (t_c - t_e)
            rej = p_in + lift
            # base_load_w and the coldtip balances
            leak = sigma_ea * (t_a4 - t_e**4) if radiation else conductance * (t_a - t_e)
            if two_node:
                link = g_m * (t_m - t_e)
                d_e = (link + leak - lift) / c_e
                d_m = (load_w - link) / c_m
            else:
                d_e = (load_w + leak - lift) / c_e
                d_m = d_e
            d_c = (rej - g_rej * (t_c - t_a)) / c_h
            d_s = (t_m - t_s) / tau if lagged else d_m
            return d_e, d_c, d_s, d_m

        def gas(t_c: float, t_e: float) -> tuple[float, float, float, float, float, float]:
            """(log-mean T_r, S, p_m, cross, K_gas, D_gas) as in :func:`.cycle.gas_coefficients`."""
            t_r = 0.5 * (t_c + t_e) if abs(t_c - t_e) < 1e-9 * t_c else (t_c - t_e) / log(t_c / t_e)
            s = v_c0 / t_c + v_r / t_r + v_e0 / t_e
            p_m = n_r / s
            cross = p_m * a_c * a_e * kappa / s
            return t_r, s, p_m, cross, p_m * a_c2 / (t_c * s) + cross * cos_phi / t_e, cross * sin_phi / (t_e * omega)

        def applied_current_a(current_a: float, t_e: float, t_c: float) -> float:
            _, _, _, _, k_gas, d_gas = gas(t_c, t_e)
            x = force_constant * current_a / hypot(spring + k_gas - m_w2, (damping + d_gas) * omega)
            return current_a if x <= limit else current_a * limit / x

        a_e_kappa_cos, a_e_kappa_sin = g.area_e_m2 * g.kappa * g.cos_phi, g.area_e_m2 * g.kappa * g.sin_phi
        two_a_c = 2.0 * g.area_c_m2
        c_mat = p.regenerator__matrix_heat_capacity_j_per_k

        def point(current_a: float, load_w: float, t_e: float, t_c: float) -> tuple[float, ...]:
            t_r, s, p_m, cross, k_gas, d_gas = gas(t_c, t_e)
            work_coef = pi * cross * sin_phi / t_e
            lift_coef = pi * cross * sin_phi / t_c
            p_amp = p_m / s * hypot(a_c / t_c + a_e_kappa_cos / t_e, a_e_kappa_sin / t_e)
            shuttle = shuttle_num * p_m / (n_r_per_mol * t_e)
            real = spring + k_gas - m_w2
            imag = (damping + d_gas) * omega
            x = force_constant * current_a / hypot(real, imag)
            p_in = 0.5 * current_a**2 * resistance + 0.5 * (damping + d_gas) * (omega * x) ** 2
            gross = f * lift_coef * x * x
            n = shuttle * x
            ineff = (0.0 if n <= 0.0 else n / (n + ntu_flow)) if ntu else fixed_ineff
            loss = f * ineff * n * cp * (t_c - t_e)
            lift = gross - loss
            swing = (1.0 - ineff) * (n * cp * (t_c - t_e)) / c_mat  # regenerator.exchange
            leak = sigma_ea * (t_a4 - t_e**4) if radiation else conductance * (t_a - t_e)
            return (current_a, load_w, t_e, t_c, x, math.atan2(imag, real), k_gas, d_gas, p_m, 2.0 * p_amp * x,
                    two_a_c * x, work_coef * x * x, (work_coef - lift_coef) * x * x, gross, loss, lift, leak, p_in,
                    0.5 * current_a**2 * resistance, p_in + lift, t_r + 0.5 * swing, t_r - 0.5 * swing)

        return rates, applied_current_a, point


#: Fast-path kernels of recently used ``(params, geometry)`` pairs, by identity (:func:`_kernel`).
_KERNELS: dict[tuple[int, int], _Kernel] = {}
_KERNEL_CACHE_SIZE = 32


def _kernel(p: PlantParams, g: cycle.Geometry) -> _Kernel:
    """The :class:`_Kernel` of ``(p, g)`` (both frozen), cached by identity; the entry keeps both alive, so an id in
    the cache cannot be reused by another object while it is there."""
    key = (id(p), id(g))
    k = _KERNELS.get(key)
    if k is not None and k.p is p and k.g is g:
        return k
    k = _Kernel(p, g)
    if len(_KERNELS) >= _KERNEL_CACHE_SIZE:
        _KERNELS.clear()  # simple and thread-safe; a kernel is cheap to rebuild
    _KERNELS[key] = k
    return k


@dataclass(frozen=True)
class CycleHistory:
    """Per-cycle record from :meth:`Plant.advance_cycles` (arrays, one entry per 50 Hz cycle, end of cycle)."""

    time_s: np.ndarray
    cold_tip_k: np.ndarray
    hot_tip_k: np.ndarray
    sensor_mount_k: np.ndarray
    stroke_m: np.ndarray
    pressure_swing_pa: np.ndarray
    swept_volume_m3: np.ndarray
    cycle_work_j: np.ndarray
    rejected_heat_w: np.ndarray
    input_power_w: np.ndarray
    lift_w: np.ndarray


_OP_FIELDS = tuple(f.name for f in fields(OperatingPoint))
#: ``(telemetry key, index in the OperatingPoint fields)`` of :meth:`Plant.telemetry`, in its key order.
_TELEMETRY_FIELDS = tuple((name, _OP_FIELDS.index(name)) for name in (
    "cold_tip_k", "hot_tip_k", "stroke_m", "input_power_w", "pressure_swing_pa", "swept_volume_m3",
    "cycle_work_j", "net_cycle_work_j", "rejected_heat_w", "lift_w", "gross_lift_w", "regen_loss_w",
    "leak_w", "current_a", "load_w", "mean_pressure_pa", "gas_spring_n_per_m", "copper_loss_w",
    "regen_matrix_hot_k", "regen_matrix_cold_k"))
_PHASE_FIELD = _OP_FIELDS.index("phase_rad")
_CURRENT_FIELD = _OP_FIELDS.index("current_a")


class Plant:
    """The cryocooler plant with state ``(T_E, T_C, T_m)`` and time.

    Parameters
    ----------
    params : PlantParams
    initial_cold_tip_k : float, optional
        Start temperature of the cold tip and the diode mount (K); default ``cold_tip.initial_k``. The hot tip
        starts at ambient.
    """

    def __init__(self, params: PlantParams, initial_cold_tip_k: float | None = None) -> None:
        self.params = params
        self._g = cycle.geometry(params)
        t0 = params.cold_tip__initial_k if initial_cold_tip_k is None else initial_cold_tip_k
        if not math.isfinite(t0) or not _MIN_K <= t0 <= 2.0 * params.cold_tip__ambient_k:
            raise RangeError(f"initial_cold_tip_k: {t0!r} is outside [{_MIN_K:g}, "
                             f"{2.0 * params.cold_tip__ambient_k:g}] K")
        self._state: State = (float(t0), float(params.cold_tip__ambient_k), float(t0), float(t0))
        self._kernel = _Kernel(params, self._g)
        self._time_s = 0.0
        self._current_a = 0.0
        self._load_w = 0.0

    def _fast(self) -> _Kernel:
        """This plant's :class:`_Kernel` (rebuilt should ``params`` have been replaced)."""
        k = self._kernel
        if k.p is not self.params or k.g is not self._g:
            k = self._kernel = _Kernel(self.params, self._g)
        return k

    # --- state ----------------------------------------------------------------------------------------------
    @property
    def state(self) -> State:
        """``(T_E, T_C, T_s, T_M)`` in K: tip (expansion space), hot tip, diode reading, cold-finger mount."""
        return self._state

    @property
    def time_s(self) -> float:
        """Simulated time since construction (s)."""
        return self._time_s

    def set_state(self, cold_tip_k: float, hot_tip_k: float | None = None, mount_k: float | None = None,
                  finger_k: float | None = None) -> None:
        """Set the slow states (K): tip, hot tip (default ambient), diode reading ``mount_k`` and cold-finger mount
        node ``finger_k`` (both default: the cold tip)."""
        for name, v in (("cold_tip_k", cold_tip_k), ("hot_tip_k", hot_tip_k), ("mount_k", mount_k),
                        ("finger_k", finger_k)):
            if v is not None and (not math.isfinite(v) or v < _MIN_K):
                raise RangeError(f"{name}: {v!r} is outside [{_MIN_K:g}, inf) K")
        self._state = (float(cold_tip_k), float(self.params.cold_tip__ambient_k if hot_tip_k is None else hot_tip_k),
                       float(cold_tip_k if mount_k is None else mount_k),
                       float(cold_tip_k if finger_k is None else finger_k))

    # --- fast path ------------------------------------------------------------------------------------------
    def advance(self, dt_s: float, current_a: float, load_w: float) -> None:
        """Advance ``dt_s`` seconds with constant coil-current amplitude (A) and load (W) (fast path,
        :func:`integrate`); the drive's over-stroke protection acts at every evaluation (:func:`rates`)."""
        check_inputs(self.params, current_a, load_w, dt_s)
        self._state = _integrate(self._fast(), self._state, float(dt_s), float(current_a), float(load_w))
        self._time_s += float(dt_s)
        self._current_a, self._load_w = float(current_a), float(load_w)

    # --- per-cycle model ------------------------------------------------------------------------------------
    def advance_cycles(self, n: int, current_a: float, load_w: float) -> CycleHistory:
        """Advance ``n`` drive cycles, one explicit update per cycle; returns the per-cycle record."""
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
            raise RangeError(f"n: {n!r} is not a non-negative integer number of cycles")
        p = self.params
        dt = 1.0 / p.drive__frequency_hz
        check_inputs(p, current_a, load_w, dt * n)
        fast = self._fast()
        out = np.empty((11, n))
        y = self._state
        for k in range(n):
            t_e = max(y[0], _MIN_K)
            op = OperatingPoint(*fast.point(fast.applied_current_a(current_a, t_e, y[1]), load_w, t_e, y[1]))
            d = fast.rates(y, current_a, load_w)
            y = tuple(a + b * dt for a, b in zip(y, d, strict=True))
            y = (max(y[0], _MIN_K), y[1], max(y[2], _MIN_K), max(y[3], _MIN_K))
            out[:, k] = (self._time_s + (k + 1) * dt, y[0], y[1], y[2], op.stroke_m, op.pressure_swing_pa,
                         op.swept_volume_m3, op.cycle_work_j, op.rejected_heat_w, op.input_power_w, op.lift_w)
        self._state = y
        self._time_s += n * dt
        self._current_a, self._load_w = float(current_a), float(load_w)
        return CycleHistory(*out)

    # --- outputs --------------------------------------------------------------------------------------------
    def operating_point(self) -> OperatingPoint:
        """The :class:`OperatingPoint` at the present state and last inputs."""
        return OperatingPoint(*self._point())

    def _point(self) -> tuple[float, ...]:
        """The :class:`OperatingPoint` fields (in field order) at the present state and last inputs."""
        k = self._fast()
        t_e, t_c, _, _ = self._state
        applied = k.applied_current_a(self._current_a, max(t_e, _MIN_K), t_c)
        return k.point(applied, self._load_w, t_e, t_c)

    def telemetry(self) -> dict[str, float]:
        """Present values (SI units, K): temperatures, stroke, powers, pressure swing, cycle quantities, time."""
        values = self._point()
        tm = {name: float(values[i]) for name, i in _TELEMETRY_FIELDS}
        tm["stroke_phase_rad"] = float(values[_PHASE_FIELD])
        tm["commanded_current_a"] = self._current_a
        tm["stroke_limited"] = 1.0 if values[_CURRENT_FIELD] < self._current_a else 0.0
        tm["sensor_mount_k"] = float(self._state[2])
        tm["finger_mount_k"] = float(self._state[3])
        tm["time_s"] = float(self._time_s)
        return tm

    def pv_loop(self, n_points: int = 200) -> tuple[np.ndarray, np.ndarray]:
        """One cycle's P-V loop at the present operating point: (total gas volume m^3, pressure Pa)."""
        if isinstance(n_points, bool) or not isinstance(n_points, (int, np.integer)) or n_points < 4:
            raise RangeError(f"n_points: {n_points!r} must be an integer >= 4")
        op = self.operating_point()
        v, pr, _, _ = cycle.pv_loop(self._g, op.stroke_m, op.hot_tip_k, op.cold_tip_k, n_points)
        return v, pr


def _linear_key(p: PlantParams) -> tuple[float, float, float, float, float, float]:
    """The parameters that fix :func:`linear_matrix`: ``(C_H, G_rej, C_E, C_M, G_m, tau_m)`` (``C_M = 0``: one node)."""
    return (p.hot_tip__heat_capacity_j_per_k, p.hot_tip__rejection_conductance_w_per_k,
            p.cold_tip__heat_capacity_j_per_k, p.cold_tip__mount_heat_capacity_j_per_k,
            p.cold_tip__mount_conductance_w_per_k, p.sensor__mount_time_constant_s)


def _linear_matrix_of(key: tuple[float, float, float, float, float, float]) -> np.ndarray:
    c_h, g_rej, c_e, c_m, g_m, tau = key
    lin = np.zeros((4, 4))
    lin[1, 1] = -g_rej / c_h
    if c_m > 0.0:
        lin[0, 0], lin[0, 3] = -g_m / c_e, g_m / c_e
        lin[3, 0], lin[3, 3] = g_m / c_m, -g_m / c_m
    if tau > 0.0:
        lin[2, 2], lin[2, 3] = -1.0 / tau, 1.0 / tau
    else:
        lin[2] = lin[3]
    return lin


def linear_matrix(p: PlantParams) -> np.ndarray:
    """The constant linear part ``L`` (1/s, 4x4 over ``(T_E, T_C, T_s, T_M)``) of :func:`rates`, split off by the
    fast path: the tip-mount link ``G_m (T_M - T_E)`` (two-node cold finger), the hot tip's rejection
    ``-G_rej T_C / C_H`` and the diode lag ``(T_M - T_s) / tau_m`` (with ``tau_m = 0`` the diode row is the mount
    row). Everything else (lift, regenerator loss, base load, rejected heat, the detector load and the constant
    ambient terms) is the nonlinear remainder ``N(y) = rates(y) - L y``."""
    return _linear_matrix_of(_linear_key(p))


def expm(a: np.ndarray) -> np.ndarray:
    """``e^A`` of a square matrix: scaling and squaring of its Taylor series, summed to rounding.

    numpy only: importing ``scipy.linalg`` costs ~0.2 s, which the plant node would pay on its first step, on the
    graph's critical path. For the small matrices here it agrees with ``scipy.linalg.expm`` to ~1e-15 (tested).
    """
    n = a.shape[0]
    norm = float(np.abs(a).sum(axis=0).max()) if n else 0.0  # the 1-norm
    squarings = max(0, math.ceil(math.log2(norm / _EXPM_SCALED_NORM))) if norm > _EXPM_SCALED_NORM else 0
    x = a / 2.0 ** squarings
    term = out = np.eye(n)
    for k in range(1, _EXPM_MAX_TERMS):
        term = term @ x / k
        out = out + term
        if not np.abs(term).max() > np.finfo(float).eps * np.abs(out).max():
            break
    for _ in range(squarings):
        out = out @ out
    return out


def phi_functions(a: np.ndarray, order: int = 3) -> list[np.ndarray]:
    """``[e^A, phi_1(A), ..., phi_order(A)]`` for a square matrix ``A`` (``phi_k(z) = sum_j z^j / (j + k)!``), from
    one :func:`expm` of the block matrix ``[[A, I, 0, ..], [0, 0, I, ..], .., [0, .., 0]]`` whose top block row they
    are (valid for singular ``A``)."""
    m = a.shape[0]
    big = np.zeros(((order + 1) * m, (order + 1) * m))
    big[:m, :m] = a
    for k in range(order):
        big[k * m:(k + 1) * m, (k + 1) * m:(k + 2) * m] = np.eye(m)
    top = expm(big)[:m]
    return [top[:, k * m:(k + 1) * m] for k in range(order + 1)]


@functools.lru_cache(maxsize=_PHI_CACHE_SIZE)
def _etd_coefficients(key: tuple[float, float, float, float, float, float], h: float
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The ETDRK4 stage matrices (read-only, 4 x 8/12/20/32) for the linear part of ``key`` (:func:`_linear_key`)
    and the step ``h`` (s), cached per ``(key, h)``; see :func:`integrate` for what they multiply."""
    lin = _linear_matrix_of(key)
    eye = np.eye(4)
    e_half, phi1_half = phi_functions(0.5 * h * lin, 1)
    e_full, phi1, phi2, phi3 = phi_functions(h * lin, 3)
    q = 0.5 * h * phi1_half
    d = e_half - eye
    b1 = h * (phi1 - 3.0 * phi2 + 4.0 * phi3)
    b2 = h * (2.0 * phi2 - 4.0 * phi3)
    b4 = h * (4.0 * phi3 - phi2)
    stages = (np.hstack([eye, q]),  # a on (y, f_y)
              np.hstack([e_half, -d, q]),  # b on (y, a, f_a)
              np.hstack([d, e_half, -2.0 * d, -q, 2.0 * q]),  # c on (y, a, b, f_y, f_b)
              np.hstack([e_full - b1 @ lin, -b2 @ lin, -b2 @ lin, -b4 @ lin, b1, b2, b2, b4]))  # y+ on (y..c, f_y..f_c)
    for m in stages:
        m.setflags(write=False)
    return stages


def max_substep_s(p: PlantParams) -> float:
    """The fast path's largest sub-step (s): ``simulation.max_step_s``.

    The stiff modes are linear and constant (:func:`linear_matrix`: the tip-mount link, coupled mode
    ``C_E C_M / (G_m (C_E + C_M))`` ~0.27 s, the diode lag ``tau_m`` and the hot tip's ``C_H / G_rej``); the
    exponential integrator (:func:`integrate`) treats them exactly, so they set no step limit. The step is bounded
    only by the accuracy of the nonlinear remainder (lift, regenerator loss, base load), which varies on the tip's own
    time scale (tens of seconds): with the shipped 0.5 s a 1 s advance differs from 1000 x 1 ms by ~3e-8 K.
    """
    return p.simulation__max_step_s


def integrate(p: PlantParams, g: cycle.Geometry, state: State, dt_s: float, current_a: float,
              load_w: float) -> State:
    """Advance ``state`` by ``dt_s`` (s) in equal sub-steps ``h`` of at most :func:`max_substep_s` with exponential
    time differencing (ETDRK4 of Cox & Matthews 2002): the constant linear part ``L`` (:func:`linear_matrix`) is
    integrated exactly, the remainder ``N(y) = f(y) - L y`` (``f`` = :func:`rates`) to fourth order. Per sub-step:

    ``a = y + Q f(y)``, ``b = E2 y - D a + Q f(a)``, ``c = E2 a + D y - 2 D b + Q (2 f(b) - f(y))``,
    ``y+ = E y + h [b_1 N(y) + b_2 (N(a) + N(b)) + b_4 N(c)]``

    with ``E = e^{Lh}``, ``E2 = e^{Lh/2}``, ``D = E2 - I``, ``Q = (h/2) phi_1(Lh/2)``, ``b_1 = phi_1 - 3 phi_2 +
    4 phi_3``, ``b_2 = 2 phi_2 - 4 phi_3``, ``b_4 = 4 phi_3 - phi_2`` of ``Lh`` (Cox & Matthews' stages with
    ``Q L = D`` substituted). The matrices are cached per ``(L, h)`` (:func:`_etd_coefficients`), so a caller
    advancing by the same ``dt_s`` again and again computes them once. Returns the new state.
    """
    return _integrate(_kernel(p, g), state, dt_s, current_a, load_w)


def _integrate(k: _Kernel, state: State, dt_s: float, current_a: float, load_w: float) -> State:
    """:func:`integrate` with the kernel of ``(p, g)`` at hand."""
    if dt_s <= 0.0:
        return state
    n = max(1, math.ceil(dt_s / k.max_step_s - 1e-9))
    stage_a, stage_b, stage_c, final = _etd_coefficients(k.linear_key, dt_s / n)
    dot_a, dot_b, dot_c, dot_final = stage_a.dot, stage_b.dot, stage_c.dot, final.dot
    rates_ = k.rates
    y = tuple(map(float, state))
    for _ in range(n):  # vectors as tuples of floats (rates is scalar code); one matrix product per stage
        f_y = rates_(y, current_a, load_w)
        a = tuple(dot_a(y + f_y).tolist())
        f_a = rates_(a, current_a, load_w)
        b = tuple(dot_b(y + a + f_a).tolist())
        f_b = rates_(b, current_a, load_w)
        c = tuple(dot_c(y + a + b + f_y + f_b).tolist())
        f_c = rates_(c, current_a, load_w)
        t_e, t_c, t_s, t_m = dot_final(y + a + b + c + f_y + f_a + f_b + f_c).tolist()
        y = (max(t_e, _MIN_K), t_c, max(t_s, _MIN_K), max(t_m, _MIN_K))
    return y


def cooldown_solve_ivp(p: PlantParams, current_a: float, duration_s: float, load_w: float = 0.0,
                       initial_cold_tip_k: float | None = None, rtol: float = 1e-8, atol: float = 1e-8,
                       n_out: int = 1201) -> tuple[np.ndarray, np.ndarray]:
    """The same equations integrated by ``scipy.integrate.solve_ivp`` (LSODA) for benchmarks and cross-checks.

    Returns ``(time_s, states)`` with ``states`` of shape ``(4, n_out)``: rows T_E, T_C, T_s, T_M (K).
    """
    from scipy.integrate import solve_ivp

    check_inputs(p, current_a, load_w, duration_s)
    g = cycle.geometry(p)
    t0 = p.cold_tip__initial_k if initial_cold_tip_k is None else initial_cold_tip_k
    y0 = [t0, p.cold_tip__ambient_k, t0, t0]
    t_eval = np.linspace(0.0, duration_s, n_out)
    sol = solve_ivp(lambda _t, y: rates(p, g, (y[0], y[1], y[2], y[3]), current_a, load_w), (0.0, duration_s), y0,
                    method="LSODA", t_eval=t_eval, rtol=rtol, atol=atol)
    return sol.t, sol.y
