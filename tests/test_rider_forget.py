"""A forget reaches what is still on its way to the rider store (real SQLite, issue 28 item 5):
the forget ledger's generations, a trip end of a rider forgotten after the trip started refused
inside the write's transaction (queued, retried or written by another connection), a schema-1
store migrated, and no rider id in the ledger."""

from __future__ import annotations

import sqlite3

import pytest

from test_rider_store_busy import _counts, _hold_exclusive, _wait
from wbt_ros.model import load_model
from wbt_ros.paths import DEFAULT_MODEL
from wbt_ros.riders import trip_writer as writer_module
from wbt_ros.riders.forget_watch import ForgetWatch
from wbt_ros.riders.store import SCHEMA_VERSION, RiderForgotten, RiderStore
from wbt_ros.riders.trip_writer import EndedTrip, TripWriter


@pytest.fixture(scope="module")
def model():
    return load_model(DEFAULT_MODEL)


def test_each_forget_raises_the_generation_and_names_the_rider_only_by_a_salted_digest(tmp_path, model):
    path = tmp_path / "riders.db"
    with RiderStore(path) as store:
        assert store.forget_generation() == 0 and store.forgotten_at("alice") == 0
        store.record_trip("alice", "t1", _counts(model), model)
        assert store.forget("alice") == 1
        assert store.forget("carol") == 0  # never written: still noted (a node may hold her trip)
        assert store.forget_generation() == 2
        assert (store.forgotten_at("alice"), store.forgotten_at("carol"), store.forgotten_at("bob")) == (1, 2, 0)
    raw = path.read_bytes()
    assert b"alice" not in raw and b"carol" not in raw


def test_a_trip_that_started_before_its_riders_forget_is_never_written(tmp_path, model):
    with RiderStore(tmp_path / "riders.db") as store:
        gen = store.forget_generation()
        store.forget("alice")
        with pytest.raises(RiderForgotten):
            store.record_trip("alice", "t1", _counts(model), model, started_at=gen)
        assert store.rows() == []
        assert store.record_trip("alice", "t2", _counts(model), model, started_at=store.forget_generation())
        assert [r.trips for r in store.rows("alice")] == [1]  # a trip started after it: the new history


def test_a_trip_end_retried_while_the_store_was_locked_is_dropped_by_a_forget(tmp_path, model, monkeypatch):
    monkeypatch.setattr(writer_module, "RETRY_FIRST_S", 0.3)
    monkeypatch.setattr(writer_module, "RETRY_MAX_S", 0.3)
    db = tmp_path / "riders.db"
    RiderStore(db).close()
    other = _hold_exclusive(db)
    writer = TripWriter(db, model, busy_timeout_s=0.05)
    try:
        assert writer.submit(EndedTrip("alice", "t1", _counts(model), started_at=0))
        _wait(lambda: writer.failed >= 1)
    finally:
        other.rollback()
        other.close()
    with RiderStore(db) as store:  # `wbt riders forget` in another connection, between two retries
        store.forget("alice")
    _wait(lambda: writer.forgotten == 1)
    assert writer.written == 0 and writer.waiting() == []
    writer.close()
    with RiderStore(db, readonly=True) as store:
        assert store.rows() == []


def test_discard_drops_a_queued_trip_before_its_turn(tmp_path, model):
    db = tmp_path / "riders.db"
    RiderStore(db).close()
    other = _hold_exclusive(db)
    writer = TripWriter(db, model, busy_timeout_s=0.05)
    try:
        writer.submit(EndedTrip("bob", "b1", _counts(model)))  # being retried: alice's waits behind it
        writer.submit(EndedTrip("alice", "t1", _counts(model), started_at=3))
        writer.submit(EndedTrip("alice", "t2", _counts(model), started_at=5))
        _wait(lambda: writer.failed >= 1)
        assert writer.discard("alice", 4) == 1  # t1 started before the forget at 4, t2 after
        assert [e.trip_id for e in writer.waiting()] == ["b1", "t2"]
    finally:
        other.rollback()
        other.close()
    _wait(lambda: writer.written == 2)
    assert writer.forgotten == 1
    writer.close()


def test_a_schema_1_store_gets_the_ledger_when_opened_writable_and_reads_as_never_forgotten(tmp_path, model):
    path = tmp_path / "riders.db"
    with RiderStore(path) as store:
        store.record_trip("alice", "t1", _counts(model), model)
    with sqlite3.connect(path) as db:  # as wbt_ros 0.2 left it
        db.execute("DROP TABLE forgotten")
        db.execute("DELETE FROM meta WHERE key IN ('forget_salt', 'forget_generation')")
        db.execute("PRAGMA user_version=1")
    with RiderStore(path, readonly=True) as store:
        assert store.forget_generation() == 0 and store.forgotten_at("alice") == 0
        assert store.rows("alice")[0].trips == 1
    with RiderStore(path) as store:
        assert store.forget("alice") == 1 and store.forgotten_at("alice") == 1
    with sqlite3.connect(path) as db:
        assert db.execute("PRAGMA user_version").fetchone()[0] == SCHEMA_VERSION


def test_the_watch_sees_a_forget_once_and_marks_the_trips_that_started_before_it(tmp_path, model):
    with RiderStore(tmp_path / "riders.db") as store:
        watch = ForgetWatch()
        watch.trip_started("alice", "replayed")  # before going live (a restart): generation unknown
        watch.go_live()
        assert watch.check(store, {"alice"}) == []  # nothing forgotten yet
        watch.trip_started("alice", "t1")
        store.forget("alice")
        assert watch.check(store, {"alice", "bob"}) == [("alice", 1)]
        assert watch.check(store, {"alice"}) == []  # seen
        watch.trip_started("alice", "t2")
        assert watch.is_forgotten("alice", "t1") and watch.is_forgotten("alice", "replayed")
        assert not watch.is_forgotten("alice", "t2") and not watch.is_forgotten("bob", "t1")
