"""Scalar fast paths: the diode spline without scipy per call, the plant kernel without the composed model functions.

Both must give the numbers of the plain formulation (scipy's PPoly / np.interp; ``_rates_reference`` /
``_operating_point_reference`` built from :mod:`cycle`, :mod:`motor`, :mod:`regenerator`, :mod:`coldtip`).
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import pickle
import random
from pathlib import Path

import numpy as np
import pytest

from cryocooler_ros.errors import RangeError
from cryocooler_ros.model import cycle
from cryocooler_ros.model.diode import DiodeSensor, load_curve
from cryocooler_ros.model.params import PlantParams
from cryocooler_ros.model.plant import (
    _MIN_K,
    OperatingPoint,
    Plant,
    _etd_coefficients,
    _kernel,
    _linear_key,
    _operating_point_reference,
    _rates_reference,
    applied_current_a,
    check_inputs,
    integrate,
    max_substep_s,
    operating_point,
    rates,
)

ROOT = Path(__file__).resolve().parent.parent
PARAMS = PlantParams.load(ROOT / "config" / "plant.yaml")
CURVE = ROOT / "config" / "dt670_curve.csv"

#: Scalar spline vs scipy (the fast path replicates scipy's evaluation order, so it is bit-identical in practice).
SPLINE_REL_TOL = 1e-15
#: Kernel vs the composed functions (same operations in the same order: bit-identical in practice).
KERNEL_REL_TOL = 1e-14
#: Fast-path integration vs the plain formulation over a sequence of advances (the brief's bound).
ADVANCE_REL_TOL = 1e-12

VARIANTS = [{}, {"cold_tip__mount_heat_capacity_j_per_k": 0.0}, {"sensor__mount_time_constant_s": 0.0},
            {"cold_tip__leak_model": "linear", "regenerator__effectiveness_model": "constant"}]


def _close(a: float, b: float, rel: float) -> bool:
    return a == b or abs(a - b) <= rel * max(abs(a), abs(b))


# --- diode ----------------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def curve():
    return DiodeSensor(PARAMS, curve_path=CURVE).curve


class _Scipy:
    """scipy's CubicHermiteSpline of the curve (knots, published voltages, limited slopes) and its derivative: the
    reference the model's own piecewise cubic must reproduce (the model no longer imports scipy.interpolate)."""

    def __init__(self, curve) -> None:
        from scipy.interpolate import CubicHermiteSpline

        t_k, v_v, _ = load_curve(CURVE)
        self.spline = CubicHermiteSpline(t_k, v_v, curve.slopes_v_per_k)
        self.dspline = self.spline.derivative()


@pytest.fixture(scope="module")
def ref(curve):
    return _Scipy(curve)


def test_piecewise_cubic_is_scipys_bit_for_bit(curve, ref):
    t = np.concatenate([np.linspace(curve.t_min_k, curve.t_max_k, 20011), ref.spline.x, [-5.0, 1e3]])
    assert np.array_equal(curve._spline.c, ref.spline.c)
    assert np.array_equal(curve._spline(t), ref.spline(t))
    assert np.array_equal(curve._dspline(t), ref.dspline(t))


def _curve_points(curve) -> list[float]:
    knots = curve._spline.x.tolist()
    rng = random.Random(11)
    pts = knots + [math.nextafter(k, math.inf) for k in knots[:-1]] + [math.nextafter(k, -math.inf) for k in knots[1:]]
    pts += [0.5 * (a + b) for a, b in itertools.pairwise(knots)]
    pts += [rng.uniform(curve.t_min_k, curve.t_max_k) for _ in range(5000)]
    return pts


def test_scalar_spline_and_derivative_match_scipy_at_knots_ends_and_between(curve, ref):
    pts = _curve_points(curve)
    assert curve.t_min_k in pts and curve.t_max_k in pts
    for t in pts:
        assert _close(curve.voltage(t), float(ref.spline(t)), SPLINE_REL_TOL), t
        assert _close(curve.sensitivity_v_per_k(t), float(ref.dspline(t)), SPLINE_REL_TOL), t
        assert _close(curve._value(t), float(ref.spline(t)), SPLINE_REL_TOL), t


def test_scalar_derivative_extrapolates_like_scipy_outside_the_curve(curve, ref):
    for t in (0.0, 0.5 * curve.t_min_k, 400.0, -3.0, 1e4):
        assert _close(curve.sensitivity_v_per_k(t), float(ref.dspline(t)), SPLINE_REL_TOL), t
    assert math.isnan(curve.sensitivity_v_per_k(math.nan))


