"""Malformed configuration (issue 8): every node, started with a broken params file or a bad ``-p`` override,
refuses to start with exit status 2 and a one-line message naming the key, never a traceback.

Cases per node: malformed YAML, an unknown key, a wrong type and an out-of-range value in a params file laid over
the shipped one, and a wrong-typed and an unknown ``-p name:=value``. The processes of all cases run a few at a
time (each is a whole rclpy start-up); the measured time to exit is printed.
"""

from __future__ import annotations

import subprocess
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
from conftest import executable

from cryocooler_ros.config import config_path

pytestmark = [pytest.mark.ros, pytest.mark.slow]

FILES = {"plant_simulator": "plant.yaml", "controller": "controller.yaml", "load_injector": "load_injector.yaml",
         "tctm_gateway": "tctm_gateway.yaml"}
#: A float parameter of each node with a value above its maximum.
FLOAT_KEY = {"plant_simulator": ("sim.sensor_period_s", 1000.0), "controller": ("antiwindup.tracking_time_s", 1e12),
             "load_injector": ("publish.period_s", 1e6), "tctm_gateway": ("tm.rate_hz", 1000.0)}
CASES = ("bad_yaml", "unknown_key", "wrong_type", "out_of_range", "bad_p_override", "unknown_p_override")
HANG_GUARD_S = 30.0  # only against a hang; the measured time is reported, not asserted


def _nested(dotted: str, value: str) -> str:
    """A params-file body setting ``dotted`` (indentation under ``ros__parameters``)."""
    parts = dotted.split(".")
    lines = []
    for depth, part in enumerate(parts[:-1]):
        lines.append("    " + "  " * depth + f"{part}:")
    lines.append("    " + "  " * (len(parts) - 1) + f"{parts[-1]}: {value}")
    return "\n".join(lines) + "\n"


def _case(node: str, case: str, tmp: Path) -> tuple[list[str], str | None]:
    """argv and the key the message must name (None for malformed YAML)."""
    key, big = FLOAT_KEY[node]
    argv = [executable(node), "--ros-args", "--params-file", str(config_path(FILES[node]))]
    head = f"{node}:\n  ros__parameters:\n"
    bad = tmp / f"{node}-{case}.yaml"
    if case == "bad_yaml":
        bad.write_text(head + "    a: [1, 2\n    b: {c: \n")
        return [executable(node), "--ros-args", "--params-file", str(bad)], None
    if case == "unknown_key":
        bad.write_text(head + _nested("no_such.key_s", "1.0"))
        return [*argv, "--params-file", str(bad)], "no_such.key_s"
    if case == "wrong_type":
        bad.write_text(head + _nested(key, '"not a number"'))
        return [*argv, "--params-file", str(bad)], key
    if case == "out_of_range":
        bad.write_text(head + _nested(key, repr(big)))
        return [*argv, "--params-file", str(bad)], key
    if case == "bad_p_override":
        return [*argv, "-p", f"{key}:=abc"], key
    return [*argv, "-p", "bogus_param:=1.0"], "bogus_param"


@pytest.fixture(scope="module")
def outcomes(tmp_path_factory: pytest.TempPathFactory) -> dict[tuple[str, str], tuple[int | None, str, float, str]]:
    tmp = tmp_path_factory.mktemp("bad_config")
    jobs = {(n, c): _case(n, c, tmp) for n in FILES for c in CASES}

    def run(item):
        (node, case), (argv, key) = item
        t0 = time.monotonic()
        try:
            p = subprocess.run(argv, capture_output=True, text=True, timeout=HANG_GUARD_S)
            code, out = p.returncode, p.stdout + p.stderr
        except subprocess.TimeoutExpired as exc:
            code, out = None, f"did not exit within {HANG_GUARD_S} s: {exc.stdout!r} {exc.stderr!r}"
        return (node, case), (code, out, time.monotonic() - t0, key)

    with ThreadPoolExecutor(max_workers=3) as pool:
        results = dict(pool.map(run, jobs.items()))
    times = sorted(r[2] for r in results.values() if r[0] is not None)
    if times:
        print(f"\nbad-config exits: {len(times)}/{len(results)} cases exited, median {times[len(times) // 2]:.2f} s, "
              f"slowest {times[-1]:.2f} s (3 at a time on this machine)")
    return results


@pytest.mark.parametrize("case", CASES)
@pytest.mark.parametrize("node", tuple(FILES))
def test_node_refuses_bad_config(outcomes, node, case):
    code, out, _elapsed, key = outcomes[(node, case)]
    assert code == 2, f"exit status {code}:\n{out}"
    assert "Traceback" not in out, out
    assert f"{node}: refusing to start" in out, out
    if key is not None:
        assert key in out, f"message does not name {key}:\n{out}"
    lines = [ln for ln in out.strip().splitlines() if ln.strip()]
    assert len(lines) <= 3, f"expected a short message, got:\n{out}"


@pytest.mark.parametrize(("node", "key"), [("controller", "sample_period_s"), ("tctm_gateway", "kp")])
def test_wrong_type_of_a_top_level_key_in_an_overlay_file(tmp_path, node, key):
    bad = tmp_path / "bad.yaml"
    bad.write_text(f"{node}:\n  ros__parameters:\n    {key}: \"not a number\"\n")
    argv = [executable(node), "--ros-args", "--params-file", str(config_path(FILES[node])), "--params-file", str(bad)]
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        out, _ = proc.communicate(timeout=8.0)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
    assert proc.returncode == 2 and key in out, out
