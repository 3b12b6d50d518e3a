"""Run one scenario on the full graph: four node processes, an in-process recorder, outputs in a run folder.

The recorder is a lock-step participant (phase 2): at each of its sync times it has received every message
published before, so the MCAP recording and the housekeeping CSV are complete and, with the lock-step clock,
identical run after run for the same scenario and seed.
"""

from __future__ import annotations

import json
import math
import os
import signal
import struct
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import rclpy
import rclpy.experimental
import yaml
from rclpy.context import Context
from rclpy.node import Node

from .config import config_path
from .load.profiles import profile_to_dict
from .scenario import Scenario
from .supervisor import Child, Supervisor

NODES = ("plant_simulator", "controller", "load_injector", "tctm_gateway")
#: Each node's parameter file in config/.
CONFIG_FILES = {"plant_simulator": "plant.yaml", "controller": "controller.yaml",
                "load_injector": "load_injector.yaml", "tctm_gateway": "tctm_gateway.yaml"}
CSV_COLUMNS = ("time_s", "sequence", "mode", "controller_mode", "cold_tip_k", "setpoint_k", "filtered_setpoint_k",
               "current_a", "load_w", "input_power_w", "stroke_m", "controller", "kp", "ki", "health", "safe",
               "tc_accepted", "tc_rejected", "time_in_band_s", "tripped_checks")
#: Per-sample channels of the controller state (one row per control period), for step metrics finer than 1 Hz.
SAMPLE_COLUMNS = ("time_s", "measurement_k", "setpoint_k", "filtered_setpoint_k", "current_a", "error_k",
                  "p_term", "i_term", "mode", "structure", "saturated", "antiwindup_active", "stale")
SYNC_PERIOD_S = 10.0
#: The recorder may be this many syncs behind the plant (60 s simulated: ~100 messages per topic at most, far inside
#: the 1000-deep history of the stream QoS), so it takes the CPU the loop leaves.
RECORDER_LAG_TICKS = 6
#: The housekeeping packet's key of each CSV column (the packet's power_w is the CSV's input_power_w).
_HK_KEYS = tuple("power_w" if c == "input_power_w" else c for c in CSV_COLUMNS)
#: Typed-channel messages remembered per channel (value text -> bytes; most channels repeat their value).
_TYPED_CACHE_MAX = 1024


def _type_name(cls: type) -> str:
    return f"{cls.__module__.split('.')[0]}/msg/{cls.__name__}"


def recorded_topics() -> dict[str, type]:
    """Every topic of the graph with its message type (the lock-step protocol's own topics excepted)."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import Temperature
    from std_msgs.msg import Float64

    from .nodes.common import TOPICS
    from .nodes.tctm_gateway import TYPED_CHANNELS

    topics: dict[str, type] = {
        TOPICS["temperature"]: Temperature, TOPICS["current_cmd"]: Float64, TOPICS["load"]: Float64,
        TOPICS["plant_state"]: DiagnosticStatus, TOPICS["controller_state"]: DiagnosticStatus,
        TOPICS["load_state"]: DiagnosticStatus, TOPICS["events"]: DiagnosticStatus,
        TOPICS["diagnostics"]: DiagnosticArray, "/cryocooler/tm/housekeeping": DiagnosticStatus,
        "/clock": Clock,
    }
    topics.update({f"/cryocooler/tm/{ch}": t for ch, t in TYPED_CHANNELS.items()})
    return topics


@dataclass
class RunResult:
    """Where a run's outputs are and what it measured."""

    out_dir: Path
    completed: bool
    sim_time_s: float
    wall_time_s: float
    metrics: dict[str, Any] = field(default_factory=dict)
    files: dict[str, str] = field(default_factory=dict)
    failures: list[str] = field(default_factory=list)
    #: Lock-step: wall time from the first ``/clock`` message to the recorder's final sync (bring-up excluded).
    loop_wall_s: float | None = None


