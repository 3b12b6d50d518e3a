"""Plant API: fast path vs per-cycle model vs solve_ivp, step-size independence, bad input, telemetry, params."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cryocooler_ros.errors import ConfigError, RangeError
from cryocooler_ros.model.params import PLANT_PARAMS, PlantParams
from cryocooler_ros.model.plant import Plant, cooldown_solve_ivp
from cryocooler_ros.model.steady_state import current_for_cold_tip, load_line_fold, steady_state

ROOT = Path(__file__).resolve().parent.parent
YAML = ROOT / "config" / "plant.yaml"
PARAMS = PlantParams.load(YAML)
#: Steepest accepted -dT/dI of the load line (K/A): the calibration bounds it at 1000 K/A (scripts/calibrate_plant.py).
MAX_LOAD_LINE_SLOPE_K_PER_A = 1500.0

TELEMETRY_KEYS = {"cold_tip_k", "hot_tip_k", "stroke_m", "input_power_w", "pressure_swing_pa", "swept_volume_m3",
                  "cycle_work_j", "rejected_heat_w", "lift_w", "leak_w", "current_a", "load_w", "sensor_mount_k",
                  "time_s"}


def test_telemetry_has_the_documented_keys_and_is_finite():
    plant = Plant(PARAMS)
    plant.advance(1.0, 1.6, 0.1)
    tm = plant.telemetry()
    assert set(tm) >= TELEMETRY_KEYS
    assert all(math.isfinite(v) for v in tm.values())
    assert tm["time_s"] == pytest.approx(1.0)
    assert tm["current_a"] == 1.6 and tm["load_w"] == 0.1


def test_fast_path_matches_per_cycle_model_over_a_cooldown_minute():
    a, b = Plant(PARAMS), Plant(PARAMS)
    a.advance(60.0, 1.8, 0.0)
    hist = b.advance_cycles(3000, 1.8, 0.0)
    assert b.time_s == pytest.approx(60.0)
    assert len(hist.cold_tip_k) == 3000
    for x, y in zip(a.state, b.state, strict=True):
        assert x == pytest.approx(y, abs=0.05)
    assert hist.cold_tip_k[-1] == pytest.approx(b.state[0])
    assert np.all(np.diff(hist.cold_tip_k) < 0)  # cooling from 300 K


def test_fast_path_is_independent_of_the_caller_step():
    a, b = Plant(PARAMS, 200.0), Plant(PARAMS, 200.0)
    a.advance(60.0, 1.7, 0.2)
    for _ in range(600):
        b.advance(0.1, 1.7, 0.2)
    for x, y in zip(a.state, b.state, strict=True):
        assert x == pytest.approx(y, abs=1e-4)
    c = Plant(PARAMS, 200.0)
    for _ in range(1000):
        c.advance(0.001, 1.7, 0.2)
    d = Plant(PARAMS, 200.0)
    d.advance(1.0, 1.7, 0.2)
    assert c.state[0] == pytest.approx(d.state[0], abs=1e-6)


def test_fast_path_agrees_with_solve_ivp():
    t, y = cooldown_solve_ivp(PARAMS, 1.8, 600.0, n_out=61)
    plant = Plant(PARAMS)
    for k in range(1, len(t)):
        plant.advance(t[k] - t[k - 1], 1.8, 0.0)
        assert plant.state[0] == pytest.approx(y[0, k], abs=5e-3)


@pytest.mark.parametrize(("dt", "i", "q"), [(float("nan"), 1.5, 0.0), (1.0, -0.1, 0.0), (1.0, 99.0, 0.0),
                                            (1.0, 1.5, float("inf")), (-1.0, 1.5, 0.0), (1.0, 1.5, -1.0)])
def test_bad_inputs_raise_and_leave_state_unchanged(dt, i, q):
    plant = Plant(PARAMS)
    plant.advance(5.0, 1.5, 0.0)
    before = (plant.state, plant.time_s)
    with pytest.raises(RangeError):
        plant.advance(dt, i, q)
    assert (plant.state, plant.time_s) == before


def test_no_temperature_below_zero_or_nan_at_range_extremes():
    for i in (0.0, PARAMS.drive__max_current_a):
        for q in (0.0, PARAMS.drive__max_load_w):
            plant = Plant(PARAMS)
            plant.advance(3600.0, i, q)
            assert all(math.isfinite(s) and s > 0.0 for s in plant.state)


def test_pv_loop_shape():
    plant = Plant(PARAMS, 151.0)
    plant.advance(0.1, 1.55, 0.0)
    v, p = plant.pv_loop(100)
    assert v.shape == p.shape == (100,)
    assert np.all(p > 0)
    assert np.ptp(p) == pytest.approx(plant.telemetry()["pressure_swing_pa"], rel=0.1)


def test_steady_state_dict_and_load_line():
    r = steady_state(PARAMS, 1.6, 0.0)
    assert set(r) >= {"current_a", "load_w", "cold_tip_k", "input_power_w", "stroke_m"}
    warmer = steady_state(PARAMS, 1.6, 0.5)
    assert warmer["cold_tip_k"] > r["cold_tip_k"]
    with pytest.raises(RangeError):
        steady_state(PARAMS, float("nan"), 0.0)


def test_steady_state_decreases_smoothly_with_current():
    currents = np.linspace(1.3, 2.2, 46)
    temps = np.array([steady_state(PARAMS, float(i))["cold_tip_k"] for i in currents])
    slopes = np.diff(temps) / np.diff(currents)
    assert np.all(slopes < 0)
    assert np.max(np.abs(np.diff(slopes))) < 0.5 * np.max(np.abs(slopes))  # no jumps (no hysteresis branch)


@pytest.mark.parametrize("load_w", [0.0, 0.5])
def test_load_line_has_no_fold_on_a_fine_current_grid(load_w):
    # a fold (bistable steady state) shows up as a jump of the warm-start steady state between two grid currents
    # from 0.3 A: below it the barely driven tip sits within ~1 K of ambient and warms slightly with current (copper
    # loss heats the warm end, the regenerator carries it down); docs/plant_model.md
    # up to 2.4 A: the coldest tip (134.2 K) is reached near 2.5 A; beyond that optimum current the NTU regenerator
    # loss and the copper loss grow faster than the lift and the tip warms again (docs/plant_model.md)
    currents = np.round(np.arange(0.3, 2.4 + 1e-9, 0.01), 6)
    temps = np.array([steady_state(PARAMS, float(i), load_w)["cold_tip_k"] for i in currents])
    slopes = np.diff(temps) / np.diff(currents)
    assert np.all(slopes < 0.0)
    assert np.max(-slopes) < MAX_LOAD_LINE_SLOPE_K_PER_A
    # and the exact criterion: the inverse load line I(T_E) falls monotonically (one steady state per current)
    assert np.all(load_line_fold(PARAMS, load_w) < 0.0)  # grid: from the 3 A tip (135.7 K) to ambient


def test_inverse_load_line_round_trips():
    for i in (1.2, 1.48, 1.83, 2.2):
        t = steady_state(PARAMS, i, 0.2)["cold_tip_k"]
        assert current_for_cold_tip(PARAMS, t, 0.2) == pytest.approx(i, rel=1e-6)


def test_fast_path_is_stable_for_long_steps_and_a_fast_sensor_mount():
    fast_mount = PARAMS.with_values(sensor__mount_time_constant_s=0.05)
    a, b = Plant(fast_mount), Plant(fast_mount)
    a.advance(60.0, 1.9, 0.3)
    for _ in range(6000):
        b.advance(0.01, 1.9, 0.3)
    for x, y in zip(a.state, b.state, strict=True):
        assert math.isfinite(x) and x == pytest.approx(y, abs=1e-4)


def test_params_file_ignores_node_shell_keys(tmp_path):
    text = YAML.read_text().replace("    motor:\n", "    sim:\n      rate_hz: 10.0\n    fault:\n      stuck: false\n"
                                    "    lockstep: true\n    lockstep_topic: /clock\n    motor:\n")
    f = tmp_path / "shell.yaml"
    f.write_text(text)
    assert PlantParams.load(f) == PARAMS


def test_steady_state_is_what_the_dynamics_reach():
    plant = Plant(PARAMS)
    for _ in range(3):
        plant.advance(3600.0, 1.69, 0.0)
    assert plant.state[0] == pytest.approx(steady_state(PARAMS, 1.69)["cold_tip_k"], abs=0.01)


def test_params_file_refuses_unknown_and_missing_keys(tmp_path):
    text = YAML.read_text()
    bad = tmp_path / "unknown.yaml"
    bad.write_text(text.replace("    motor:\n", "    motor:\n      bogus_k: 1.0\n"))
    with pytest.raises(ConfigError, match=r"motor\.bogus_k"):
        PlantParams.load(bad)
    missing = tmp_path / "missing.yaml"
    missing.write_text("\n".join(line for line in text.splitlines() if "moving_mass_kg" not in line))
    with pytest.raises(ConfigError, match=r"motor\.moving_mass_kg"):
        PlantParams.load(missing)
    out_of_range = tmp_path / "range.yaml"
    out_of_range.write_text(text.replace("effectiveness: 0.98", "effectiveness: 1.5"))
    with pytest.raises(RangeError, match=r"regenerator\.effectiveness"):
        PlantParams.load(out_of_range)


def test_every_spec_is_a_dataclass_field_and_round_trips():
    assert set(PARAMS.to_dict()) == {s.name for s in PLANT_PARAMS}
    assert PlantParams.from_dict(PARAMS.to_dict()) == PARAMS


def test_over_stroke_protection_lowers_the_drive_current_to_the_stroke_limit():
    """The drive's over-stroke protection: a command whose stroke would exceed ``drive.max_stroke_m`` is applied
    lowered so that the stroke sits at the limit (flagged); below the limit the command is applied unchanged."""
    import dataclasses

    from cryocooler_ros.model.params import PlantParams
    from cryocooler_ros.model.plant import Plant

    p = PlantParams.load()
    free = Plant(p, initial_cold_tip_k=140.0)
    free.advance(0.6, 2.0, 0.0)
    stroke_per_a = free.telemetry()["stroke_m"] / 2.0
    limit = 0.75 * 2.0 * stroke_per_a  # 2 A would exceed it by a third, 1 A stays below
    lp = dataclasses.replace(p, drive__max_stroke_m=limit)
    plant = Plant(lp, initial_cold_tip_k=140.0)
    plant.advance(0.6, 2.0, 0.0)
    tm = plant.telemetry()
    assert tm["stroke_limited"] == 1.0 and tm["commanded_current_a"] == 2.0
    assert tm["current_a"] < 2.0
    assert tm["stroke_m"] == pytest.approx(limit, rel=1e-9)  # at the limit, at every evaluated state
    # a lower drive means less lift: the limited plant ends warmer than the free one
    assert tm["cold_tip_k"] > free.telemetry()["cold_tip_k"]
    plant.advance(0.6, 1.0, 0.0)
    tm = plant.telemetry()
    assert tm["stroke_limited"] == 0.0 and tm["current_a"] == 1.0 == tm["commanded_current_a"]
    assert tm["stroke_m"] < limit


def test_stroke_limit_of_the_gateway_matches_the_plant():
    from cryocooler_ros.config import config_path, load_node_params
    from cryocooler_ros.model.params import PLANT_PARAMS
    from cryocooler_ros.tctm.params import GATEWAY_PARAMS

    plant = load_node_params(config_path("plant.yaml"), "plant_simulator", PLANT_PARAMS)
    gateway = load_node_params(config_path("tctm_gateway.yaml"), "tctm_gateway", GATEWAY_PARAMS)
    assert gateway["limits.max_stroke_m"] == plant["drive.max_stroke_m"]


@pytest.mark.parametrize("h", [0.01, 0.2, 0.6, 5.0, 600.0])
def test_expm_matches_scipy_on_the_fast_path_block_matrices(h):
    from scipy.linalg import expm as scipy_expm

    from cryocooler_ros.model.plant import expm, linear_matrix

    lin = h * linear_matrix(PlantParams.load())
    big = np.zeros((16, 16))
    big[:4, :4] = lin
    big[:4, 4:8] = big[4:8, 8:12] = big[8:12, 12:16] = np.eye(4)
    want = scipy_expm(big)
    assert np.allclose(expm(big), want, rtol=1e-12, atol=1e-12 * np.abs(want).max())


@pytest.mark.parametrize("scale", [1e-3, 0.3, 3.0, 30.0])
def test_expm_matches_scipy_on_random_matrices(scale):
    from scipy.linalg import expm as scipy_expm

    from cryocooler_ros.model.plant import expm

    a = np.random.default_rng(3).normal(size=(6, 6)) * scale
    want = scipy_expm(a)
    assert np.allclose(expm(a), want, rtol=1e-11, atol=1e-11 * np.abs(want).max())
    assert np.array_equal(expm(np.zeros((3, 3))), np.eye(3))


def test_the_fast_path_does_not_import_scipy():
    # scipy.linalg costs ~0.2 s to import: the plant node would pay it on its first step, on the critical path
    code = ("import sys; from cryocooler_ros.model.plant import Plant; from cryocooler_ros.model.params import "
            "PlantParams; p = Plant(PlantParams.load()); p.advance(0.6, 1.5, 0.1); p.advance(0.4, 1.5, 0.1); "
            "print(sorted(m for m in sys.modules if m.startswith('scipy')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_phi_functions_match_the_scalar_formulas_including_a_zero_eigenvalue():
    from cryocooler_ros.model.plant import phi_functions

    z = np.array([-3.7, -0.2, 0.0, 0.5])
    got = phi_functions(np.diag(z), 3)
    with np.errstate(divide="ignore", invalid="ignore"):
        expected = [np.exp(z), (np.exp(z) - 1) / z, (np.exp(z) - 1 - z) / z**2, (np.exp(z) - 1 - z - z**2 / 2) / z**3]
    for k, (m, e) in enumerate(zip(got, expected, strict=True)):
        e[2] = 1.0 / math.factorial(k)  # phi_k(0) = 1/k!
        assert np.allclose(m, np.diag(e), rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("overrides", [{}, {"cold_tip__mount_heat_capacity_j_per_k": 0.0},
                                       {"sensor__mount_time_constant_s": 0.0},
                                       {"cold_tip__mount_heat_capacity_j_per_k": 0.0,
                                        "sensor__mount_time_constant_s": 0.0}])
def test_linear_matrix_is_the_exact_linear_part_of_the_rates(overrides):
    # T_s and T_M (columns 2, 3) enter the rates only linearly (link, diode lag): L holds those columns exactly
    from cryocooler_ros.model import cycle
    from cryocooler_ros.model.plant import linear_matrix, rates

    p = PARAMS.with_values(**overrides)
    g = cycle.geometry(p)
    lin = linear_matrix(p)
    y = np.array([150.0, 305.0, 152.0, 151.0])
    for j in (2, 3):
        dy = np.zeros(4)
        dy[j] = 0.5
        diff = np.subtract(rates(p, g, tuple(y + dy), 1.7, 0.2), rates(p, g, tuple(y), 1.7, 0.2))
        assert np.allclose(diff, lin[:, j] * 0.5, rtol=1e-9, atol=1e-12)
    assert lin[1, 1] == pytest.approx(-p.hot_tip__rejection_conductance_w_per_k / p.hot_tip__heat_capacity_j_per_k)


def _fast_path_tracks_solve_ivp(p, n_out: int) -> tuple[float, float, float, float]:
    """Advance a plant from 300 K at 1.8 A, 0.2 W between the output times of ``cooldown_solve_ivp`` (600 s) and
    check every state against LSODA to 5 mK at each; returns the final state."""
    t, y = cooldown_solve_ivp(p, 1.8, 600.0, load_w=0.2, n_out=n_out)
    plant = Plant(p)
    for k in range(1, len(t)):
        plant.advance(t[k] - t[k - 1], 1.8, 0.2)
        for j in range(4):
            assert plant.state[j] == pytest.approx(y[j, k], abs=5e-3)
    return plant.state


@pytest.mark.parametrize("overrides", [{"cold_tip__mount_heat_capacity_j_per_k": 0.0},
                                       {"sensor__mount_time_constant_s": 0.0},
                                       {"cold_tip__mount_heat_capacity_j_per_k": 0.0,
                                        "sensor__mount_time_constant_s": 0.0}])
def test_single_node_and_direct_diode_fast_path_agree_with_solve_ivp(overrides):
    p = PARAMS.with_values(**overrides)
    t_e, _, t_s, t_m = _fast_path_tracks_solve_ivp(p, n_out=31)
    if p.cold_tip__mount_heat_capacity_j_per_k == 0.0:
        assert t_m == pytest.approx(t_e, abs=1e-9)  # one node: the mount is the tip
    if p.sensor__mount_time_constant_s == 0.0:
        assert t_s == pytest.approx(t_m, abs=1e-9)  # the diode reads the mount directly


def test_fast_path_is_accurate_at_long_sub_steps_on_a_very_stiff_cold_finger():
    # a 100x stiffer tip-mount link (coupled mode ~2.7 ms) and a 10 ms diode, 5 s sub-steps: the linear modes are
    # integrated exactly, so the step is ~2000x the fastest time constant and the result still matches LSODA
    p = PARAMS.with_values(cold_tip__mount_conductance_w_per_k=100.0 * PARAMS.cold_tip__mount_conductance_w_per_k,
                           sensor__mount_time_constant_s=0.01, simulation__max_step_s=5.0)
    _fast_path_tracks_solve_ivp(p, n_out=13)


def test_fast_path_matrix_functions_are_computed_once_per_step_size():
    from cryocooler_ros.model.plant import _etd_coefficients

    p = PARAMS.with_values(simulation__max_step_s=0.4321)  # a sub-step no other test uses
    plant = Plant(p, 150.0)
    plant.advance(0.4321, 1.7, 0.0)
    before = _etd_coefficients.cache_info()
    for _ in range(50):
        plant.advance(0.4321, 1.7, 0.0)
    after = _etd_coefficients.cache_info()
    assert after.misses == before.misses
    assert after.hits - before.hits == 50
