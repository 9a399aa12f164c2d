"""Crash consistency of the real node (issue 18 item 4): a ``wbt-node`` process with
``state_file`` set, fed a reordered stream of typed events at 1,000 messages/s (0-50 ms
jitter), is killed with SIGKILL at 20 random points of the stream and restarted on the same
state file each time; the stream goes on.

What "equal" means here.  An input the node had not made durable may be lost by a kill, but
never one whose outputs were published.  So after each restart, before anything is sent
again, the restored node must hold what the dead process published: its latched
``Recommendation`` (sent at start-up; header stamp = ``Timeline.latest_stamp_ns``, the newest
stamp ever inserted, which only grows) is stamped no earlier than the newest ``BeliefState``
the dead process published.  (A necessary condition only: a lost published input stamped
below that newest one is not seen here; ``events_applied`` is no better, it is not monotone
under reordering -- a late event can hold back one applied before.)  Then the feeder sends
again what the kill may have lost (see tests/reordered_feed.py: the sim clock stood still
while the node was dead, so none of it is too old, and what the node kept is dropped by
key).  At the end every event is in, so the node's final belief must be the uninterrupted
run's -- the in-order fold of the whole stream by the engine (``Timeline`` with the node's
parameters), bit for bit: the last ``BeliefState`` marginals, and the joint belief restored
offline from the final state file.

The node runs on sim time (``use_sim_time``, the feeder's ``/clock``) so that the node's clock
can stand still across a restart; every wait is on a topic or a readiness value, never a
sleep alone.  About a minute on a quiet 2-core machine (21 node start-ups).
"""

from __future__ import annotations

import random
import time

import numpy as np
import pytest

pytest.importorskip("rclpy", reason="ROS 2 rclpy (optional group 'ros') is not installed")
pytest.importorskip("wbt_msgs", reason="wbt_msgs is not built (python3 bootstrap.py setup)")

from msg_adapters import typed
from reordered_feed import LAG_NS, STEP_NS, T0_NS, Feeder, reordered_stream
from ros_fixtures import engine_for, model_files, process_factory, unique_namespace  # noqa: F401
from wbt_ros.engine.timeline import Timeline
from wbt_ros.node.parameters import SPEC_BY_NAME

STREAM_EVENTS = 10_000  # 10 s at 1,000 messages/s
KILLS = 20
#: How long one start-up may take on a loaded CI machine (s).
START_S = 60.0


def _default(name: str):
    return SPEC_BY_NAME[name].default


def _timeline(model) -> Timeline:
    """A fresh timeline with the node's default parameters (the node runs with them)."""
    return Timeline(
        engine_for(model),
        _default("reorder_window_s"),
        _default("decision_timeout_s"),
        _default("max_other_agents"),
        _default("max_future_s"),
    )


def _reference(model, items) -> Timeline:
    """The uninterrupted run: every event in stamp order, at its stamp."""
    tl = _timeline(model)
    for it in sorted(items, key=lambda it: it.stamp_ns):
        tl.insert(typed.stamped_event_from_message(it.message()), it.stamp_ns)
    tl.advance(max(it.stamp_ns for it in items) + 10**9)
    return tl


def _start(feeder: Feeder, process_factory, namespace: str, params: dict):
    """Start the node; wait until it has the feeder's clock, its input matched the feeder's
    publisher and its latched Recommendation arrived.  The process, its first diagnostics
    values and that Recommendation."""
    matched, spawned = feeder.matched, time.time_ns()
    node = process_factory(namespace, **params)
    far = 2**63

    def ready():
        diags = [
            v for _, v in feeder.sent_between("diagnostics", spawned, far) if v.get("clock") == "sim time (/clock)"
        ]
        recs = feeder.sent_between("recommendations", spawned, far)
        return feeder.matched > matched and diags and recs and (diags[0], recs[0])

    try:
        diag, rec = feeder.wait_for(ready, START_S, "the node to start")
    except AssertionError:
        raise AssertionError(f"node did not start:\n{node.log()[-2000:]}") from None
    return node, diag, rec


def _restored_state(path, model):
    """The timeline the state file (snapshot + journal, or a single-file checkpoint) restores."""
    from wbt_ros.durable import DurableState
    from wbt_ros.durable.timeline_log import restore

    store = DurableState(path)
    got = store.recover()
    store.close()
    tl = _timeline(model)
    restore(tl, got, str(path))
    return tl


def test_kill_9_at_20_random_points_of_a_reordered_stream_ends_at_the_uninterrupted_belief(
    model_files, process_factory, tmp_path
):
    path, model = model_files[0]
    state = tmp_path / "belief.json"
    ns = unique_namespace("crash")
    items = reordered_stream(STREAM_EVENTS)
    last_stamp = max(it.stamp_ns for it in items)
    rng = random.Random(18)
    kills = sorted(T0_NS + int(rng.uniform(0.2e9, last_stamp - T0_NS - 0.2e9)) for _ in range(KILLS))
    params = {"model_file": path, "state_file": state, "use_sim_time": True, "diagnostics_period_s": 0.1}
    feeder = Feeder(ns, items)
    restarts = []
    try:
        node, _, _ = _start(feeder, process_factory, ns, params)
        for kill_at in kills:
            feeder.play(kill_at, START_S)
            node.kill9()
            killed = time.time_ns()
            published = feeder.sent_between("beliefs", 0, killed)
            node, diag, rec = _start(feeder, process_factory, ns, params)
            newest = max(published, key=lambda b: b.stamp_ns) if published else None
            if newest is not None:
                assert rec.stamp_ns >= newest.stamp_ns, (
                    f"kill at {(kill_at - T0_NS) / 1e9:.3f} s: the restart's newest event is stamped "
                    f"{(rec.stamp_ns - T0_NS) / 1e9:.3f} s, the dead process had published "
                    f"{(newest.stamp_ns - T0_NS) / 1e9:.3f} s"
                )
            assert not list(tmp_path.glob("*.bad-*")), "the restart quarantined the state file"
            feeder.acked_ns = max(rec.stamp_ns, T0_NS)
            resent = feeder.resend_after((newest.stamp_ns if newest else T0_NS) - LAG_NS - STEP_NS)
            restarts.append((kill_at, rec.stamp_ns, int(diag["interaction_events"]), resent))
        feeder.play(last_stamp + int(_default("reorder_window_s") * 1e9) + 10**9, START_S)
        reference = _reference(model, items)
        count = reference.tracker.events_processed
        since = time.time_ns()
        feeder.wait_for(
            lambda: any(
                int(v["interaction_events"]) == count and v["inputs_held"] == "0"
                for _, v in feeder.sent_between("diagnostics", since, 2**63)
            ),
            START_S,
            f"the node to apply all {count} interaction events",
        )
        final = feeder.sent_between("beliefs", 0, 2**63)[-1]
        node.kill9()
    finally:
        feeder.close()
    assert final.events_applied == count
    assert final.p_wellbeing == np.asarray(reference.tracker.belief.w).tobytes()
    assert final.p_trust == np.asarray(reference.tracker.belief.t).tobytes()
    again = _restored_state(state, model)
    assert again.tracker.belief.wt.tobytes() == reference.tracker.belief.wt.tobytes()
    assert again.tracker.belief.wo.tobytes() == reference.tracker.belief.wo.tobytes()
    assert again.tracker.events_processed == count
    # The kills fell mid-stream, with a belief to restore; the node really saw the stream reordered.
    assert sum(1 for _, _, events, _ in restarts if events > 0) >= KILLS - 1
    assert max(int(v["inputs_reordered"]) for _, v in feeder.diagnostics) > 0
