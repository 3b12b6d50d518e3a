"""The launcher's supervisor (issue 8): a child that dies is reported with its status and log tail, and restarted
when configured to (``cryocooler run --restart``); one that is not configured to stays down."""

from __future__ import annotations

import io

import pytest

from cryocooler_ros.config import config_path

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def test_dead_child_is_reported_and_restarted_only_when_configured(tmp_path):
    from diagnostic_msgs.msg import DiagnosticStatus

    from cryocooler_ros.nodes.common import TOPICS
    from cryocooler_ros.ros.client import GraphClient
    from cryocooler_ros.supervisor import Child, Supervisor

    keep = Child("load_injector", "load_injector", [config_path("load_injector.yaml")], {"lockstep": False},
                 restart=True)
    once = Child("controller", "controller", [config_path("controller.yaml")], {"lockstep": False})
    out = io.StringIO()
    sup = Supervisor([keep, once], tmp_path, out=out)
    sup.start_all()
    try:
        with GraphClient("supervisor_test") as c:
            states = c.subscribe(DiagnosticStatus, TOPICS["load_state"])
            assert c.wait_for_node("load_injector", 30.0) and c.wait_for_node("controller", 30.0)
            assert c.spin_until(lambda: len(states) >= 1, 15.0)
            assert sup.poll() == []
            first_pid = keep.proc.pid
            sup.kill("load_injector")
            sup.kill("controller")
            dead = sup.poll()
            assert [ch.name for ch in dead] == ["load_injector", "controller"]
            report = out.getvalue()
            assert "node load_injector exited unexpectedly with status -9" in report
            assert "node controller exited unexpectedly with status -9" in report
            assert "restarting load_injector (restart 1)" in report and "restarting controller" not in report
            assert keep.restarts == 1 and keep.proc is not None and keep.proc.pid != first_pid
            assert once.proc is None and once.restarts == 0
            # the restarted node is back on the graph and publishes again
            n = len(states)
            assert c.spin_until(lambda: len(states) > n + 1, 20.0), "restarted load_injector does not publish"
            assert keep.proc.poll() is None
            assert sup.poll() == []
    finally:
        codes = sup.stop_all()
    assert codes["load_injector"] == 0 and codes["controller"] is None
