"""The node's rider layer over the engine, ROS-free (wbt_ros/node/rider_path.py's RiderLink on a
Timeline): a trip runs on its rider's model, an ended trip's counts reach the store once final,
a rider with no history is the population model bit for bit, another rider in a trip is
rejected, and a checkpoint mid-trip restores the trip's model and its recording exactly.
Expected numbers come from wbt_ros/riders computed here, never from the code under test."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from wbt_ros.bags import replay, scenarios
from wbt_ros.bags.golden_compare import rows_differ
from wbt_ros.bags.replay_table import read_golden
from wbt_ros.engine import BeliefTracker, CompiledModel
from wbt_ros.engine.events import Contributor, RiderIntention, RiderReport, RobotAction, ScooterAction
from wbt_ros.engine.tracker import Outcome
from wbt_ros.model import load_model
from wbt_ros.node.rider_path import RiderLink
from wbt_ros.paths import BAG_DIR, DEFAULT_MODEL
from wbt_ros.riders import rider_model, smooth_trip
from wbt_ros.riders.session import TripRecorder
from wbt_ros.riders.store import RiderStore
from wbt_ros.timeline import StampedEvent, Timeline

S = 1_000_000_000
WINDOW_S = 0.25
TRIP = [
    RobotAction(1),
    RiderReport(wellbeing=2.0, trust=6.0),
    Contributor("scooter"),
    RiderIntention(1),
    ScooterAction(0),
    RiderReport(wellbeing=1.0),
    RobotAction(0),
]


@pytest.fixture(scope="module")
def population():
    return CompiledModel.from_model(load_model(DEFAULT_MODEL))


class NodeTimeline(Timeline):
    """A Timeline driven as the node's input path drives it (wbt_ros/node/input_path.py): what
    each call commits is handed to the rider layer (``rider_path.committed``)."""

    def _hand_over(self, result):
        if self.trip_models is not None:
            self.trip_models.record_committed(result.committed)
        return result

    def insert(self, se, now_ns):
        return self._hand_over(super().insert(se, now_ns))

    def insert_batch(self, items):
        batch = super().insert_batch(items)
        self._hand_over(batch.merged)
        return batch

    def advance(self, now_ns):
        return self._hand_over(super().advance(now_ns))


def timeline(population, store=None, rider=""):
    tl = NodeTimeline(BeliefTracker(population), WINDOW_S)
    values = {"rider_id": rider, "rider_store": str(store or ""), "rider_strength": 1.0}
    link = RiderLink(values, population, tl.tracker.report_likelihood)
    link.attach(tl)
    return tl, link


def feed(tl, events, t0, trip_id, rider_id):
    """Events 10 ms apart from ``t0``, each inserted when it happens; returns the last stamp."""
    stamp = t0
    for k, event in enumerate(events):
        stamp = t0 + k * 10_000_000
        tl.insert(StampedEvent(stamp, event, trip_id, producer="p", rider_id=rider_id), stamp)
    return stamp


def offline_counts(compiled, events):
    recorder = TripRecorder()
    for event in events:
        recorder.apply(event)
    return smooth_trip(compiled, recorder.trip()).counts


def test_a_rider_with_no_history_is_the_population_model_bit_for_bit(population, tmp_path):
    plain = Timeline(BeliefTracker(population), WINDOW_S)
    riders, link = timeline(population, tmp_path / "riders.db")
    feed(plain, TRIP, S, "t1", "")
    feed(riders, TRIP, S, "t1", "alice")
    assert riders.tracker.compiled is population
    assert np.array_equal(riders.tracker.belief.wt, plain.tracker.belief.wt)
    assert riders.tracker.recommend().expected_utility.tolist() == plain.tracker.recommend().expected_utility.tolist()
    link.close()


def test_the_next_trip_of_a_rider_runs_on_the_posterior_of_the_first(population, tmp_path):
    tl, link = timeline(population, tmp_path / "riders.db")
    last = feed(tl, TRIP, S, "t1", "alice")
    start_bob = last + S
    tl.insert(StampedEvent(start_bob, RobotAction(1), "t2", producer="p", rider_id="bob"), start_bob)
    assert link.writer.pending == 0 and link.writer.written == 0  # t1 is not final yet
    tl.advance(start_bob + int(WINDOW_S * S) + 1)  # t2's first event is committed: t1 ended
    assert link.writer.drain(10.0) and link.writer.written == 1, link.writer.last_error
    with RiderStore(tmp_path / "riders.db", readonly=True) as store:
        counts = store.counts("alice", population.model)
    assert counts is not None and counts.trips == 1
    expected = offline_counts(population, TRIP)
    for key, table in expected.tables.items():
        np.testing.assert_allclose(counts.tables[key], table, rtol=0, atol=1e-12)
    start = start_bob + 2 * S
    tl.insert(StampedEvent(start, RobotAction(0), "t3", producer="p", rider_id="alice"), start)
    personal = BeliefTracker(CompiledModel.from_model(rider_model(population.model, counts, 1.0)))
    personal.robot_action(0)
    assert tl.tracker.compiled.fingerprint == personal.compiled.fingerprint != population.fingerprint
    np.testing.assert_allclose(tl.tracker.belief.wt, personal.belief.wt, rtol=0, atol=1e-15)
    crowd = BeliefTracker(population)
    crowd.robot_action(0)
    assert np.abs(tl.tracker.belief.wt - crowd.belief.wt).max() > 1e-4  # the first trip changed this one
    link.close()


def test_an_event_naming_another_rider_within_the_trip_is_rejected(population, tmp_path):
    tl, link = timeline(population, tmp_path / "riders.db")
    feed(tl, TRIP[:1], S, "t1", "alice")
    result = tl.insert(StampedEvent(S + 5, RobotAction(0), "t1", producer="p", rider_id="bob"), S + 5)
    assert result.pending and "names rider 'bob' in trip 't1' of rider 'alice'" in result.pending
    ok = tl.insert(StampedEvent(S + 6, RobotAction(0), "t1", producer="p"), S + 6)  # "" = the trip's rider
    assert ok.pending is None and tl.tracker.events_processed == 2
    link.close()


def test_the_rider_parameter_fixes_the_rider_of_a_trip_without_id(population, tmp_path):
    db = tmp_path / "riders.db"
    tl, link = timeline(population, db)
    feed(tl, TRIP, S, "t1", "alice")
    tl.insert(StampedEvent(3 * S, RobotAction(1), "t2", producer="p", rider_id="bob"), 3 * S)
    tl.advance(4 * S)
    assert link.writer.drain(10.0) and link.writer.written == 1
    link.end_trip_now(tl)
    tl.reset()  # ~/reset: the next events have no trip id; the first one's rider is the trip's
    assert tl.fold.rider_id is None
    tl.insert(StampedEvent(5 * S, RobotAction(1), producer="p", rider_id="alice"), 5 * S)
    assert tl.fold.rider_id == "alice" and tl.tracker.compiled is not population
    link.close()


def test_a_checkpoint_mid_trip_restores_the_trips_model_and_recording_exactly(population, tmp_path):
    db = tmp_path / "riders.db"
    tl, link = timeline(population, db)
    feed(tl, TRIP, S, "t1", "alice")
    tl.insert(StampedEvent(3 * S, RobotAction(1), "t2", producer="p", rider_id="bob"), 3 * S)
    tl.advance(4 * S)
    assert link.writer.drain(10.0)
    # alice's second trip, on her model; half of it committed, half in the reorder window
    half = TRIP[:4]
    feed(tl, half, 10 * S, "t3", "alice")
    tl.advance(11 * S)  # committed: in the recording (the checkpoint's base)
    feed(tl, TRIP[4:], 11 * S, "t3", "alice")  # retained: the checkpoint's history
    doc = json.loads(json.dumps(tl.state_dict()))
    assert doc["timeline"]["rider_trip"]["rider_id"] == "alice" and doc["timeline"]["fold"]["trip_model"]

    def finish(timeline_, link_):
        timeline_.insert(StampedEvent(20 * S, RobotAction(0), "t4", producer="p", rider_id="bob"), 20 * S)
        timeline_.advance(21 * S)
        assert link_.writer.drain(10.0), link_.writer.last_error
        with RiderStore(db, readonly=True) as store:
            return store.counts("alice", population.model)

    # a restart: a new timeline and link on the same store, restored from the document
    tl2, link2 = timeline(population, db)
    tl2.load_state(doc)
    assert link2.restore(tl2, True) == ""
    assert tl2.tracker.compiled.fingerprint == tl.tracker.compiled.fingerprint
    assert np.array_equal(tl2.tracker.belief.wt, tl.tracker.belief.wt)
    link.close()
    restarted = finish(tl2, link2)
    link2.close()
    assert restarted is not None and restarted.trips == 2
    # the uninterrupted run, on a copy of the store as it was before t3 ended
    first = offline_counts(population, TRIP)
    second_model = CompiledModel.from_model(rider_model(population.model, first, 1.0))  # one trip: trips == 1
    expected = first.add(offline_counts(second_model, TRIP))
    for key, table in expected.tables.items():
        np.testing.assert_allclose(restarted.tables[key], table, rtol=0, atol=1e-12)


class _RiderTimeline(NodeTimeline):
    """The timeline as the node drives it with ``rider_id`` set: every event names the rider."""

    def insert(self, se, now_ns):
        return super().insert(dataclasses.replace(se, rider_id=se.rider_id or "carol"), now_ns)


@pytest.mark.parametrize("scenario", scenarios.all_scenarios(), ids=lambda s: s.name)
def test_every_golden_bag_replays_to_its_golden_for_a_rider_with_no_history(scenario, tmp_path):
    """A rider with no history (store on, row absent) gives today's outputs: each golden, row by row."""
    bag = BAG_DIR / scenario.filename
    golden = read_golden(BAG_DIR / f"{scenario.name}.golden.json")
    model = load_model(DEFAULT_MODEL)
    tracker = BeliefTracker(model)
    d = replay._defaults()
    tl = _RiderTimeline(tracker, d["reorder_window_s"], d["decision_timeout_s"], d["max_other_agents"])
    link = RiderLink(
        {"rider_id": "carol", "rider_store": str(tmp_path / "r.db"), "rider_strength": 1.0},
        tracker.population,
        tracker.report_likelihood,
    )
    link.attach(tl)
    inputs, _ = replay.input_messages(replay.read_input_bag(bag))
    start = inputs[0].message.log_time
    rows = [replay.state_row(tracker, 0, 0.0, "", "", "prior", outcome=Outcome(True, True)).as_dict()]
    for n, item in enumerate(inputs, 1):
        rows.append(replay._replay_one(tl, tracker, n, item, (item.message.log_time - start) / 1e9).as_dict())
    link.close()
    assert rows_differ(rows, golden["rows"]) == []