def test_array_voltage_still_uses_the_vectorised_path_and_agrees(curve):
    t = np.linspace(curve.t_min_k, curve.t_max_k, 777)
    v = curve.voltage(t)
    assert isinstance(v, np.ndarray) and v.shape == t.shape
    for ti, vi in zip(t.tolist(), v.tolist(), strict=True):
        assert _close(curve.voltage(ti), vi, SPLINE_REL_TOL)
    assert isinstance(curve.voltage(np.float64(150.0)), float)


@pytest.mark.parametrize("where", ["nan", "inf", "-inf", "below", "above", "negative"])
def test_voltage_range_check_is_kept(curve, where):
    t_k = {"nan": math.nan, "inf": math.inf, "-inf": -math.inf, "below": math.nextafter(curve.t_min_k, 0.0),
           "above": math.nextafter(curve.t_max_k, math.inf), "negative": -1.0}[where]
    with pytest.raises(RangeError, match=r"temperature_k: .* is outside the diode curve"):
        curve.voltage(t_k)
    with pytest.raises(RangeError, match="temperature_k"):
        curve.voltage(np.array([150.0, t_k]))


def _temperature_reference(curve, ref: _Scipy, v_v: float) -> float:
    """The inverse as scipy/numpy compute it (np.interp start, Newton on scipy's PPoly objects)."""
    if not math.isfinite(v_v) or v_v < curve.v_min_v or v_v > curve.v_max_v:
        return math.nan
    t = float(np.interp(v_v, curve._grid_v, curve._grid_t))
    for _ in range(3):
        t = min(max(t - (float(ref.spline(t)) - v_v) / float(ref.dspline(t)), curve.t_min_k), curve.t_max_k)
    return t


def test_inverse_matches_the_scipy_formulation_including_grid_points_and_ends(curve, ref):
    rng = random.Random(5)
    grid_v = curve._grid_v.tolist()
    volts = grid_v[::37] + [curve.v_min_v, curve.v_max_v] + [rng.uniform(curve.v_min_v, curve.v_max_v)
                                                              for _ in range(3000)]
    for v in volts:
        assert _close(curve.temperature(v), _temperature_reference(curve, ref, v), SPLINE_REL_TOL), v
        assert _close(curve._interp(v), float(np.interp(v, curve._grid_v, curve._grid_t)), SPLINE_REL_TOL), v
    for v in (math.nan, math.inf, curve.v_min_v * 0.99, curve.v_max_v * 1.01):
        assert math.isnan(curve.temperature(v))


def test_sensor_readings_match_the_scipy_formulation():
    a, b = DiodeSensor(PARAMS, curve_path=CURVE), DiodeSensor(PARAMS, curve_path=CURVE)
    ref = _Scipy(b.curve)
    for t in np.linspace(2.0, 299.0, 400).tolist():
        r = a.read(t)
        v = float(ref.spline(t)) + float(b._rng.normal(0.0, PARAMS.sensor__noise_rms_v))
        v = min(max(round(v / b.lsb_v) * b.lsb_v, 0.0), PARAMS.sensor__adc_full_scale_v)
        assert r.voltage_v == pytest.approx(v, rel=SPLINE_REL_TOL, abs=0.0)
        assert _close(r.temperature_k, _temperature_reference(b.curve, ref, v), SPLINE_REL_TOL)


# --- plant kernel ---------------------------------------------------------------------------------------------
def _params(overrides: dict) -> PlantParams:
    return PARAMS.with_values(**overrides) if overrides else PARAMS


def _states(n: int, seed: int) -> list[tuple[float, float, float, float]]:
    rng = random.Random(seed)
    out = [(300.0, 300.0, 300.0, 300.0), (0.5, 300.0, 0.7, 0.9), (150.0, 150.0 * (1 + 1e-11), 150.0, 150.0)]
    for _ in range(n):
        t_e = rng.uniform(60.0, 310.0)
        out.append((t_e, rng.uniform(290.0, 330.0), t_e + rng.uniform(-3.0, 3.0), t_e + rng.uniform(-3.0, 3.0)))
    return out


@pytest.mark.parametrize("overrides", VARIANTS)
def test_kernel_rates_match_the_composed_functions(overrides):
    p = _params(overrides)
    g = cycle.geometry(p)
    limited = 0
    for state in _states(300, 1):
        for current_a in (0.0, 0.7, 1.6, 2.4, p.drive__max_current_a):
            for load_w in (0.0, 0.33):
                got = rates(p, g, state, current_a, load_w)
                want = _rates_reference(p, g, state, current_a, load_w)
                assert all(_close(x, y, KERNEL_REL_TOL) for x, y in zip(got, want, strict=True)), (state, current_a)
                t_e = max(state[0], _MIN_K)
                limited += applied_current_a(p, g, current_a, t_e, state[1]) < current_a
    assert limited > 0  # the over-stroke protection was exercised


