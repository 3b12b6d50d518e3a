"""The ``ros2 run`` contract without the ros2 CLI: colcon builds the package as ``ros.ament_python`` and each
executable resolves exactly as ``ros2 run`` resolves it (package prefix + ``lib/<pkg>/<exe>``) and starts."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import REPO, NodeProcess

NODES = ("plant_simulator", "controller", "tctm_gateway", "load_injector")
VENV_BIN = Path(sys.executable).parent


def _copy_source(dst: Path) -> None:
    ignore = shutil.ignore_patterns(".venv", ".git", "build", "install", "log", "runs", "__pycache__", "*.egg-info")
    shutil.copytree(REPO, dst, ignore=ignore)


@pytest.fixture(scope="module")
def workspace(tmp_path_factory: pytest.TempPathFactory) -> Path:
    ws = tmp_path_factory.mktemp("colcon_ws")
    _copy_source(ws / "src" / "cryocooler_ros")
    env = {**os.environ, "PATH": f"{VENV_BIN}:{os.environ['PATH']}"}
    listed = subprocess.run(["colcon", "list", "--base-paths", "src"], cwd=ws, env=env, capture_output=True,
                            text=True, timeout=120)
    assert listed.returncode == 0, listed.stderr
    assert "(ros.ament_python)" in listed.stdout, listed.stdout
    build = subprocess.run(["colcon", "build", "--base-paths", "src"], cwd=ws, env=env, capture_output=True,
                           text=True, timeout=300)
    assert build.returncode == 0, build.stdout + build.stderr
    return ws


def _ros2_run_path(ws: Path, exe: str) -> tuple[Path, dict[str, str]]:
    """Resolve ``exe`` as ``ros2 run cryocooler_ros <exe>`` does, with the workspace overlaid."""
    prefix = ws / "install" / "cryocooler_ros"
    env = dict(os.environ)
    env["AMENT_PREFIX_PATH"] = f"{prefix}:{env.get('AMENT_PREFIX_PATH', '')}"
    pyver = f"python{sys.version_info.major}.{sys.version_info.minor}"
    env["PYTHONPATH"] = str(prefix / "lib" / pyver / "site-packages")
    code = (
        "from ament_index_python.packages import get_package_prefix; import os, sys;"
        "print(os.path.join(get_package_prefix('cryocooler_ros'), 'lib', 'cryocooler_ros', sys.argv[1]))"
    )
    out = subprocess.run([sys.executable, "-c", code, exe], env=env, capture_output=True, text=True, check=True)
    return Path(out.stdout.strip()), env


@pytest.mark.ros
@pytest.mark.slow
def test_colcon_installs_share_files(workspace: Path):
    share = workspace / "install" / "cryocooler_ros" / "share"
    assert (share / "ament_index" / "resource_index" / "packages" / "cryocooler_ros").is_file()
    assert (share / "cryocooler_ros" / "package.xml").is_file()
    for name in ("plant.yaml", "controller.yaml", "tctm_gateway.yaml", "load_injector.yaml"):
        assert (share / "cryocooler_ros" / "config" / name).is_file(), name


@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.parametrize("exe", NODES)
def test_ros2_run_resolves_and_starts(workspace: Path, exe: str):
    from cryocooler_ros.testing.graph_probe import wait_for_node

    path, env = _ros2_run_path(workspace, exe)
    assert path.is_file() and os.access(path, os.X_OK), path
    assert path.parent == workspace / "install" / "cryocooler_ros" / "lib" / "cryocooler_ros"
    proc = NodeProcess(exe, [str(path)], env=env)
    try:
        assert wait_for_node(exe, 20.0, alive=proc.alive), proc.output()
        time.sleep(0.3)
        assert proc.stop() == 0, proc.output()
    finally:
        proc.stop()
        proc.close()
