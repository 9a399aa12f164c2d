"""The decision node in-process (real rclpy, background executor, isolated domain): outputs
equal the engine's, latched recommendation, run-time parameters, reset, bad inputs,
checkpoint quarantine."""

import numpy as np
import pytest

pytest.importorskip("rclpy", reason="ROS 2 rclpy (optional group 'ros') is not installed")

from msg_adapters import outputs as out
from node_driver import ACTION, Driver, durable_state, script
from node_launch import launch, model_files, ros  # noqa: F401
from ros_fixtures import Probe, engine_for, probe_factory, unique_namespace  # noqa: F401
from wbt_ros.engine import Contributor, RiderIntention, RiderReport, RobotAction, ScooterAction
from wbt_ros.engine.checkpoint import write_checkpoint

FAST_DIAG = {"diagnostics_period_s": 0.1}


@pytest.fixture
def wired(model_files, launch):
    """``wire(**params)`` -> (node, driver) on a fresh namespace, driver started."""

    def wire(model_index=0, **params):
        path, model = model_files[model_index]
        ns = unique_namespace()
        params = {"model_file": str(path), **FAST_DIAG, **params}
        node, probe = launch(ns, in_process=True, probe_type=Probe, **params)
        tracker = engine_for(
            model,
            params.get("objective", "wellbeing"),
            params.get("yield_cost", 0.0),
            params.get("report_sd_bins", 0.5),
        )
        driver = Driver(probe, tracker)
        driver.start()
        return node, driver

    return wire


def test_published_belief_utilities_and_recommendations_equal_the_engine_for_a_random_sequence(wired):
    _, driver = wired(objective="tradeoff", yield_cost=0.05)
    driver.run(script(np.random.default_rng(3), 25))
    assert driver.expected[2] > 20  # the sequence exercised the belief path


def test_decision_opening_and_intention_each_publish_a_recommendation(wired):
    _, driver = wired()
    before = driver.expected
    driver.step("interaction/contributor", "scooter", Contributor("scooter"))
    assert driver.expected[:2] == (before[0] + 1, before[1] + 1) and driver.expected[2:] == before[2:]
    driver.step("interaction/rider_intention", "yield", RiderIntention(1))
    driver.step("interaction/scooter_action", "yield", ScooterAction(1))


# probe_factory: a second probe joining a running node; launch always starts a node with its probe
def test_late_joining_subscriber_gets_the_latched_recommendation(wired, probe_factory):
    node, driver = wired(objective="trust")
    driver.run(script(np.random.default_rng(5), 6))
    late = probe_factory(driver.probe.namespace)
    assert late.wait_counts((1, 0, 0, 0))[0] == 1
    assert out.action_from_message(late.last(ACTION)) == driver.tracker.recommend().action
    assert late.last(ACTION).data == driver.probe.last(ACTION).data


def test_valid_parameter_change_republishes_the_recommendation_under_the_new_objective(wired):
    _, driver = wired()
    driver.run(script(np.random.default_rng(8), 4))
    [result] = driver.probe.set_parameters(objective="tradeoff")
    assert result.successful
    driver.tracker.set_decision("tradeoff", 0.0)
    driver.expect_extra(recommendation=1)
    driver.check_recommendation()
    results = driver.probe.set_parameters(yield_cost=0.3)
    assert results[0].successful
    driver.tracker.set_decision("tradeoff", 0.3)
    driver.expect_extra(recommendation=1)
    driver.check_recommendation()
    driver.run(script(np.random.default_rng(9), 3))


@pytest.mark.parametrize(
    "name, value, reason",
    [
        ("objective", "happiness", "must be one of"),
        ("yield_cost", -0.5, "range"),
        ("yield_cost", 1, "type"),
        ("input_queue_depth", 5, "read-only"),
        ("warn_throttle_s", -1.0, "range"),
    ],
)
def test_invalid_parameter_change_is_refused_with_the_reason_and_the_old_value_kept(wired, name, value, reason):
    node, driver = wired()
    old = driver.probe.get_parameter(name)
    [result] = driver.probe.set_parameters(**{name: value})
    assert not result.successful
    assert reason in result.reason
    assert driver.probe.get_parameter(name) == old
    driver.run(script(np.random.default_rng(10), 2))  # the node still follows the engine, old settings


def test_model_file_change_validates_first_then_resets_to_the_new_prior(wired, model_files, tmp_path):
    node, driver = wired()
    driver.run(script(np.random.default_rng(4), 3))
    bad = tmp_path / "bad_model.yaml"
    bad.write_text("kind: wbt_ros/model\nschema_version: 1\ncpds: {}\n")
    [result] = driver.probe.set_parameters(model_file=str(bad))
    assert not result.successful and str(bad) in result.reason and "missing section" in result.reason
    driver.run(script(np.random.default_rng(5), 2))  # unchanged model and belief
    copy = tmp_path / "same_numbers.yaml"
    copy.write_text(model_files[0][0].read_text())
    [result] = driver.probe.set_parameters(model_file=str(copy))
    assert result.successful
    driver.run(script(np.random.default_rng(7), 2))  # same fingerprint: the belief is kept
    new_path, new_model = model_files[1]
    [result] = driver.probe.set_parameters(model_file=str(new_path))
    assert result.successful
    driver.tracker = engine_for(new_model)
    driver.expect_extra(recommendation=1, belief=1)
    driver.check_recommendation()
    driver.check_belief()
    diag = driver.probe.wait_diagnostics(lambda d: d["values"]["model_file"] == str(new_path))
    assert diag and diag["values"]["model_fingerprint"] == new_model.fingerprint()
    driver.run(script(np.random.default_rng(6), 3))


