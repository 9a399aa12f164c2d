"""The node's durable journal (issue 18) on a real node: an old single-file checkpoint is
migrated, a corrupt journal is quarantined with one line, and the outputs of a wake-up's
batch are published once, only after the batch's records are on disk.  Restart = snapshot
+ journal is also test_node_typed.py's kill -9 test (it runs with the journal now).  Expected
values come from the engine (a local Timeline fed the same events), never from the node."""

from __future__ import annotations

import signal
import time

import numpy as np
import pytest

pytest.importorskip("wbt_msgs.msg", reason="wbt_msgs is not built here (python3 bootstrap.py setup)")

from rclpy.parameter import Parameter  # noqa: E402

from msg_adapters import typed  # noqa: E402
from node_driver import durable_state, script  # noqa: E402
from node_launch import TypedProbe, int_value, launch, model_files, ros  # noqa: E402,F401
from ros_fixtures import WAIT_S, unique_namespace, wait_until  # noqa: E402,F401
from test_node_typed import ROLE, assert_state_equals, reference  # noqa: E402,F401
from wbt_ros.durable.records import HEADER_BYTES  # noqa: E402
from wbt_ros.durable.store import SNAPSHOT_KIND  # noqa: E402
from wbt_ros.engine import Contributor, RiderIntention, RiderReport  # noqa: E402
from wbt_ros.engine.checkpoint import write_checkpoint  # noqa: E402
from wbt_ros.timeline import StampedEvent  # noqa: E402


def _events(model, n_interactions: int, seed: int, t0: int) -> list[StampedEvent]:
    rng = np.random.default_rng(seed)
    return [
        StampedEvent(t0 + k * 10_000_000, ev, producer=ROLE[type(ev)])
        for k, (_, _, ev) in enumerate(script(rng, n_interactions))
    ]


def test_an_old_single_file_checkpoint_is_migrated_to_snapshot_and_journal(model_files, tmp_path, launch):
    path, model = model_files[0]
    events = _events(model, 4, 3, time.time_ns() - 1_000_000_000)
    old = reference(model, events, reorder_window_s=3600.0)
    state = tmp_path / "belief.json"
    write_checkpoint(state, old.state_dict())  # the format of every release before the journal
    assert state.read_text().startswith("{")
    ns = unique_namespace("jm")
    node, probe = launch(ns, model_file=path, state_file=state, diagnostics_period_s=0.1)
    try:
        assert "migrated the single-file checkpoint to snapshot + journal" in node.log()
        assert state.read_text().partition("\n")[0].find(SNAPSHOT_KIND) > 0  # rewritten at once
        assert (tmp_path / "belief.json.journal").exists() and not list(tmp_path.glob("*.bad-*"))
        assert wait_until(lambda: probe.states or probe.recs, WAIT_S)
        assert durable_state(state, model)["events_processed"] == old.tracker.events_processed
        diag = probe.diagnostics_where(lambda d: int_value(d, "interaction_events") == old.tracker.events_processed)
        assert diag and diag["level"] == "OK", diag
    finally:
        probe.close()
        node.stop(signal.SIGINT)


