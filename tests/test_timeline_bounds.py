"""The timeline's bounds (issue 17): clock skew (max_future_s), ~/reset, state bounded in the
number of trips and road users ever seen, bounded history, strict checkpoints.  Each case of
the issue's "Why" that concerns the engine is a test here; the node's are in
tests/test_node_bounds.py."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest

from node_driver import script
from wbt_ros.engine import BeliefTracker, Contributor, RiderReport, RobotAction, ScooterAction
from wbt_ros.engine.checkpoint import CheckpointError
from wbt_ros.engine.tracker import EventRejected
from wbt_ros.model import load_model
from wbt_ros.paths import DEFAULT_MODEL
from wbt_ros.timeline import (
    DEFAULT_MAX_FUTURE_S,
    ENDED_TRIPS_KEPT,
    MAX_HISTORY_ENTRIES,
    MAX_SCHEDULED_ENTRIES,
    RECENT_EVICTIONS_KEPT,
    EventTooNew,
    EventTooOld,
    StampedEvent,
    Timeline,
)

S = 1_000_000_000
T0 = 1_735_689_600 * S
HOUR = 3600 * S
MAX_SEC_NS = (2**31 - 1) * S


@pytest.fixture(scope="module")
def model():
    return load_model(DEFAULT_MODEL)


def timeline(model, **kw) -> Timeline:
    kw.setdefault("reorder_window_s", 0.25)
    return Timeline(BeliefTracker(model, "wellbeing", 0.0), **kw)


def beliefs(tl: Timeline) -> tuple:
    tr = tl.tracker
    return (tr.belief.wt.tobytes(), tr.belief.wo.tobytes(), tr.phase, tr.events_processed, tl.decision_id, tl.trip_id)


def feed(tl: Timeline, events, now_of=lambda se: se.stamp_ns):
    for se in events:
        tl.insert(se, now_of(se))


def control_and_poisoned(model, poison: StampedEvent, now: int):
    """Two timelines fed the same 10 robot events; the second also gets ``poison`` first."""
    events = [StampedEvent(now + k * 10_000_000, RobotAction(k % 2), producer="perception") for k in range(10)]
    control, poisoned = timeline(model), timeline(model)
    with pytest.raises(EventTooNew) as info:
        poisoned.insert(poison, now)
    feed(control, events)
    feed(poisoned, events)
    return control, poisoned, str(info.value)


def test_a_report_stamped_an_hour_ahead_is_rejected_naming_its_lead_and_taints_nothing(model):
    poison = StampedEvent(T0 + HOUR, RiderReport(1.0, 1.0), producer="hmi")
    control, poisoned, reason = control_and_poisoned(model, poison, T0)
    assert reason.startswith("stamped 3600.000 s after now, beyond max_future_s (0.5 s)")
    assert beliefs(poisoned) == beliefs(control) and poisoned.too_new == 1
    assert poisoned.latest_stamp_ns == control.latest_stamp_ns <= T0 + 90_000_000


def test_the_largest_representable_stamp_is_rejected_and_reset_clears_every_stamp(model):
    tl = timeline(model)
    with pytest.raises(EventTooNew):
        tl.insert(StampedEvent(MAX_SEC_NS, RiderReport(1.0, 1.0)), T0)
    tl.insert(StampedEvent(T0, RobotAction(1)), T0)
    tl.insert(StampedEvent(T0 + 400_000_000, RobotAction(0)), T0)  # within the bound: scheduled
    assert len(tl.scheduled) == 1 and tl.latest_stamp_ns == T0
    tl.reset()
    assert tl.latest_stamp_ns == 0 and not tl.scheduled and not tl.entries and tl.fold.open_ns is None
    tl.advance(T0 + S)  # the scheduled event was dropped by the reset: it never comes due
    assert tl.tracker.events_processed == 0 and tl.latest_stamp_ns == 0


def test_a_new_trip_stamped_an_hour_ahead_does_not_freeze_the_outputs(model):
    poison = StampedEvent(T0 + HOUR, RobotAction(1), trip_id="trip-from-the-future", producer="perception")
    control, poisoned, _ = control_and_poisoned(model, poison, T0)
    assert poisoned.tracker.events_processed == control.tracker.events_processed == 10
    assert poisoned.trip_id == ""


def test_a_decision_opened_an_hour_ahead_leaves_no_phantom_open_decision(model):
    poison = StampedEvent(T0 + HOUR, Contributor("scooter"), agent_id="bot", producer="planner")
    control, poisoned, _ = control_and_poisoned(model, poison, T0)
    assert not poisoned.tracker.decision_open and poisoned.decision_id == 0 and beliefs(poisoned) == beliefs(control)


def test_an_event_stamped_slightly_ahead_waits_and_never_taints_outputs_of_events_before_it(model):
    ahead = StampedEvent(T0 + 400_000_000, RiderReport(1.0, 1.0), producer="hmi")
    before = [StampedEvent(T0 + k * 50_000_000, RobotAction(1), producer="perception") for k in range(1, 6)]
    tl, control = timeline(model), timeline(model)
    result = tl.insert(ahead, T0)
    assert result.scheduled and not result.outcome.belief_changed
    for se in before:
        tl.insert(se, se.stamp_ns)
        control.insert(se, se.stamp_ns)
        assert beliefs(tl) == beliefs(control), "an event stamped ahead changed an earlier output"
        assert tl.latest_stamp_ns <= se.stamp_ns
    due = tl.advance(ahead.stamp_ns)
    assert due.outcome.belief_changed and tl.latest_stamp_ns == ahead.stamp_ns
    control.insert(ahead, ahead.stamp_ns)
    assert beliefs(tl) == beliefs(control)


def test_default_max_future_is_half_a_second():
    assert DEFAULT_MAX_FUTURE_S == 0.5


def test_ended_trips_kept_are_bounded_and_the_last_trips_stragglers_are_still_rejected(model):
    tl = timeline(model, reorder_window_s=0.0)
    for k in range(3 * ENDED_TRIPS_KEPT):
        tl.insert(StampedEvent(T0 + k, RobotAction(1), trip_id=f"trip{k}"), T0 + k)
    assert len(tl.fold.ended_trips) == ENDED_TRIPS_KEPT and tl.fold.trips == 3 * ENDED_TRIPS_KEPT
    late = tl.insert(StampedEvent(T0 + 10_000, RobotAction(0), trip_id=f"trip{3 * ENDED_TRIPS_KEPT - 2}"), T0 + 10_000)
    assert late.pending and "already ended" in late.pending


def test_evictions_and_checkpoints_do_not_grow_with_the_road_users_ever_seen(model):
    sizes = []
    for n in (500, 3000):
        tl = timeline(model, reorder_window_s=0.0, max_agents=8)
        evicted = 0
        for k in range(n):
            evicted += tl.insert(StampedEvent(T0 + k, RobotAction(k % 2), agent_id=f"ped{k}"), T0 + k).evictions
        assert evicted == tl.fold.evictions == n - 8
        assert len(tl.fold.recent_evictions) == RECENT_EVICTIONS_KEPT and len(tl.tracker.others) == 7
        assert len(tl.fold.last_seen) == 8
        assert len(tl.tracker.others._journal) <= 4 and len(tl.fold.last_seen._journal) <= 4
        sizes.append(len(json.dumps(tl.state_dict())))
    assert abs(sizes[1] - sizes[0]) < 64, sizes  # the same content but a few digits


def test_history_is_bounded_even_when_the_clock_stands_still(model):
    tl = timeline(model, reorder_window_s=10.0)
    now = T0 + 5 * S  # the clock stands still (sim time paused): nothing leaves the window
    for k in range(MAX_HISTORY_ENTRIES + 50):
        tl.insert(StampedEvent(T0 + k, RiderReport(float(1 + k % 7), None), producer="hmi"), now)
    assert len(tl.entries) <= MAX_HISTORY_ENTRIES
    with pytest.raises(EventTooOld, match="before events committed early"):
        tl.insert(StampedEvent(T0 + 10, RiderReport(2.0, None), producer="late"), now)


def test_events_stamped_ahead_waiting_are_bounded(model):
    tl = timeline(model)
    for k in range(MAX_SCHEDULED_ENTRIES):
        tl.insert(StampedEvent(T0 + 1 + k, RiderReport(3.0, None), producer=f"p{k}"), T0)
    with pytest.raises(EventRejected, match="already waiting"):
        tl.insert(StampedEvent(T0 + 1, RiderReport(4.0, None)), T0)
    assert len(tl.scheduled) == MAX_SCHEDULED_ENTRIES


def test_a_rejected_restored_event_is_flagged_so_that_the_node_does_not_uncount_it(model):
    tl = timeline(model, reorder_window_s=1.0)
    tl.insert(StampedEvent(T0, ScooterAction(1)), T0)  # held: no open decision
    second = timeline(model, reorder_window_s=1.0)
    second.load_state(json.loads(json.dumps(tl.state_dict())), now_ns=T0)
    done = second.advance(T0 + 2 * S)
    assert len(done.rejected) == 1 and done.rejected_restored == 1


# -- strict checkpoints ----------------------------------------------------------------------


@pytest.fixture(scope="module")
def checkpoint(model):
    tl = timeline(model, reorder_window_s=5.0)
    rng = np.random.default_rng(2)
    events = [
        StampedEvent(T0 + k * 10_000_000, ev, trip_id="t1", agent_id="bot1", producer="p")
        for k, (_, _, ev) in enumerate(script(rng, 12))
    ]
    feed(tl, events, lambda se: se.stamp_ns + 5_000_000)
    doc = json.loads(json.dumps(tl.state_dict()))
    assert doc["timeline"]["history"], "the fixture must hold history"
    return doc


def _set(doc, path, value):
    *head, last = path
    for k in head:
        doc = doc[k]
    doc[last] = value


def _history_kind(doc, kind):
    return next(i for i, e in enumerate(doc["timeline"]["history"]) if e["kind"] == kind)


def _nested(depth: int) -> list:
    value: list = []
    for _ in range(depth):
        value = [value]
    return value


MUTATIONS = {
    "action 'yes'": lambda d: _set(d, ("timeline", "history", _history_kind(d, "RobotAction"), "action"), "yes"),
    "report w=9": lambda d: d["timeline"]["history"].append(
        {"stamp_ns": T0 + 10 * S, "kind": "RiderReport", "trip_id": "", "agent_id": "", "producer": "x"}
        | {"wellbeing": 9, "trust": None}
    ),
    "last_seen []": lambda d: _set(d, ("timeline", "fold", "last_seen"), []),
    "deep nesting": lambda d: _set(d, ("timeline", "history", 0, "action"), _nested(100_000)),
    "deep nesting in a belief": lambda d: _set(d, ("wo",), _nested(100_000)),
    "belief NaN": lambda d: _set(d, ("wt", 0), float("nan")),
    "foreign fingerprint": lambda d: _set(d, ("model_fingerprint",), "0" * 64),
    "negative count": lambda d: _set(d, ("events_processed",), -3),
    "negative reorders": lambda d: _set(d, ("timeline", "reorders"), -8),
    "bool as count": lambda d: _set(d, ("timeline", "duplicates"), True),
    "entry an hour ahead": lambda d: _set(d, ("timeline", "history", 0, "stamp_ns"), T0 + HOUR),
    "latest stamp in 2038": lambda d: _set(d, ("timeline", "latest_stamp_ns"), MAX_SEC_NS),
    "1 MB trip id": lambda d: _set(d, ("timeline", "history", 0, "trip_id"), "x" * 1_000_000),
    "id with a space": lambda d: _set(d, ("agent",), "bot 1"),
    "history not a list": lambda d: _set(d, ("timeline", "history"), {"a": 1}),
    "duplicate entry": lambda d: d["timeline"]["history"].append(copy.deepcopy(d["timeline"]["history"][0])),
    "unknown kind": lambda d: _set(d, ("timeline", "history", 0, "kind"), "__class__"),
    "timeline a list": lambda d: _set(d, ("timeline",), []),
    "too many ended trips": lambda d: _set(d, ("timeline", "fold", "ended_trips"), [f"t{k}" for k in range(999)]),
    "evictions fewer than listed": lambda d: _set(d, ("timeline", "fold", "recent_evictions"), [["a", 1]]),
}


@pytest.mark.parametrize("name", sorted(MUTATIONS))
def test_every_malformed_checkpoint_is_refused_with_one_line_and_the_timeline_left_at_the_prior(
    model, checkpoint, name
):
    doc = copy.deepcopy(checkpoint)
    MUTATIONS[name](doc)
    tl = timeline(model, reorder_window_s=5.0)
    with pytest.raises(CheckpointError) as info:
        tl.load_state(doc, "belief.json", now_ns=T0 + S)
    line = str(info.value)
    assert "\n" not in line and len(line) < 1200, line
    assert tl.tracker.events_processed == 0 and not tl.entries and tl.latest_stamp_ns == 0


def test_the_valid_checkpoint_itself_restores(model, checkpoint):
    tl = timeline(model, reorder_window_s=5.0)
    tl.load_state(copy.deepcopy(checkpoint), "belief.json", now_ns=T0 + S)
    assert tl.entries and tl.trip_id == "t1"


def test_re_applied_events_change_the_agent_tables_in_place_never_copying_them(model):
    tl = timeline(model, reorder_window_s=1.0, max_agents=1000)
    for k in range(300):  # 300 road users tracked at once
        tl.insert(StampedEvent(T0 + k * 1000, RobotAction(k % 2), agent_id=f"bot{k}"), T0 + k * 1000)
    others, seen = tl.tracker.others, tl.fold.last_seen
    late = StampedEvent(T0 + 500, Contributor("robot"), agent_id="bot7")  # rewinds ~300 events
    assert tl.insert(late, T0 + 400_000).reordered
    assert tl.tracker.others is others and tl.fold.last_seen is seen
    control = timeline(model, reorder_window_s=1.0, max_agents=1000)
    for se in sorted([late, *(e.event for e in tl.entries if e.event is not late)], key=StampedEvent.key):
        control.insert(se, se.stamp_ns)
    assert beliefs(tl) == beliefs(control)
    assert {k: v.tobytes() for k, v in tl.tracker.others.items()} == {
        k: v.tobytes() for k, v in control.tracker.others.items()
    }