@pytest.mark.parametrize("overrides", VARIANTS)
def test_kernel_operating_point_matches_the_composed_functions(overrides):
    p = _params(overrides)
    g = cycle.geometry(p)
    for t_e, t_c, _, _ in _states(100, 2):
        for current_a in (0.0, 1.2, 2.9):
            got = dataclasses.astuple(operating_point(p, current_a, 0.2, t_e, t_c, g))
            want = dataclasses.astuple(_operating_point_reference(p, current_a, 0.2, t_e, t_c, g))
            assert all(_close(x, y, KERNEL_REL_TOL) for x, y in zip(got, want, strict=True)), (t_e, current_a)
    assert operating_point(p, 1.5, 0.0, 150.0, 300.0) == operating_point(p, 1.5, 0.0, 150.0, 300.0, g)


def _integrate_reference(p, g, state, dt_s, current_a, load_w):
    """The ETDRK4 step of :func:`integrate` with :func:`_rates_reference` and fresh arrays (the plain formulation)."""
    if dt_s <= 0.0:
        return state
    n = max(1, math.ceil(dt_s / max_substep_s(p) - 1e-9))
    stage_a, stage_b, stage_c, final = _etd_coefficients(_linear_key(p), dt_s / n)
    y = tuple(map(float, state))
    for _ in range(n):
        f_y = _rates_reference(p, g, y, current_a, load_w)
        a = tuple(stage_a.dot(np.array(y + f_y)).tolist())
        f_a = _rates_reference(p, g, a, current_a, load_w)
        b = tuple(stage_b.dot(np.array(y + a + f_a)).tolist())
        f_b = _rates_reference(p, g, b, current_a, load_w)
        c = tuple(stage_c.dot(np.array(y + a + b + f_y + f_b)).tolist())
        f_c = _rates_reference(p, g, c, current_a, load_w)
        t_e, t_c, t_s, t_m = final.dot(np.array(y + a + b + c + f_y + f_a + f_b + f_c)).tolist()
        y = (max(t_e, _MIN_K), t_c, max(t_s, _MIN_K), max(t_m, _MIN_K))
    return y


def _node_steps(duration_s: float) -> list[float]:
    """The plant node's advance intervals: the union of a 0.6 s and a 1.0 s grid (0.6, 0.4, 0.2, ...)."""
    ms = {k * 600 for k in range(1, int(duration_s / 0.6) + 1)} | {k * 1000 for k in range(1, int(duration_s) + 1)}
    ns = sorted(ms)
    return [(b - a) / 1000.0 for a, b in zip([0, *ns], ns, strict=False)]


def _drive(t_s: float) -> tuple[float, float]:
    """A cool-down at a current the stroke limit cuts back, then a wandering (closed-loop-like) current and load
    pulses."""
    if t_s < 400.0:
        return 2.6, 0.0
    return 1.55 + 0.15 * math.sin(t_s / 37.0) + (0.1 if int(t_s / 90) % 2 else 0.0), 0.2205 if int(t_s / 150) % 3 == 1 \
        else 0.0


@pytest.mark.parametrize("overrides", [{}, {"drive__max_stroke_m": 0.9e-3},
                                       {"cold_tip__mount_heat_capacity_j_per_k": 0.0, "drive__max_stroke_m": 0.9e-3}])
def test_advance_matches_the_plain_formulation_over_a_cooldown_and_a_closed_loop_sequence(overrides):
    p = _params(overrides)
    g = cycle.geometry(p)
    plant = Plant(p)
    ref = plant.state
    t_s, worst, limited = 0.0, 0.0, 0
    for dt in _node_steps(900.0):
        current_a, load_w = _drive(t_s)
        plant.advance(dt, current_a, load_w)
        ref = _integrate_reference(p, g, ref, dt, current_a, load_w)
        t_s += dt
        worst = max(worst, max(abs(x - y) / abs(y) for x, y in zip(plant.state, ref, strict=True)))
        limited += plant.telemetry()["stroke_limited"] > 0.0
    assert worst <= ADVANCE_REL_TOL
    assert ref[0] < 200.0  # it did cool down
    assert (limited > 0) == ("drive__max_stroke_m" in overrides)  # the over-stroke protection acted when it could
    assert integrate(p, g, (200.0, 305.0, 201.0, 200.5), 7.3, 1.7, 0.1) == pytest.approx(
        _integrate_reference(p, g, (200.0, 305.0, 201.0, 200.5), 7.3, 1.7, 0.1), rel=ADVANCE_REL_TOL, abs=0.0)


