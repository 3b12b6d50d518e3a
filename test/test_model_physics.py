"""Unit tests of the physical pieces: motor (eq 1), cycle (eqs 2-10), regenerator, cold-tip balance."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest

from cryocooler_ros.model import cycle, motor, regenerator
from cryocooler_ros.model.params import PlantParams
from cryocooler_ros.model.plant import operating_point
from cryocooler_ros.model.steady_state import steady_operating_point

ROOT = Path(__file__).resolve().parent.parent
PARAMS = PlantParams.load(ROOT / "config" / "plant.yaml")


def test_motor_resonance_without_gas_spring_is_sqrt_k_over_m():
    m, k, d = 1.0, 40000.0, 0.116
    f_expected = math.sqrt(k / m) / (2 * math.pi)
    freqs = np.linspace(0.5 * f_expected, 1.5 * f_expected, 20001)
    strokes = [motor.stroke_response(1.0, 2 * math.pi * f, m, d, k, 10.0).stroke_m for f in freqs]
    f_peak = freqs[int(np.argmax(strokes))]
    assert f_peak == pytest.approx(f_expected, abs=2 * (freqs[1] - freqs[0]))
    assert motor.natural_frequency_hz(m, k) == pytest.approx(f_expected, rel=1e-12)
    at_res = motor.stroke_response(1.0, 2 * math.pi * f_expected, m, d, k, 10.0)
    assert at_res.phase_rad == pytest.approx(math.pi / 2, abs=1e-9)
    assert at_res.stroke_m == pytest.approx(10.0 / (d * 2 * math.pi * f_expected), rel=1e-9)


def test_motor_power_equals_mean_force_times_velocity():
    w, m, d, k, kf = 2 * math.pi * 50, 1.0, 5.0, 40000.0, 30.0
    r = motor.stroke_response(1.5, w, m, d, k, kf)
    t = np.linspace(0, 2 * math.pi / w, 4000, endpoint=False)
    force = kf * 1.5 * np.sin(w * t)
    vel = r.stroke_m * w * np.cos(w * t - r.phase_rad)
    mech = float(np.mean(force * vel))
    assert motor.electrical_power_w(1.5, 0.0, r.stroke_m, w, d) == pytest.approx(mech, rel=1e-6)


def test_cycle_is_carnot_and_gas_damping_carries_the_work():
    g = cycle.geometry(PARAMS)
    gc = cycle.gas_coefficients(g, 305.0, 150.0)
    assert gc.lift_j_per_m2 / gc.work_j_per_m2 == pytest.approx(150.0 / 305.0, rel=1e-12)
    assert math.pi * gc.gas_damping_n_s_per_m * g.omega_rad_s == pytest.approx(gc.work_j_per_m2, rel=1e-12)


def test_gas_spring_softens_as_the_tip_cools():
    g = cycle.geometry(PARAMS)
    ks = [cycle.gas_coefficients(g, 300.0, t).gas_spring_n_per_m for t in (300.0, 250.0, 200.0, 150.0, 100.0)]
    assert all(a > b for a, b in itertools.pairwise(ks))


def test_pv_loop_area_matches_linearised_net_work():
    g = cycle.geometry(PARAMS)
    op = steady_operating_point(PARAMS, 1.55)
    v, p, v_c, _ = cycle.pv_loop(g, op.stroke_m, op.hot_tip_k, op.cold_tip_k, 2000)
    dv = np.roll(v, -1) - v
    area = float(np.sum(0.5 * (p + np.roll(p, -1)) * dv))
    assert abs(area) == pytest.approx(op.net_cycle_work_j, rel=0.05)
    w_c = -float(np.sum(0.5 * (p + np.roll(p, -1)) * (np.roll(v_c, -1) - v_c)))
    assert w_c == pytest.approx(op.cycle_work_j, rel=0.05)


def test_regenerator_balances_and_loses_one_minus_effectiveness():
    rx = regenerator.exchange(0.98, 1e-3, 20.786, 300.0, 150.0, 20.0)
    gas = 1e-3 * 20.786 * 150.0
    assert rx.stored_j == pytest.approx(0.98 * gas, rel=1e-12)
    assert rx.released_j == pytest.approx(rx.stored_j, rel=1e-12)
    assert rx.loss_j == pytest.approx(0.02 * gas, rel=1e-12)
    assert rx.matrix_hot_k - rx.matrix_cold_k == pytest.approx(rx.stored_j / 20.0, rel=1e-12)
    assert regenerator.exchange(1.0, 1e-3, 20.786, 300.0, 150.0, 20.0).loss_j == 0.0
    assert regenerator.log_mean_k(300.0, 150.0) == pytest.approx(150.0 / math.log(2.0), rel=1e-12)


@pytest.mark.parametrize("current_a", [1.48, 1.55, 1.69, 1.83, 2.2])
def test_steady_state_energy_balance_closes(current_a):
    op = steady_operating_point(PARAMS, current_a, 0.1)
    assert abs(op.load_w + op.leak_w - op.lift_w) <= 0.01 * op.lift_w
    # machine: electrical input + heat lifted = heat rejected at the warm end (within 1 %)
    assert op.input_power_w + op.lift_w == pytest.approx(op.rejected_heat_w, rel=0.01)
    # hot end: rejected heat leaves through the rejection conductance
    g_rej = PARAMS.hot_tip__rejection_conductance_w_per_k
    assert g_rej * (op.hot_tip_k - PARAMS.cold_tip__ambient_k) == pytest.approx(op.rejected_heat_w, rel=0.01)


def test_operating_point_is_finite_over_the_input_range():
    for te in (2.0, 20.0, 77.0, 150.0, 300.0, 400.0):
        for i in (0.0, 0.01, 1.5, PARAMS.drive__max_current_a):
            op = operating_point(PARAMS, i, 0.0, te, 300.0)
            assert all(math.isfinite(getattr(op, f)) for f in ("stroke_m", "lift_w", "input_power_w"))


def test_ntu_regenerator_ineffectiveness_grows_with_the_shuttled_charge():
    h_a, f, cp = 40.0, 50.0, 20.786
    ntu = lambda n: h_a / (2.0 * f * n * cp)  # noqa: E731
    for n in (1e-5, 1e-4, 1e-3):
        assert regenerator.ineffectiveness(h_a, f, cp, n) == pytest.approx(1.0 / (1.0 + ntu(n)), rel=1e-12)
    values = [regenerator.ineffectiveness(h_a, f, cp, n) for n in (1e-5, 1e-4, 1e-3, 1e-2)]
    assert all(a < b for a, b in itertools.pairwise(values))
    assert regenerator.ineffectiveness(h_a, f, cp, 0.0) == 0.0


def test_regenerator_loss_grows_faster_than_the_span_as_the_tip_cools():
    # the NTU model: colder gas is denser, more charge is shuttled, the ineffectiveness rises with the span
    assert PARAMS.regenerator__effectiveness_model == "ntu"
    ratios = []
    for t_e in (170.0, 150.0, 130.0):
        op = operating_point(PARAMS, 1.6, 0.0, t_e, 305.0)
        ratios.append(op.regen_loss_w / (op.stroke_m * (305.0 - t_e)))
    assert all(a < b for a, b in itertools.pairwise(ratios))


def test_two_node_cold_finger_mount_sits_q_over_g_above_the_tip():
    from cryocooler_ros.model.steady_state import steady_state

    g_m = PARAMS.cold_tip__mount_conductance_w_per_k
    assert PARAMS.cold_tip__mount_heat_capacity_j_per_k > 0.0
    r0, r1 = steady_state(PARAMS, 1.7, 0.0), steady_state(PARAMS, 1.7, 0.3)
    assert r0["mount_k"] == pytest.approx(r0["cold_tip_k"], abs=1e-12)
    assert r1["mount_k"] - r1["cold_tip_k"] == pytest.approx(0.3 / g_m, rel=1e-12)
    # the tip balance (Table 1) does not depend on the link: a stiffer link gives the same no-load tip
    stiff = PARAMS.with_values(cold_tip__mount_conductance_w_per_k=50.0 * g_m)
    assert steady_state(stiff, 1.7)["cold_tip_k"] == pytest.approx(r0["cold_tip_k"], abs=1e-9)


def test_two_node_cold_finger_delays_the_diode_behind_the_tip():
    from cryocooler_ros.model.plant import Plant
    from cryocooler_ros.model.steady_state import steady_state

    t0 = steady_state(PARAMS, 1.7)["cold_tip_k"]
    plant = Plant(PARAMS, t0)
    plant.set_state(t0, steady_state(PARAMS, 1.7)["hot_tip_k"])
    plant.advance(5.0, 2.2, 0.0)  # more current: the tip cools first, the mount and the diode follow
    t_e, _, t_s, t_m = plant.state
    assert t_e < t_m < t_s <= t0


def test_radiation_base_load_is_stefan_boltzmann_and_vanishes_at_ambient():
    from cryocooler_ros.model import coldtip
    from cryocooler_ros.model.plant import base_load_w, undriven_tip_k

    ea, t_a = 2.0e-3, 300.0
    assert coldtip.radiation_leak_w(ea, t_a, t_a) == 0.0
    expected = 5.670374419e-8 * ea * (t_a**4 - 150.0**4)
    assert coldtip.radiation_leak_w(ea, t_a, 150.0) == pytest.approx(expected, rel=1e-12)
    # nearly flat in T_E at 140-160 K, unlike a conductance: slope = 4 sigma eps A T^3
    slope = (coldtip.radiation_leak_w(ea, t_a, 149.5) - coldtip.radiation_leak_w(ea, t_a, 150.5)) / 1.0
    assert slope == pytest.approx(4 * 5.670374419e-8 * ea * 150.0**3, rel=1e-3)
    rad = PARAMS.with_values(cold_tip__leak_model="radiation", cold_tip__radiation_emissivity_area_m2=ea)
    lin = PARAMS.with_values(cold_tip__leak_model="linear")
    assert base_load_w(rad, 150.0) == pytest.approx(expected, rel=1e-12)
    g = lin.cold_tip__h_w_per_m2_k * lin.cold_tip__leak_area_m2
    assert base_load_w(lin, 150.0) == pytest.approx(g * (lin.cold_tip__ambient_k - 150.0), rel=1e-12)
    # the undriven tip (no refrigeration) balances a detector load with the base load alone
    t_up = undriven_tip_k(rad, 0.5)
    assert base_load_w(rad, t_up) == pytest.approx(-0.5, rel=1e-9)
    assert undriven_tip_k(lin, 0.5) == pytest.approx(lin.cold_tip__ambient_k + 0.5 / g, rel=1e-12)


@pytest.mark.parametrize("model", ["linear", "radiation"])
def test_steady_state_balances_for_each_base_load_model(model):
    p = PARAMS.with_values(cold_tip__leak_model=model)
    op = steady_operating_point(p, 1.6, 0.2)
    assert abs(op.load_w + op.leak_w - op.lift_w) <= 0.01 * op.lift_w
    assert 2.0 < op.cold_tip_k < p.cold_tip__ambient_k
