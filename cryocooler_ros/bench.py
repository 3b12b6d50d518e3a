"""``cryocooler bench``: speed, determinism, real-time latency and jitter, bring-up time and memory, in one run.

A benchmark, never a pass/fail test: every figure is measured and printed. What is measured:

- ``graph_speedup``: simulated s / wall s of a closed-loop scenario (:func:`bench_scenario`, 1 h; ``--quick``
  shorter) on the full graph in lock-step simulated time, recording included (``cryocooler run`` end to end: start,
  run, stop, post-processing without plots); ``graph_loop_speedup``: the same without bring-up and shut-down (from
  the first ``/clock`` message to the recorder's final sync).
- ``deterministic``: the same scenario run twice gives byte-identical housekeeping CSVs.
- ``latency_ms``: in real time, from the receipt of a diode sample on ``/cryocooler/sensor/temperature`` to the
  receipt of the next current command on ``/cryocooler/cmd/current_a`` (both by one in-process client, so transport
  delays cancel). The controller samples on its own 1.2 s timer and the sensor runs at 5 Hz, so this includes the
  phase between the two timers (up to one sensor period) as well as processing; ``processing_latency_ms`` is the same
  from the sample's header stamp (the plant's clock) and ``sample_phase`` is not separated from it.
- ``jitter_ms``: p99 of |receipt interval of current commands - controller period| in real time.
- ``bringup_s``: from the start of the real-time run (before the node processes start) to the first current command
  received while the controller reports closed loop (COOLDOWN from the set-point, so it includes the gateway's
  hand-over persistence); ``bringup_first_command_s``: to the first current command of any mode.
- ``rss_mib_per_node``: the largest VmRSS (``/proc/<pid>/status``) of each node process during the real-time run.
- ``model_cooldown_s``: wall time of a 20-min cool-down on the plant's fast path (:meth:`Plant.advance`, ETDRK4);
  ``solve_ivp_cooldown_s``: the same equations through :func:`cooldown_solve_ivp` (LSODA); best of ``repeats``.
"""

from __future__ import annotations

import math
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any, TextIO

import numpy as np

__all__ = ["bench_scenario", "measure_model", "measure_realtime", "measure_speedup", "run_bench"]

_MIB = 1024.0 * 1024.0


def bench_scenario(duration_s: float, *, realtime: bool = False) -> dict[str, Any]:
    """Closed loop at 145 K (2-DOF, short COOLDOWN hand-over from 146 K), the three Table 2 pulses, noise on.

    In real time the plant starts at the set-point (140 K), so COOLDOWN hands over to IMAGING after its persistence.
    """
    if realtime:
        return {"name": "bench_realtime", "description": "bench: real-time closed loop", "duration_s": duration_s,
                "time_mode": "real", "initial_state": {"cold_tip_k": 140.0, "mode": "OFF"},
                "tc_script": [{"at_s": 0.0, "tc": "setpoint_k", "value": 140.0},
                              {"at_s": 0.0, "tc": "mode", "value": "COOLDOWN"}],
                "plant": {"sensor_noise": True, "seed": 1}, "record": {"plots": False}}
    pulses = ("table2_pulse_118p8mw", "table2_pulse_220p5mw", "table2_pulse_330mw")
    step = duration_s / (len(pulses) + 1)
    return {"name": "bench_closed_loop", "description": "bench: closed loop, set-point 145 K, three load pulses",
            "duration_s": duration_s, "time_mode": "sim", "initial_state": {"cold_tip_k": 146.0, "mode": "OFF"},
            "tc_script": [{"at_s": 0.0, "tc": "setpoint_k", "value": 145.0},
                          {"at_s": 0.0, "tc": "mode", "value": "COOLDOWN"}],
            "load": [{"at_s": round((k + 1) * step), "profile": name} for k, name in enumerate(pulses)],
            "plant": {"sensor_noise": True, "seed": 7}, "record": {"plots": False}}