def test_consecutive_trips_of_a_rider_do_not_lag(population, tmp_path):
    """The trip that directly follows the same rider's runs on that trip's counts already (the
    store cannot have them yet: that trip is final only once the next one's first event is)."""
    tl, link = timeline(population, tmp_path / "riders.db")
    last = feed(tl, TRIP, S, "t1", "alice")
    start = last + 50_000_000  # within the reorder window: t1 is not final
    tl.insert(StampedEvent(start, RobotAction(0), "t2", producer="p", rider_id="alice"), start)
    first = offline_counts(population, TRIP)
    personal = BeliefTracker(CompiledModel.from_model(rider_model(population.model, first, 1.0)))
    personal.robot_action(0)
    assert link.writer.written == 0
    np.testing.assert_allclose(tl.tracker.belief.wt, personal.belief.wt, rtol=0, atol=1e-15)
    # t1 is written once final; the trip after t2 counts both
    tl.advance(start + S)
    assert link.writer.drain(10.0) and link.writer.written == 1
    with RiderStore(tmp_path / "riders.db", readonly=True) as store:
        assert_counts_equal(store.counts("alice", population.model), first)
    link.close()


def test_a_late_event_of_the_ending_trip_rebuilds_the_next_trips_model_as_in_order_arrival(population, tmp_path):
    late = StampedEvent(S + 190 * 10_000_000, RiderReport(wellbeing=7.0), "t1", producer="p", rider_id="alice")
    start = S + 200 * 10_000_000
    opening = StampedEvent(start, RobotAction(0), "t2", producer="p", rider_id="alice")
    results = []
    for order in ("in order", "late"):
        tl, link = timeline(population, tmp_path / f"{order}.db")
        feed(tl, TRIP, S, "t1", "alice")
        events = [late, opening] if order == "in order" else [opening, late]
        for se in events:
            tl.insert(se, start + 1)
        results.append((tl.tracker.compiled.fingerprint, tl.tracker.belief.wt.copy()))
        link.close()
    assert results[0][0] == results[1][0] and np.array_equal(results[0][1], results[1][1])
    without = CompiledModel.from_model(rider_model(population.model, offline_counts(population, TRIP), 1.0))
    assert results[1][0] != without.fingerprint  # the late report is in t2's model


