"""``cryocooler validate --graph``: Tables 1, 2, 3 and the Fig. 7 cool-down through the running ROS graph.

The same experiments as :mod:`cryocooler_ros.model.validation` and :mod:`cryocooler_ros.control.table3`, but run as
scenarios on the four node processes in lock-step simulated time (:func:`cryocooler_ros.runner.run_scenario`), one
after another, each in its own folder. Results are read back from the recorded MCAP (``/cryocooler/plant/state`` at
1 Hz carries the plant's true cold tip and diode-mount temperatures; ``/cryocooler/controller/state`` at the
controller's 1.2 s period its set-point; ``/cryocooler/sensor/temperature`` at 5 Hz the diode reading), because the
housekeeping CSV (1 Hz) carries only the diode reading.

Protocols (what the core does, run by telecommands; sensor noise off so graph and core see the same numbers):

- Table 1: open loop, the currents held one after another, ``table1_segment_s`` each (three t95 of the slowest step);
  the row's value is the plant's cold tip at the end of that current's last segment. The default order
  1.55 -> 1.69 -> 1.83 -> 1.55 -> 1.48 A also gives the Figs 8-10 steps (each from a steady state). The run starts
  from the paper's temperature of the first current, not the model's, so the graph must really reach steady state.
- Table 2: open loop at the current whose no-load steady state is the Table 2 intercept (the data-implied start,
  :func:`~cryocooler_ros.model.validation.table2_baseline_k`), ``table2_settle_s`` to settle (the graph's hot tip
  starts at ambient), then the three 45 s pulses ``table2_spacing_s`` apart; the peak of the diode-mount temperature
  within ``pulse + 60 s`` of each pulse start.
- Fig. 7: open loop from 300 K at :func:`~cryocooler_ros.model.validation.cooldown_current_a` (7.27 W at the warm
  start); the cool-down time is the first time the cold tip is within ``validation.cooldown_band_k`` of its final
  value (the graph's last sample, ``cooldown_s`` into the run; the core uses the exact steady state).
- Table 3: :class:`~cryocooler_ros.control.table3.Table3Setup`'s protocol: open loop at the holding current for
  ``open_loop_s``, IMAGING (closed loop, bumpless) at the initial set-point for ``closed_loop_settle_s``, the set-point
  step, then after ``setpoint_window_s`` the 0.5 W pulse of ``pulse_s``; the core's metric functions on the
  diode-mount temperature. The step's time is the first controller sample that used the new set-point.

Every TC and load time is a multiple of 6 s (1 s housekeeping and 1.2 s controller grids coincide).
"""

from __future__ import annotations

import math
import sys
import tempfile
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

import numpy as np

__all__ = ["GRAPH_TOLERANCE_K", "PARTS", "GraphProtocol", "collect_graph", "cooldown_scenario", "read_run",
           "table1_scenario", "table2_scenario", "table3_scenario"]

GRAPH_TOLERANCE_K = 0.05
"""Graph and core must agree to this (K) on every temperature (issue 7)."""
PARTS: tuple[str, ...] = ("table1", "table2", "cooldown", "table3")
"""The experiments :func:`collect_graph` can run, in the order it runs them."""


@dataclass(frozen=True)
class GraphProtocol:
    """Durations (s) of the graph experiments; every time a multiple of 6 s."""

    table1_order_a: tuple[float, ...] = (1.55, 1.69, 1.83, 1.55, 1.48)
    """Open-loop currents in the order they are held (each Table 1 current at least once)."""
    table1_segment_s: float = 2400.0
    """How long each current is held: three t95 of the slowest step (1.55 -> 1.48 A, t95 ~ 800 s on the radiation
    plant; 1200 s left it 0.09 K short of steady state)."""
    table2_settle_s: float = 600.0
    """Open-loop settling before the first pulse."""
    table2_spacing_s: float = 780.0
    """Pulse start to pulse start (recovery to < 1 mK of the baseline)."""
    table2_after_s: float = 60.0
    """Peak search window after the pulse's end (as the core's pulse_response)."""
    cooldown_s: float = 2400.0
    """Cool-down run length (the final value is read at its end)."""


