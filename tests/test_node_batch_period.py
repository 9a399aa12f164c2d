"""The wake-up timer (``batch_period_s``, ``node/input_path.py``): inputs wait for it, a decision
opening does not, and the timer inserts what waits when it fires.

The node is added to an executor that the test spins by hand, so nothing fires unless the test
lets it: the assertions are about what is queued and inserted, never about how long it took.
"""

from __future__ import annotations

import time

import pytest

pytest.importorskip("wbt_msgs.msg", reason="wbt_msgs is not built here (python3 bootstrap.py setup)")

from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

from msg_adapters import typed  # noqa: E402
from node_launch import model_files, ros  # noqa: E402,F401
from ros_fixtures import WAIT_S, unique_namespace, wait_until  # noqa: E402
from test_node_typed import reference  # noqa: E402
from wbt_ros.engine import Contributor, RiderIntention, RiderReport, RobotAction  # noqa: E402
from wbt_ros.timeline import StampedEvent  # noqa: E402


@pytest.fixture
def held_node(ros, model_files):
    """A DecisionNode on an executor nobody spins (the test spins it), and that executor."""
    from wbt_ros.node.decision_node import DecisionNode

    made = []

    def make(**params):
        overrides = [Parameter(k, value=v) for k, v in params.items()]
        node = DecisionNode(context=ros.context, namespace=unique_namespace("bp"), parameter_overrides=overrides)
        executor = SingleThreadedExecutor(context=ros.context)
        executor.add_node(node)
        made.append((node, executor))
        return node, executor

    yield make
    for node, executor in made:
        executor.remove_node(node)
        executor.shutdown()
        node.destroy_node()


def _send(node, se: StampedEvent) -> None:
    node.tracking.inputs.on_event(typed.interaction_event_msg(se))


def _spin_until(executor, done) -> bool:
    return wait_until(lambda: executor.spin_once(timeout_sec=0.01) or done(), WAIT_S)


@pytest.mark.parametrize("period", [0.05, 0.0])
def test_inputs_wait_for_the_wake_up_timer_and_a_decision_opening_goes_in_at_once(held_node, model_files, period):
    path, model = model_files[0]
    node, executor = held_node(model_file=str(path), batch_period_s=period, reorder_window_s=5.0)
    inputs, counters = node.tracking.inputs, node.tracking.state.counters
    t0 = time.time_ns() - 1_000_000_000
    sent = [
        StampedEvent(t0, Contributor("robot"), producer="planner"),
        StampedEvent(t0 + 1_000_000, RobotAction(1), producer="perception"),
        StampedEvent(t0 + 2_000_000, Contributor("scooter"), producer="planner"),
        StampedEvent(t0 + 3_000_000, RiderIntention(1), producer="hmi"),
        StampedEvent(t0 + 4_000_000, RiderReport(4, 5), producer="hmi"),
    ]
    _send(node, sent[0])
    _send(node, sent[1])
    assert len(inputs.pending) == 2 and counters.batches == 0  # held: the timer has not fired
    _send(node, sent[2])
    assert not inputs.pending  # the opening: inserted at the end of its callback, with what waited
    assert counters.batches == 2 and counters.accepted == 3  # the batch is cut before the opening
    _send(node, sent[3])
    _send(node, sent[4])
    assert len(inputs.pending) == 2
    assert _spin_until(executor, lambda: not inputs.pending)  # the timer fires: one batch for both
    assert counters.batches == 3 and counters.accepted == 5 and counters.largest_batch == 2
    ids = node.tracking.outputs.decision_ids  # one opening, one id, none skipped
    assert (ids.highest, ids.skipped) == (1, 0)
    got, expected = node.tracking.state.timeline.tracker, reference(model, sent).tracker
    assert got.events_processed == expected.events_processed and got.intention == expected.intention == 1
    assert got.belief.w.tolist() == expected.belief.w.tolist() and got.belief.t.tolist() == expected.belief.t.tolist()


def test_the_batch_period_is_bounded_and_read_only(held_node, model_files):
    from wbt_ros.node.startup import StartupError

    path, _ = model_files[0]
    with pytest.raises(StartupError, match=r"batch_period_s must be in \[0, 0.05\], got 0.2"):
        held_node(model_file=str(path), batch_period_s=0.2)
    node, _ = held_node(model_file=str(path))
    assert node.get_parameter("batch_period_s").value == 0.005
    result = node.set_parameters([Parameter("batch_period_s", value=0.01)])[0]
    assert not result.successful and "read-only" in result.reason