class _Recorder:
    """In-process recorder node: MCAP of every topic, CSV of the housekeeping channels."""

    def __init__(self, out_dir: Path, end_s: float, lockstep: bool, topics: dict[str, type]) -> None:
        from .nodes.common import TOPICS
        from .recording import CsvChannels, McapRecorder
        from .ros.lockstep import Participant

        self.context = Context()
        rclpy.init(context=self.context, args=[])
        self.node = Node("recorder", context=self.context,
                         parameter_overrides=[rclpy.parameter.Parameter("use_sim_time", value=False)])
        self.executor = rclpy.experimental.EventsExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.mcap = McapRecorder(out_dir / "recording.mcap")
        self.csv = CsvChannels(out_dir / "housekeeping.csv", list(CSV_COLUMNS))
        self.samples = CsvChannels(out_dir / "controller_samples.csv", list(SAMPLE_COLUMNS))
        self.end_s = end_s
        self.done = False
        self._latest_texts: dict[str, str] = {}
        self.sim_ns = 0
        self.first_clock_wall: float | None = None
        self.done_wall: float | None = None
        # Non-blocking: nothing waits for the recorder's work (it feeds nothing back), so it overlaps with the rest
        # of the graph; each sync still waits until every message announced before it has arrived.
        self.lock = Participant(self.node, "recorder", lockstep=lockstep, phase=2, blocking=False,
                                lag_ticks=RECORDER_LAG_TICKS)
        from .nodes.tctm_gateway import TYPED_CHANNELS

        # The typed TM channels are a projection of the housekeeping packet: written from each packet received
        # (the bytes the gateway publishes, nodes.tctm_gateway.typed_channel_message) instead of 16 more subscriptions.
        # /diagnostics likewise (the packet's status with its time: nodes.tctm_gateway.diagnostics_bytes).
        self._typed = {f"/cryocooler/tm/{ch}": ch for ch in TYPED_CHANNELS}
        for topic, msg_type in topics.items():
            self.mcap.add_topic(topic, _type_name(msg_type))
        for topic, msg_type in topics.items():  # the callbacks write to their topic's channel and derived ones
            if topic in self._typed or topic == TOPICS["diagnostics"]:
                continue
            cb = self._callback(topic)
            if lockstep and not topic.startswith("/cryocooler/sim/"):
                # Counted (every publisher of these is a participant): each sync, and the final one, has every
                # message published before it, so the recording ends complete without waiting on the wall clock.
                self.lock.subscription(msg_type, topic, cb, raw=True)
            else:
                from .ros.qos import STREAM

                self.node.create_subscription(msg_type, topic, cb, STREAM, raw=True)
        if lockstep:
            self.lock.every(SYNC_PERIOD_S, self._sync)
            self.lock.add_wake_source(lambda t: round(end_s * 1e9) if t < round(end_s * 1e9) else None,
                                      self._sync)

    @property
    def latest(self) -> dict[str, Any]:
        """The last housekeeping packet received, parsed (``nodes.common.parse_items``; empty before the first)."""
        from .nodes.common import parse_items

        return parse_items(list(self._latest_texts.items()))

    def _callback(self, topic: str) -> Callable[[bytes], None]:
        from .nodes.common import TOPICS, status_texts
        from .nodes.tctm_gateway import TYPED_CHANNELS, diagnostics_bytes, typed_channel_message

        append = self.mcap.appender(topic)
        if topic == "/clock":
            def clock_cb(data: bytes) -> None:
                # rosgraph_msgs/Clock in CDR: 4-byte encapsulation header, int32 sec, uint32 nanosec
                sec, nanosec = struct.unpack_from("<iI" if data[1] == 1 else ">iI", data, 4)
                self.sim_ns = sec * 1_000_000_000 + nanosec
                if self.first_clock_wall is None:
                    self.first_clock_wall = time.monotonic()
                append(data, self.sim_ns)
            return clock_cb

        if topic == "/cryocooler/tm/housekeeping":
            diagnostics = self.mcap.appender(TOPICS["diagnostics"])
            typed = [(ch, self.mcap.appender(f"/cryocooler/tm/{ch}"), {}) for ch in TYPED_CHANNELS]

            def housekeeping_cb(data: bytes) -> None:
                t = self.sim_ns
                append(data, t)
                texts = status_texts(data)
                diagnostics(diagnostics_bytes(texts, data), t)
                for ch, write, cache in typed:  # typed_channel_message's bytes, remembered per value text
                    text = texts.get(ch, "")
                    msg = cache.get(text)
                    if msg is None:
                        if len(cache) >= _TYPED_CACHE_MAX:
                            cache.clear()
                        msg = cache[text] = typed_channel_message(texts, ch)
                    write(msg, t)
                self._latest_texts = texts
                self.csv.write_texts(texts, _HK_KEYS)
            return housekeeping_cb

        if topic == "/cryocooler/controller/state":
            def state_cb(data: bytes) -> None:
                append(data, self.sim_ns)
                self.samples.write_texts(status_texts(data))
            return state_cb

        return lambda data: append(data, self.sim_ns)

    def _sync(self, t_s: float) -> None:
        if t_s >= self.end_s - 1e-9:
            self.done = True
            self.done_wall = time.monotonic()

    def spin_for(self, seconds: float, *, until_done: bool = False) -> None:
        """Spin for ``seconds`` (wall), or less if ``until_done`` and the final sync has run."""
        end = time.monotonic() + seconds
        while time.monotonic() < end and not (until_done and self.done):
            self.executor.spin_once(timeout_sec=min(0.05, max(0.0, end - time.monotonic())))

    def close(self) -> None:
        self.mcap.close()
        self.csv.close()
        self.samples.close()
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def _overrides(scenario: Scenario, out_dir: Path, lockstep: bool) -> Path:
    """One params file with the scenario's settings for every node (applied after config/<node>.yaml)."""
    # In lock-step each node's time is its tick's (Participant.time_s, stamp: the value /clock carries) and nothing
    # in the nodes reads their ROS clock, so they do not subscribe to /clock (use_sim_time false): measured, that saves
    # about a sixth of the graph's CPU (one /clock delivery per node per instant). /clock is still published for
    # other tools (the recorder stamps with it; a user's own node sets use_sim_time as usual).
    common: dict[str, Any] = {"lockstep": lockstep, "use_sim_time": False}
    plant: dict[str, Any] = {**common, "sim.initial_cold_tip_k": float(scenario.initial_state.cold_tip_k)}
    if lockstep:
        plant["sim.end_time_s"] = float(scenario.duration_s)
        plant["lockstep.participants"] = [*NODES[1:], "recorder"]
    plant.update(dict(scenario.plant.parameters))
    if scenario.plant.sensor_noise is not None:
        plant["sensor.noise_enabled"] = bool(scenario.plant.sensor_noise)
    if scenario.plant.seed is not None:
        plant["sensor.seed"] = int(scenario.plant.seed)
    controller = {**common, **dict(scenario.controller_overrides)}
    load: dict[str, Any] = dict(common)
    inline = {ev.name: ev.profile for ev in scenario.load if ev.inline}
    if inline:
        prof_dir = out_dir / "params" / "loads"
        prof_dir.mkdir(parents=True, exist_ok=True)
        for src in config_path("load_injector.yaml").parent.joinpath("loads").glob("*.yaml"):
            (prof_dir / src.name).write_text(src.read_text())
        for name, prof in inline.items():
            (prof_dir / f"{name}.yaml").write_text(yaml.safe_dump(profile_to_dict(prof)))
        load["profiles.directory"] = str(prof_dir)
    if scenario.load:
        load["schedule.times_s"] = [float(ev.at_s) for ev in scenario.load]
        load["schedule.profiles"] = [ev.name for ev in scenario.load]
    gateway: dict[str, Any] = {**common, "initial_mode": scenario.initial_state.mode}
    if plant.get("sensor.noise_enabled") is False:
        # The frozen-reading check presumes readout noise: a noise-free, settled, quantised reading repeats exactly.
        gateway["health.frozen.enabled"] = False
    script = scenario.tc_script_data()
    if isinstance(script, Path):
        gateway["script.file"] = str(script)
    elif script:
        path = out_dir / "params" / "tc_script.yaml"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(_ros_yaml({"name": scenario.name, "steps": script}))
        gateway["script.file"] = str(path)
    data = {"plant_simulator": plant, "controller": controller, "load_injector": load, "tctm_gateway": gateway}
    path = out_dir / "params" / "scenario_overrides.yaml"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(_ros_yaml({k: {"ros__parameters": v} for k, v in data.items()}))
    return path