@dataclass
class RunData:
    """Channels of one graph run read back from its MCAP (times s, temperatures K)."""

    plant: dict[str, np.ndarray]
    controller: dict[str, np.ndarray]
    sensor_t_s: np.ndarray
    sensor_k: np.ndarray
    wall_s: float
    out_dir: Path


# --- scenarios --------------------------------------------------------------------------------------------------
def _base(name: str, duration_s: float, cold_tip_k: float, description: str) -> dict[str, Any]:
    return {"name": name, "description": description, "duration_s": float(duration_s), "time_mode": "sim",
            "initial_state": {"cold_tip_k": float(cold_tip_k), "mode": "OFF"},
            "plant": {"sensor_noise": False}, "record": {"topics": "all", "plots": False}}


def _open_loop(current_a: float, at_s: float = 0.0) -> list[dict[str, Any]]:
    return [{"at_s": at_s, "tc": "open_loop_current_a", "value": float(current_a)},
            {"at_s": at_s, "tc": "mode", "value": "OPEN_LOOP"}]


def table1_scenario(order_a: Sequence[float], segment_s: float, start_k: float) -> dict[str, Any]:
    """Open-loop currents held ``segment_s`` each, from ``start_k``."""
    script = _open_loop(order_a[0])
    script += [{"at_s": k * segment_s, "tc": "open_loop_current_a", "value": float(i)}
               for k, i in enumerate(order_a) if k > 0]
    return {**_base("graph_table1", len(order_a) * segment_s, start_k, "validate --graph: Table 1 / Figs 8-10"),
            "tc_script": script}


def table2_scenario(current_a: float, start_k: float, loads_w: Sequence[float], pulse_s: float,
                    proto: GraphProtocol) -> dict[str, Any]:
    """Open loop at ``current_a`` from ``start_k``, then one ``pulse_s`` pulse per load."""
    starts = [proto.table2_settle_s + k * proto.table2_spacing_s for k in range(len(loads_w))]
    load = [{"at_s": s, "inline": {"type": "pulse", "amplitude_w": float(q), "width_s": float(pulse_s),
                                   "start_s": 0.0}} for s, q in zip(starts, loads_w, strict=True)]
    end = starts[-1] + pulse_s + proto.table2_after_s
    return {**_base("graph_table2", end, start_k, "validate --graph: Table 2 pulses"),
            "tc_script": _open_loop(current_a), "load": load}


def cooldown_scenario(current_a: float, start_k: float, duration_s: float) -> dict[str, Any]:
    """Open loop at ``current_a`` from ``start_k`` (the warm start)."""
    return {**_base("graph_cooldown", duration_s, start_k, "validate --graph: Fig. 7 cool-down"),
            "tc_script": _open_loop(current_a)}


def table3_times(setup: Any) -> dict[str, float]:
    """Scenario times (s) of the Table 3 protocol: closed loop, step, pulse, end."""
    closed = setup.open_loop_s
    step = closed + setup.closed_loop_settle_s
    pulse = step + setup.setpoint_window_s
    return {"closed_s": closed, "step_s": step, "pulse_s": pulse, "end_s": pulse + setup.disturbance_window_s}


