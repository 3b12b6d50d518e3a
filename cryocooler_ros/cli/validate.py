"""``cryocooler validate``: the paper's measurements beside the calibrated model (Tables 1-2, Figs 7-10)."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

NAME = "validate"
HELP = "compare the calibrated plant with the paper (Table 1, Table 2, Figs 7-10); --json for one JSON object"


def configure(parser: argparse.ArgumentParser) -> None:
    """Add the subcommand's options."""
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of tables")
    parser.add_argument("--params", type=Path, default=None, help="plant params file (default: shipped plant.yaml)")
    parser.add_argument("--transients", action="store_true", help="include the Figs 8-10 traces in --json")
    parser.add_argument("--graph", action="store_true",
                        help="run the experiments through the running ROS graph (four node processes, simulated "
                        "time) and show graph beside core; run it inside scripts/netns_exec.sh")
    parser.add_argument("--parts", default=",".join(("table1", "table2", "cooldown", "table3")),
                        help="with --graph: comma-separated experiments to run (table1,table2,cooldown,table3)")
    parser.add_argument("--keep", type=Path, default=None,
                        help="with --graph: keep the runs (MCAP, CSV, logs) in this folder instead of a temporary one")


def _table3() -> list[dict[str, Any]] | None:
    try:
        from ..control.table3 import table3_rows
    except ImportError:
        return None
    return table3_rows()


def collect(params_path: Path | None = None, transients: bool = False) -> dict[str, Any]:
    """The ``--json`` object: table1, table2, cooldown, figs8_10 (+ table3 when the controller provides it)."""
    from ..model import validation
    from ..model.params import PlantParams

    p = PlantParams.load(params_path)
    res = validation.run_all(p)
    out: dict[str, Any] = {
        "table1": [{k: r[k] for k in ("current_a", "paper_k", "model_k", "error_k")} for r in res["table1"]],
        "table2": [{k: r[k] for k in ("load_w", "pulse_s", "paper_peak_k", "model_peak_k", "error_k")}
                   for r in res["table2"]],
        "cooldown": {k: res["cooldown"][k] for k in ("paper_min", "model_min", "input_power_w")},
        "figs8_10": [{k: v for k, v in r.items() if transients or k not in ("time_s", "sensor_k")}
                     for r in res["figs8_10"]],
    }
    t3 = _table3()
    if t3 is not None:
        out["table3"] = t3
    return out


def _fmt(v: Any) -> str:
    return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.2f}"


