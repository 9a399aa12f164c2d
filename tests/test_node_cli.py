"""``wbt node ...`` (the operator commands that stand in for ros2cli) against real nodes in
subprocesses: status from /diagnostics, ~/reset, parameters (list, get, describe, set, refused),
lifecycle transitions, and the exit codes (0 done, 1 no answer, 2 usage, 3 refused / not OK)."""

from __future__ import annotations

import signal
import subprocess
import sys

import pytest

pytest.importorskip("rclpy", reason="ROS 2 rclpy (optional group 'ros') is not installed")

from node_launch import launch, model_files, ros  # noqa: F401
from ros_fixtures import REPO_ROOT, WAIT_S, Probe, process_factory, unique_namespace  # noqa: F401

WBT = [sys.executable, "-m", "wbt_ros.cli", "node"]


def wbt_node(*args: str, timeout_s: float = 10.0) -> subprocess.CompletedProcess:
    return subprocess.run(
        [*WBT, *args, "--timeout", str(timeout_s)], capture_output=True, text=True, cwd=REPO_ROOT, timeout=120
    )


@pytest.fixture
def plain_node(model_files, launch):
    ns = unique_namespace("cli")
    node, probe = launch(
        ns, probe_type=Probe, model_file=model_files[0][0], diagnostics_period_s=0.2, warn_throttle_s=0.0
    )
    return ns, node, probe


def test_status_parameters_and_reset_of_a_running_node(plain_node, model_files):
    ns, node, probe = plain_node
    status = wbt_node("status", "--namespace", ns)
    assert status.returncode == 0, status.stderr
    assert status.stdout.startswith(f"{ns}/wbt_decision_support: OK: tracking")
    assert "model_file" in status.stdout and str(model_files[0][0]) in status.stdout

    listed = wbt_node("param", "list", "--namespace", ns)
    assert listed.returncode == 0 and {"objective", "yield_cost", "model_file"} <= set(listed.stdout.split())
    got = wbt_node("param", "get", "objective", "yield_cost", "--namespace", ns)
    assert got.returncode == 0 and got.stdout.splitlines() == ["objective: 'wellbeing'", "yield_cost: 0.0"]
    described = wbt_node("param", "describe", "yield_cost", "input_queue_depth", "--namespace", ns)
    assert described.returncode == 0
    assert "yield_cost (double)" in described.stdout and "range: [0, 2]" in described.stdout
    assert "input_queue_depth (integer) read-only" in described.stdout

    done = wbt_node("param", "set", "yield_cost", "1", "--node", f"{ns}/wbt_decision_support")  # 1 -> 1.0
    assert done.returncode == 0 and done.stdout.strip() == "yield_cost: set to 1.0", done.stderr
    assert probe.get_parameter("yield_cost") == 1.0  # really set on the node
    refused = wbt_node("param", "set", "objective", "fastest", "--namespace", ns)
    assert refused.returncode == 3 and "objective must be one of" in refused.stderr
    assert len(refused.stderr.strip().splitlines()) == 1
    assert probe.get_parameter("objective") == "wellbeing"
    bad_type = wbt_node("param", "set", "yield_cost", "cheap", "--namespace", ns)
    assert bad_type.returncode == 2 and "expected a number" in bad_type.stderr  # a usage error (issue 31)
    not_a_double = wbt_node("param", "set", "reorder_window_s", "abc", "--namespace", ns)
    assert not_a_double.returncode == 2 and not_a_double.stderr.strip() == (
        "wbt node: error: reorder_window_s: value 'abc': expected a number (double)"
    )
    unknown = wbt_node("param", "get", "yeild_cost", "--namespace", ns)
    assert unknown.returncode == 3 and "not declared: yeild_cost" in unknown.stderr

    probe.send("interaction/contributor", "robot")
    probe.send("interaction/robot_action", "unyield")
    assert probe.wait_diagnostics(lambda d: d["values"]["inputs_accepted"] == "2")
    reset = wbt_node("reset", "--namespace", ns)
    assert reset.returncode == 0 and reset.stdout.startswith("belief reset to the prior of"), reset.stderr


