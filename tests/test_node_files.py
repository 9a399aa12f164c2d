"""The node against hostile files (issue 17, items 4 and 5), over real rclpy: a run-time
``model_file`` of /dev/zero, a FIFO or an alias bomb is refused and the old model kept; a
``state_file`` that is malformed in any way is quarantined at start-up and the node starts from
the prior; a FIFO as model, state or parameter file at start-up is one error line, not a hang;
counters stay non-negative across a restart."""

from __future__ import annotations

import copy
import json
import time

import numpy as np
import pytest

pytest.importorskip("rclpy", reason="ROS 2 rclpy (optional group 'ros') is not installed")

from node_driver import Driver, durable_state, script
from node_launch import launch, model_files, ros  # noqa: F401
from ros_fixtures import Probe, engine_for, probe_factory, run_node_cli, unique_namespace  # noqa: F401 -- for managed
from test_input_files import alias_bomb, fifo  # noqa: F401 -- fifo: a fixture
from test_node_lifecycle import managed  # noqa: F401 -- a fixture
from wbt_ros.engine import BeliefTracker
from wbt_ros.engine.checkpoint import CHECKPOINT_KIND
from wbt_ros.timeline import StampedEvent, Timeline

FAST_DIAG = {"diagnostics_period_s": 0.1}


@pytest.fixture
def wired(model_files, launch):
    def wire(**params):
        path, model = model_files[0]
        ns = unique_namespace("f")
        node, probe = launch(ns, in_process=True, probe_type=Probe, **{"model_file": str(path), **FAST_DIAG, **params})
        driver = Driver(probe, engine_for(model))
        driver.start()
        return node, driver

    return wire


# --- run-time model_file and state_file --------------------------------------------------------


@pytest.mark.parametrize("case", ["/dev/zero", "fifo", "alias bomb", "directory"])
def test_a_run_time_model_file_that_could_hang_or_explode_is_refused_and_the_old_one_kept(case, wired, fifo, tmp_path):
    node, driver = wired()
    driver.run(script(np.random.default_rng(40), 2))
    old = driver.probe.get_parameter("model_file")
    target = {"/dev/zero": "/dev/zero", "fifo": str(fifo), "directory": str(tmp_path)}.get(case)
    if case == "alias bomb":
        bomb = tmp_path / "bomb.yaml"
        bomb.write_text("kind: wbt_ros/model\nschema_version: 1\n" + alias_bomb())
        target = str(bomb)
    [result] = driver.probe.set_parameters(model_file=target)
    assert not result.successful and target in result.reason and "\n" not in result.reason
    assert ("alias" in result.reason) if case == "alias bomb" else ("not a regular file" in result.reason)
    assert driver.probe.get_parameter("model_file") == old
    driver.run(script(np.random.default_rng(41), 2))  # same model, same belief, still responsive


def test_a_run_time_state_file_that_is_a_fifo_is_refused(wired, fifo):
    _, driver = wired()
    [result] = driver.probe.set_parameters(state_file=str(fifo))
    assert not result.successful and "FIFO" in result.reason
    assert driver.probe.get_parameter("state_file") == ""
    driver.run(script(np.random.default_rng(42), 2))


# --- checkpoints at start-up ---------------------------------------------------------------------


def _checkpoint(model) -> dict:
    """A valid checkpoint of ``model`` with history in the reorder window (as the node writes it)."""
    tl = Timeline(BeliefTracker(model, "wellbeing", 0.0), reorder_window_s=10.0)
    t0 = time.time_ns()
    for k, (_, _, event) in enumerate(script(np.random.default_rng(43), 4)):
        tl.insert(StampedEvent(t0 + k * 1000, event, "", "", "interaction/x"), t0 + k * 1000)
    assert tl.entries
    return {"kind": CHECKPOINT_KIND, "schema_version": 1, **tl.state_dict()}


def _action_yes(doc):
    entry = next(e for e in doc["timeline"]["history"] if e["kind"] in ("RobotAction", "ScooterAction"))
    entry["action"] = "yes"


BAD_CHECKPOINTS = {
    "deep nesting": lambda doc, tmp: "[" * 100_000 + "]" * 100_000,
    "timeline.fold.last_seen is []": lambda doc, tmp: doc["timeline"]["fold"].update(last_seen=[]),
    "an action 'yes' in the history": lambda doc, tmp: _action_yes(doc),
    "belief NaN": lambda doc, tmp: doc["wt"].__setitem__(0, float("nan")),
    "a foreign fingerprint": lambda doc, tmp: doc.update(model_fingerprint="f" * 64),
    "negative counts": lambda doc, tmp: doc.update(events_processed=-8),
}


@pytest.mark.parametrize("case", list(BAD_CHECKPOINTS))
def test_a_malformed_checkpoint_is_quarantined_and_the_node_starts_from_the_prior(case, wired, model_files, tmp_path):
    doc = copy.deepcopy(_checkpoint(model_files[0][1]))
    text = BAD_CHECKPOINTS[case](doc, tmp_path)
    text = text if isinstance(text, str) else json.dumps(doc)
    state = tmp_path / "belief.json"
    state.write_text(text)
    node, driver = wired(state_file=str(state))  # started: no crash, no traceback
    [moved] = tmp_path.glob("belief.json.bad-*")
    assert moved.read_text() == text
    assert durable_state(state, model_files[0][1])["events_processed"] == 0
    diag = driver.probe.wait_diagnostics(lambda d: "quarantined" in d["values"]["checkpoint"])
    assert diag and diag["level"] == "WARN"
    driver.run(script(np.random.default_rng(44), 3))  # the driver's engine starts from the prior too


