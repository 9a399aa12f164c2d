"""The managed node (``DecisionLifecycleNode`` / ``wbt-lifecycle-node``) driven through its real
``change_state`` / ``get_state`` services: what exists and what is published in each state,
the inactive-input policy, failed configure, checkpoint restore on configure, and the process
ending on ``shutdown``."""

from __future__ import annotations

import signal
import subprocess
import sys
import uuid

import numpy as np
import pytest

pytest.importorskip("rclpy", reason="ROS 2 rclpy (optional group 'ros') is not installed")
import rclpy  # noqa: E402 -- after the importorskip
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState
from rclpy.parameter import Parameter

from msg_adapters import typed
from msg_adapters.ros_types import interface_class
from node_driver import Driver, script
from ros_fixtures import (  # noqa: F401
    REPO_ROOT,
    WAIT_S,
    engine_for,
    model_files,
    node_test_params,
    probe_factory,
    ros,
    unique_namespace,
    wait_future,
    wait_until,
)
from wbt_ros.engine import RobotAction

NAME = "wbt_decision_support"


class Manager:
    """What a lifecycle manager does: calls the node's change_state / get_state services."""

    def __init__(self, session, namespace: str):
        self.session = session
        self.node = session.add(rclpy.create_node(f"manager_{uuid.uuid4().hex[:8]}", context=session.context))
        self.change = self.node.create_client(ChangeState, f"{namespace}/{NAME}/change_state")
        self.get = self.node.create_client(GetState, f"{namespace}/{NAME}/get_state")

    def state(self) -> str:
        """get_state is idempotent, so a call whose response is lost is asked again.

        Right after discovery the node's response writer may not yet match this client's reader
        (a known DDS race for a fresh process under load): the request is served, the reply lost.
        """
        assert self.get.wait_for_service(timeout_sec=WAIT_S)
        for _ in range(3):
            future = self.get.call_async(GetState.Request())
            if wait_until(future.done, WAIT_S / 2):
                return future.result().current_state.label
            self.get.remove_pending_request(future)
        raise AssertionError("get_state: no response to 3 calls")

    def transition(self, transition_id: int) -> bool:
        assert self.change.wait_for_service(timeout_sec=WAIT_S)
        request = ChangeState.Request()
        request.transition.id = transition_id
        return wait_future(self.change.call_async(request)).success

    def close(self):
        self.session.remove(self.node)


# probe_factory, not launch: a DecisionLifecycleNode, which launch does not start (nor wait for)
@pytest.fixture
def managed(ros, model_files, probe_factory):
    """``make(**params)`` -> (node, manager, probe, namespace): an unconfigured managed node."""
    from wbt_ros.node.lifecycle_node import DecisionLifecycleNode

    made = []

    def make(**params):
        ns = unique_namespace("lc")
        probe = probe_factory(ns)
        params = node_test_params(model_files, **params)
        node = ros.add(
            DecisionLifecycleNode(
                context=ros.context,
                namespace=ns,
                parameter_overrides=[
                    Parameter(k, value=str(v) if not isinstance(v, (int, float, bool)) else v)
                    for k, v in params.items()
                ],
            )
        )
        manager = Manager(ros, ns)
        made.append((node, manager))
        return node, manager, probe, ns

    try:
        yield make
    finally:
        for node, manager in made:
            manager.close()
            ros.remove(node)


def publishers_of(probe) -> int:
    return sum(sub.get_publisher_count() for sub in probe.subs.values())


def test_full_cycle_unconfigured_inactive_active_inactive_unconfigured(managed, model_files):
    node, manager, probe, ns = managed()
    model = model_files[0][1]
    assert manager.state() == "unconfigured"
    assert probe.wait_diagnostics(
        lambda d: d["values"].get("lifecycle_state") == "unconfigured" and "waiting for configure" in d["message"]
    )
    assert publishers_of(probe) == 0 and all(p.get_subscription_count() == 0 for p in probe.pubs.values())

    assert manager.transition(Transition.TRANSITION_CONFIGURE)
    assert manager.state() == "inactive"
    assert wait_until(
        lambda: publishers_of(probe) == 4 and all(p.get_subscription_count() > 0 for p in probe.pubs.values())
    )
    assert probe.settled_counts() == (0, 0, 0, 0)  # configured, nothing published while inactive
    assert not probe.reset().success

    assert manager.transition(Transition.TRANSITION_ACTIVATE)
    assert manager.state() == "active"
    driver = Driver(probe, engine_for(model))
    driver.start()  # the activation published the current recommendation, belief and summary
    driver.run(script(np.random.default_rng(40), 5))

    assert manager.transition(Transition.TRANSITION_DEACTIVATE)
    assert manager.state() == "inactive"
    before = probe.settled_counts()
    probe.send("interaction/contributor", "robot")
    probe.send("interaction/robot_action", "unyield")  # dropped: the belief must not move
    dropped = 2
    if typed.available():  # the typed, stamped input is gated the same way
        from wbt_ros.engine import Contributor
        from wbt_ros.timeline import StampedEvent

        events = probe.node.create_publisher(interface_class(typed.INTERACTION_EVENT_TYPE), "interaction/events", 10)
        assert wait_until(lambda: events.get_subscription_count() > 0)
        events.publish(
            typed.interaction_event_msg(
                StampedEvent(node.get_clock().now().nanoseconds, Contributor("scooter"), producer="test")
            )
        )
        dropped = 3
    assert probe.wait_diagnostics(lambda d: d["values"].get("inputs_dropped_inactive") == str(dropped))
    assert probe.settled_counts() == before

    assert manager.transition(Transition.TRANSITION_ACTIVATE)
    driver.expect_extra(recommendation=1, belief=1)  # republished on activation
    driver.check_recommendation()
    driver.check_belief()  # equal to the engine that never saw the dropped inputs
    driver.step("interaction/contributor", "robot", Contributor("robot"))
    driver.step("interaction/robot_action", "yield", RobotAction(1))

    assert manager.transition(Transition.TRANSITION_DEACTIVATE)
    assert manager.transition(Transition.TRANSITION_CLEANUP)
    assert manager.state() == "unconfigured"
    assert node.tracking is None
    assert wait_until(lambda: publishers_of(probe) == 0)
    assert manager.transition(Transition.TRANSITION_CONFIGURE)  # configurable again
    assert manager.state() == "inactive"