def assert_counts_equal(got, want):
    assert got is not None and got.trips == want.trips
    for key, table in want.tables.items():
        np.testing.assert_allclose(got.tables[key], table, rtol=0, atol=1e-12)


def test_a_checkpoint_taken_as_a_riders_next_trip_starts_restores_that_trips_model_exactly(population, tmp_path):
    """The ending trip partly final (in the record), partly in the window, the next trip's first
    event in the window: the restart re-applies it on a model counting the whole ending trip."""
    tl, link = timeline(population, tmp_path / "riders.db")
    feed(tl, TRIP[:4], S, "t1", "alice")
    tl.advance(2 * S)  # the first half of t1 is final
    feed(tl, TRIP[4:], 2 * S, "t1", "alice")
    start = 2 * S + 100_000_000
    tl.insert(StampedEvent(start, RobotAction(0), "t2", producer="p", rider_id="alice"), start)
    doc = json.loads(json.dumps(tl.state_dict()))
    assert doc["timeline"]["history"] and doc["timeline"]["rider_trip"]["events"]
    tl2, link2 = timeline(population, tmp_path / "riders.db")
    tl2.load_state(doc)
    assert link2.restore(tl2, True) == ""
    assert tl2.tracker.compiled.fingerprint == tl.tracker.compiled.fingerprint != population.fingerprint
    assert np.array_equal(tl2.tracker.belief.wt, tl.tracker.belief.wt)
    link.close()
    link2.close()