def measure_speedup(duration_s: float, base: Path, out: TextIO = sys.stderr) -> dict[str, Any]:
    """Run :func:`bench_scenario` twice in simulated time: speed-up of each run and whether the CSVs are identical."""
    from .runner import run_scenario
    from .scenario import parse_scenario

    scenario = parse_scenario(bench_scenario(duration_s))
    runs = []
    for k in range(2):
        d = base / f"speedup_{k}"
        t0 = time.monotonic()
        res = run_scenario(scenario, d, progress=False, out=out)
        wall = time.monotonic() - t0
        csv = d / "housekeeping.csv"
        runs.append({"completed": res.completed, "sim_s": res.sim_time_s, "wall_s": wall, "loop_s": res.loop_wall_s,
                     "runner_wall_s": res.wall_time_s, "csv": csv.read_bytes() if csv.exists() else b"",
                     "failures": res.failures})
        print(f"bench: simulated run {k + 1}: {res.sim_time_s:g} s in {wall:.1f} s wall", file=out, flush=True)
    ok = all(r["completed"] for r in runs)
    return {
        "graph_speedup": duration_s / runs[0]["wall_s"] if ok else None,
        "graph_speedup_second_run": duration_s / runs[1]["wall_s"] if ok else None,
        "graph_wall_s": [r["wall_s"] for r in runs],
        "graph_loop_speedup": duration_s / runs[0]["loop_s"] if ok and runs[0]["loop_s"] else None,
        "graph_loop_wall_s": [r["loop_s"] for r in runs],
        "deterministic": ok and runs[0]["csv"] == runs[1]["csv"] and len(runs[0]["csv"]) > 0,
        "csv_rows": runs[0]["csv"].count(b"\n") - 1,
        "failures": [f for r in runs for f in r["failures"]],
    }


def _children_rss(parent: int, names: tuple[str, ...]) -> dict[str, float]:
    """VmRSS (MiB) of the direct children of ``parent`` that run one of ``names`` (a node's console script)."""
    out: dict[str, float] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
            if int(fields[1]) != parent:
                continue
            pid_dir = stat.parent
            argv = [Path(a.decode()).name for a in (pid_dir / "cmdline").read_bytes().split(b"\0")[:3]]
            name = next((a for a in argv if a in names), None)
            if name is None:
                continue
            for line in (pid_dir / "status").read_text().splitlines():
                if line.startswith("VmRSS:"):
                    out[name] = int(line.split()[1]) * 1024 / _MIB
        except (OSError, IndexError, ValueError):
            continue
    return out


def _pct(values: list[float], q: float) -> float | None:
    return float(np.percentile(values, q)) if values else None


def measure_realtime(duration_s: float, base: Path, out: TextIO = sys.stderr) -> dict[str, Any]:
    """Real-time run of the full graph with an in-process client timing samples and commands."""
    import os

    from diagnostic_msgs.msg import DiagnosticStatus
    from sensor_msgs.msg import Temperature
    from std_msgs.msg import Float64

    from .nodes.common import TOPICS, parse_state
    from .ros.client import GraphClient
    from .runner import NODES, run_scenario
    from .scenario import parse_scenario

    scenario = parse_scenario(bench_scenario(duration_s, realtime=True))
    samples: list[tuple[float, float]] = []  # (receipt monotonic s, stamp wall s)
    commands: list[float] = []
    closed: list[float] = []  # receipt times of controller states in closed loop
    rss: dict[str, float] = {}
    stop = threading.Event()
    client = GraphClient("bench")

    def on_sample(msg: Temperature) -> None:
        samples.append((time.monotonic(), msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9 - time.time()
                        + time.monotonic()))

    def on_command(msg: Float64) -> None:
        commands.append(time.monotonic())

    def on_state(msg: DiagnosticStatus) -> None:
        if parse_state(msg).get("mode") == "closed_loop":
            closed.append(time.monotonic())

    from .ros.qos import STREAM

    client.node.create_subscription(Temperature, TOPICS["temperature"], on_sample, STREAM)
    client.node.create_subscription(Float64, TOPICS["current_cmd"], on_command, STREAM)
    client.node.create_subscription(DiagnosticStatus, TOPICS["controller_state"], on_state, STREAM)

    def spin() -> None:
        last_rss = 0.0
        while not stop.is_set():
            client.executor.spin_once(timeout_sec=0.02)
            if time.monotonic() - last_rss > 1.0:
                last_rss = time.monotonic()
                for k, v in _children_rss(os.getpid(), NODES).items():
                    rss[k] = max(rss.get(k, 0.0), v)

    thread = threading.Thread(target=spin, daemon=True)
    thread.start()
    t_start = time.monotonic()
    try:
        res = run_scenario(scenario, base / "realtime", realtime=True, progress=False, out=out)
    finally:
        stop.set()
        thread.join(timeout=5.0)
        client.close()
    print(f"bench: real-time run: {len(samples)} samples, {len(commands)} commands", file=out, flush=True)
    from .control.params import load_controller_params

    period = float(load_controller_params()["sample_period_s"])
    recv = np.array([s[0] for s in samples])
    stamps = np.array([s[1] for s in samples])
    lat, proc = [], []
    for c in commands:
        i = int(np.searchsorted(recv, c, side="right")) - 1
        if i >= 0 and c - recv[i] < period:
            lat.append((c - recv[i]) * 1e3)
            proc.append((c - stamps[i]) * 1e3)
    cmd = np.array(commands)
    jit = list(np.abs(np.diff(cmd) - period) * 1e3) if cmd.size > 2 else []
    # the controller publishes a sample's command, then its state: the first closed-loop state's command is the
    # last command received before it
    first_closed = [max([c for c in commands if c <= closed[0]], default=closed[0])] if closed else []
    return {
        "latency_ms": {"median": _pct(lat, 50), "p99": _pct(lat, 99)},
        "processing_latency_ms": {"median": _pct(proc, 50), "p99": _pct(proc, 99)},
        "jitter_ms": {"p99": _pct(jit, 99), "median": _pct(jit, 50), "max": max(jit) if jit else None},
        "bringup_s": (first_closed[0] - t_start) if first_closed else None,
        "bringup_first_command_s": (commands[0] - t_start) if commands else None,
        "rss_mib_per_node": {k: round(v, 1) for k, v in sorted(rss.items())},
        "realtime_completed": res.completed,
        "realtime_samples": len(samples),
        "realtime_commands": len(commands),
    }