def table3_scenario(case: str, holding_current_a: float, setup: Any) -> dict[str, Any]:
    """One Table 3 case (:data:`cryocooler_ros.control.table3.CASES`) as a scenario."""
    from .control.table3 import CASES

    c = CASES[case]
    t = table3_times(setup)
    t0, t1 = setup.initial_setpoint_k, setup.initial_setpoint_k + setup.step_k
    script = [{"at_s": 0.0, "tc": "controller", "value": c["structure"]},
              {"at_s": 0.0, "tc": "kp", "value": float(c["gains.kp"])},
              {"at_s": 0.0, "tc": "ki", "value": float(c["gains.ki"])},
              {"at_s": 0.0, "tc": "setpoint_k", "value": float(t0)},
              *_open_loop(holding_current_a),
              {"at_s": t["closed_s"], "tc": "mode", "value": "IMAGING"},
              {"at_s": t["step_s"], "tc": "setpoint_k", "value": float(t1)}]
    load = [{"at_s": t["pulse_s"], "inline": {"type": "pulse", "amplitude_w": float(setup.load_w),
                                               "width_s": float(setup.pulse_s), "start_s": 0.0}}]
    name = "graph_table3_" + case.replace(".", "p")
    return {**_base(name, t["end_s"], t0, f"validate --graph: Table 3 {case}"), "tc_script": script, "load": load}


# --- running and reading back -----------------------------------------------------------------------------------
def _columns(rows: list[dict[str, Any]], keys: Iterable[str]) -> dict[str, np.ndarray]:
    out = {}
    for k in keys:
        out[k] = np.array([r.get(k, math.nan) if isinstance(r.get(k), (int, float)) else math.nan for r in rows],
                          dtype=float)
    return out


def read_run(out_dir: Path) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray], np.ndarray, np.ndarray]:
    """Plant state, controller state (dicts of arrays) and the diode reading (t s, K) from ``recording.mcap``."""
    from .nodes.common import KELVIN_OFFSET, TOPICS, parse_state
    from .recording import read_mcap

    topics = (TOPICS["plant_state"], TOPICS["controller_state"], TOPICS["temperature"])
    data = read_mcap(out_dir / "recording.mcap", topics)
    plant_rows = [parse_state(m) for _, m in data.get(topics[0], [])]
    ctl_rows = [parse_state(m) for _, m in data.get(topics[1], [])]
    plant = _columns(plant_rows, ("time_s", "cold_tip_k", "sensor_mount_k", "hot_tip_k", "current_a", "load_w",
                                  "input_power_w"))
    ctl = _columns(ctl_rows, ("time_s", "setpoint_k", "filtered_setpoint_k"))
    temps = data.get(topics[2], [])
    sens_t = np.array([m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for _, m in temps], dtype=float)
    sens_k = np.array([m.temperature + KELVIN_OFFSET for _, m in temps], dtype=float)
    return plant, ctl, sens_t, sens_k


def run_graph(data: dict[str, Any], base_dir: Path, out: TextIO = sys.stderr) -> RunData:
    """Run one scenario mapping on the graph in ``base_dir/<name>`` and read it back; raises if it failed."""
    from .errors import CryocoolerError
    from .runner import run_scenario
    from .scenario import parse_scenario

    scenario = parse_scenario(data)
    out_dir = Path(base_dir) / scenario.name
    print(f"validate --graph: running {scenario.name} ({scenario.duration_s:g} s simulated) ...", file=out,
          flush=True)
    res = run_scenario(scenario, out_dir, progress=False, out=out)
    if not res.completed:
        raise CryocoolerError(f"graph run {scenario.name} did not complete: {'; '.join(res.failures) or 'unknown'}"
                              f" (logs in {out_dir / 'logs'})")
    plant, ctl, sens_t, sens_k = read_run(out_dir)
    print(f"validate --graph: {scenario.name} done in {res.wall_time_s:.1f} s wall", file=out, flush=True)
    return RunData(plant, ctl, sens_t, sens_k, res.wall_time_s, out_dir)


def _at(ch: dict[str, np.ndarray], key: str, t_s: float) -> float:
    """The last sample of ``key`` at or before ``t_s``."""
    i = int(np.searchsorted(ch["time_s"], t_s + 1e-9, side="right")) - 1
    return float(ch[key][max(i, 0)])