def test_inputs_accepted_is_never_negative_after_a_restart(ros, model_files, launch, tmp_path):
    """A held input restored from the checkpoint and rejected at commit was counted by the
    process that wrote it: the new process does not subtract it."""
    state = tmp_path / "belief.json"
    params = {"model_file": str(model_files[0][0]), "state_file": str(state), "reorder_window_s": 1.0, **FAST_DIAG}
    ns = unique_namespace("c")
    first, probe = launch(ns, in_process=True, probe_type=Probe, **params)
    driver = Driver(probe, engine_for(model_files[0][1]))
    driver.start()
    probe.send("interaction/scooter_action", "yield")  # no open decision: held in the window
    assert probe.wait_diagnostics(lambda d: d["values"]["inputs_held"] == "1")
    assert any(e["kind"] == "ScooterAction" for e in durable_state(state, model_files[0][1])["timeline"]["history"])
    ros.remove(first)
    # restores the held input; it is rejected once the window passes (seen by the restart's own probe)
    _, probe = launch(ns, in_process=True, probe_type=Probe, **params)
    diag = probe.wait_diagnostics(lambda d: int(d["values"]["inputs_rejected"]) == 1)
    assert diag and int(diag["values"]["inputs_accepted"]) == 0
    assert "no open decision" in diag["values"]["last_rejection"]


# --- start-up with a FIFO ------------------------------------------------------------------------


def _one_error_line(result, *words):
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert result.returncode == 1 and len(lines) == 1, result.stderr
    assert lines[0].startswith("wbt-node: error: ") and "Traceback" not in result.stderr
    for word in words:
        assert word in lines[0], lines[0]


@pytest.mark.parametrize("which", ["model_file", "state_file", "params file"])
def test_a_fifo_at_start_up_is_one_error_line_not_a_hang(which, fifo, model_files, tmp_path):
    # Nothing ever writes to the FIFO: a blocking read would end in run_node_cli's timeout.
    if which == "params file":
        args = ("--params-file", str(fifo), "-p", f"model_file:={model_files[0][0]}")
    elif which == "model_file":
        args = ("-p", f"model_file:={fifo}")
    else:
        args = ("-p", f"model_file:={model_files[0][0]}", "-p", f"state_file:={fifo}")
    result = run_node_cli("--ros-args", *args)
    _one_error_line(result, str(fifo), "FIFO")
    assert fifo.exists()  # not moved aside either


# --- the lifecycle node ----------------------------------------------------------------------


def test_lifecycle_node_refuses_fifo_files_while_unconfigured_and_configures_after(managed, fifo):
    from lifecycle_msgs.msg import Transition

    node, manager, probe, ns = managed()
    [model_result] = probe.set_parameters(model_file=str(fifo))
    assert not model_result.successful and "FIFO" in model_result.reason
    [state_result] = probe.set_parameters(state_file=str(fifo))
    assert not state_result.successful and "FIFO" in state_result.reason
    assert probe.get_parameter("state_file") == "" and probe.get_parameter("model_file") != str(fifo)
    assert manager.transition(Transition.TRANSITION_CONFIGURE)


def test_inputs_accepted_is_never_negative_after_a_lifecycle_cleanup(managed, tmp_path):
    from lifecycle_msgs.msg import Transition

    state = tmp_path / "belief.json"
    node, manager, probe, ns = managed(state_file=state, reorder_window_s=1.0)
    assert manager.transition(Transition.TRANSITION_CONFIGURE)
    assert manager.transition(Transition.TRANSITION_ACTIVATE)
    assert probe.connected()
    probe.send("interaction/scooter_action", "yield")  # no open decision: held in the window
    assert probe.wait_diagnostics(lambda d: d["values"].get("inputs_held") == "1")
    for transition in ("DEACTIVATE", "CLEANUP", "CONFIGURE", "ACTIVATE"):
        assert manager.transition(getattr(Transition, f"TRANSITION_{transition}")), transition
    diag = probe.wait_diagnostics(lambda d: int(d["values"].get("inputs_rejected", 0)) == 1)
    assert diag and int(diag["values"]["inputs_accepted"]) == 0


def test_the_callback_boundaries_turn_any_exception_into_a_refusal_and_one_line(ros):
    """What no check foresaw still never reaches rclpy's executor (a real node for the logger)."""
    import rclpy
    from rclpy.parameter import Parameter
    from std_srvs.srv import Trigger

    from wbt_ros.node.parameter_changes import fail_on_error, refuse_on_error

    node = rclpy.create_node(f"boundary_{unique_namespace('b').strip('/')}", context=ros.context)
    try:

        @refuse_on_error
        def broken_parameters(_node, params):
            raise KeyError("x" * 10_000)

        @fail_on_error
        def broken_service(_node, request, response):
            raise RecursionError("deep")

        result = broken_parameters(node, [Parameter("objective", value="trust")])
        assert not result.successful and "objective" in result.reason and "KeyError" in result.reason
        assert len(result.reason) < 400 and "\n" not in result.reason
        response = broken_service(node, Trigger.Request(), Trigger.Response())
        assert not response.success and "RecursionError: deep" in response.message
    finally:
        node.destroy_node()
