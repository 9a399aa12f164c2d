"""The node's state file over real rclpy (issue 28): one node per state file (a second is
refused at start-up and at a run-time change, naming the holder's pid), a journal of another
store is not replayed, and a directory removed while running then re-created is written
again, so a restart restores the belief."""

import os
import shutil

import numpy as np
import pytest

pytest.importorskip("rclpy", reason="ROS 2 rclpy (optional group 'ros') is not installed")

from node_driver import Driver, durable_state, script
from node_launch import launch, model_files, ros  # noqa: F401
from ros_fixtures import Probe, engine_for, unique_namespace

FAST_DIAG = {"diagnostics_period_s": 0.1}


@pytest.fixture
def wired(model_files, launch):
    """``wire(**params)`` -> (node, driver) on a fresh namespace, driver started."""

    def wire(**params):
        path, model = model_files[0]
        ns = unique_namespace()
        node, probe = launch(ns, in_process=True, probe_type=Probe, model_file=str(path), **FAST_DIAG, **params)
        driver = Driver(probe, engine_for(model))
        driver.start()
        return node, driver

    return wire


def _start(ros, model_files, state):
    from rclpy.parameter import Parameter

    from wbt_ros.node.decision_node import DecisionNode

    return DecisionNode(
        context=ros.context,
        namespace=unique_namespace(),
        parameter_overrides=[
            Parameter("model_file", value=str(model_files[0][0])),
            Parameter("state_file", value=str(state)),
        ],
    )


def test_a_second_node_on_the_same_state_file_is_refused_naming_the_holder(ros, wired, model_files, tmp_path):
    from wbt_ros.node.decision_node import StartupError

    state = tmp_path / "belief.json"
    node, driver = wired(state_file=str(state))
    driver.run(script(np.random.default_rng(40), 3))
    with pytest.raises(StartupError) as err:
        _start(ros, model_files, state)
    line = str(err.value)
    assert "\n" not in line and f"in use by process {os.getpid()}" in line and "state_file" in line
    # at run time: another node asked to take it over is refused, its own file kept
    other, other_driver = wired(state_file=str(tmp_path / "other.json"))
    [result] = other_driver.probe.set_parameters(state_file=str(state))
    assert not result.successful and f"in use by process {os.getpid()}" in result.reason
    assert other.get_parameter("state_file").value == str(tmp_path / "other.json")
    driver.run(script(np.random.default_rng(41), 2))  # the owner's journal is whole: nobody else wrote
    assert durable_state(state, model_files[0][1])["wt"] == driver.tracker.belief.wt.tolist()


def test_the_lock_is_released_when_the_node_is_destroyed(ros, model_files, tmp_path):
    state = tmp_path / "belief.json"
    first = _start(ros, model_files, state)
    first.destroy_node()
    second = _start(ros, model_files, state)  # not refused
    assert second.tracking.state.store.state is not None and second.tracking.state.store.state.lock.held
    second.destroy_node()


def test_a_journal_of_another_store_is_not_replayed_and_diagnostics_warn(ros, wired, model_files, tmp_path):
    mine, theirs = tmp_path / "mine", tmp_path / "theirs"
    mine.mkdir()
    theirs.mkdir()
    node, driver = wired(state_file=str(mine / "belief.json"))
    driver.run(script(np.random.default_rng(42), 2))
    other, other_driver = wired(state_file=str(theirs / "belief.json"))
    other_driver.run(script(np.random.default_rng(43), 5))
    ros.remove(node)
    ros.remove(other)
    shutil.copy(theirs / "belief.json.journal", mine / "belief.json.journal")
    restarted, again = wired(state_file=str(mine / "belief.json"))
    assert len(list(mine.glob("belief.json.journal.bad-*"))) == 1
    diag = again.probe.wait_diagnostics(lambda d: "not replayed" in d["values"]["checkpoint"])
    assert diag and diag["level"] == "WARN" and "not replayed" in diag["message"]
    # the snapshot restored alone: the belief is the first node's at its last snapshot (start-up)
    assert restarted.tracking.state.tracker.events_processed == 0


def test_a_directory_removed_while_running_is_written_again_once_back(wired, model_files, tmp_path):
    folder = tmp_path / "state"
    folder.mkdir()
    state = folder / "belief.json"
    node, driver = wired(state_file=str(state))
    driver.run(script(np.random.default_rng(44), 3))
    shutil.rmtree(folder)
    driver.run(script(np.random.default_rng(45), 3))  # still published, from the in-memory belief
    diag = driver.probe.wait_diagnostics(lambda d: d["level"] == "ERROR")
    assert diag and ("removed or replaced" in diag["message"] or "cannot write" in diag["message"])
    folder.mkdir()
    diag = driver.probe.wait_diagnostics(lambda d: d["level"] == "OK", timeout=15.0)
    assert diag and diag["values"]["checkpoint"].startswith("ok:")
    assert (folder / "belief.json.lock").exists()  # the lock is taken again on the new directory
    driver.run(script(np.random.default_rng(46), 2))
    # what a restart restores: every input published, those while the directory was gone too
    assert durable_state(state, model_files[0][1])["wt"] == driver.tracker.belief.wt.tolist()
