"""Closed-loop simulation against a stand-in first-order thermal plant; shipped controller.yaml loads."""

import numpy as np
import pytest

from cryocooler_ros.control.closed_loop import piecewise, simulate
from cryocooler_ros.control.controller import CryoController
from cryocooler_ros.control.metrics import disturbance_info, step_info
from cryocooler_ros.control.params import CONTROLLER_PARAMS, ControllerConfig, load_controller_params
from cryocooler_ros.paramspec import defaults


class LagPlant:
    """dT/dt = (T0 - g (I - I0) + r q - T)/tau, with a sensor lag ds/dt = (T - s)/tau_s (exact per step)."""

    def __init__(self, t0_k=151.0, i0_a=1.55, g_k_per_a=40.0, r_k_per_w=10.0, tau_s=60.0, tau_sensor_s=3.0):
        self.t0, self.i0, self.g, self.r, self.tau, self.tau_s = t0_k, i0_a, g_k_per_a, r_k_per_w, tau_s, tau_sensor_s
        self.t = self.s = t0_k
        self.calls = []

    def advance(self, dt_s, current_a, load_w):
        self.calls.append((dt_s, current_a, load_w))
        target = self.t0 - self.g * (current_a - self.i0) + self.r * load_w
        self.t = target + (self.t - target) * np.exp(-dt_s / self.tau)
        self.s = self.t + (self.s - self.t) * np.exp(-dt_s / self.tau_s)

    def telemetry(self):
        return {"cold_tip_k": self.t, "sensor_mount_k": self.s}


def closed(structure="1dof", **kw):
    ctl = CryoController(ControllerConfig.from_params(None, structure=structure, drive__gain_a_per_unit=0.01, **kw))
    ctl.set_open_loop(1.55)
    ctl.update(151.0)
    ctl.set_closed_loop(151.0)
    return ctl


def test_integral_action_removes_offset_and_tracks_step():
    plant, ctl = LagPlant(), closed("1dof")
    out = simulate(plant, ctl, duration_s=1500.0, setpoint_k=piecewise([(0, 151.0), (60.0, 146.0)]))
    assert out["cold_tip_k"][-1] == pytest.approx(146.0, abs=0.01)
    assert out["current_a"][-1] == pytest.approx(1.55 + 5.0 / 40.0, abs=1e-3)
    info = step_info(out["t_s"], out["cold_tip_k"], t0_s=60.0, initial=151.0, final=146.0)
    assert np.isfinite(info["settling_time_s"])


def test_sample_and_hold_and_substeps():
    plant, ctl = LagPlant(), closed()
    out = simulate(plant, ctl, duration_s=12.0, substeps=4, load_w=0.5)
    ts = ctl.sample_period_s
    assert len(plant.calls) == 40 and all(c[0] == pytest.approx(ts / 4) for c in plant.calls)
    cur = out["current_a"].reshape(-1, 4)
    assert np.all(cur == cur[:, :1])  # held within each period
    assert np.allclose(np.diff(out["t_s"]), ts / 4)


def test_2dof_no_overshoot_where_1dof_overshoots_and_same_disturbance_path():
    results = {}
    for structure in ("1dof", "2dof"):
        plant, ctl = LagPlant(), closed(structure, gains__kp=15.0, gains__ki=3.0)
        sp = simulate(plant, ctl, duration_s=900.0, setpoint_k=piecewise([(0, 151.0), (12.0, 146.0)]))
        dist = simulate(plant, ctl, duration_s=300.0, load_w=piecewise([(0, 0.0), (12.0, 0.5), (42.0, 0.0)]))
        results[structure] = (
            step_info(sp["t_s"], sp["cold_tip_k"], t0_s=12.0, initial=151.0, final=146.0),
            disturbance_info(dist["t_s"], dist["cold_tip_k"], t0_s=12.0, reference=146.0, band_k=0.1),
        )
    assert results["1dof"][0]["overshoot_k"] > 0.2
    assert results["2dof"][0]["overshoot_k"] < 0.5 * results["1dof"][0]["overshoot_k"]
    # the load path does not pass through the set-point filter
    assert results["2dof"][1]["peak_k"] == pytest.approx(results["1dof"][1]["peak_k"], rel=0.05)


def test_shipped_params_file_loads_and_uses_paper_gains(monkeypatch):
    import pathlib

    monkeypatch.setenv("CRYOCOOLER_SHARE_DIR", str(pathlib.Path(__file__).resolve().parent.parent))
    params = load_controller_params()
    assert set(params) == set(defaults(CONTROLLER_PARAMS))
    assert (params["gains.kp"], params["gains.ki"], params["setpoint_filter.a"]) == (10.0, 0.3, 0.98)
    assert params["structure"] == "2dof"
    CryoController.from_params(params)
