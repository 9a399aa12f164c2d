"""A busy rider store (real SQLite, another connection holding its lock): opening says it is
transient, a trip-end write is retried with backoff and kept waiting until written, each
failure is logged (throttled); a file that is not a store is not transient (issue 28, item 4)."""

from __future__ import annotations

import sqlite3
import threading
import time

import pytest

from wbt_ros.engine import CompiledModel
from wbt_ros.model import load_model
from wbt_ros.paths import DEFAULT_MODEL
from wbt_ros.riders import ROBOT, SCOOTER, Trip, TripStep, bins_likelihood, smooth_trip
from wbt_ros.riders import trip_writer as writer_module
from wbt_ros.riders.store import RiderStore, RiderStoreError
from wbt_ros.riders.trip_writer import EndedTrip, TripWriter


@pytest.fixture(scope="module")
def model():
    return load_model(DEFAULT_MODEL)


def _counts(model):
    trip = Trip((TripStep(ROBOT, 1, after=bins_likelihood(5, 4)), TripStep(SCOOTER, 1, 1)))
    return smooth_trip(CompiledModel.from_model(model), trip).counts


def _hold_exclusive(path) -> sqlite3.Connection:
    """Another process's writer in the middle of a transaction: readers and writers wait."""
    other = sqlite3.connect(path, isolation_level=None)
    other.execute("BEGIN EXCLUSIVE")
    return other


def _wait(cond, timeout_s: float = 20.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not cond():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.02)


def test_opening_a_locked_store_is_a_transient_error_and_a_foreign_file_is_not(tmp_path):
    db = tmp_path / "riders.db"
    RiderStore(db).close()
    other = _hold_exclusive(db)
    try:
        with pytest.raises(RiderStoreError) as exc:
            RiderStore(db, busy_timeout_s=0.05)
        assert exc.value.transient and "locked" in str(exc.value) and "not a rider store" not in str(exc.value)
    finally:
        other.rollback()
        other.close()
    RiderStore(db).close()  # free again
    junk = tmp_path / "junk.db"
    junk.write_bytes(b"this is not sqlite" * 100)
    junk.chmod(0o600)
    with pytest.raises(RiderStoreError) as exc:
        RiderStore(junk)
    assert not exc.value.transient and "not a rider store" in str(exc.value)


def test_a_trip_end_is_retried_while_the_store_is_locked_and_written_after(tmp_path, model, monkeypatch):
    monkeypatch.setattr(writer_module, "RETRY_FIRST_S", 0.05)
    monkeypatch.setattr(writer_module, "RETRY_MAX_S", 0.2)
    monkeypatch.setattr(writer_module, "LOG_EVERY_S", 0.5)
    db = tmp_path / "riders.db"
    RiderStore(db).close()
    lines: list[tuple[str, str]] = []
    other = _hold_exclusive(db)
    writer = TripWriter(db, model, log=lambda level, line: lines.append((level, line)), busy_timeout_s=0.05)
    try:
        assert writer.submit(EndedTrip("alice", "t1", _counts(model)))
        _wait(lambda: writer.failed >= 3)
        assert [e.trip_id for e in writer.waiting()] == ["t1"]  # kept: a snapshot now holds it
        assert "retried" in writer.last_error and "kept until written" in writer.last_error
        warnings = [line for level, line in lines if level == "warning"]
        assert warnings and len(warnings) < writer.failed  # throttled, one line per LOG_EVERY_S
        time.sleep(0.6)
    finally:
        other.rollback()
        other.close()
    _wait(lambda: writer.written == 1)
    assert writer.waiting() == [] and any("written after" in line for _, line in lines)
    writer.close()
    with RiderStore(db, readonly=True) as store:
        assert store.last_trip_id("alice", model) == "t1"


def test_a_write_that_cannot_succeed_is_not_retried(tmp_path, model):
    db = tmp_path / "riders.db"
    RiderStore(db).close()
    writer = TripWriter(db, model)
    bad = EndedTrip("not a valid id because of spaces and / slashes" * 3, "t1", _counts(model))
    writer.submit(bad)
    assert writer.drain(10.0) and writer.failed == 1 and writer.waiting() == [] and "retried" not in writer.last_error
    writer.close()


def test_closing_while_retrying_leaves_the_trip_waiting_and_returns(tmp_path, model):
    db = tmp_path / "riders.db"
    RiderStore(db).close()
    other = _hold_exclusive(db)
    try:
        writer = TripWriter(db, model, busy_timeout_s=0.05)
        writer.submit(EndedTrip("alice", "t1", _counts(model)))
        _wait(lambda: writer.failed >= 1, 30.0)
        started = time.monotonic()
        closer = threading.Thread(target=writer.close, args=(0.2,))
        closer.start()
        closer.join(10.0)
        assert not closer.is_alive() and time.monotonic() - started < 5.0
        assert [e.trip_id for e in writer.waiting()] == ["t1"]
    finally:
        other.rollback()
        other.close()