def test_telemetry_is_the_operating_point_and_balances_energy():
    plant = Plant(PARAMS, 160.0)
    plant.advance(30.0, 2.2, 0.1)
    tm = plant.telemetry()
    t_e, t_c, t_s, t_m = plant.state
    g = cycle.geometry(PARAMS)
    applied = applied_current_a(PARAMS, g, 2.2, t_e, t_c)
    op = _operating_point_reference(PARAMS, applied, 0.1, t_e, t_c, g)
    assert isinstance(plant.operating_point(), OperatingPoint)
    for f in dataclasses.fields(OperatingPoint):
        if f.name in tm:
            assert _close(tm[f.name], getattr(op, f.name), KERNEL_REL_TOL), f.name
        assert _close(getattr(plant.operating_point(), f.name), getattr(op, f.name), KERNEL_REL_TOL), f.name
    assert tm["stroke_phase_rad"] == pytest.approx(op.phase_rad, rel=KERNEL_REL_TOL)
    assert (tm["sensor_mount_k"], tm["finger_mount_k"], tm["commanded_current_a"]) == (t_s, t_m, 2.2)
    # first law of the machine: rejected = input + net lift; net lift = gross - regenerator loss
    assert tm["rejected_heat_w"] == pytest.approx(tm["input_power_w"] + tm["lift_w"], rel=1e-12)
    assert tm["lift_w"] == pytest.approx(tm["gross_lift_w"] - tm["regen_loss_w"], rel=1e-12)


def test_kernel_follows_the_parameters_it_was_built_for():
    g = cycle.geometry(PARAMS)
    assert _kernel(PARAMS, g) is _kernel(PARAMS, g)
    tight = dataclasses.replace(PARAMS, drive__max_stroke_m=0.5 * PARAMS.drive__max_stroke_m)
    assert _kernel(tight, g) is not _kernel(PARAMS, g)
    state = (150.0, 305.0, 150.0, 150.0)
    assert rates(tight, g, state, 2.5, 0.0) == pytest.approx(_rates_reference(tight, g, state, 2.5, 0.0),
                                                           rel=KERNEL_REL_TOL)
    assert rates(tight, g, state, 2.5, 0.0)[0] > rates(PARAMS, g, state, 2.5, 0.0)[0]  # less stroke, less lift


@pytest.mark.parametrize(("current_a", "load_w", "dt_s", "name"), [
    (math.nan, 0.0, 1.0, "current_a"), (-0.1, 0.0, 1.0, "current_a"), (math.inf, 0.0, 1.0, "current_a"),
    (True, 0.0, 1.0, "current_a"), ("1", 0.0, 1.0, "current_a"), (1.0, math.nan, 1.0, "load_w"),
    (1.0, 11.0, 1.0, "load_w"), (1.0, 0.0, -1.0, "dt_s"), (1.0, 0.0, math.inf, "dt_s"), (1.0, 0.0, 1e7, "dt_s")])
def test_input_checks_still_refuse_bad_values(current_a, load_w, dt_s, name):
    with pytest.raises(RangeError, match=f"^{name}: "):
        check_inputs(PARAMS, current_a, load_w, dt_s)
    inf_limits = dataclasses.replace(PARAMS, drive__max_current_a=math.inf, drive__max_load_w=math.inf,
                                     simulation__max_dt_s=math.inf)
    if any(isinstance(v, float) and math.isinf(v) for v in (current_a, load_w, dt_s)):
        with pytest.raises(RangeError, match=f"^{name}: "):
            check_inputs(inf_limits, current_a, load_w, dt_s)
    check_inputs(PARAMS, 1, np.float64(0.1), 2)  # other number types are still accepted


def test_a_plant_still_pickles_and_copies():
    plant = Plant(PARAMS, 200.0)
    plant.advance(3.0, 1.7, 0.1)
    twin = pickle.loads(pickle.dumps(plant))
    for p in (plant, twin):
        p.advance(2.6, 1.9, 0.0)
    assert twin.state == pytest.approx(plant.state, rel=KERNEL_REL_TOL)
    assert twin.telemetry() == pytest.approx(plant.telemetry(), rel=KERNEL_REL_TOL)


def test_a_plant_whose_params_are_replaced_uses_the_new_ones():
    plant, tight = Plant(PARAMS, 110.0), Plant(PARAMS, 110.0)
    tight.params = dataclasses.replace(PARAMS, drive__max_stroke_m=0.5 * PARAMS.drive__max_stroke_m)
    for p in (plant, tight):
        p.advance(0.6, 2.5, 0.0)
    assert tight.telemetry()["stroke_m"] == pytest.approx(tight.params.drive__max_stroke_m, rel=1e-9)
    assert tight.telemetry()["stroke_limited"] == 1.0 and plant.telemetry()["stroke_m"] > tight.telemetry()["stroke_m"]