#: Fast DDS participant profile for the graph's processes: a participant announcement every 0.25 s instead of
#: Fast DDS's 3 s, so peers started a moment apart find each other in well under a second (measured: bring-up of a
#: lock-step run 3.6-4.0 s instead of 6.0-6.4 s). Loaded by rmw_fastrtps as the default profile; the discovery range
#: (ROS_AUTOMATIC_DISCOVERY_RANGE) still applies.
DISCOVERY_PROFILE_XML = """<?xml version="1.0" encoding="UTF-8"?>
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="cryocooler_discovery" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <initialAnnouncements><count>20</count><period><nanosec>50000000</nanosec></period></initialAnnouncements>
          <leaseAnnouncement><sec>0</sec><nanosec>250000000</nanosec></leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
</profiles>
"""
_PROFILE_ENV = "FASTRTPS_DEFAULT_PROFILES_FILE"


def _discovery_profile(out_dir: Path) -> bool:
    """Point ``$FASTRTPS_DEFAULT_PROFILES_FILE`` at :data:`DISCOVERY_PROFILE_XML` (written into the run folder) for
    the node processes and the recorder, unless the user set one; True if it was set here (undo after the run)."""
    if os.environ.get(_PROFILE_ENV) or os.environ.get("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp") != "rmw_fastrtps_cpp":
        return False
    path = out_dir / "params" / "fastdds_discovery.xml"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(DISCOVERY_PROFILE_XML)
    os.environ[_PROFILE_ENV] = str(path)
    return True


