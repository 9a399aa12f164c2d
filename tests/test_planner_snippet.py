"""docs/node.md's planner snippet, taken from the page and run as a user would (issue 31):
against a real node process in /scooter1, twice in a row; each run closes its decision (no
rejection, no decision left open for decision_timeout_s to close) and ends on Ctrl-C (SIGINT)
with exit 0 and no traceback.
"""

from __future__ import annotations

import re
import signal
import subprocess
import sys
import time

import pytest

pytest.importorskip("rclpy", reason="ROS 2 rclpy (optional group 'ros') is not installed")

from wbt_ros.bags.node_process import NodeProcess
from wbt_ros.node.remote import RemoteNode
from wbt_ros.paths import DEFAULT_MODEL, REPO_ROOT
from wbt_ros.ros_session import ros_session


def snippet() -> str:
    text = (REPO_ROOT / "docs" / "node.md").read_text(encoding="utf-8")
    section = text.split("## Planner snippet", 1)[1]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


def _accepted(remote) -> int:
    return int(remote.status()["values"]["inputs_accepted"])


def _run_once(path, remote, accepted: int, timeout_s: float = 60.0) -> tuple[int, str, str]:
    """Run the snippet; Ctrl-C once the node has accepted ``accepted`` inputs in all (this
    run's contributor and action reached it: a planner stopped before its last message is
    delivered would leave the decision open, however long a sleep waited)."""
    proc = subprocess.Popen(
        [sys.executable, str(path)], cwd=REPO_ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    lines = []
    deadline = time.monotonic() + timeout_s
    try:
        while time.monotonic() < deadline:
            line = proc.stdout.readline()
            if not line:
                break
            lines.append(line)
            if "-> scooter action:" in line:
                break
        deadline = time.monotonic() + 30
        while _accepted(remote) < accepted and time.monotonic() < deadline:
            pass  # each status() waits for the node's next /diagnostics (0.2 s)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return proc.returncode, "".join(lines) + out, err


def test_the_planner_snippet_closes_its_decision_and_stops_cleanly_on_ctrl_c(tmp_path):
    code = snippet()
    assert 'namespace="/scooter1"' in code
    path = tmp_path / "planner.py"
    path.write_text(code, encoding="utf-8")
    node = NodeProcess(DEFAULT_MODEL, namespace="scooter1", extra_params={"diagnostics_period_s": "0.2"})
    try:
        node.wait_ready(60)
        with ros_session("wbt_test_planner_snippet") as session:
            remote = RemoteNode(session, "/scooter1/wbt_decision_support", timeout_s=30)
            for run in (1, 2):
                code, out, err = _run_once(path, remote, 2 * run)  # contributor + action per run
                assert code == 0, f"run {run}: exit {code}\n{out}\n{err}"
                assert "Traceback" not in err, err
                assert "-> scooter action:" in out and "recommended:" in out, out
            values = remote.status()["values"]
            deadline = time.monotonic() + 30  # the last action final (past the reorder window)
            while values["decision_open"] != "False" and time.monotonic() < deadline:
                values = remote.status()["values"]
        assert values["inputs_accepted"] == "4", values  # contributor + action, twice
        assert values["inputs_rejected"] == "0" and values["decision_open"] == "False", values
        assert values["decision_timeouts"] == "0", values
    finally:
        node.cleanup()