def test_status_warn_exits_3_and_json_carries_the_values(model_files, process_factory, tmp_path):
    """A corrupt checkpoint quarantined at start-up keeps the status at WARN."""
    import json

    ns = unique_namespace("cliw")
    state = tmp_path / "belief.json"
    state.write_text("{not json")
    process_factory(ns, model_file=model_files[0][0], state_file=state, diagnostics_period_s=0.2)
    result = wbt_node("status", "--namespace", ns, "--json", timeout_s=30)
    assert result.returncode == 3, result.stdout + result.stderr
    status = json.loads(result.stdout)
    assert status["level"] == "WARN" and "quarantined" in status["message"]
    assert status["values"]["inputs_rejected"] == "0" and status["hardware_id"] == f"{ns}/wbt_decision_support"


def test_no_such_node_exits_1_in_one_line():
    result = wbt_node("status", "--namespace", "nobody_here", timeout_s=1.0)
    assert result.returncode == 1
    assert result.stderr.strip() == (
        "wbt node: error: /nobody_here/wbt_decision_support: no status on "
        "/diagnostics within 1 s (is the node running? check --namespace / --name)"
    )
    reset = wbt_node("reset", "--namespace", "nobody_here", timeout_s=1.0)
    assert reset.returncode == 1 and "no such service" in reset.stderr


def test_lifecycle_commands_need_the_managed_node(plain_node):
    ns, _, _ = plain_node
    result = wbt_node("lifecycle", "get", "--namespace", ns, timeout_s=2.0)
    assert result.returncode == 1 and "wbt-lifecycle-node" in result.stderr


def test_lifecycle_transitions_of_the_managed_node(ros, model_files, tmp_path):
    ns = unique_namespace("clilc")
    log_path = tmp_path / "node.log"
    with open(log_path, "wb") as log:
        proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "wbt_ros.node",
                "--lifecycle",
                "--ros-args",
                "-r",
                f"__ns:={ns}",
                "-p",
                f"model_file:={model_files[0][0]}",
                "-p",
                "diagnostics_period_s:=0.2",
            ],
            cwd=REPO_ROOT,
            stdout=log,
            stderr=subprocess.STDOUT,
        )
    try:
        assert wbt_node("lifecycle", "get", "--namespace", ns, timeout_s=30).stdout.strip() == "unconfigured"
        early = wbt_node("lifecycle", "activate", "--namespace", ns)
        assert early.returncode == 3
        assert "cannot activate from state unconfigured (possible: configure, shutdown)" in early.stderr
        unconfigured = wbt_node("reset", "--namespace", ns)
        assert unconfigured.returncode == 3 and "is the node running" not in unconfigured.stderr
        assert unconfigured.stderr.strip() == (
            f"wbt node: refused: {ns}/wbt_decision_support is unconfigured: a managed node has ~/reset "
            "once configured (wbt node lifecycle configure, then activate)"
        )
        for transition, state in (
            ("configure", "inactive"),
            ("activate", "active"),
            ("deactivate", "inactive"),
            ("cleanup", "unconfigured"),
            ("configure", "inactive"),
            ("activate", "active"),
        ):
            result = wbt_node("lifecycle", transition, "--namespace", ns)
            assert result.returncode == 0 and result.stdout.strip() == f"{transition}: now {state}", result.stderr
        status = wbt_node("status", "--namespace", ns)
        assert status.returncode == 0 and "lifecycle_state  " in status.stdout and " active" in status.stdout
        done = wbt_node("lifecycle", "shutdown", "--namespace", ns)
        assert done.returncode == 0 and done.stdout.strip() == "shutdown: now finalized"
        assert proc.wait(timeout=WAIT_S * 2) == 0
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGKILL)
            proc.wait()


def test_the_default_other_road_user_reads_the_same_in_the_timeout_warn_and_the_status(model_files, launch):
    """Issue 31: the WARN said 'default', `wbt node status` and the Recommendation ''."""
    import json

    ns = unique_namespace("clid")
    params = dict(model_file=model_files[0][0], diagnostics_period_s=0.2, decision_timeout_s=0.5)
    _, probe = launch(ns, probe_type=Probe, **params)
    probe.send("interaction/contributor", "scooter")  # std_msgs: the default other road user
    assert probe.wait_diagnostics(lambda d: d["values"]["decision_timeouts"] == "1")
    status = wbt_node("status", "--namespace", ns, "--json", timeout_s=30)
    values = json.loads(status.stdout)["values"]
    assert values["other_road_users"] == "'' (the default)"
    assert "(other road user '' (the default), opened at" in values["last_decision_timeout"]