def test_a_batch_of_rider_events_out_of_order_gives_the_one_by_one_result(population, tmp_path):
    """insert_batch puts its rewinds off: the trip models and the trip records are still the
    in-order ones (consecutive trips of alice, the second's first event before a late one of the first)."""
    t1 = [StampedEvent(S + k * 10_000_000, ev, "t1", producer="p", rider_id="alice") for k, ev in enumerate(TRIP)]
    t2 = [
        StampedEvent(S + 100_000_000 + k * 10_000_000, ev, "t2", producer="p", rider_id="alice")
        for k, ev in enumerate(TRIP)
    ]
    now = S + 200_000_000
    arrival = [t1[0], t1[1], t2[0], t1[2], t1[3], t1[4], t2[1], t1[5], t1[6]] + t2[2:]
    results = []
    for batched in (False, True):
        tl, link = timeline(population, tmp_path / f"b{batched}.db")
        if batched:
            tl.insert_batch([(se, now) for se in arrival])
        else:
            for se in sorted(arrival, key=StampedEvent.key):
                tl.insert(se, now)
        tl.advance(now + S)
        belief = tl.tracker.belief.wt.copy()  # the end of t2, on the model counting t1
        tl.insert(StampedEvent(now + 2 * S, RobotAction(1), "t3", producer="p", rider_id="bob"), now + 2 * S)
        tl.advance(now + 3 * S)
        assert link.writer.drain(10.0) and link.writer.written == 2, link.writer.last_error
        with RiderStore(tmp_path / f"b{batched}.db", readonly=True) as store:
            results.append((belief, store.counts("alice", population.model)))
        link.close()
    (wt0, c0), (wt1, c1) = results
    assert np.array_equal(wt0, wt1) and c0.trips == c1.trips == 2
    for key in c0.tables:
        assert np.array_equal(c0.tables[key], c1.tables[key])
