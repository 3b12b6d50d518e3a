"""The network rule: ROS tests run in a namespace with only loopback and localhost-only discovery."""

import os

import pytest
from conftest import interfaces


@pytest.mark.ros
def test_namespace_has_only_loopback():
    assert interfaces() == ["lo"]
    assert os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert 0 <= int(os.environ["ROS_DOMAIN_ID"]) <= 101
    assert os.environ["ROS_LOG_DIR"].startswith(os.environ.get("TMPDIR", "/tmp"))


@pytest.mark.ros
def test_loopback_is_up():
    import subprocess

    out = subprocess.run(["ip", "-o", "link", "show", "lo"], capture_output=True, text=True, check=True).stdout
    assert "UP" in out.split("<", 1)[1].split(">", 1)[0].split(",")
