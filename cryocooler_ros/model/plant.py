"""The cryocooler plant: a per-cycle 50 Hz model (:meth:`Plant.advance_cycles`) and a fast path for long runs
(:meth:`Plant.advance`) integrating the same slow states.

Slow states: cold tip ``T_E``, hot tip ``T_C``, diode mount ``T_m``. Fast (per-cycle) quantities follow from them
and the coil current through eq 1 (:mod:`.motor`) and the cycle (:mod:`.cycle`, :mod:`.regenerator`):
:func:`operating_point`.

- Per-cycle model: one explicit update per drive cycle (``dt = 1/f``), as the paper's S-function, recording stroke,
  pressure swing, swept volume, cycle work, rejected heat, tip temperatures and input power for every cycle.
- Fast path: classical RK4 on the same right-hand side with sub-steps of at most ``simulation.max_step_s`` and
  a quarter of the fastest slow time constant (:func:`max_substep_s`); exact
  for any ``dt_s`` from 1 ms to minutes (the step only splits, never grows). Checked against the per-cycle model in
  the tests.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import RangeError
from . import coldtip, cycle, motor, regenerator
from .params import PlantParams

__all__ = ["CycleHistory", "OperatingPoint", "Plant", "applied_current_a", "base_load_w", "check_inputs",
           "cooldown_solve_ivp", "max_substep_s", "operating_point", "undriven_tip_k"]

_MIN_K = 1.0
#: Largest fast-path sub-step as a fraction of the fastest slow-state time constant (see :func:`max_substep_s`).
_STEP_PER_TAU = 0.25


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
    return _driven_core(p, g, current_a, t_e_k, t_c_k)[0]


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
        self._time_s = 0.0
        self._current_a = 0.0
        self._load_w = 0.0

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
        """Advance ``dt_s`` seconds with constant coil-current amplitude (A) and load (W) (fast path, RK4); the
        drive's over-stroke protection acts at every evaluation (:func:`rates`)."""
        check_inputs(self.params, current_a, load_w, dt_s)
        self._state = integrate(self.params, self._g, self._state, float(dt_s), float(current_a), float(load_w))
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
        g = self._g
        out = np.empty((11, n))
        y = self._state
        for k in range(n):
            op = operating_point(p, applied_current_a(p, g, current_a, max(y[0], _MIN_K), y[1]), load_w,
                                 max(y[0], _MIN_K), y[1], g)
            d = rates(p, g, y, current_a, load_w)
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
        t_e, t_c, _, _ = self._state
        applied = applied_current_a(self.params, self._g, self._current_a, max(t_e, _MIN_K), t_c)
        return operating_point(self.params, applied, self._load_w, t_e, t_c, self._g)

    def telemetry(self) -> dict[str, float]:
        """Present values (SI units, K): temperatures, stroke, powers, pressure swing, cycle quantities, time."""
        op = self.operating_point()
        tm = {k: float(getattr(op, k)) for k in (
            "cold_tip_k", "hot_tip_k", "stroke_m", "input_power_w", "pressure_swing_pa", "swept_volume_m3",
            "cycle_work_j", "net_cycle_work_j", "rejected_heat_w", "lift_w", "gross_lift_w", "regen_loss_w",
            "leak_w", "current_a", "load_w", "mean_pressure_pa", "gas_spring_n_per_m", "copper_loss_w",
            "regen_matrix_hot_k", "regen_matrix_cold_k")}
        tm["stroke_phase_rad"] = float(op.phase_rad)
        tm["commanded_current_a"] = self._current_a
        tm["stroke_limited"] = 1.0 if op.current_a < self._current_a else 0.0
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


def max_substep_s(p: PlantParams) -> float:
    """The fast path's sub-step (s): ``simulation.max_step_s``, at most a quarter of the fastest linear time constant.

    The fastest slow-state time constants are the sensor's ``tau_m``, the hot tip's ``C_H / G_rej`` and, with the
    two-node cold finger, the tip's and the mount's ``C / G_m``; the tip's own balance is slower (``C_E`` over the
    leak plus the lift's temperature derivative). A quarter of the fastest keeps classical RK4 well inside its
    stability limit (``h / tau < 2.78``) and accurate, for any caller ``dt_s``.
    """
    taus = [p.hot_tip__heat_capacity_j_per_k / p.hot_tip__rejection_conductance_w_per_k]
    if p.sensor__mount_time_constant_s > 0.0:
        taus.append(p.sensor__mount_time_constant_s)
    if _two_node(p):
        g_m = p.cold_tip__mount_conductance_w_per_k
        taus.append(p.cold_tip__mount_heat_capacity_j_per_k * p.cold_tip__heat_capacity_j_per_k
                    / (g_m * (p.cold_tip__mount_heat_capacity_j_per_k + p.cold_tip__heat_capacity_j_per_k)))
    return min(p.simulation__max_step_s, _STEP_PER_TAU * min(taus))


def integrate(p: PlantParams, g: cycle.Geometry, state: State, dt_s: float, current_a: float,
              load_w: float) -> State:
    """RK4 over ``dt_s`` in equal sub-steps of at most :func:`max_substep_s`; returns the new state."""
    if dt_s <= 0.0:
        return state
    n = max(1, math.ceil(dt_s / max_substep_s(p) - 1e-9))
    h = dt_s / n
    y = state
    for _ in range(n):
        k1 = rates(p, g, y, current_a, load_w)
        k2 = rates(p, g, tuple(a + 0.5 * h * b for a, b in zip(y, k1, strict=True)), current_a, load_w)
        k3 = rates(p, g, tuple(a + 0.5 * h * b for a, b in zip(y, k2, strict=True)), current_a, load_w)
        k4 = rates(p, g, tuple(a + h * b for a, b in zip(y, k3, strict=True)), current_a, load_w)
        y = tuple(a + h / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
                  for a, b1, b2, b3, b4 in zip(y, k1, k2, k3, k4, strict=True))
        y = (max(y[0], _MIN_K), y[1], max(y[2], _MIN_K), max(y[3], _MIN_K))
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
