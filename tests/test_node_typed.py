"""The typed, stamped input ``interaction/events`` on a real node: time order across producer
processes with jitter, too-late and duplicate inputs, stale decisions, trips, several other
road users, kill -9 in the middle of a reordered stream.  Expected values always come from
the engine (a local Timeline fed the same stamped events), never from the node."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip(
    "wbt_msgs.msg",
    reason="wbt_msgs is not built here (python3 bootstrap.py setup builds it when cmake, make and g++ are on PATH)",
)

from wbt_msgs.msg import InteractionEvent  # noqa: E402

from msg_adapters import typed  # noqa: E402
from node_driver import script  # noqa: E402
from node_launch import TypedProbe, int_value, launch, model_files, ros  # noqa: E402,F401 (TypedProbe: old imports)
from ros_fixtures import REPO_ROOT, WAIT_S, engine_for, node_test_params, unique_namespace, wait_until  # noqa: E402,F401
from wbt_ros import contract  # noqa: E402
from wbt_ros.engine import Contributor, RiderIntention, RiderReport, RobotAction, ScooterAction  # noqa: E402
from wbt_ros.timeline import StampedEvent, Timeline  # noqa: E402

S = 1_000_000_000
PRODUCER = Path(__file__).with_name("event_producer.py")


@pytest.fixture
def typed_node(model_files, launch):
    """``make(sim=False, **params)`` -> (node, probe, model): an in-process node and its probe
    (tests/node_launch.py).  With ``sim`` the node runs on ``use_sim_time`` and ``probe.clock`` (a
    :class:`SimClock` at ``SIM_START_S``) is its time: windows and timeouts then hold on any load."""

    def make(sim=False, **params):
        ns = unique_namespace("ty")
        node, probe = launch(ns, in_process=True, sim=sim, **node_test_params(model_files, **params))
        return node, probe, model_files[0][1]

    return make


def reference(model, events, objective="wellbeing", yield_cost=0.0, **kw) -> Timeline:
    """The engine alone, fed the events in stamp order."""
    tl = Timeline(engine_for(model, objective, yield_cost), kw.pop("reorder_window_s", 1e6), **kw)
    for se in sorted(events, key=StampedEvent.key):
        tl.insert(se, se.stamp_ns)
    return tl


def assert_state_equals(state: dict, tl: Timeline) -> None:
    tr = tl.tracker
    assert state["p_wellbeing"] == tr.belief.w.tolist() and state["p_trust"] == tr.belief.t.tolist()
    assert state["events_applied"] == tr.events_processed
    assert state["others"] == {(a or ""): wo.tolist() for a, wo, _, _ in tr.other_summaries()}


ROLE = {
    Contributor: "planner",
    ScooterAction: "planner",
    RobotAction: "perception",
    RiderIntention: "hmi",
    RiderReport: "hmi",
}


def event_fields(se: StampedEvent) -> dict:
    msg = typed.interaction_event_msg(se)
    return {
        "trip_id": msg.trip_id,
        "other_id": msg.other_id,
        "kind": msg.kind,
        "contributor": msg.contributor,
        "action": msg.action,
        "wellbeing": msg.wellbeing,
        "trust": msg.trust,
    }


def test_three_producer_processes_with_jitter_give_exactly_the_in_order_belief(typed_node, tmp_path):
    # On the test's /clock, standing still while the producers publish (paced on the wall clock,
    # 50 ms jitter): every stamp is in the past and within the window however late a loaded
    # machine delivers it, so what is tested is exact reordering, never the load (the window
    # bound is tested below).  Moving the clock past the window then makes every event final.
    window_s = 2.0
    node, probe, model = typed_node(sim=True, reorder_window_s=window_s)
    rng = np.random.default_rng(11)
    steps = script(rng, 30)
    spacing, jitter = 20_000_000, 50_000_000
    offsets = [(k * spacing, ev) for k, (_, _, ev) in enumerate(steps)]
    by_role: dict[str, list] = {}
    for off, ev in offsets:
        by_role.setdefault(ROLE[type(ev)], []).append((off, ev))
    procs = []
    for role, items in by_role.items():
        plan = tmp_path / f"{role}.json"
        plan.write_text(
            json.dumps(
                {
                    "topic": f"{probe.namespace}/{contract.EVENTS}",
                    "producer": role,
                    "offsets": [
                        {
                            "offset_ns": off,
                            "jitter_ns": int(rng.integers(0, jitter)),
                            **event_fields(StampedEvent(S, ev)),
                        }
                        for off, ev in items
                    ],
                }
            )
        )
        procs.append(
            subprocess.Popen(
                [sys.executable, str(PRODUCER), str(plan)],
                cwd=REPO_ROOT,
                text=True,
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                stderr=subprocess.STDOUT,
            )
        )
    try:
        for p in procs:
            assert p.stdout.readline().strip() == "connected"
        start = time.time_ns() + 300_000_000  # wall clock: when the producers publish
        stamp_start = probe.clock.now_ns - S  # sim clock: the stamps, 1 s to 0.42 s before it
        for p in procs:
            p.stdin.write(f"{start} {stamp_start}\n")
            p.stdin.flush()
        for p in procs:
            assert p.stdout.readline().startswith("done"), p.stdout.read()
            p.wait(timeout=WAIT_S)
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
    events = [StampedEvent(stamp_start + off, ev, producer=ROLE[type(ev)]) for off, ev in offsets]
    expected = reference(model, events)
    probe.clock.advance(window_s + 0.5)  # every event final (committed), none held
    diag = probe.diagnostics_where(
        lambda d: (
            int_value(d, "inputs_accepted") == len(events)
            and int_value(d, "inputs_held") == 0
            and int_value(d, "interaction_events") == expected.tracker.events_processed
        )
    )
    assert diag, f"node did not take every event: {probe.diags[-1]['values'] if probe.diags else None}"
    assert int_value(diag, "inputs_rejected") == 0 and int_value(diag, "inputs_too_old") == 0
    assert wait_until(
        lambda: (
            probe.states
            and probe.states[-1]["events_applied"] == expected.tracker.events_processed
            and probe.states[-1]["p_wellbeing"] == expected.tracker.belief.w.tolist()
        ),
        WAIT_S,
    )
    assert_state_equals(probe.states[-1], expected)
    rec = expected.tracker.recommend()
    assert wait_until(lambda: probe.recs[-1]["expected_utility"] == rec.expected_utility.tolist(), WAIT_S)
    assert probe.recs[-1]["decision_id"] == expected.decision_id


def test_too_late_and_duplicate_events_are_rejected_or_dropped_and_counted(typed_node):
    node, probe, model = typed_node(sim=True, reorder_window_s=0.1)
    now = probe.clock.now_ns  # stands still: 2 s back is too old, now is not, whatever the load
    probe.send(StampedEvent(now - 2 * S, RobotAction(1), producer="perception"))
    diag = probe.diagnostics_where(lambda d: int_value(d, "inputs_rejected") == 1)
    assert diag and diag["level"] == "WARN", probe.diags[-1]["values"] if probe.diags else None
    assert "older than the reorder window (0.1 s)" in diag["values"]["last_rejection"]
    assert "s before now" in diag["values"]["last_rejection"]
    fresh = StampedEvent(now, RobotAction(1), producer="perception")
    probe.send(fresh)
    probe.send(fresh)
    diag = probe.diagnostics_where(
        lambda d: int_value(d, "duplicates_dropped") == 1 and int_value(d, "interaction_events") == 1
    )
    assert diag and int_value(diag, "inputs_accepted") == 1
    assert_state_equals(probe.states[-1], reference(model, [fresh]))


def test_stale_decision_is_closed_with_a_warning_and_later_robot_events_are_accepted(typed_node):
    node, probe, model = typed_node(sim=True, reorder_window_s=0.05, decision_timeout_s=0.5)
    opened = StampedEvent(probe.clock.now_ns, Contributor("scooter"), agent_id="bot", producer="planner")
    probe.send(opened)
    assert probe.diagnostics_where(lambda d: int_value(d, "inputs_accepted") == 1)
    probe.clock.advance(0.6)  # past the decision timeout, on the node's clock
    diag = probe.diagnostics_where(
        lambda d: (
            int_value(d, "decision_timeouts") == 1
            and d["level"] == "WARN"
            and d["message"].startswith("stale decision: decision 1")
        )
    )
    assert diag and "'bot'" in diag["message"] and "marginalised" in diag["message"]
    robot = StampedEvent(probe.clock.now_ns, RobotAction(0), agent_id="bot", producer="perception")
    probe.send(robot)
    diag = probe.diagnostics_where(lambda d: int_value(d, "interaction_events") == 2)
    assert diag and int_value(diag, "inputs_rejected") == 0 and diag["values"]["decision_open"] == "False"
    expected = reference(model, [opened], reorder_window_s=0.05, decision_timeout_s=0.5)
    assert expected.advance(robot.stamp_ns).timeouts == 1  # the timeout fires in the reference too
    expected.insert(robot, robot.stamp_ns)
    assert wait_until(lambda: probe.states[-1]["events_applied"] == 2, WAIT_S)
    assert_state_equals(probe.states[-1], expected)


def test_several_other_road_users_trade_off_eviction_and_new_trip(typed_node):
    node, probe, model = typed_node(
        sim=True, reorder_window_s=0.2, objective="tradeoff", yield_cost=0.2, max_other_agents=2
    )
    t = probe.clock.now_ns - 50_000_000  # 50 ms back: the last event (t + 11 ms) is not ahead of now
    plan = [
        (Contributor("robot"), "bot1"),
        (RobotAction(0), "bot1"),
        (Contributor("robot"), "ped2"),
        (RobotAction(1), "ped2"),
        (Contributor("scooter"), "bot1"),
    ]
    events = [
        StampedEvent(t + k * 1_000_000, ev, trip_id="trip-1", agent_id=a, producer="p")
        for k, (ev, a) in enumerate(plan)
    ]
    for se in reversed(events):  # all out of order, within the window
        probe.send(se)
    expected = reference(model, events, "tradeoff", 0.2, max_agents=2)
    rec = expected.tracker.recommend()
    assert wait_until(
        lambda: (
            probe.recs
            and probe.recs[-1]["decision_id"] == 1
            and probe.recs[-1]["expected_utility"] == rec.expected_utility.tolist()
        ),
        WAIT_S,
    )
    assert probe.recs[-1]["other_id"] == "bot1" and probe.recs[-1]["decision_open"]
    # every event in (the state after 4 of them already names both road users)
    n = expected.tracker.events_processed
    assert wait_until(lambda: probe.states[-1]["events_applied"] == n, WAIT_S)
    assert_state_equals(probe.states[-1], expected)
    # close, then a third road user: ped2 (least recently seen) is evicted
    more = [
        StampedEvent(t + 10_000_000, ScooterAction(1), trip_id="trip-1", agent_id="bot1", producer="p"),
        StampedEvent(t + 11_000_000, RobotAction(1), trip_id="trip-1", agent_id="cyc3", producer="p"),
    ]
    for se in more:
        probe.send(se)
    expected = reference(model, events + more, "tradeoff", 0.2, max_agents=2)
    n = expected.tracker.events_processed
    assert wait_until(lambda: probe.states[-1]["events_applied"] == n, WAIT_S)
    assert set(probe.states[-1]["others"]) == {"bot1", "cyc3"}
    assert_state_equals(probe.states[-1], expected)
    # a new trip starts from the prior
    new_trip = StampedEvent(probe.clock.now_ns, RobotAction(1), trip_id="trip-2", agent_id="bot9", producer="p")
    probe.send(new_trip)
    assert wait_until(lambda: probe.states[-1]["trip_id"] == "trip-2", WAIT_S)
    assert_state_equals(probe.states[-1], reference(model, [new_trip], "tradeoff", 0.2))


def test_kill_9_in_the_middle_of_a_reordered_stream_then_restart_gives_the_uninterrupted_result(
    model_files, launch, tmp_path
):
    path, model = model_files[0]
    state = tmp_path / "belief.json"
    ns = unique_namespace("tk")
    rng = np.random.default_rng(5)
    t0 = time.time_ns()
    events = [
        StampedEvent(t0 + k * 10_000_000, ev, producer=ROLE[type(ev)]) for k, (_, _, ev) in enumerate(script(rng, 24))
    ]
    order = list(rng.permutation(len(events)))
    cut = len(order) // 2
    params = dict(model_file=path, state_file=state, reorder_window_s=10.0, diagnostics_period_s=0.1)

    def run(indices, expect_accepted):
        node, probe = launch(ns, **params)
        for i in indices:
            probe.send(events[i])
        assert probe.diagnostics_where(lambda d: int_value(d, "inputs_accepted") >= expect_accepted), node.log()
        return node, probe

    first, probe1 = run(order[:cut], cut)
    first.kill9()
    probe1.close()
    second, probe2 = run(order[cut:], len(order) - cut)
    try:
        expected = reference(model, events)
        assert wait_until(
            lambda: (
                probe2.states
                and probe2.states[-1]["events_applied"] == expected.tracker.events_processed
                and probe2.states[-1]["p_wellbeing"] == expected.tracker.belief.w.tolist()
            ),
            WAIT_S,
        ), (probe2.states[-1] if probe2.states else None, second.log())
        assert_state_equals(probe2.states[-1], expected)
        assert "restored belief from" in second.log() and "history in the reorder window" in second.log()
    finally:
        probe2.close()
        second.stop(signal.SIGINT)


def test_generated_constants_match_the_adapters(typed_node=None):
    assert (
        InteractionEvent.KIND_CONTRIBUTOR,
        InteractionEvent.KIND_OTHER_ACTION,
        InteractionEvent.KIND_RIDER_INTENTION,
        InteractionEvent.KIND_SCOOTER_ACTION,
        InteractionEvent.KIND_RIDER_REPORT,
    ) == (1, 2, 3, 4, 5)
    assert (InteractionEvent.CONTRIBUTOR_OTHER, InteractionEvent.CONTRIBUTOR_SCOOTER) == (
        typed.CONTRIBUTOR_OTHER,
        typed.CONTRIBUTOR_SCOOTER,
    )
    assert InteractionEvent.NOT_REPORTED == typed.NOT_REPORTED
    for se in [
        StampedEvent(5 * S + 7, Contributor("scooter"), "trip", "bot", "planner"),
        StampedEvent(6 * S, RiderReport(3.0, None), "", "", "hmi"),
        StampedEvent(7 * S, RiderIntention(1)),
        StampedEvent(8 * S, ScooterAction(0), agent_id="x"),
    ]:
        assert typed.stamped_event_from_message(typed.interaction_event_msg(se)) == se


def test_the_readable_form_rebuilt_from_the_engine_value_is_the_messages():
    """The node describes an accepted input only when it is rejected later (too old), from the
    engine value: the line must be the one ``describe`` gives for the message itself."""
    long_id = "a.b:c/d@e+f#g_h-" * 4  # 64 characters, every character an id may hold
    for se in [
        StampedEvent(5 * S + 7, Contributor("scooter"), "trip", "bot", "planner"),
        StampedEvent(5 * S + 999_999_999, Contributor("robot"), long_id, "", long_id),
        StampedEvent(6 * S + 500_000, RiderReport(3.0, None), "", "", "hmi"),
        StampedEvent(1_700_000_000 * S + 123_456_789, RiderIntention(1)),
        StampedEvent(8 * S, ScooterAction(0), agent_id="x"),
        StampedEvent(9 * S + 1, RobotAction(1), agent_id="car_7"),
    ]:
        msg = typed.interaction_event_msg(se)
        assert typed.describe_stamped(typed.stamped_event_from_message(msg, contract.EVENTS)) == typed.describe(msg)


@pytest.mark.parametrize(
    "fields, words",
    [
        ({"kind": 9}, "kind 9: not one of"),
        ({"kind": 2, "action": 3}, "action 3: must be ACTION_UNYIELD (0) or ACTION_YIELD (1)"),
        ({"kind": 1, "contributor": 2}, "contributor 2"),
        ({"kind": 5, "wellbeing": 9.0}, "wellbeing 9.0 is out of range"),
        ({"kind": 5}, "neither wellbeing nor trust"),
    ],
)
def test_malformed_events_are_refused_with_one_line(fields, words):
    msg = InteractionEvent(**fields)
    msg.header.stamp.sec = 100
    with pytest.raises(typed.InvalidMessage, match=None) as info:
        typed.stamped_event_from_message(msg)
    assert words in str(info.value)
    msg.header.stamp.sec = 0
    with pytest.raises(typed.InvalidMessage, match="header.stamp is zero"):
        typed.stamped_event_from_message(InteractionEvent(kind=2))
