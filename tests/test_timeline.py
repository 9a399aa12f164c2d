"""Time-ordered event application (engine/timeline.py): exact reordering, windows, timeouts, trips, agents."""

from __future__ import annotations

import json

import numpy as np
import pytest

from node_driver import script
from wbt_ros.engine import BeliefTracker, Contributor, RiderIntention, RiderReport, RobotAction, ScooterAction
from wbt_ros.engine.checkpoint import CheckpointError
from wbt_ros.engine.decision import expected_utilities
from wbt_ros.model import load_model
from wbt_ros.paths import DEFAULT_MODEL
from wbt_ros.timeline import EventTooOld, StampedEvent, Timeline

S = 1_000_000_000  # ns per second
T0 = 1_735_689_600 * S


@pytest.fixture(scope="module")
def model():
    return load_model(DEFAULT_MODEL)


def timeline(model, **kw) -> Timeline:
    kw.setdefault("reorder_window_s", 1.0)
    return Timeline(BeliefTracker(model, "tradeoff", 0.3), **kw)


def stamped(steps, spacing_ns=10_000_000, producer="p", **kw):
    return [StampedEvent(T0 + k * spacing_ns, ev, producer=producer, **kw) for k, (_, _, ev) in enumerate(steps)]


def state(tl: Timeline) -> tuple:
    tr = tl.tracker
    return (
        tr.belief.wt.tobytes(),
        tr.belief.wo.tobytes(),
        tr.phase,
        tr.intention,
        tr.events_processed,
        tr.agent,
        {k: v.tobytes() for k, v in tr.others.items()},
        tl.decision_id,
        tl.trip_id,
    )


def test_in_order_stream_gives_exactly_the_trackers_belief_and_recommendations(model):
    rng = np.random.default_rng(1)
    steps = script(rng, 80)
    ref, tl = BeliefTracker(model, "tradeoff", 0.3), timeline(model, reorder_window_s=0.0)
    for se in stamped(steps):
        expected = ref.apply(se.event)
        result = tl.insert(se, se.stamp_ns)
        assert result.outcome == expected and result.pending is None and not result.reordered
        assert np.array_equal(tl.tracker.belief.wt, ref.belief.wt)
        assert np.array_equal(tl.tracker.belief.wo, ref.belief.wo)
        assert np.array_equal(tl.tracker.recommend().expected_utility, ref.recommend().expected_utility)
    assert len(tl.entries) == 1  # window 0: all but the newest (same-stamp events may still come) committed