def measure_model(duration_s: float = 1200.0, repeats: int = 3) -> dict[str, Any]:
    """A cool-down of ``duration_s`` from ambient at the 7.27 W current: fast path vs ``solve_ivp`` (best of n)."""
    from .model.params import PlantParams
    from .model.plant import Plant, cooldown_solve_ivp
    from .model.validation import cooldown_current_a

    p = PlantParams.load()
    i_c = cooldown_current_a(p)
    fast, ivp = math.inf, math.inf
    end_fast = end_ivp = math.nan
    for _ in range(repeats):
        t0 = time.perf_counter()
        plant = Plant(p, initial_cold_tip_k=p.cold_tip__ambient_k)
        plant.advance(duration_s, i_c, 0.0)
        fast = min(fast, time.perf_counter() - t0)
        end_fast = plant.state[0]
        t0 = time.perf_counter()
        _, y = cooldown_solve_ivp(p, i_c, duration_s, initial_cold_tip_k=p.cold_tip__ambient_k)
        ivp = min(ivp, time.perf_counter() - t0)
        end_ivp = float(y[0, -1])
    return {"model_cooldown_s": fast, "solve_ivp_cooldown_s": ivp, "model_speedup_vs_solve_ivp": ivp / fast,
            "model_vs_solve_ivp_final_k": end_fast - end_ivp}


#: Groups of figures :func:`run_bench` can be limited to (``cryocooler bench --only``).
GROUPS = ("graph_speedup", "realtime", "model")


def run_bench(quick: bool = False, out: TextIO = sys.stderr, work_dir: Path | None = None,
              only: tuple[str, ...] | None = None) -> dict[str, Any]:
    """Every figure of the module docstring as one JSON-serialisable dict (``only``: those groups of :data:`GROUPS`;
    ``graph_speedup`` includes ``deterministic``)."""
    wanted = set(only or GROUPS)
    unknown = wanted - set(GROUPS)
    if unknown:
        raise ValueError(f"unknown benchmark group(s) {sorted(unknown)}; known: {', '.join(GROUPS)}")
    sim_s = 600.0 if quick else 3600.0
    rt_s = 8.0 if quick else 20.0
    result: dict[str, Any] = {"quick": quick, "speedup_scenario_s": sim_s, "realtime_s": rt_s}
    if "model" in wanted:
        result.update(measure_model(repeats=1 if quick else 3))
    with tempfile.TemporaryDirectory(prefix="cryocooler-bench-") as tmp:
        base = Path(work_dir) if work_dir is not None else Path(tmp)
        if "graph_speedup" in wanted:
            result.update(measure_speedup(sim_s, base, out))
        if "realtime" in wanted:
            result.update(measure_realtime(rt_s, base, out))
    order = ("graph_speedup", "graph_loop_speedup", "deterministic", "latency_ms", "jitter_ms", "model_cooldown_s",
             "solve_ivp_cooldown_s", "model_speedup_vs_solve_ivp", "bringup_s", "rss_mib_per_node")
    return {**{k: result[k] for k in order if k in result}, **{k: v for k, v in result.items() if k not in order}}
