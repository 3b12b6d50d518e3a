"""Soak benchmark (issue 8): a long closed-loop run on the full graph in lock-step simulated time.

The scenario (built here, written to the run folder as ``soak_scenario.yaml``): cool-down from 146 K and hand-over to
IMAGING at 145 K, then every hour STANDBY at +10 min and IMAGING again at +30 min (mode changes every hour), a no-op
TC every hour, and a 220.5 mW, 45 s detector pulse every 20 minutes. It reports

* memory (VmRSS) of every node process at start (after the first simulated minutes) and at the end, and the growth;
* gaps in the housekeeping sequence numbers (CSV) and in every recorded topic (MCAP sequence numbers);
* the gateway's TC counters against the TCs the script sent;
* recording completeness: messages per topic against what the rates predict.

Usage (inside the network namespace, like every ROS process here)::

    bash scripts/netns_exec.sh .venv/bin/python scripts/soak.py                 # the 24-hour soak (~15 min wall)
    bash scripts/netns_exec.sh .venv/bin/python scripts/soak.py --hours 3 --json

Exit status 0 when every check passes (growth within ``--max-growth-mib`` per node, no gap, counters exact,
recording complete), 1 otherwise.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import os
import sys
import threading
import time
from pathlib import Path
from typing import Any

import yaml

NODES = ("plant_simulator", "controller", "load_injector", "tctm_gateway")
PULSE_PERIOD_S = 1200.0
PULSE_PROFILE = "table2_pulse_220p5mw"
SETTLE_S = 20.0  # wall seconds after start before the "start" memory sample


def build_scenario(hours: float) -> dict[str, Any]:
    """The soak scenario as a scenario-file mapping (see docs/scenarios.md)."""
    duration = hours * 3600.0
    steps: list[dict[str, Any]] = [{"at_s": 0.0, "tc": "setpoint_k", "value": 145.0},
                                   {"at_s": 0.0, "tc": "mode", "value": "COOLDOWN"}]
    for h in range(math.ceil(hours)):
        base = h * 3600.0
        for at, tc, value in ((base + 300.0, "noop", None), (base + 600.0, "mode", "STANDBY"),
                              (base + 1800.0, "mode", "IMAGING")):
            if at < duration - 1.0:
                step = {"at_s": at, "tc": tc}
                if value is not None:
                    step["value"] = value
                steps.append(step)
    load = [{"at_s": float(t), "profile": PULSE_PROFILE}
            for t in range(int(PULSE_PERIOD_S), int(duration) - 60, int(PULSE_PERIOD_S))]
    return {"name": "soak", "description": f"{hours:g} h soak: IMAGING/STANDBY every hour, pulses every 20 min",
            "duration_s": duration, "time_mode": "sim", "initial_state": {"cold_tip_k": 146.0, "mode": "OFF"},
            "tc_script": steps, "load": load, "plant": {"sensor_noise": True, "seed": 11},
            "record": {"topics": "all", "csv_channels": ["cold_tip_k", "setpoint_k", "current_a", "load_w", "mode"],
                       "plots": False}}


def _rss_kib(pid: int) -> int | None:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    except OSError:
        return None
    return None


def _children() -> dict[str, int]:
    """Node processes started by this process (the supervisor's children), by node name."""
    me = os.getpid()
    out: dict[str, int] = {}
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
            ppid = int(stat.rsplit(")", 1)[1].split()[1])
            if ppid != me:
                continue
            cmd = (d / "cmdline").read_bytes().split(b"\0")
        except (OSError, ValueError, IndexError):
            continue
        for name in NODES:
            if any(Path(a.decode(errors="replace")).name == name for a in cmd[:2]):
                out[name] = int(d.name)
    return out


class MemoryMonitor(threading.Thread):
    """Samples VmRSS of the node processes (and this one, which hosts the recorder) every ``period_s``."""

    def __init__(self, period_s: float = 2.0) -> None:
        super().__init__(daemon=True)
        self.period_s = period_s
        self.start_kib: dict[str, int] = {}
        self.last_kib: dict[str, int] = {}
        self.max_kib: dict[str, int] = {}
        self.stop_flag = threading.Event()
        self.t0 = time.monotonic()

    def run(self) -> None:
        while not self.stop_flag.wait(self.period_s):
            pids = _children()
            pids["recorder (runner process)"] = os.getpid()
            for name, pid in pids.items():
                kib = _rss_kib(pid)
                if kib is None:
                    continue
                if time.monotonic() - self.t0 >= SETTLE_S and name not in self.start_kib:
                    self.start_kib[name] = kib
                self.last_kib[name] = kib
                self.max_kib[name] = max(kib, self.max_kib.get(name, 0))


def analyse(out_dir: Path, scenario: dict[str, Any], result: Any, mem: MemoryMonitor) -> dict[str, Any]:
    from cryocooler_ros.config import config_path, load_node_params
    from cryocooler_ros.control.params import CONTROLLER_PARAMS
    from cryocooler_ros.recording import mcap_summary, read_csv_channels
    from cryocooler_ros.tctm.params import GATEWAY_PARAMS

    duration = float(scenario["duration_s"])
    ch = read_csv_channels(out_dir / "housekeeping.csv")
    seq = [int(s) for s in ch["sequence"]]
    seq_gaps = [[a, b] for a, b in itertools.pairwise(seq) if b != a + 1]
    sent = len(scenario["tc_script"])
    tc = {"sent": sent, "accepted": int(ch["tc_accepted"][-1]), "rejected": int(ch["tc_rejected"][-1])}
    tc["consistent"] = tc["accepted"] + tc["rejected"] == sent and tc["rejected"] == 0
    summary = mcap_summary(out_dir / "recording.mcap")
    ctrl = load_node_params(config_path("controller.yaml"), "controller", CONTROLLER_PARAMS)
    gw = load_node_params(config_path("tctm_gateway.yaml"), "tctm_gateway", GATEWAY_PARAMS)
    plant = yaml.safe_load(config_path("plant.yaml").read_text())["plant_simulator"]["ros__parameters"]
    sensor_period = float(plant.get("sim", {}).get("sensor_period_s", 0.6))
    expected = {"/cryocooler/sensor/temperature": duration / sensor_period,
                "/cryocooler/cmd/current_a": duration / ctrl["sample_period_s"],
                "/cryocooler/tm/housekeeping": duration * gw["tm.rate_hz"],
                "/cryocooler/plant/state": duration / 1.0,
                "/clock": None}
    topics = {}
    for topic, info in summary["topics"].items():
        want = expected.get(topic)
        topics[topic] = {"messages": info["message_count"], "missing_by_sequence": info["missing"],
                         "expected": None if want is None else round(want),
                         "complete": info["missing"] == 0 and (want is None or info["message_count"] >= want - 2)}
    memory = {name: {"start_mib": round(mem.start_kib.get(name, 0) / 1024, 1),
                     "end_mib": round(mem.last_kib.get(name, 0) / 1024, 1),
                     "max_mib": round(mem.max_kib.get(name, 0) / 1024, 1),
                     "growth_mib": round((mem.last_kib.get(name, 0) - mem.start_kib.get(name, 0)) / 1024, 1)}
              for name in sorted(mem.last_kib)}
    temp = ch["cold_tip_k"]
    mode = ch["mode"]
    imaging = [t for t, m in zip(temp, mode, strict=False) if m == "IMAGING" and math.isfinite(t)]
    return {"hours": duration / 3600.0, "completed": result.completed, "sim_time_s": result.sim_time_s,
            "wall_time_s": round(result.wall_time_s, 1),
            "speedup": round(result.sim_time_s / result.wall_time_s, 1) if result.wall_time_s else None,
            "memory": memory, "housekeeping_packets": len(seq), "housekeeping_sequence_gaps": seq_gaps, "tc": tc,
            "topics": topics, "imaging_max_abs_error_k": round(max(abs(t - 145.0) for t in imaging), 3)
            if imaging else None, "failures": result.failures, "out_dir": str(out_dir)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--hours", type=float, default=24.0, help="simulated hours (default 24)")
    ap.add_argument("--out", type=Path, default=None, help="run folder (default runs/soak-<time>)")
    ap.add_argument("--max-growth-mib", type=float, default=5.0, help="allowed RSS growth per node (MiB)")
    ap.add_argument("--json", action="store_true", help="print the report as JSON")
    args = ap.parse_args(argv)

    from cryocooler_ros.runner import default_out_dir, run_scenario
    from cryocooler_ros.scenario import load_scenario

    out_dir = args.out or default_out_dir("soak")
    out_dir.mkdir(parents=True, exist_ok=True)
    data = build_scenario(args.hours)
    path = out_dir / "soak_scenario.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    scenario = load_scenario(path)
    mem = MemoryMonitor()
    mem.start()
    try:
        result = run_scenario(scenario, out_dir, progress=not args.json,
                              timeout_s=120.0 + scenario.duration_s / 20.0)
    finally:
        mem.stop_flag.set()
    report = analyse(out_dir, data, result, mem)
    nodes = [v for k, v in report["memory"].items() if k in NODES]
    ok = (report["completed"] and not report["housekeeping_sequence_gaps"] and report["tc"]["consistent"]
          and all(t["complete"] for t in report["topics"].values()) and len(nodes) == len(NODES)
          and all(v["growth_mib"] <= args.max_growth_mib for v in nodes))
    report["ok"] = bool(ok)
    (out_dir / "soak_report.json").write_text(json.dumps(report, indent=2))
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        print(f"soak {report['hours']:g} h simulated in {report['wall_time_s']} s wall ({report['speedup']}x), "
              f"completed={report['completed']}")
        for name, m in report["memory"].items():
            print(f"  memory {name:28s} start {m['start_mib']:7.1f} MiB  end {m['end_mib']:7.1f} MiB  "
                  f"growth {m['growth_mib']:+6.1f} MiB  (max {m['max_mib']:.1f})")
        print(f"  housekeeping packets {report['housekeeping_packets']}, sequence gaps "
              f"{report['housekeeping_sequence_gaps'] or 'none'}")
        tc = report["tc"]
        print(f"  TCs sent {tc['sent']}, TM accepted {tc['accepted']}, rejected {tc['rejected']} "
              f"({'consistent' if tc['consistent'] else 'INCONSISTENT'})")
        for topic, t in sorted(report["topics"].items()):
            print(f"  {topic:40s} {t['messages']:8d} msgs  expected {t['expected'] if t['expected'] else '-':>8}  "
                  f"missing {t['missing_by_sequence']}  {'ok' if t['complete'] else 'INCOMPLETE'}")
        print(f"  IMAGING (incl. the STANDBY->IMAGING transients) max |T - 145 K| = "
              f"{report['imaging_max_abs_error_k']} K; report: {out_dir}/soak_report.json")
        print("PASS" if ok else "FAIL")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
