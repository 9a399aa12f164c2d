"""Riders' trips restart exactly with the snapshot + journal (issue 21 item 6 with issue 18's
durable state), ROS-free: the node's rider layer (node/rider_path.py's RiderLink) on a Timeline,
the journal kept as the node keeps it (the timeline's calls, ``durable/timeline_log``, plus what
the rider layer journals about them), a kill = the journal stops at call k and the store file is
copied as it was then; the restart (snapshot + journal into a fresh timeline on that store copy)
then makes the rest of the calls, and its timeline, belief and store rows must equal the
uninterrupted run's, bit for bit.

The restart points that matter: after trip 2's start and after trip 1's store write (the store
read at restart already holds trip 1: replaying trip 2's start must not count it again), with
the snapshot before trip 2's start (journal replay) or with trip 2's start in the snapshot's
history (re-applied by load_state); and between a trip end's queueing and its write."""

from __future__ import annotations

import json
import shutil
import sqlite3

import pytest

from wbt_ros.durable.store import Recovered
from wbt_ros.durable.timeline_log import (
    advance_record,
    apply_record,
    insert_record,
    restore,
    snapshot_document,
)
from wbt_ros.engine import BeliefTracker, CompiledModel
from wbt_ros.engine.events import RiderIntention, RiderReport, RobotAction, ScooterAction
from wbt_ros.model import load_model
from wbt_ros.node.rider_path import RiderLink
from wbt_ros.paths import DEFAULT_MODEL
from wbt_ros.riders.store import RiderStore
from wbt_ros.timeline import StampedEvent, Timeline

S = 1_000_000_000
MS = 1_000_000
WINDOW_S = 0.25
TRIP = [RobotAction(1), RiderReport(wellbeing=2.0, trust=6.0), RiderIntention(1), ScooterAction(0), RobotAction(0)]


@pytest.fixture(scope="module")
def population():
    return CompiledModel.from_model(load_model(DEFAULT_MODEL))


def make(population, store):
    tl = Timeline(BeliefTracker(population), WINDOW_S)
    link = RiderLink({"rider_id": "", "rider_store": str(store), "rider_strength": 1.0}, population, None)
    link.attach(tl)
    return tl, link


