"""Crash consistency of the real node (issue 18 item 4): a ``wbt-node`` process with
``state_file`` set, fed a reordered stream of typed events at 1,000 messages/s (0-50 ms
jitter), is killed with SIGKILL at random points of the stream and restarted on the same
state file each time; the stream goes on.  The suite kills it 3 times (``$WBT_NODE_CRASH_KILLS``,
1-100); ``benchmarks/node_crash_kills.py`` runs the 20-kill version (docs/contributing.md: run it
when you touch wbt_ros/durable/ or the node's state file).

What "equal" means here.  An input the node had not made durable may be lost by a kill, but
never one whose outputs were published.  The feeder is the node's only writer, so the node
takes the inputs in the order sent; and the timeline's state is a deterministic fold of the
set of events inserted (``wbt_ros/timeline/``), so every state the node can be in is a
state of the *shadow path*: the engine's ``Timeline`` started from the state restored at the
last restart and fed what was sent since, one input at a time.  After each kill, checked
exactly (bit for bit): every ``BeliefState`` the dead process published is on that path; the
state its files restore (read offline from a copy, snapshot + journal or the single-file
checkpoint) is on it too, *no earlier than the last belief published* (published inputs are
never lost); and the restarted node's latched ``Recommendation`` is stamped as that restored
state.  Then the feeder sends again what the kill may have lost (tests/reordered_feed.py: the
sim clock stood still while the node was dead, so none of it is too old; what the node kept
is dropped by key).  At the end every event is in, so the node's final belief is the
uninterrupted run's -- the in-order fold of the whole stream by the engine, bit for bit: the
last ``BeliefState`` marginals, and the joint belief restored offline from the final state
file.  (``events_applied`` alone proves nothing: it is not monotone under reordering, a late
event can hold back one applied before.)

The node runs on sim time (``use_sim_time``, the feeder's ``/clock``) so that the node's clock
can stand still across a restart, with a 1 s reorder window (see WINDOW_S); every wait is on a
topic or a readiness value, never a sleep alone.  Each kill costs a node start-up (1-5 s on the
shared 2-core machine, mostly DDS discovery): 3 kills take about 25 s, 20 about 1.5 minutes.
"""

from __future__ import annotations

import os
import random
import shutil
import time

import numpy as np
import pytest

pytest.importorskip("rclpy", reason="ROS 2 rclpy (optional group 'ros') is not installed")
pytest.importorskip("wbt_msgs", reason="wbt_msgs is not built (python3 bootstrap.py setup)")

from msg_adapters import typed
from reordered_feed import LAG_NS, STEP_NS, T0_NS, Feeder, reordered_stream
from ros_fixtures import engine_for, model_files, process_factory, unique_namespace  # noqa: F401
from wbt_ros.engine.tracker import EventRejected
from wbt_ros.node.parameters import SPEC_BY_NAME
from wbt_ros.timeline import Timeline

STREAM_EVENTS = 10_000  # 10 s at 1,000 messages/s
#: Kills in one run: 3 in the suite (each one exercises the whole restart path), 20 in the benchmark.
KILLS = int(os.environ.get("WBT_NODE_CRASH_KILLS", "3"))
if not 1 <= KILLS <= 100:
    raise ValueError(f"WBT_NODE_CRASH_KILLS={KILLS}: expected 1 to 100 kills")
#: The node's reorder window (s): 1 s, not the default 0.25 s, so that the feeder's /clock can
#: run CLOCK_LEAD_NS ahead (see tests/reordered_feed.py) and still no event is too old.
WINDOW_S = 1.0
#: How long one start-up may take on a loaded CI machine (s).
START_S = 60.0


def _default(name: str):
    return SPEC_BY_NAME[name].default


