"""The network rule: ROS tests run in a namespace with only loopback and localhost-only discovery."""

import os

import pytest


@pytest.mark.ros
def test_namespace_has_only_loopback():
    assert sorted(os.listdir("/sys/class/net")) == ["lo"]
    assert os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert 0 <= int(os.environ["ROS_DOMAIN_ID"]) <= 101
    assert os.environ["ROS_LOG_DIR"].startswith(os.environ.get("TMPDIR", "/tmp"))


@pytest.mark.ros
def test_loopback_is_up():
    with open("/sys/class/net/lo/operstate") as fh:
        state = fh.read().strip()
    # lo reports "unknown" when up (no carrier concept); "down" when not brought up
    assert state in {"unknown", "up"}