def test_failed_configure_stays_unconfigured_with_the_reason_then_succeeds_after_a_fix(managed, tmp_path, model_files):
    bad = tmp_path / "bad_model.yaml"
    bad.write_text("kind: [unclosed\n")
    node, manager, probe, ns = managed(model_file=bad)
    assert not manager.transition(Transition.TRANSITION_CONFIGURE)
    assert manager.state() == "unconfigured"
    status = probe.wait_diagnostics(lambda d: d["level"] == "ERROR")
    assert "configure failed" in status["message"] and str(bad) in status["message"]
    assert "not valid YAML" in status["values"]["last_configure_error"]
    assert publishers_of(probe) == 0

    results = probe.set_parameters(model_file=str(model_files[1][0]))  # allowed while unconfigured
    assert results[0].successful
    refused = probe.set_parameters(objective="fastest")  # values are still checked
    assert not refused[0].successful and "must be one of" in refused[0].reason
    assert manager.transition(Transition.TRANSITION_CONFIGURE)
    assert manager.state() == "inactive"
    assert probe.wait_diagnostics(
        lambda d: d["level"] == "OK" and d["values"].get("model_file") == str(model_files[1][0])
    )


def test_configure_restores_the_checkpoint_and_cleanup_keeps_it_on_disk(managed, model_files, tmp_path):
    state = tmp_path / "belief.json"
    model = model_files[0][1]
    steps = script(np.random.default_rng(41), 6)
    node, manager, probe, ns = managed(state_file=state)
    assert manager.transition(Transition.TRANSITION_CONFIGURE)
    assert manager.transition(Transition.TRANSITION_ACTIVATE)
    engine = engine_for(model)
    driver = Driver(probe, engine)
    driver.start()
    driver.run(steps)
    assert manager.transition(Transition.TRANSITION_DEACTIVATE)
    assert manager.transition(Transition.TRANSITION_CLEANUP)
    assert state.exists()

    assert manager.transition(Transition.TRANSITION_CONFIGURE)  # restores what the file holds
    np.testing.assert_array_equal(node.tracking.state.tracker.belief.wt, engine.belief.wt)
    assert manager.transition(Transition.TRANSITION_ACTIVATE)
    driver.expect_extra(recommendation=1, belief=1)  # the same probe, subscribed throughout
    driver.check_recommendation()
    driver.check_belief()


def test_wbt_lifecycle_node_process_exits_0_on_shutdown(ros, model_files, tmp_path):
    ns = unique_namespace("lcp")
    log_path = tmp_path / "node.log"
    executable = [sys.executable, "-m", "wbt_ros.node", "--lifecycle"]
    with open(log_path, "wb") as log:
        proc = subprocess.Popen(
            [*executable, "--ros-args", "-r", f"__ns:={ns}", "-p", f"model_file:={model_files[0][0]}"],
            cwd=REPO_ROOT,
            stdout=log,
            stderr=subprocess.STDOUT,
        )
    manager = Manager(ros, ns)
    try:
        assert manager.state() == "unconfigured"
        assert manager.transition(Transition.TRANSITION_CONFIGURE)
        assert manager.transition(Transition.TRANSITION_ACTIVATE)
        assert wait_until(lambda: "ready:" in log_path.read_text())
        assert manager.transition(Transition.TRANSITION_ACTIVE_SHUTDOWN)
        assert proc.wait(timeout=WAIT_S * 2) == 0, log_path.read_text()
        text = log_path.read_text()
        assert "unconfigured: waiting for 'configure'" in text and "shut down: everything released" in text
    finally:
        manager.close()
        if proc.poll() is None:
            proc.send_signal(signal.SIGKILL)
            proc.wait()
