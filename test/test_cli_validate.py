"""The ``cryocooler validate`` printer: one set of tables for the core and, with core columns, for ``--graph``."""

from __future__ import annotations

import pytest

from cryocooler_ros.cli import validate

GRAPH_DATA = {
    "table1": [{"current_a": 1.48, "paper_k": 159.23, "model_k": 158.8123, "core_k": 158.8101,
                "graph_minus_core_k": 0.0022, "error_k": -0.4177}],
    "figs8_10": [{"figure": "fig8", "from_a": 1.55, "to_a": 1.69, "start_k": 152.1, "final_k": 144.1,
                  "t63_s": 116.0, "core_t63_s": 117.0, "t95_s": 323.0, "core_t95_s": None}],
    "table2": [{"load_w": 0.1188, "pulse_s": 45.0, "paper_peak_k": 140.4, "model_peak_k": 140.3811,
                "core_peak_k": 140.3799, "graph_minus_core_k": 0.0012, "error_k": -0.0189}],
    "cooldown": {"input_power_w": 7.27, "paper_min": 20.0, "model_min": 19.4, "core_min": 19.5, "final_k": 145.7,
                 "core_final_k": 145.71},
    "table3": [{"case": "1dof_kp15", "response": "setpoint", "metric": "overshoot_k", "paper": 3.4, "model": 2.91,
                "core": 2.95}],
}


def test_graph_tables_show_graph_and_core_side_by_side(capsys: pytest.CaptureFixture[str]) -> None:
    validate._print(GRAPH_DATA, graph=True)
    out = capsys.readouterr().out
    t1 = next(line for line in out.splitlines() if line.strip().startswith("1.48"))
    assert t1.split() == ["1.48", "159.23", "158.812", "158.810", "+0.0022", "-0.418"]
    fig8 = next(line for line in out.splitlines() if "fig8" in line)
    assert fig8.split()[-4:] == ["116", "117", "323", "-"]
    assert "graph 19.40 min, core 19.50 min" in out
    assert next(line for line in out.splitlines() if "overshoot_k" in line).split()[-3:] == ["3.40", "2.91", "2.95"]


def test_core_tables_have_no_core_columns(capsys: pytest.CaptureFixture[str]) -> None:
    data = {k: v for k, v in GRAPH_DATA.items()}
    data["figs8_10"] = [{**GRAPH_DATA["figs8_10"][0], "paper_start_k": 151.26, "paper_final_k": 144.66}]
    validate._print(data, graph=False)
    out = capsys.readouterr().out
    assert "core" not in out
    assert "151.26->144.66" in out and "model 19.40 min" in out
    assert next(line for line in out.splitlines() if "overshoot_k" in line).split()[-2:] == ["3.40", "2.91"]