def calls(trip_ids=("t1", "t2", "t3")):
    """The timeline calls of three consecutive trips of alice: each event inserted 5 ms after its
    stamp, the clock advanced 100 ms after each trip's last event (still within the window), then
    one second later (the trip's events committed)."""
    out = []
    t = S
    for trip_id in trip_ids:
        for k, event in enumerate(TRIP):
            stamp = t + k * 20 * MS
            out.append(
                insert_record(StampedEvent(stamp, event, trip_id, producer="p", rider_id="alice"), stamp + 5 * MS)
            )
        out.append(advance_record(stamp + 100 * MS))
        t += 2 * S
        out.append(advance_record(t - S // 2))
    return out


def step(tl, link, record, journal):
    """One call as the node makes it: the call, then its journal records (the rider layer's first),
    then the trip ends it queued are written (the writer thread keeps up)."""
    apply_record(tl, record)
    journal.extend([*link.take_journal(), record])
    assert link.writer.drain(10.0), link.writer.last_error


def rows(path):
    with RiderStore(path, readonly=True) as store:
        return [(r.rider_id, r.trips, r.last_trip_id) for r in store.rows()]


def counts_bytes(path, population):
    with RiderStore(path, readonly=True) as store:
        counts = store.counts("alice", population.model)
    return None if counts is None else counts.to_vector().tobytes()


def commit_of(todo, trip_id):
    """The call that commits trip ``trip_id``'s first event (it ends the trip before it)."""
    start = first_index(todo, trip_id)
    return start + len(TRIP) + 1  # after its inserts, the advance within the window, the one past it


def first_index(records, trip_id):
    return next(i for i, r in enumerate(records) if r["op"] == "insert" and r["event"]["trip_id"] == trip_id)


def run_with_restart(population, tmp_path, snap_at, kill_at, hold_writer=False, todo=None):
    """(uninterrupted timeline, restarted timeline, their store paths, the store's rows at the
    kill): the snapshot is taken
    after call ``snap_at``, the kill after call ``kill_at`` (``hold_writer``: the trip ends
    queued by the call at ``kill_at`` are not written before the kill)."""
    todo = todo or calls()
    full_db, part_db = tmp_path / "full.db", tmp_path / "part.db"
    tl, link = make(population, full_db)
    journal: list = []
    snapshot = None
    for i, record in enumerate(todo):
        if hold_writer and i == kill_at:  # killed before the writer thread wrote what this call queued
            lock = sqlite3.connect(full_db, isolation_level=None)
            lock.execute("BEGIN EXCLUSIVE")  # the writer waits (its busy timeout is 2 s)
            apply_record(tl, record)
            journal.extend([*link.take_journal(), record])
            if i == snap_at:
                snapshot, journal = json.loads(json.dumps(snapshot_document(tl))), []
                assert snapshot["timeline"]["trip_models"][0]["op"] == "trip_end"  # trip 1, not written
            shutil.copy(full_db, part_db)
            lock.execute("COMMIT")
            lock.close()
            assert link.writer.drain(10.0)
        else:
            step(tl, link, record, journal)
            if i == snap_at:
                snapshot, journal = json.loads(json.dumps(snapshot_document(tl))), []
        if i == kill_at:
            recovered = Recovered(snapshot, list(journal))
            if not hold_writer:
                shutil.copy(full_db, part_db)
    link.close()
    at_kill = rows(part_db)
    tl2, link2 = make(population, part_db)
    restore(tl2, recovered, "test")
    link2.restore(tl2, True)
    assert link2.writer.drain(10.0)
    for record in todo[kill_at + 1 :]:
        step(tl2, link2, record, [])
    link2.close()
    return tl, tl2, full_db, part_db, at_kill


def assert_same(population, tl, tl2, full_db, part_db):
    assert json.dumps(tl2.state_dict(), sort_keys=True) == json.dumps(tl.state_dict(), sort_keys=True)
    assert tl2.tracker.belief.wt.tobytes() == tl.tracker.belief.wt.tobytes()
    assert rows(part_db) == rows(full_db)
    assert counts_bytes(part_db, population) == counts_bytes(full_db, population)


def test_restart_after_trip_2_started_and_trip_1_was_written(population, tmp_path):
    todo = calls()
    # the snapshot before trip 2's start; killed once trip 2's first event is committed (trip 1 written)
    tl, tl2, full_db, part_db, at_kill = run_with_restart(
        population, tmp_path, first_index(todo, "t2") - 1, commit_of(todo, "t2")
    )
    assert at_kill == [("alice", 1, "t1")]  # the store read at the restart holds trip 1
    assert rows(full_db) == [("alice", 2, "t2")]  # t3 never ends: its last events stay the current trip
    assert_same(population, tl, tl2, full_db, part_db)


def test_restart_with_trip_2s_start_in_the_snapshots_history(population, tmp_path):
    todo = calls()
    snap = first_index(todo, "t2") + 1  # trip 2's first events in the reorder window: re-applied by load_state
    tl, tl2, full_db, part_db, at_kill = run_with_restart(population, tmp_path, snap, commit_of(todo, "t2"))
    assert at_kill == [("alice", 1, "t1")]
    assert_same(population, tl, tl2, full_db, part_db)


def test_restart_between_a_trip_ends_queueing_and_its_write(population, tmp_path):
    todo = calls()
    kill = commit_of(todo, "t2")  # queues trip 1's end; the store copy is taken before it is written
    tl, tl2, full_db, part_db, at_kill = run_with_restart(population, tmp_path, first_index(todo, "t2") - 1, kill, True)
    assert at_kill == []
    assert_same(population, tl, tl2, full_db, part_db)


def test_a_snapshot_while_a_trip_end_waits_for_the_writer(population, tmp_path):
    todo = calls()
    kill = commit_of(todo, "t2")  # the snapshot after the call that queued trip 1's end, the kill before its write
    tl, tl2, full_db, part_db, at_kill = run_with_restart(population, tmp_path, kill, kill, True)
    assert at_kill == []
    assert_same(population, tl, tl2, full_db, part_db)


def test_a_trip_without_id_replayed_is_written_once(population, tmp_path):
    todo = calls(("", "t2", "t3"))
    kill = commit_of(todo, "t2")  # trip "" ended and written
    tl, tl2, full_db, part_db, at_kill = run_with_restart(population, tmp_path, -1, kill, todo=todo)
    assert [r[:2] for r in at_kill] == [("alice", 1)] and at_kill[0][2].startswith("#")
    assert [r[:2] for r in rows(full_db)] == [("alice", 2)] and rows(full_db)[0][2] == "t2"
    assert_same(population, tl, tl2, full_db, part_db)


@pytest.mark.parametrize("snap", ["none", "half"])
def test_every_kill_point(population, tmp_path, snap):
    todo = calls()
    for kill in range(len(todo)):
        snap_at = -1 if snap == "none" else kill // 2
        run = tmp_path / str(kill)
        run.mkdir()
        tl, tl2, full_db, part_db, at_kill = run_with_restart(population, run, snap_at, kill)
        assert_same(population, tl, tl2, full_db, part_db)


def test_a_snapshot_taken_while_trip_1_commits_around_trip_2s_start(population, tmp_path):
    """Trip 2 starts while trip 1's last events are in the window; the snapshot is taken once
    some of them are committed (trip 1's recording longer, its retained part shorter than when
    trip 2's model was built), the kill once trip 1 is written."""
    todo = []
    for k, event in enumerate(TRIP):
        stamp = S + k * 20 * MS
        todo.append(insert_record(StampedEvent(stamp, event, "t1", producer="p", rider_id="alice"), stamp + 5 * MS))
    start2 = S + 100 * MS
    todo.append(insert_record(StampedEvent(start2, TRIP[0], "t2", producer="p", rider_id="alice"), start2 + 5 * MS))
    todo.append(advance_record(S + 300 * MS))  # trip 1's first three events committed, trip 2's start retained
    todo.append(advance_record(S + 1500 * MS))  # trip 2's start committed: trip 1 ends, is written
    for k, event in enumerate(TRIP[1:], 1):
        stamp = S + 2 * S + k * 20 * MS
        todo.append(insert_record(StampedEvent(stamp, event, "t2", producer="p", rider_id="alice"), stamp + 5 * MS))
    todo.append(advance_record(5 * S))
    snap, kill = len(TRIP) + 1, len(TRIP) + 2
    tl, tl2, full_db, part_db, at_kill = run_with_restart(population, tmp_path, snap, kill, todo=todo)
    assert at_kill == [("alice", 1, "t1")]
    assert_same(population, tl, tl2, full_db, part_db)
