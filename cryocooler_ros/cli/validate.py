"""``cryocooler validate``: the paper's measurements beside the calibrated model (Tables 1-2, Figs 7-10)."""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Callable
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


def _fmt(v: Any, spec: str = ".2f") -> str:
    return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else format(v, spec)


Column = tuple[str, int, Callable[[dict[str, Any]], str]]


def _col(header: str, width: int, key: str, spec: str) -> Column:
    return header, width, lambda r: _fmt(r[key], spec)


def _table(title: str, rows: list[dict[str, Any]], columns: list[Column]) -> None:
    print(title)
    print("  " + " ".join(f"{h:>{w}}" for h, w, _ in columns))
    for r in rows:
        print("  " + " ".join(f"{f(r):>{w}}" for _, w, f in columns))


def _step(r: dict[str, Any], prefix: str = "") -> str:
    return f"{r[prefix + 'start_k']:.2f}->{r[prefix + 'final_k']:.2f}"


def _print(data: dict[str, Any], graph: bool) -> None:
    """The side-by-side tables; ``graph`` adds the core columns beside the graph's (``cryocooler validate --graph``)."""
    model = "graph K" if graph else "model K"
    core = " (graph, core)" if graph else ""
    if "table1" in data:
        cols = [_col("I (A)", 6, "current_a", ".2f"), _col("paper K", 9, "paper_k", ".2f"),
                _col(model, 9, "model_k", ".3f")]
        if graph:
            cols += [_col("core K", 9, "core_k", ".3f"), _col("g-c K", 8, "graph_minus_core_k", "+.4f")]
        _table(f"Table 1 - steady cold tip vs motor current (no load){core}", data["table1"],
               [*cols, _col("error K", 8, "error_k", "+.3f")])
    if data.get("figs8_10"):
        cols = [("fig", 5, lambda r: str(r["figure"])), ("step A", 11, lambda r: f"{r['from_a']:.2f}->{r['to_a']:.2f}")]
        if not graph:
            cols.append(("paper K", 15, lambda r: _step(r, "paper_")))
        cols += [(model, 15, _step), _col("t63 s", 6, "t63_s", ".0f")]
        if graph:
            cols.append(_col("core", 5, "core_t63_s", ".0f"))
        cols.append(_col("t95 s", 6, "t95_s", ".0f"))
        if graph:
            cols.append(_col("core", 5, "core_t95_s", ".0f"))
        _table(f"Figs 8-10 - open-loop current steps (diode mount){core}", data["figs8_10"], cols)
    if "table2" in data:
        cols = [_col("Q (W)", 7, "load_w", ".4f"), _col("pulse s", 8, "pulse_s", ".1f"),
                _col("paper K", 9, "paper_peak_k", ".2f"), _col(model, 9, "model_peak_k", ".3f")]
        if graph:
            cols += [_col("core K", 9, "core_peak_k", ".3f"), _col("g-c K", 8, "graph_minus_core_k", "+.4f")]
        _table(f"Table 2 - peak diode-mount temperature for a load pulse{core}", data["table2"],
               [*cols, _col("error K", 8, "error_k", "+.3f")])
    if "cooldown" in data:
        c = data["cooldown"]
        line = (f"Fig. 7 - cool-down at {c['input_power_w']:.2f} W: paper {_fmt(c['paper_min'])} min, "
                f"{model.split()[0]} {_fmt(c['model_min'])} min")
        if graph:
            line += (f", core {_fmt(c['core_min'])} min; final {c['final_k']:.3f} K "
                     f"(core {c['core_final_k']:.3f} K)")
        print(line)
    if "table3" in data:
        cols = [("case", 11, lambda r: r["case"]), ("response", 11, lambda r: r["response"]),
                ("metric", 12, lambda r: r["metric"]), _col("paper", 7, "paper", ".2f"),
                _col(model.split()[0], 8, "model", ".2f")]
        if graph:
            cols.append(_col("core", 8, "core", ".2f"))
        _table(f"Table 3 - closed loop{core or ' (paper vs model)'}", data["table3"], cols)


def _run_graph(args: argparse.Namespace) -> int:
    from ..graph_validation import collect_graph

    parts = [p.strip() for p in args.parts.split(",") if p.strip()]
    data = collect_graph(args.params, parts, work_dir=args.keep)
    if args.json:
        print(json.dumps(data, indent=2))
        return 0
    _print(data, graph=True)
    g = data["graph"]
    print(f"graph vs core: largest temperature difference {_fmt(g['max_abs_graph_minus_core_k'])} K "
          f"(tolerance {g['tolerance_k']} K); wall time per experiment "
          + ", ".join(f"{k} {v:.0f} s" for k, v in g["wall_s"].items()))
    return 0


def run(args: argparse.Namespace) -> int:
    """Print the comparison; exit status 0."""
    if args.graph:
        return _run_graph(args)
    data = collect(args.params, args.transients)
    if args.json:
        print(json.dumps(data, indent=2))
        return 0
    _print(data, graph=False)
    return 0