# --- the experiments --------------------------------------------------------------------------------------------
def graph_table1(p: Any, core: dict[str, Any], proto: GraphProtocol, base: Path, out: TextIO
                 ) -> tuple[list[dict[str, Any]], list[dict[str, Any]], float]:
    """Table 1 rows and the Figs 8-10 steps contained in ``proto.table1_order_a``."""
    from .model.validation import FIGS8_10, TABLE1

    paper = {r[0]: r[1] for r in TABLE1}
    order = proto.table1_order_a
    seg = proto.table1_segment_s
    run = run_graph(table1_scenario(order, seg, paper.get(order[0], p.cold_tip__ambient_k)), base, out)
    pl = run.plant
    core_rows = {r["current_a"]: r for r in core["table1"]}
    rows = []
    for current, exp_k, _ in TABLE1:
        ks = [k for k, i in enumerate(order) if i == current]
        if not ks:
            continue
        end = (ks[-1] + 1) * seg
        g = _at(pl, "cold_tip_k", end)
        drift = g - _at(pl, "cold_tip_k", end - 60.0)
        c = core_rows[current]["model_k"]
        rows.append({"current_a": current, "paper_k": exp_k, "model_k": g, "error_k": g - exp_k, "core_k": c,
                     "graph_minus_core_k": g - c, "drift_last_60s_k": drift})
    figs = []
    core_figs = {(r["from_a"], r["to_a"]): r for r in core.get("figs8_10", [])}
    for name, a, b in FIGS8_10:
        for k in range(1, len(order)):
            if order[k - 1] == a and order[k] == b:
                t0 = k * seg
                sel = (pl["time_s"] >= t0 - 1e-9) & (pl["time_s"] <= (k + 1) * seg + 1e-9)
                t, y = pl["time_s"][sel] - t0, pl["sensor_mount_k"][sel]
                frac = (y - y[0]) / (y[-1] - y[0])
                i63 = int(np.argmax(frac >= 1.0 - math.exp(-1.0)))
                i95 = int(np.argmax(frac >= 0.95))
                cf = core_figs.get((a, b), {})
                figs.append({"figure": name, "from_a": a, "to_a": b, "start_k": float(y[0]), "final_k": float(y[-1]),
                             "t63_s": float(t[i63]), "t95_s": float(t[i95]), "paper_start_k": paper[a],
                             "paper_final_k": paper[b], "start_error_k": float(y[0]) - paper[a],
                             "final_error_k": float(y[-1]) - paper[b], "core_t63_s": cf.get("t63_s"),
                             "core_t95_s": cf.get("t95_s")})
                break
    return rows, figs, run.wall_s


def graph_table2(p: Any, core: dict[str, Any], proto: GraphProtocol, base: Path, out: TextIO
                 ) -> tuple[list[dict[str, Any]], float]:
    """Table 2 rows from the data-implied start."""
    from .model.validation import TABLE2, current_for_steady, table2_baseline_k

    base_k, _ = table2_baseline_k()
    i_b = current_for_steady(p, base_k)
    dur = p.validation__pulse_duration_s
    loads = [r[0] for r in TABLE2]
    run = run_graph(table2_scenario(i_b, base_k, loads, dur, proto), base, out)
    pl = run.plant
    core_rows = {r["load_w"]: r for r in core["table2"]}
    rows = []
    for k, (load, exp_k, _) in enumerate(TABLE2):
        t0 = proto.table2_settle_s + k * proto.table2_spacing_s
        sel = (pl["time_s"] >= t0 - 1e-9) & (pl["time_s"] <= t0 + dur + proto.table2_after_s + 1e-9)
        peak = float(np.max(pl["sensor_mount_k"][sel]))
        ssel = (run.sensor_t_s >= t0 - 1e-9) & (run.sensor_t_s <= t0 + dur + proto.table2_after_s + 1e-9)
        c = core_rows[load]["model_peak_k"]
        rows.append({"load_w": load, "pulse_s": dur, "paper_peak_k": exp_k, "model_peak_k": peak,
                     "error_k": peak - exp_k, "core_peak_k": c, "graph_minus_core_k": peak - c,
                     "diode_peak_k": float(np.max(run.sensor_k[ssel])), "baseline_current_a": i_b,
                     "baseline_k": _at(pl, "sensor_mount_k", t0), "core_baseline_k": core_rows[load]["baseline_k"]})
    return rows, run.wall_s