@pytest.mark.parametrize("seed", range(6))
def test_any_arrival_order_within_the_window_gives_the_in_order_belief_bit_for_bit(model, seed):
    rng = np.random.default_rng(seed)
    events = stamped(script(rng, 40))
    in_order = timeline(model)
    for se in events:
        in_order.insert(se, se.stamp_ns)
    shuffled = timeline(model)
    # arrival = stamp + random delay up to 0.5 s (window 1 s): every order the jitter allows
    arrivals = sorted((se.stamp_ns + int(rng.integers(0, S // 2)), k) for k, se in enumerate(events))
    for now, k in arrivals:
        shuffled.insert(events[k], now)
    assert shuffled.reorders > 0
    assert state(shuffled) == state(in_order)
    assert shuffled.pending == 0


def test_intention_arriving_after_its_scooter_action_is_put_before_it(model):
    tl, ref = timeline(model, reorder_window_s=0.05), BeliefTracker(model, "tradeoff", 0.3)
    ref.scooter_event(1, intention=0)
    tl.insert(StampedEvent(T0, Contributor("scooter")), T0)
    late_action = tl.insert(StampedEvent(T0 + 10_000_000, ScooterAction(1), producer="planner"), T0 + 10_000_000)
    assert late_action.pending is None
    result = tl.insert(StampedEvent(T0 + 5_000_000, RiderIntention(0), producer="hmi"), T0 + 15_000_000)
    assert result.reordered and result.outcome.belief_changed and result.pending is None
    assert np.array_equal(tl.tracker.belief.wt, ref.belief.wt)


def test_event_older_than_the_window_is_rejected_naming_its_age(model):
    tl = timeline(model, reorder_window_s=0.1)
    tl.insert(StampedEvent(T0, RobotAction(1)), T0)
    before = state(tl)
    with pytest.raises(EventTooOld, match=r"stamped 0\.250 s before now, older than the reorder window \(0\.1 s\)"):
        tl.insert(StampedEvent(T0 - 250_000_000, RobotAction(0)), T0)
    assert state(tl) == before and tl.too_old == 1


def test_duplicates_are_dropped_and_counted_but_the_same_content_from_another_producer_is_not(model):
    tl = timeline(model)
    se = StampedEvent(T0, RobotAction(1), producer="perception")
    tl.insert(se, T0)
    after_one = state(tl)
    again = tl.insert(StampedEvent(T0, RobotAction(1), producer="perception", source="x"), T0 + 1)
    assert again.duplicate and tl.duplicates == 1 and state(tl) == after_one
    other = tl.insert(StampedEvent(T0, RobotAction(1), producer="planner"), T0 + 2)
    assert not other.duplicate and tl.tracker.events_processed == 2


def test_an_event_that_does_not_fit_is_held_in_the_window_then_reported_once(model):
    tl = timeline(model, reorder_window_s=0.1)
    held = tl.insert(StampedEvent(T0, ScooterAction(1)), T0)
    assert held.pending and "no open decision" in held.pending and held.rejected == []
    done = tl.advance(T0 + 200_000_000)
    assert [(se.event, reason) for se, reason in done.rejected] == [(ScooterAction(1), held.pending)]
    assert tl.advance(T0 + 300_000_000).rejected == []


def test_stale_decision_is_closed_by_the_timeout_with_the_action_marginalised_then_robots_are_accepted(model):
    tl = timeline(model, reorder_window_s=0.1, decision_timeout_s=2.0)
    tl.insert(StampedEvent(T0, RobotAction(1)), T0)
    ref = BeliefTracker(model, "tradeoff", 0.3)
    ref.apply(RobotAction(1))
    tl.insert(StampedEvent(T0 + S, Contributor("scooter"), agent_id="bot1"), T0 + S)
    assert tl.advance(T0 + 2 * S).timeouts == 0 and tl.tracker.decision_open
    fired = tl.advance(T0 + 3 * S)
    assert fired.timeouts == 1 and fired.outcome.belief_changed and not tl.tracker.decision_open
    assert "decision 1 (other road user 'bot1'" in tl.fold.last_timeout and "marginalised" in tl.fold.last_timeout
    # marginalised = equal mixture of the two scooter steps
    ref.contributor("scooter")
    mixed = [ref.snapshot()]
    wt = []
    for a in (0, 1):
        ref.restore(mixed[0])
        ref.scooter_action(a)
        wt.append(ref.belief.wt)
    assert np.allclose(tl.tracker.belief.wt, 0.5 * (wt[0] + wt[1]), atol=1e-15)
    later = tl.insert(StampedEvent(T0 + 4 * S, RobotAction(0), agent_id="bot1"), T0 + 4 * S)
    assert later.pending is None


def test_a_real_scooter_action_stamped_before_the_timeout_still_wins_when_late_within_the_window(model):
    tl = timeline(model, reorder_window_s=1.0, decision_timeout_s=2.0)
    tl.insert(StampedEvent(T0, Contributor("scooter")), T0)
    assert tl.advance(T0 + 2 * S + 1).timeouts == 1
    tl.insert(StampedEvent(T0 + 2 * S - 1000, ScooterAction(1)), T0 + 2 * S + 500_000_000)
    ref = BeliefTracker(model, "tradeoff", 0.3)
    ref.scooter_event(1)
    assert np.array_equal(tl.tracker.belief.wt, ref.belief.wt) and tl.fold.timeouts == 0


def test_a_new_trip_id_starts_from_the_prior_and_the_old_trips_events_are_then_rejected(model):
    tl = timeline(model, reorder_window_s=0.0)
    tl.insert(StampedEvent(T0, RobotAction(1), trip_id="a"), T0)
    tl.insert(StampedEvent(T0 + 1, RobotAction(1), trip_id="a"), T0 + 1)
    result = tl.insert(StampedEvent(T0 + 2, RobotAction(0), trip_id="b"), T0 + 2)
    ref = BeliefTracker(model, "tradeoff", 0.3)
    ref.apply(RobotAction(0))
    assert result.outcome.belief_changed and tl.trip_id == "b"
    assert np.array_equal(tl.tracker.belief.wt, ref.belief.wt) and tl.tracker.events_processed == 1
    old = tl.insert(StampedEvent(T0 + 3, RobotAction(1), trip_id="a"), T0 + 3)
    assert old.pending == "trip 'a' already ended (trip 'b' started since)"
    assert tl.insert(StampedEvent(T0 + 4, RobotAction(1)), T0 + 4).pending is None  # "" = current trip


def test_each_other_road_user_has_its_own_wo_and_the_tradeoff_uses_the_decisions_one(model):
    tl = timeline(model, reorder_window_s=0.0)
    # bot1 is unyielded to twice; ped2 only announced: their wO must differ
    for k, (ev, agent) in enumerate(
        [
            (Contributor("robot"), "bot1"),
            (RobotAction(0), "bot1"),
            (Contributor("scooter"), "bot1"),
            (ScooterAction(0), "bot1"),
            (Contributor("scooter"), "ped2"),
        ]
    ):
        tl.insert(StampedEvent(T0 + k, ev, agent_id=agent), T0 + k)
    tr = tl.tracker
    assert tr.agent == "ped2" and set(tr.others) == {"bot1"}
    assert np.array_equal(tr.belief.wo, model_prior_wo(tr))  # ped2: new, prior wO
    assert not np.array_equal(tr.others["bot1"], tr.belief.wo)
    eu = tr.recommend().expected_utility
    assert np.array_equal(eu, expected_utilities(tr.compiled, tr.belief, "tradeoff", 0.3))
    # the same rider belief with bot1's wO gives another trade-off: the agent matters
    from wbt_ros.engine.belief import Belief

    with_bot1 = expected_utilities(tr.compiled, Belief(tr.belief.wt, tr.others["bot1"]), "tradeoff", 0.3)
    assert not np.allclose(eu, with_bot1)
    wrong = tl.insert(StampedEvent(T0 + 10, ScooterAction(1), agent_id="bot1"), T0 + 10)
    assert "while the open decision concerns 'ped2'" in wrong.pending


def model_prior_wo(tr):
    return tr.compiled.prior_wo


def test_least_recently_seen_other_road_user_is_evicted_beyond_max_agents(model):
    tl = timeline(model, reorder_window_s=0.0, max_agents=2)
    evicted = []
    for k, agent in enumerate(["a", "b", "a", "c"]):
        evicted += tl.insert(StampedEvent(T0 + k, RobotAction(1), agent_id=agent), T0 + k).evicted
    assert evicted == [("b", T0 + 3)]
    assert tl.tracker.agent_ids == ["a", "c"]


def test_one_agent_id_equals_the_default_agent_exactly(model):
    rng = np.random.default_rng(7)
    steps = script(rng, 40)
    named, default = timeline(model), timeline(model)
    for a, b in zip(stamped(steps, agent_id="bot"), stamped(steps)):
        named.insert(a, a.stamp_ns)
        default.insert(b, b.stamp_ns)
    assert named.tracker.belief.wt.tobytes() == default.tracker.belief.wt.tobytes()
    assert named.tracker.belief.wo.tobytes() == default.tracker.belief.wo.tobytes()


def test_restart_from_a_checkpoint_mid_reordered_stream_gives_the_uninterrupted_result(model):
    rng = np.random.default_rng(3)
    events = stamped(script(rng, 40), producer="x")
    arrivals = sorted((se.stamp_ns + int(rng.integers(0, S // 2)), k) for k, se in enumerate(events))
    whole, first = timeline(model), timeline(model)
    for now, k in arrivals:
        whole.insert(events[k], now)
    cut = len(arrivals) // 2
    for now, k in arrivals[:cut]:
        first.insert(events[k], now)
    assert first.entries, "the cut must fall inside the window"
    doc = json.loads(json.dumps(first.state_dict()))
    second = timeline(model)
    second.load_state(doc)
    assert state(second) == state(first)
    for now, k in arrivals[cut:]:
        second.insert(events[k], now)
    assert state(second) == state(whole)
    assert second.duplicates == whole.duplicates


def test_malformed_timeline_in_a_checkpoint_is_refused_and_the_tracker_left_at_the_prior(model):
    tl = timeline(model)
    tl.insert(StampedEvent(T0, RobotAction(1)), T0)
    doc = tl.state_dict()
    doc["timeline"]["history"][0]["kind"] = "Nonsense"
    fresh = timeline(model)
    with pytest.raises(CheckpointError, match="malformed timeline"):
        fresh.load_state(doc)
    assert fresh.tracker.events_processed == 0


def test_rider_report_and_intention_do_not_change_the_focused_agent(model):
    tl = timeline(model, reorder_window_s=0.0)
    tl.insert(StampedEvent(T0, Contributor("scooter"), agent_id="bot"), T0)
    tl.insert(StampedEvent(T0 + 1, RiderIntention(1), agent_id="ignored"), T0 + 1)
    tl.insert(StampedEvent(T0 + 2, RiderReport(3.0, None), agent_id="ignored"), T0 + 2)
    assert tl.tracker.agent == "bot" and tl.tracker.others == {}
