"""Strict loading of the load injector's params file and of load-profile folders."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from cryocooler_ros.errors import ConfigError, RangeError
from cryocooler_ros.load import LoadInjectorCore, load_load_params, load_profile_dir
from cryocooler_ros.load.profiles import profile_to_dict

REPO = Path(__file__).resolve().parent.parent


@pytest.fixture(autouse=True)
def _share_dir(monkeypatch):
    monkeypatch.setenv("CRYOCOOLER_SHARE_DIR", str(REPO))


def shipped_params() -> dict:
    return yaml.safe_load((REPO / "config" / "load_injector.yaml").read_text())


def write(tmp_path: Path, data, name="load_injector.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data))
    return path


def test_params_missing_key_refused_naming_it(tmp_path):
    data = shipped_params()
    del data["load_injector"]["ros__parameters"]["load"]["max_width_s"]
    with pytest.raises(ConfigError, match=r"missing parameter\(s\) load.max_width_s"):
        load_load_params(write(tmp_path, data))


def test_params_unknown_key_refused_naming_it(tmp_path):
    data = shipped_params()
    data["load_injector"]["ros__parameters"]["load"]["max_lod_w"] = 1.0
    with pytest.raises(ConfigError, match=r"unknown parameter.*load\.max_lod_w"):
        load_load_params(write(tmp_path, data))


def test_params_out_of_range_refused(tmp_path):
    data = shipped_params()
    data["load_injector"]["ros__parameters"]["publish"]["period_s"] = 0.0
    with pytest.raises(RangeError, match=r"publish\.period_s"):
        load_load_params(write(tmp_path, data))


def test_profile_folder_refuses_a_bad_file_naming_file_and_key(tmp_path):
    (tmp_path / "good.yaml").write_text("type: pulse\namplitude_w: 0.1\nwidth_s: 45\n")
    (tmp_path / "bad.yaml").write_text("type: pulse\namplitude_w: 0.1\nwidth_s: 45\nstart: 3\n")
    with pytest.raises(ConfigError, match=r"bad.yaml.*unknown key\(s\) start"):
        load_profile_dir(tmp_path)
    (tmp_path / "bad.yaml").unlink()
    (tmp_path / "Bad-Name.yaml").write_text("type: constant\npower_w: 0.1\n")
    with pytest.raises(ConfigError, match="not a valid profile name"):
        load_profile_dir(tmp_path)


def test_every_shipped_profile_round_trips():
    profiles = load_profile_dir(REPO / "config" / "loads")
    assert len(profiles) >= 6
    for name, profile in profiles.items():
        assert type(profile).__name__ and profile_to_dict(profile)["type"] == profile.TYPE, name


def test_from_config_with_absolute_profile_folder(tmp_path):
    (tmp_path / "loads").mkdir()
    (tmp_path / "loads" / "only.yaml").write_text("type: constant\npower_w: 0.1\n")
    data = shipped_params()
    data["load_injector"]["ros__parameters"]["profiles"]["directory"] = str(tmp_path / "loads")
    data["load_injector"]["ros__parameters"]["profiles"]["default"] = "only"
    core = LoadInjectorCore.from_config(write(tmp_path, data), t_s=1.0)
    assert core.profile_names == ("only",)
    assert core.load_w(1.0) == pytest.approx(0.1, abs=1e-15)