def graph_cooldown(p: Any, core: dict[str, Any], proto: GraphProtocol, base: Path, out: TextIO
                   ) -> tuple[dict[str, Any], float]:
    """Fig. 7: cool-down time (min) at the 7.27 W current."""
    from .model.validation import COOLDOWN_PAPER_MIN, cooldown_current_a

    i_c = cooldown_current_a(p)
    t_a = p.cold_tip__ambient_k
    run = run_graph(cooldown_scenario(i_c, t_a, proto.cooldown_s), base, out)
    t, y = run.plant["time_s"], run.plant["cold_tip_k"]
    final = float(y[-1])
    excess = y - final - p.validation__cooldown_band_k
    j = int(np.argmax(excess <= 0.0))
    done = float(t[j]) if j == 0 else float(np.interp(0.0, [excess[j], excess[j - 1]], [t[j], t[j - 1]]))
    power = run.plant["input_power_w"]
    c = core["cooldown"]
    return ({"paper_min": COOLDOWN_PAPER_MIN, "model_min": done / 60.0, "input_power_w": c["input_power_w"],
             "graph_initial_power_w": float(power[np.flatnonzero(run.plant["current_a"] > 0)[0]])
             if np.any(run.plant["current_a"] > 0) else None,
             "current_a": i_c, "final_k": final, "core_final_k": c.get("final_k"), "core_min": c["model_min"],
             "graph_minus_core_min": done / 60.0 - c["model_min"],
             "graph_minus_core_final_k": final - c["final_k"] if c.get("final_k") is not None else None},
            run.wall_s)


def graph_table3(p: Any, proto: GraphProtocol, base: Path, out: TextIO, cases: Iterable[str] | None = None
                 ) -> tuple[list[dict[str, Any]], float]:
    """Table 3 rows (``case, response, metric, paper, model``) + ``core`` and ``graph_minus_core``."""
    from .control.metrics import disturbance_info, step_info
    from .control.params import load_controller_params
    from .control.table3 import CASES, METRICS, PAPER_TABLE3, Table3Setup, _holding_current_a, run_case

    setup = Table3Setup()
    flat = load_controller_params()
    i_hold = _holding_current_a(p, setup.initial_setpoint_k, min(flat["drive.current_max_a"],
                                                                  p.drive__max_current_a))
    t = table3_times(setup)
    t1 = setup.initial_setpoint_k + setup.step_k
    band = setup.band_fraction * abs(setup.step_k)
    rows: list[dict[str, Any]] = []
    wall = 0.0
    for case in cases or CASES:
        core_res = run_case(case, flat, p, setup)
        run = run_graph(table3_scenario(case, i_hold, setup), base, out)
        wall += run.wall_s
        pl, ctl = run.plant, run.controller
        stepped = np.flatnonzero(np.abs(ctl["setpoint_k"] - t1) < 1e-9)
        t_step = float(ctl["time_s"][stepped[0]]) if stepped.size else math.nan
        sel = (pl["time_s"] >= t_step - 1e-9) & (pl["time_s"] < t_step + setup.setpoint_window_s)
        sp = step_info(pl["time_s"][sel] - t_step, pl["sensor_mount_k"][sel], initial=setup.initial_setpoint_k,
                       final=t1, band_k=band, resolution_k=setup.resolution_k)
        dsel = (pl["time_s"] >= t["pulse_s"] - 1e-9) & (pl["time_s"] < t["end_s"] + 1e-9)
        dist = disturbance_info(pl["time_s"][dsel] - t["pulse_s"], pl["sensor_mount_k"][dsel], reference=t1,
                                band_k=band)
        got = _table3_metrics(sp, dist)
        want = _table3_metrics(core_res["setpoint_info"], core_res["disturbance_info"])
        for key in METRICS:
            g, c = got[key], want[key]
            rows.append({"case": case, "response": key[0], "metric": key[1], "paper": PAPER_TABLE3[case][key],
                         "model": g, "core": c,
                         "graph_minus_core": None if g is None or c is None else round(g - c, 4),
                         "step_applied_s": t_step - t["step_s"]})
    return rows, wall


