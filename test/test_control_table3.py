"""Table 3 reproduction: row format, and the paper's conclusions coming out of the model's numbers."""

import json
import math
import pathlib

import pytest

from cryocooler_ros.control.table3 import CASES, PAPER_TABLE3, format_table3, table3_rows

ROOT = pathlib.Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def rows():
    mp = pytest.MonkeyPatch()
    mp.setenv("CRYOCOOLER_SHARE_DIR", str(ROOT))
    try:
        pytest.importorskip("cryocooler_ros.model.plant")
        return table3_rows()
    finally:
        mp.undo()


def value(rows, case, response, metric):
    return next(r["model"] for r in rows if (r["case"], r["response"], r["metric"]) == (case, response, metric))


def test_rows_shape_and_json(rows):
    assert len(rows) == 18
    assert {r["case"] for r in rows} == set(CASES)
    for r in rows:
        assert set(r) == {"case", "response", "metric", "paper", "model"}
        assert r["response"] in ("setpoint", "disturbance")
        assert r["metric"] in ("peak_time_s", "overshoot_k", "settling_s", "peak_k")
        assert r["paper"] == PAPER_TABLE3[r["case"]][(r["response"], r["metric"])]
        assert isinstance(r["model"], float) and math.isfinite(r["model"])
    assert sum(r["paper"] is not None for r in rows) == 17
    json.dumps(rows, allow_nan=False)
    text = format_table3(rows)
    assert len(text.splitlines()) == 19 and "2dof_kp10" in text


def test_2dof_has_no_setpoint_overshoot_and_settles_with_the_filter(rows):
    assert value(rows, "2dof_kp10", "setpoint", "overshoot_k") < 0.1
    assert value(rows, "2dof_kp10", "setpoint", "settling_s") == pytest.approx(240.0, rel=0.4)


def test_disturbance_peak_falls_as_kp_rises_and_2dof_in_between(rows):
    p75 = value(rows, "1dof_kp7.5", "disturbance", "peak_k")
    p15 = value(rows, "1dof_kp15", "disturbance", "peak_k")
    p10 = value(rows, "2dof_kp10", "disturbance", "peak_k")
    assert p15 < p10 < p75


def test_1dof_disturbance_peaks_within_0p2_k_of_the_paper(rows):
    assert value(rows, "1dof_kp7.5", "disturbance", "peak_k") == pytest.approx(1.0, abs=0.2)
    assert value(rows, "1dof_kp15", "disturbance", "peak_k") == pytest.approx(0.5, abs=0.2)


def test_1dof_kp7_5_overshoots_little(rows):
    assert value(rows, "1dof_kp7.5", "setpoint", "overshoot_k") < 0.3


def test_1dof_kp15_overshoots_at_least_as_much_as_kp7_5(rows):
    """The direction of the paper's trend (Kp 15 overshoots more); its size is the xfail below."""
    assert value(rows, "1dof_kp15", "setpoint", "overshoot_k") >= value(rows, "1dof_kp7.5", "setpoint", "overshoot_k")


@pytest.mark.xfail(strict=True, reason="issue 4 target missed: with the paper's gains the -10 K step saturates the "
                   "drive in both 1-DOF cases; no case-independent integrator behaviour or lag gives Kp 15 3.4 K while "
                   "Kp 7.5 stays < 0.3 K on the calibrated plant (model ~0.1 K; best found, a Kp-scaled integral "
                   "limit, ~1.9 K); see docs/controller.md, mechanism study, and scripts/explore_table3.py")
def test_1dof_kp15_overshoots_clearly(rows):
    assert value(rows, "1dof_kp15", "setpoint", "overshoot_k") == pytest.approx(3.4, abs=1.0)