def _timeline(model) -> Timeline:
    """A fresh timeline with the node's parameters (its defaults but the window)."""
    return Timeline(
        engine_for(model),
        WINDOW_S,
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


# process_factory, not launch: the feeder (own context, own /clock) is the probe the start waits on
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


def _restored_state(path, model, copy_to=None) -> Timeline:
    """The timeline the state file (snapshot + journal, or a single-file checkpoint) restores;
    read from a copy in ``copy_to`` when given (recovery drops a torn tail: the node must find
    the files as the kill left them)."""
    from wbt_ros.durable import DurableState
    from wbt_ros.durable.timeline_log import restore

    if copy_to is not None:
        shutil.rmtree(copy_to, ignore_errors=True)
        copy_to.mkdir()
        for f in path.parent.glob(path.name + "*"):
            shutil.copy2(f, copy_to / f.name)
        path = copy_to / path.name
    store = DurableState(path)
    got = store.recover()
    store.close()
    tl = _timeline(model)
    restore(tl, got, str(path))
    return tl


def _key(tl: Timeline) -> tuple:
    """What a BeliefState shows of a timeline (stamp, events applied, P(w), P(t)), + P(w, t)."""
    b = tl.tracker.belief
    return (
        tl.latest_stamp_ns,
        tl.tracker.events_processed,
        np.asarray(b.w).tobytes(),
        np.asarray(b.t).tobytes(),
        b.wt.tobytes(),
    )


def _shadow(start: Timeline, sent) -> list[tuple]:
    """The states a node starting from ``start`` goes through as it takes ``sent`` (item, its
    clock) one by one, in the order sent: a node's every state lies on this path (one writer,
    so the node takes them in this order; a batch of them ends on one of these states)."""
    states = [_key(start)]
    for item, now in sent:
        try:
            start.insert(typed.stamped_event_from_message(item.message()), now)
        except EventRejected:
            pass  # a resent event now older than the window: the node rejects it too
        states.append(_key(start))
    return states


def _check_generation(states: list[tuple], published, restored: Timeline, where: str) -> int:
    """Every belief a node process published is a state of its shadow path, and the state
    its kill left on disk is one too, no earlier than the last one published: what was
    published is never lost.  Returns how many beliefs were checked."""
    index: dict[tuple, list[int]] = {}
    for j, key in enumerate(states):
        index.setdefault(key[:4], []).append(j)
    for b in published:
        assert (b.stamp_ns, b.events_applied, b.p_wellbeing, b.p_trust) in index, (
            f"{where}: a published belief (stamp {(b.stamp_ns - T0_NS) / 1e9:.3f} s, {b.events_applied} events) "
            "is not the in-order fold of any prefix of what the node was sent"
        )
    on_disk = [j for j, key in enumerate(states) if key == _key(restored)]
    assert on_disk, f"{where}: the state file holds a state the node never went through"
    if published:
        last = max(published, key=lambda b: b.sent_ns)
        first_j = min(index[(last.stamp_ns, last.events_applied, last.p_wellbeing, last.p_trust)])
        assert max(on_disk) >= first_j, (
            f"{where}: the state file holds the state after {max(on_disk)} of the {len(states) - 1} inputs sent, "
            f"the node had published the state after {first_j}: published inputs were lost"
        )
    return len(published)


def test_kill_9_at_random_points_of_a_reordered_stream_ends_at_the_uninterrupted_belief(
    model_files, process_factory, tmp_path
):
    path, model = model_files[0]
    state = tmp_path / "belief.json"
    ns = unique_namespace("crash")
    items = reordered_stream(STREAM_EVENTS)
    last_stamp = max(it.stamp_ns for it in items)
    rng = random.Random(18)
    kills = sorted(T0_NS + int(rng.uniform(0.2e9, last_stamp - T0_NS - 0.2e9)) for _ in range(KILLS))
    params = {
        "model_file": path,
        "state_file": state,
        "use_sim_time": True,
        "reorder_window_s": WINDOW_S,
        "diagnostics_period_s": 0.1,
    }
    feeder = Feeder(ns, items)
    durable, checked, restored_events = _timeline(model), 0, []
    try:
        node, _, _ = _start(feeder, process_factory, ns, params)
        spawned, first_sent, resend_from = 0, 0, T0_NS
        for k, kill_at in enumerate(kills):
            feeder.play(kill_at, START_S)
            node.kill9()
            killed = time.time_ns()
            where = f"kill {k + 1} at {(kill_at - T0_NS) / 1e9:.3f} s"
            published = feeder.sent_between("beliefs", spawned, killed)
            states = _shadow(durable, feeder.sent[first_sent:])
            durable = _restored_state(state, model, tmp_path / "copy")
            checked += _check_generation(states, published, durable, where)
            spawned, first_sent = time.time_ns(), len(feeder.sent)
            node, diag, rec = _start(feeder, process_factory, ns, params)
            assert rec.stamp_ns == durable.latest_stamp_ns, f"{where}: the node restored another state"
            assert not list(tmp_path.glob("*.bad-*")), f"{where}: the restart quarantined the state file"
            feeder.acked_ns = max(rec.stamp_ns, T0_NS)
            if published:  # what was sent before the newest one published is durable (reordered_feed)
                resend_from = max(b.stamp_ns for b in published) - LAG_NS - STEP_NS
            feeder.resend_after(resend_from)  # else: as after the last kill (nothing newer proved durable)
            restored_events.append(int(diag["interaction_events"]))
        feeder.play(last_stamp + int(WINDOW_S * 1e9) + 10**9, START_S)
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
    assert sum(1 for events in restored_events if events > 0) >= KILLS - 1 and checked > 1000
    assert max(int(v["inputs_reordered"]) for _, v in feeder.diagnostics) > 0