def _table3_metrics(sp: dict[str, float], dist: dict[str, float]) -> dict[tuple[str, str], float | None]:
    vals = {("setpoint", "peak_time_s"): sp["peak_time_s"], ("setpoint", "overshoot_k"): sp["overshoot_k"],
            ("setpoint", "settling_s"): sp["settling_time_s"], ("disturbance", "peak_time_s"): dist["peak_time_s"],
            ("disturbance", "peak_k"): dist["peak_k"], ("disturbance", "settling_s"): dist["settling_time_s"]}
    return {k: (round(float(v), 4) if v is not None and math.isfinite(v) else None) for k, v in vals.items()}


def collect_graph(params_path: Path | None = None, parts: Sequence[str] = PARTS, *,
                  proto: GraphProtocol | None = None, work_dir: Path | None = None, table3_cases: Sequence[str] | None
                  = None, out: TextIO = sys.stderr) -> dict[str, Any]:
    """The ``validate --graph --json`` object: the ``validate --json`` keys for the parts run, values from the graph.

    Each row also carries the core's value and ``graph_minus_core``; ``graph`` holds the wall times, the run
    folder and ``max_abs_graph_minus_core_k`` (largest temperature difference over the rows run).
    ``params_path`` is not supported for the graph (the nodes read the installed ``config/plant.yaml``).
    """
    from .errors import ConfigError
    from .model import validation
    from .model.params import PlantParams

    if params_path is not None:
        raise ConfigError("--params is not supported with --graph (the plant node reads config/plant.yaml)")
    unknown = sorted(set(parts) - set(PARTS))
    if unknown:
        raise ConfigError(f"unknown graph validation part(s) {unknown}; known: {', '.join(PARTS)}")
    proto = proto or GraphProtocol()
    p = PlantParams.load()
    core = validation.run_all(p)
    tmp = None
    if work_dir is None:
        tmp = tempfile.TemporaryDirectory(prefix="cryocooler-validate-graph-")
        base = Path(tmp.name)
    else:
        base = Path(work_dir)
    result: dict[str, Any] = {}
    walls: dict[str, float] = {}
    diffs: list[float] = []
    try:
        if "table1" in parts:
            result["table1"], figs, walls["table1"] = graph_table1(p, core, proto, base, out)
            result["figs8_10"] = figs
            diffs += [abs(r["graph_minus_core_k"]) for r in result["table1"]]
        if "table2" in parts:
            result["table2"], walls["table2"] = graph_table2(p, core, proto, base, out)
            diffs += [abs(r["graph_minus_core_k"]) for r in result["table2"]]
        if "cooldown" in parts:
            result["cooldown"], walls["cooldown"] = graph_cooldown(p, core, proto, base, out)
            if result["cooldown"]["graph_minus_core_final_k"] is not None:
                diffs.append(abs(result["cooldown"]["graph_minus_core_final_k"]))
        if "table3" in parts:
            result["table3"], walls["table3"] = graph_table3(p, proto, base, out, table3_cases)
            diffs += [abs(r["graph_minus_core"]) for r in result["table3"]
                      if r["metric"].endswith("_k") and r["graph_minus_core"] is not None]
    finally:
        if tmp is not None:
            tmp.cleanup()
    result["graph"] = {"wall_s": walls, "tolerance_k": GRAPH_TOLERANCE_K,
                       "max_abs_graph_minus_core_k": max(diffs) if diffs else None,
                       "agree": bool(diffs) and max(diffs) <= GRAPH_TOLERANCE_K,
                       "work_dir": None if tmp is not None else str(base)}
    return result