def _run_graph(args: argparse.Namespace) -> int:
    from ..graph_validation import collect_graph

    parts = [p.strip() for p in args.parts.split(",") if p.strip()]
    data = collect_graph(args.params, parts, work_dir=args.keep)
    if args.json:
        print(json.dumps(data, indent=2))
        return 0
    if "table1" in data:
        print("Table 1 - steady cold tip vs motor current (no load), graph beside core")
        print(f"  {'I (A)':>6} {'paper K':>9} {'graph K':>9} {'core K':>9} {'g-c K':>8} {'error K':>8}")
        for r in data["table1"]:
            print(f"  {r['current_a']:6.2f} {r['paper_k']:9.2f} {r['model_k']:9.3f} {r['core_k']:9.3f} "
                  f"{r['graph_minus_core_k']:+8.4f} {r['error_k']:+8.3f}")
    if data.get("figs8_10"):
        print("Figs 8-10 - open-loop current steps (diode mount), graph beside core")
        print(f"  {'fig':>5} {'step A':>11} {'graph K':>15} {'t63 s':>6} {'core':>5} {'t95 s':>6} {'core':>5}")
        for r in data["figs8_10"]:
            print(f"  {r['figure']:>5} {r['from_a']:.2f}->{r['to_a']:.2f} {r['start_k']:7.2f}->{r['final_k']:6.2f} "
                  f"{r['t63_s']:6.0f} {_fmt0(r['core_t63_s']):>5} {r['t95_s']:6.0f} {_fmt0(r['core_t95_s']):>5}")
    if "table2" in data:
        print("Table 2 - peak diode-mount temperature for a load pulse, graph beside core")
        print(f"  {'Q (W)':>7} {'pulse s':>8} {'paper K':>9} {'graph K':>9} {'core K':>9} {'g-c K':>8} {'error K':>8}")
        for r in data["table2"]:
            print(f"  {r['load_w']:7.4f} {r['pulse_s']:8.1f} {r['paper_peak_k']:9.2f} {r['model_peak_k']:9.3f} "
                  f"{r['core_peak_k']:9.3f} {r['graph_minus_core_k']:+8.4f} {r['error_k']:+8.3f}")
    if "cooldown" in data:
        c = data["cooldown"]
        print(f"Fig. 7 - cool-down at {c['input_power_w']:.2f} W: paper {_fmt(c['paper_min'])} min, graph "
              f"{_fmt(c['model_min'])} min, core {_fmt(c['core_min'])} min; final {c['final_k']:.3f} K "
              f"(core {c['core_final_k']:.3f} K)")
    if "table3" in data:
        print("Table 3 - closed loop (paper, graph, core)")
        for r in data["table3"]:
            print(f"  {r['case']:>11} {r['response']:>11} {r['metric']:>12} {_fmt(r['paper']):>7} "
                  f"{_fmt(r['model']):>8} {_fmt(r['core']):>8}")
    g = data["graph"]
    print(f"graph vs core: largest temperature difference {_fmt(g['max_abs_graph_minus_core_k'])} K "
          f"(tolerance {g['tolerance_k']} K); wall time per experiment "
          + ", ".join(f"{k} {v:.0f} s" for k, v in g["wall_s"].items()))
    return 0


def _fmt0(v: Any) -> str:
    return "-" if v is None else f"{v:.0f}"


def run(args: argparse.Namespace) -> int:
    """Print the comparison; exit status 0."""
    if args.graph:
        return _run_graph(args)
    data = collect(args.params, args.transients)
    if args.json:
        print(json.dumps(data, indent=2))
        return 0
    print("Table 1 - steady cold tip vs motor current (no load)")
    print(f"  {'I (A)':>6} {'paper K':>9} {'model K':>9} {'error K':>8}")
    for r in data["table1"]:
        print(f"  {r['current_a']:6.2f} {r['paper_k']:9.2f} {r['model_k']:9.2f} {r['error_k']:+8.3f}")
    print("Table 2 - peak sensor temperature for a load pulse")
    print(f"  {'Q (W)':>7} {'pulse s':>8} {'paper K':>9} {'model K':>9} {'error K':>8}")
    for r in data["table2"]:
        print(f"  {r['load_w']:7.4f} {r['pulse_s']:8.1f} {r['paper_peak_k']:9.2f} {r['model_peak_k']:9.2f} "
              f"{r['error_k']:+8.3f}")
    c = data["cooldown"]
    print(f"Fig. 7 - cool-down at {c['input_power_w']:.2f} W: paper {_fmt(c['paper_min'])} min, "
          f"model {_fmt(c['model_min'])} min")
    print("Figs 8-10 - open-loop current steps (sensor reading)")
    print(f"  {'fig':>5} {'step A':>11} {'paper K':>15} {'model K':>15} {'t63 s':>6} {'t95 s':>6}")
    for r in data["figs8_10"]:
        print(f"  {r['figure']:>5} {r['from_a']:.2f}->{r['to_a']:.2f} {r['paper_start_k']:7.2f}->"
              f"{r['paper_final_k']:6.2f} {r['start_k']:7.2f}->{r['final_k']:6.2f} {r['t63_s']:6.0f} "
              f"{r['t95_s']:6.0f}")
    if "table3" in data:
        print("Table 3 - closed loop (paper vs model)")
        for r in data["table3"]:
            print(f"  {r['case']:>11} {r['response']:>11} {r['metric']:>12} {_fmt(r['paper']):>7} "
                  f"{_fmt(r['model']):>7}")
    return 0