class _QuotedDumper(yaml.SafeDumper):
    """Quotes every string: the ROS params parser reads a bare ``nan``, ``true`` or ``1e3`` as a number or bool."""


_QuotedDumper.add_representer(str, lambda d, v: d.represent_scalar("tag:yaml.org,2002:str", v, style="'"))


def _ros_yaml(data: Any) -> str:
    """YAML for a ROS params file, strings always quoted."""
    return yaml.dump(data, Dumper=_QuotedDumper, sort_keys=False)


def run_scenario(scenario: Scenario, out_dir: Path, *, realtime: bool = False, rate: float = 0.0,
                 progress: bool = True, restart: bool = False, timeout_s: float | None = None,
                 out=sys.stderr) -> RunResult:
    """Run ``scenario`` on the full graph and write recording, CSV, plots and summary into ``out_dir``."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    lockstep = not realtime
    overrides = _overrides(scenario, out_dir, lockstep)
    children = [Child(n, n, [config_path(CONFIG_FILES[n]), overrides], restart=restart) for n in NODES]
    if lockstep and rate > 0:
        children[0].overrides = {"sim.rate": float(rate)}
    sup = Supervisor(children, out_dir / "logs", out=out)
    own_profile = _discovery_profile(out_dir)
    t0 = time.monotonic()
    try:
        sup.start_all()  # the nodes start up while the recorder is set up here
        recorder = _Recorder(out_dir, scenario.duration_s, lockstep, recorded_topics())
    except BaseException:
        sup.stop_all()
        if own_profile:
            os.environ.pop(_PROFILE_ENV, None)
        raise
    stop = {"flag": False}

    def on_signal(signum: int, frame: Any) -> None:
        stop["flag"] = True

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    limit = timeout_s if timeout_s is not None else (60.0 + scenario.duration_s / 20.0 if lockstep
                                                     else scenario.duration_s + 60.0)
    last_print = 0.0
    completed = False
    from .ros.node_base import start_profile, stop_profile

    profiler = start_profile()
    try:  # whatever happens, every child is stopped (and waited for) at the end
        try:
            while not stop["flag"]:
                recorder.spin_for(0.2, until_done=lockstep)
                if sup.poll() and not restart:
                    break
                packet = recorder.latest
                sim_t = float(packet.get("time_s", 0.0) or 0.0)
                if lockstep and recorder.done:
                    completed = True
                    break
                if not lockstep and time.monotonic() - t0 >= scenario.duration_s:
                    completed = True
                    break
                if progress and time.monotonic() - last_print >= 2.0 and packet:
                    last_print = time.monotonic()
                    temp = packet.get("cold_tip_k")
                    temp_s = f"{temp:.2f} K" if isinstance(temp, float) and math.isfinite(temp) else "-"
                    print(f"[{time.monotonic() - t0:6.1f} s] t={sim_t:8.1f}/{scenario.duration_s:g} s  "
                          f"cold tip {temp_s}  mode {packet.get('mode')}  health {packet.get('health')}", file=out,
                          flush=True)
                if time.monotonic() - t0 > limit:
                    sup.failures.append(f"timeout: the run did not finish within {limit:g} s wall time")
                    print(sup.failures[-1], file=out)
                    break
        finally:
            wall = time.monotonic() - t0
            stop_profile(profiler, "recorder")
            sup.signal_all()  # the nodes shut down while the recording is closed and post-processed
            recorder.close()
            if own_profile:
                os.environ.pop(_PROFILE_ENV, None)
            for s, h in old.items():
                signal.signal(s, h)
        result = RunResult(out_dir, completed, float(recorder.latest.get("time_s", 0.0) or 0.0), wall,
                           failures=list(sup.failures))
        if recorder.first_clock_wall is not None and recorder.done_wall is not None:
            result.loop_wall_s = recorder.done_wall - recorder.first_clock_wall
        result.files = {"recording": str(out_dir / "recording.mcap"), "csv": str(out_dir / "housekeeping.csv"),
                        "samples_csv": str(out_dir / "controller_samples.csv"), "logs": str(out_dir / "logs")}
        _post_process(scenario, result)
    finally:
        sup.stop_all()
    return result


def _post_process(scenario: Scenario, result: RunResult) -> None:
    """Metrics, plots and summary.json from the recorded CSV."""
    from .recording import read_csv_channels

    csv = Path(result.files["csv"])
    if not csv.exists() or csv.stat().st_size == 0:
        return
    channels = read_csv_channels(csv)
    if len(channels.get("time_s", [])) < 2:
        return
    try:
        from .run_metrics import scenario_metrics

        result.metrics = scenario_metrics(channels)
    except Exception as exc:  # a metrics problem must not lose the recording
        result.failures.append(f"metrics: {exc}")
    if scenario.record.plots:
        try:
            from .plots import plot_run

            pngs = plot_run(channels, result.out_dir, scenario.description or scenario.name)
            pv = _pv_loop_plot(scenario, channels, result.out_dir)
            if pv is not None:
                pngs.append(pv)
            result.files["plots"] = ", ".join(str(p) for p in pngs)
        except Exception as exc:
            result.failures.append(f"plots: {exc}")
    summary = {"scenario": scenario.name, "completed": result.completed, "sim_time_s": result.sim_time_s,
               "wall_time_s": result.wall_time_s,
               "speedup": result.sim_time_s / result.wall_time_s if result.wall_time_s > 0 else None,
               "metrics": result.metrics, "files": result.files, "failures": result.failures}
    (result.out_dir / "summary.json").write_text(json.dumps(summary, indent=2, default=str))
    result.files["summary"] = str(result.out_dir / "summary.json")


def _pv_loop_plot(scenario: Scenario, channels: dict[str, Any], out_dir: Path) -> Path | None:
    """The paper's Fig. 2: one cycle's P-V loop at the run's final operating point (from the plant model)."""
    import numpy as np

    from .model.params import PlantParams
    from .model.plant import Plant
    from .plots import plot_pv_loop

    temp = np.asarray(channels.get("cold_tip_k", []), dtype=float)
    cur = np.asarray(channels.get("current_a", []), dtype=float)
    ok = np.isfinite(temp) & np.isfinite(cur)
    if not ok.any():
        return None
    flat = PlantParams.load().to_dict()
    flat.update({k: v for k, v in scenario.plant.parameters.items() if k in flat})  # the model's own keys only
    plant = Plant(PlantParams.from_dict(flat), initial_cold_tip_k=float(temp[ok][-1]))
    plant.advance(1.0 / plant.params.drive__frequency_hz, float(cur[ok][-1]), 0.0)
    volume, pressure = plant.pv_loop()
    return plot_pv_loop(volume, pressure, out_dir / "pv_loop.png",
                        f"P-V loop at {cur[ok][-1]:.2f} A, {temp[ok][-1]:.1f} K")


def default_out_dir(name: str) -> Path:
    """``./runs/<scenario>-<timestamp>`` (or a temporary folder if the working directory is read-only)."""
    stamp = time.strftime("%Y%m%d-%H%M%S")
    base = Path.cwd() / "runs"
    try:
        base.mkdir(exist_ok=True)
    except OSError:
        base = Path(tempfile.mkdtemp(prefix="cryocooler-runs-"))
    return base / f"{name}-{stamp}"
