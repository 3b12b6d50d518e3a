"""Scenario metrics on synthetic signals whose answers follow from their formulas."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from cryocooler_ros.errors import RangeError
from cryocooler_ros.run_metrics import closed_loop_mask, scenario_metrics
from cryocooler_ros.tctm.dictionary import MODES

DT = 1.0  # s, sample period of the synthetic runs
T_CLOSE, T_STEP, T_LOAD, PULSE_S, T_END = 100.0, 300.0, 600.0, 60.0, 1000.0
SP0, SP1, TAU, BAND = 150.0, 145.0, 20.0, 0.1
BUMP_K, BUMP_AT, BUMP_W = 0.5, 18.0, 8.0  # disturbance: Gaussian bump, peak 0.5 K, 18 s after the load step
P_OPEN, P_CLOSED = 10.0, 5.0


def _run() -> dict[str, np.ndarray]:
    """COOLDOWN ramp to 150 K, IMAGING from T_CLOSE, step 150 -> 145 K at T_STEP, 0.5 W pulse at T_LOAD."""
    t = np.arange(0.0, T_END + DT / 2, DT)
    sp = np.where(t < T_STEP, SP0, SP1)
    sp[(t >= 50.0) & (t < 60.0)] = SP0 + 1.0  # a set-point TC during COOLDOWN: not a step response
    y = np.where(t < T_CLOSE, 300.0 - (300.0 - SP0) * t / T_CLOSE, SP0)
    after = t >= T_STEP
    y[after] = SP1 + (SP0 - SP1) * np.exp(-(t[after] - T_STEP) / TAU)
    y += BUMP_K * np.exp(-(((t - T_LOAD - BUMP_AT) / BUMP_W) ** 2))
    load = np.where((t >= T_LOAD) & (t < T_LOAD + PULSE_S), 0.5, 0.0)
    mode = np.where(t < T_CLOSE, "COOLDOWN", "IMAGING")
    return {"time_s": t, "cold_tip_k": y, "setpoint_k": sp, "filtered_setpoint_k": sp.copy(), "load_w": load,
            "input_power_w": np.where(t < T_CLOSE, P_OPEN, P_CLOSED), "mode": mode}


def test_setpoint_step_metrics():
    m = scenario_metrics(_run(), band_k=BAND)
    assert m["ignored_setpoint_changes"] == 2
    (step,) = m["setpoint_steps"]
    assert step["t_s"] == T_STEP and (step["from_k"], step["to_k"]) == (SP0, SP1)
    assert step["window_s"] == pytest.approx(T_LOAD - DT - T_STEP)
    # first-order response: inside the band from x >= tau ln(step/band); first sample after the last outside
    settle = math.ceil(TAU * math.log((SP0 - SP1) / BAND) / DT) * DT
    assert step["settling_time_s"] == pytest.approx(settle, abs=1e-9)
    rise = (math.ceil(-TAU * math.log(0.1) / DT) - math.ceil(-TAU * math.log(0.9) / DT)) * DT
    assert step["rise_time_s"] == pytest.approx(rise, abs=1e-9)
    assert step["overshoot_k"] == 0.0 and step["band_k"] == BAND


def test_disturbance_metrics():
    m = scenario_metrics(_run(), band_k=BAND)
    lead, trail = m["disturbances"]
    assert (lead["t_s"], lead["from_w"], lead["to_w"], lead["closed_loop"]) == (T_LOAD, 0.0, 0.5, True)
    assert lead["reference_k"] == SP1
    residual = (SP0 - SP1) * math.exp(-(T_LOAD - T_STEP) / TAU)  # what is left of the step response
    assert lead["peak_k"] == pytest.approx(BUMP_K, abs=2 * residual)
    assert lead["peak_time_s"] == BUMP_AT
    assert lead["peak_temperature_k"] == pytest.approx(SP1 + BUMP_K, abs=2 * residual)
    half_width = BUMP_W * math.sqrt(math.log(BUMP_K / BAND))  # |x| beyond this: inside the band
    assert lead["settling_time_s"] == pytest.approx(BUMP_AT + math.floor(half_width) + DT, abs=1e-9)
    assert trail["t_s"] == T_LOAD + PULSE_S and trail["to_w"] == 0.0
    assert trail["peak_k"] < BAND and trail["settling_time_s"] == 0.0


def test_deviation_band_and_power():
    m = scenario_metrics(_run(), band_k=BAND)
    assert m["closed_loop_s"] == pytest.approx(T_END - T_CLOSE)
    assert m["max_deviation_k"] == pytest.approx(SP0 - SP1) and m["max_deviation_time_s"] == T_STEP
    assert m["max_deviation_signed_k"] == pytest.approx(SP0 - SP1)
    out_step = math.ceil(TAU * math.log((SP0 - SP1) / BAND) / DT)  # samples outside after the step
    out_bump = 2 * math.floor(BUMP_W * math.sqrt(math.log(BUMP_K / BAND))) + 1
    in_band = (T_END - T_CLOSE) - (out_step + out_bump) * DT
    assert m["time_in_band_s"] == pytest.approx(in_band)
    assert m["time_in_band_fraction"] == pytest.approx(in_band / (T_END - T_CLOSE))
    assert m["time_in_band_filtered_s"] == pytest.approx(in_band)
    assert m["mean_power_w"] == pytest.approx((P_OPEN * T_CLOSE + P_CLOSED * (T_END - T_CLOSE)) / T_END)
    assert m["mean_power_closed_loop_w"] == pytest.approx(P_CLOSED)


def test_wider_settle_band_shortens_settling():
    narrow = scenario_metrics(_run(), band_k=BAND)["setpoint_steps"][0]["settling_time_s"]
    wide = scenario_metrics(_run(), band_k=BAND, settle_band_k=0.5)["setpoint_steps"][0]["settling_time_s"]
    assert wide == pytest.approx(math.ceil(TAU * math.log((SP0 - SP1) / 0.5) / DT) * DT) and wide < narrow


def test_unsettled_step_gives_none_and_json():
    ch = _run()
    ch["cold_tip_k"][ch["time_s"] >= T_STEP] = SP0  # never moves: neither rise nor settling
    m = scenario_metrics(ch)
    step = m["setpoint_steps"][0]
    assert step["settling_time_s"] is None and step["rise_time_s"] is None
    json.dumps(m, allow_nan=False)
    json.dumps(scenario_metrics(_run()), allow_nan=False)


def test_open_loop_pulse_peak_temperature():
    """Figs 11-13: a load pulse in open loop; reference = temperature before the pulse, peak at the trailing edge."""
    t = np.arange(0.0, 300.0, DT)
    on = (t >= 100.0) & (t < 145.0)
    x = np.clip(t - 100.0, 0.0, 45.0)
    y = 140.0 + 0.5 * (1.0 - np.exp(-x / 10.0)) * np.where(t < 145.0, 1.0, np.exp(-(t - 145.0) / 10.0))
    m = scenario_metrics({"time_s": t, "cold_tip_k": y, "load_w": np.where(on, 0.2205, 0.0),
                          "mode": np.full(t.size, "OPEN_LOOP")})
    lead, _trail = m["disturbances"]
    assert lead["closed_loop"] is False and lead["reference_k"] == 140.0
    assert lead["peak_time_s"] == 44.0
    assert lead["peak_temperature_k"] == pytest.approx(140.0 + 0.5 * (1.0 - math.exp(-4.4)), abs=1e-12)
    assert m["closed_loop_s"] == 0.0 and m["time_in_band_s"] is None and m["max_deviation_k"] is None


def test_load_ramp_is_one_event():
    t = np.arange(0.0, 100.0, DT)
    load = np.clip((t - 20.0) / 10.0, 0.0, 1.0)  # ramp 20 s .. 30 s
    m = scenario_metrics({"time_s": t, "cold_tip_k": np.full(t.size, 150.0), "load_w": load})
    (ev,) = m["disturbances"]
    assert ev["t_s"] == 21.0 and (ev["from_w"], ev["to_w"]) == (0.0, 1.0)


def test_closed_loop_mask_names_and_codes():
    names = np.array(["OFF", "cooldown", "imaging", "STANDBY", "closed_loop", "open_loop", "SAFE"])
    assert closed_loop_mask(names, names.size).tolist() == [False, False, True, True, True, False, False]
    codes = np.array([*range(len(MODES)), np.nan, 99.0])
    expect = [m in ("IMAGING", "STANDBY") for m in MODES] + [False, False]
    assert closed_loop_mask(codes, codes.size).tolist() == expect


def test_refusals():
    t = np.arange(5.0)
    with pytest.raises(RangeError, match="cold_tip_k"):
        scenario_metrics({"time_s": t})
    with pytest.raises(RangeError, match="increasing"):
        scenario_metrics({"time_s": t[::-1], "cold_tip_k": t})
    with pytest.raises(RangeError, match="band_k"):
        scenario_metrics({"time_s": t, "cold_tip_k": t}, band_k=0.0)
    with pytest.raises(RangeError, match="load_w"):
        scenario_metrics({"time_s": t, "cold_tip_k": t, "load_w": t[:3]})