def test_state_file_change_to_an_existing_file_is_refused(wired, model_files, tmp_path):
    existing = tmp_path / "someone_elses.json"
    existing.write_text("{}")
    _, driver = wired()
    [result] = driver.probe.set_parameters(state_file=str(existing))
    assert not result.successful and "exists" in result.reason
    assert existing.read_text() == "{}"
    fresh = tmp_path / "new_state.json"
    [result] = driver.probe.set_parameters(state_file=str(fresh))
    assert result.successful and durable_state(fresh, model_files[0][1])["events_processed"] == 0


def test_reset_service_returns_the_belief_to_the_prior(wired, model_files):
    _, driver = wired()
    driver.run(script(np.random.default_rng(12), 5))
    response = driver.probe.reset()
    assert response.success and "prior" in response.message
    driver.tracker = engine_for(model_files[0][1])
    driver.expect_extra(recommendation=1, belief=1)
    driver.check_belief()
    driver.check_recommendation()
    driver.run(script(np.random.default_rng(13), 2))


BAD_INPUTS = [  # (topic, value, words the reason must contain); state: idle unless noted
    ("interaction/robot_action", "Yield", "wrong case"),
    ("interaction/robot_action", " yield", "whitespace"),
    ("interaction/contributor", "bicycle", "not one of"),
    ("interaction/scooter_action", "yield", "no open decision"),
    ("interaction/rider_intention", "unyield", "no open decision"),
    ("interaction/rider_report", [float("nan"), 3.0], "NaN"),
    ("interaction/rider_report", [8.0, 0.0], "out of range"),
    ("interaction/rider_report", [0.0, 0.0], "neither"),
]
BAD_WHILE_OPEN = [  # after contributor 'scooter' and rider_intention 'yield'
    ("interaction/robot_action", "yield", "scooter is the announced contributor"),
    ("interaction/rider_intention", "unyield", "second rider intention"),
    ("interaction/contributor", "robot", "decision is open"),
]


def test_bad_inputs_are_rejected_counted_and_leave_the_belief_unchanged(wired):
    node, driver = wired(warn_throttle_s=0.0)
    probe = driver.probe
    rejected = 0

    def reject(topic, value, words):
        nonlocal rejected
        before = probe.counts()
        probe.send(topic, value)
        rejected += 1
        diag = probe.wait_diagnostics(lambda d: int(d["values"]["inputs_rejected"]) >= rejected)
        assert diag, f"{topic} {value!r} was not counted as rejected"
        assert int(diag["values"]["inputs_rejected"]) == rejected
        last = diag["values"]["last_rejection"]
        assert f"{probe.namespace}/{topic}" in last and words in last
        assert diag["level"] == "WARN"
        assert probe.counts() == before  # nothing published for a rejected input

    driver.step("interaction/robot_action", "yield", RobotAction(1))
    for topic, value, words in BAD_INPUTS:
        reject(topic, value, words)
    driver.step("interaction/contributor", "scooter", Contributor("scooter"))
    driver.step("interaction/rider_intention", "yield", RiderIntention(1))
    for topic, value, words in BAD_WHILE_OPEN:
        reject(topic, value, words)
    driver.step("interaction/rider_report", [5.0, 0.0], RiderReport(5.0, None))
    driver.step("interaction/scooter_action", "unyield", ScooterAction(0))
    driver.step("interaction/contributor", "robot", Contributor("robot"))
    reject("interaction/scooter_action", "yield", "no open decision")  # contradicts the contributor
    driver.step("interaction/robot_action", "unyield", RobotAction(0))
    calm = probe.wait_diagnostics(lambda d: d["level"] == "OK")
    assert calm and int(calm["values"]["inputs_rejected"]) == rejected


def test_corrupt_checkpoint_is_quarantined_and_the_node_starts_from_the_prior(wired, model_files, tmp_path):
    state = tmp_path / "belief.json"
    state.write_text("{not json")
    node, driver = wired(state_file=str(state))
    moved = list(tmp_path.glob("belief.json.bad-*"))
    assert len(moved) == 1 and moved[0].read_text() == "{not json"
    model = model_files[0][1]
    assert durable_state(state, model)["events_processed"] == 0
    diag = driver.probe.wait_diagnostics(lambda d: "quarantined" in d["values"]["checkpoint"])
    assert diag and diag["level"] == "WARN"
    driver.run(script(np.random.default_rng(20), 3))
    assert durable_state(state, model)["wt"] == driver.tracker.belief.wt.tolist()