def test_a_corrupt_journal_is_quarantined_with_one_line_and_the_node_starts_from_the_prior(
    model_files, tmp_path, launch
):
    path, model = model_files[0]
    state = tmp_path / "belief.json"
    ns = unique_namespace("jc")
    params = dict(model_file=path, state_file=state, diagnostics_period_s=0.1, reorder_window_s=5.0)
    events = _events(model, 6, 11, time.time_ns())
    first, probe = launch(ns, **params)
    try:
        for se in events:
            probe.send(se)
            time.sleep(0.01)  # several commits, so the journal holds several records
        assert probe.diagnostics_where(lambda d: int_value(d, "inputs_accepted") == len(events)), first.log()
    finally:
        probe.close()
        first.stop(signal.SIGINT)
    journal = tmp_path / "belief.json.journal"
    data = bytearray(journal.read_bytes().rstrip(b"\0"))
    assert len(data) > HEADER_BYTES + 200, "the journal must hold records to corrupt"
    data[HEADER_BYTES + 20] ^= 0xFF  # inside the first record, with valid records after it
    journal.write_bytes(bytes(data))
    second, probe = launch(ns, **params)
    try:
        lines = [line for line in second.log().splitlines() if "quarantin" in line or "moved it to" in line]
        assert len(lines) == 1 and "checksum" in lines[0] and "started from the prior" in lines[0], second.log()
        assert len(list(tmp_path.glob("belief.json.journal.bad-*"))) == 1
        assert len(list(tmp_path.glob("belief.json.bad-*"))) == 1
        diag = probe.diagnostics_where(lambda d: "quarantined" in d["values"]["checkpoint"])
        assert diag and diag["level"] == "WARN" and int_value(diag, "interaction_events") == 0
        assert durable_state(state, model)["events_processed"] == 0
    finally:
        probe.close()
        second.stop(signal.SIGINT)


@pytest.fixture
def unspun_node(ros, model_files, tmp_path):
    """A DecisionNode that no executor spins: the test makes its wake-up by hand."""
    from wbt_ros.node.decision_node import DecisionNode

    made = []

    def make(namespace: str, **params):
        overrides = [Parameter(k, value=str(v) if not isinstance(v, (int, float)) else v) for k, v in params.items()]
        node = DecisionNode(context=ros.context, namespace=namespace, parameter_overrides=overrides)
        made.append(node)
        return node

    yield make
    for node in made:
        node.destroy_node()


def test_a_batch_is_published_once_and_only_after_its_records_are_on_disk(unspun_node, model_files, ros, tmp_path):
    path, model = model_files[0]
    state = tmp_path / "belief.json"
    ns = unique_namespace("jb")
    node = unspun_node(ns, model_file=str(path), state_file=str(state), reorder_window_s=5.0)
    probe = TypedProbe(ros, ns)
    seen_on_disk = []
    try:
        assert wait_until(lambda: probe.pub.get_subscription_count() > 0 and probe.recs, WAIT_S)
        assert wait_until(lambda: node.tracking.outputs.belief_state.get_subscription_count() > 0, WAIT_S)
        before_recs, before_states = len(probe.recs), len(probe.states)
        # one decision's opening, then its intention and reports arriving out of order (a batch is
        # cut before an opening or a scooter action, so those are the batch's edges)
        t0 = time.time_ns() - 500_000_000
        inside = [RiderIntention(1), RiderReport(5, 4), RiderReport(2, None), RiderReport(None, 6)]
        events = [StampedEvent(t0, Contributor("scooter"), producer="planner")] + [
            StampedEvent(t0 + (k + 1) * 10_000_000, ev, producer="hmi") for k, ev in enumerate(inside)
        ]
        order = [0, *(1 + np.random.default_rng(2).permutation(len(inside)))]  # rewinds in the batch
        node.tracking.inputs.wake_armed = True  # hold the wake-up: every input goes into one batch
        for i in order:
            node.tracking.inputs.on_event(typed.interaction_event_msg(events[i]))
        assert len(node.tracking.inputs.pending) == len(events)
        sent = node.tracking.outputs.belief_state.publish

        def publish_and_look(msg):  # on the committer's thread, once the batch is durable
            seen_on_disk.append(durable_state(state, model)["events_processed"])
            sent(msg)

        node.tracking.outputs.belief_state.publish = publish_and_look
        node.tracking.inputs.on_wake()
        expected = reference(model, events)
        assert wait_until(lambda: len(probe.states) > before_states and len(probe.recs) > before_recs, WAIT_S)
        time.sleep(0.5)  # nothing more arrives: one publish for the batch
        assert len(probe.states) == before_states + 1 and len(probe.recs) == before_recs + 1
        assert seen_on_disk == [expected.tracker.events_processed]
        assert_state_equals(probe.states[-1], expected)
        assert node.tracking.state.counters.batches == 1 and node.tracking.state.counters.largest_batch == len(events)
    finally:
        probe.close()