def test_checkpoint_of_another_model_is_quarantined_not_restored(wired, model_files, tmp_path):
    state = tmp_path / "belief.json"
    other = engine_for(model_files[1][1])
    other.robot_action(1)
    write_checkpoint(state, other.state_dict())
    written = state.read_text()
    node, driver = wired(state_file=str(state))
    [moved] = tmp_path.glob("belief.json.bad-*")
    assert moved.read_text() == written
    driver.run(script(np.random.default_rng(21), 2))  # driver's tracker starts from model 0's prior


def test_failed_checkpoint_write_raises_diagnostics_to_error_and_the_node_keeps_going(wired, tmp_path):
    folder = tmp_path / "state"
    folder.mkdir()
    node, driver = wired(state_file=str(folder / "belief.json"))
    driver.run(script(np.random.default_rng(22), 2))
    (folder / "belief.json").unlink()
    (folder / "belief.json.journal").unlink()
    (folder / "belief.json.lock").unlink()  # the owner's lock (issue 28)
    folder.rmdir()
    folder.write_text("a file where the checkpoint folder was")
    driver.step("interaction/robot_action", "yield", RobotAction(1))  # still published
    diag = driver.probe.wait_diagnostics(lambda d: d["level"] == "ERROR")
    assert diag and "cannot write" in diag["values"]["checkpoint"] and "cannot write" in diag["message"]
    driver.run(script(np.random.default_rng(23), 2))


def test_bad_start_up_parameter_raises_one_line_startup_error(ros, model_files):
    from rclpy.parameter import Parameter

    from wbt_ros.node.decision_node import DecisionNode, StartupError

    with pytest.raises(StartupError) as err:
        DecisionNode(
            context=ros.context,
            namespace=unique_namespace(),
            parameter_overrides=[
                Parameter("model_file", value=str(model_files[0][0])),
                Parameter("report_sd_bins", value=-1.0),
            ],
        )
    assert str(err.value).startswith("parameter report_sd_bins must be in [0, 10]") and "\n" not in str(err.value)


def test_a_huge_bad_value_is_shown_bounded_in_diagnostics(wired):
    """A 1,000,000-character string must not travel in full into /diagnostics at 1 Hz."""
    node, driver = wired(warn_throttle_s=0.0)
    probe = driver.probe
    huge = "y" * 1_000_000
    probe.send("interaction/robot_action", huge)
    diag = probe.wait_diagnostics(lambda d: int(d["values"]["inputs_rejected"]) >= 1)
    assert diag, "the huge value was not counted as rejected"
    last = diag["values"]["last_rejection"]
    assert "(1000000 characters)" in last and "'" + "y" * 80 + "'..." in last
    assert len(last) < 400 and len(diag["message"]) < 500
    assert all(len(v) < 400 for v in diag["values"].values())


def test_diagnostics_status_name_carries_the_namespace(wired):
    """Two scooters must not merge in aggregators that key on the status name."""
    node, driver = wired()
    diag = driver.probe.wait_diagnostics(lambda d: True)
    ns = driver.probe.namespace.lstrip("/")
    assert diag["name"] == f"{ns}/wbt_decision_support: belief and decision"


def test_a_state_file_in_a_missing_directory_is_refused_and_no_directory_is_created(ros, model_files, wired, tmp_path):
    """Directory policy: the node never creates directories (a typo must not become a new tree)."""
    from rclpy.parameter import Parameter

    from wbt_ros.node.decision_node import DecisionNode, StartupError

    missing = tmp_path / "no" / "such" / "dir" / "belief.json"
    with pytest.raises(StartupError) as err:
        DecisionNode(
            context=ros.context,
            namespace=unique_namespace(),
            parameter_overrides=[
                Parameter("model_file", value=str(model_files[0][0])),
                Parameter("state_file", value=str(missing)),
            ],
        )
    assert "state_file directory" in str(err.value) and "does not exist" in str(err.value)
    assert not (tmp_path / "no").exists()
    node, driver = wired()
    [result] = driver.probe.set_parameters(state_file=str(missing))
    assert not result.successful and "does not exist" in result.reason
    assert not (tmp_path / "no").exists()


def test_look_ahead_with_the_selected_model_is_accepted(wired, tmp_path):
    """planning_horizon > 1 with a model whose intention depends on the previous stated intention
    (the shipped selected model): accepted at run time, both orders (tests/test_node_planning.py
    checks its outputs against the engine)."""
    from wbt_ros.paths import SELECTED_MODEL

    node, driver = wired()
    [result] = driver.probe.set_parameters(model_file=str(SELECTED_MODEL))
    assert result.successful
    [result] = driver.probe.set_parameters(planning_horizon=2)
    assert result.successful and node.tracking.state.tracker.planning.horizon == 2
    assert node.tracking.state.tracker.compiled.uses_previous_intention
