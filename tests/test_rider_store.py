"""The rider store (SQLite): mode 0600 at creation, schema checks, bounds, models kept apart,
forget, and crash safety under kill -9 in the middle of trip-end writes."""

from __future__ import annotations

import hashlib
import os
import signal
import sqlite3
import stat
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from wbt_ros.engine import CompiledModel
from wbt_ros.model import load_model, random_model
from wbt_ros.paths import DEFAULT_MODEL
from wbt_ros.riders import ROBOT, SCOOTER, RiderCounts, Trip, TripStep, bins_likelihood, rider_model, smooth_trip
from wbt_ros.riders import store as store_module
from wbt_ros.riders.counts import zero_counts
from wbt_ros.riders.rider_id import MAX_RIDER_ID_CHARS, rider_id_problem
from wbt_ros.riders.store import RiderStore, RiderStoreError

HERE = Path(__file__).resolve().parent


@pytest.fixture(scope="module")
def model():
    return load_model(DEFAULT_MODEL)


def _trip_counts(model, w_bin: int = 5) -> RiderCounts:
    trip = Trip((TripStep(ROBOT, 1, after=bins_likelihood(w_bin, 4)), TripStep(SCOOTER, 1, 1)))
    return smooth_trip(CompiledModel.from_model(model), trip).counts


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_a_new_store_is_created_with_mode_0600_whatever_the_umask(tmp_path, model):
    old = os.umask(0)
    try:
        with RiderStore(tmp_path / "riders.db") as store:
            store.record_trip("alice", "trip-1", _trip_counts(model), model)
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "riders.db").stat().st_mode) == 0o600
    assert sorted(p.name for p in tmp_path.iterdir()) == ["riders.db"]  # rollback journal: one file at rest


def test_counts_round_trip_and_give_the_same_rider_model(tmp_path, model):
    counts = _trip_counts(model)
    with RiderStore(tmp_path / "riders.db") as store:
        assert store.counts("alice", model) is None
        assert store.record_trip("alice", "trip-1", counts, model)
        assert not store.record_trip("alice", "trip-1", counts, model)  # the same trip again: not added
        assert store.record_trip("alice", "trip-2", counts, model)
        back = store.counts("alice", model)
    assert back is not None and back.trips == 2
    both = counts.add(counts)
    for key, table in both.tables.items():
        assert back.tables[key].tobytes() == table.tobytes()
    a, b = rider_model(model, back, 5.0), rider_model(model, both, 5.0)
    assert a.fingerprint() == b.fingerprint()


def test_counts_of_another_model_are_kept_apart_and_never_used(tmp_path, model):
    other = random_model(np.random.default_rng(1))
    with RiderStore(tmp_path / "riders.db") as store:
        store.record_trip("alice", "trip-1", _trip_counts(model), model)
        assert store.counts("alice", other) is None  # under another model alice has no history
        store.record_trip("alice", "trip-2", _trip_counts(other), other)
        rows = store.rows("alice")
        assert sorted(r.fingerprint for r in rows) == sorted([model.fingerprint(), other.fingerprint()])
        assert store.counts("alice", model).trips == 1
        with pytest.raises(ValueError, match="another model"):
            store.record_trip("alice", "trip-3", _trip_counts(other), model)


def test_forget_deletes_every_row_of_the_rider_and_leaves_no_trace_in_the_file(tmp_path, model):
    path = tmp_path / "riders.db"
    marker = 12345.678901234567
    counts = zero_counts(model)
    counts = RiderCounts(counts.fingerprint, 1, {k: t + marker for k, t in counts.tables.items()})
    other = random_model(np.random.default_rng(2))
    with RiderStore(path) as store:
        store.record_trip("alice", "t1", counts, model)
        store.record_trip("alice", "t2", _trip_counts(other), other)
        store.record_trip("bob", "t1", _trip_counts(model), model)
        assert np.float64(marker).tobytes() in path.read_bytes()
        assert store.forget("alice") == 2
        assert store.forget("alice") == 0
        assert [r.rider_id for r in store.rows()] == ["bob"]
        assert store.integrity() == "ok"
    assert np.float64(marker).tobytes() not in path.read_bytes()


@pytest.mark.parametrize(
    "bad", ["", "x" * (MAX_RIDER_ID_CHARS + 1), "alice smith", "ålice", "a\nb", "a;DROP TABLE", 7, None]
)
def test_rider_ids_beyond_their_bounds_are_refused_and_nothing_is_written(tmp_path, model, bad):
    path = tmp_path / "riders.db"
    RiderStore(path).close()
    before = _sha(path)
    with RiderStore(path) as store, pytest.raises(ValueError) as err:
        store.record_trip(bad, "trip-1", _trip_counts(model), model)
    assert "\n" not in str(err.value) and len(str(err.value)) < 200
    assert _sha(path) == before
    assert rider_id_problem("scooter17:rider-0042@fleet.example") is None


def test_a_full_store_refuses_new_riders_but_updates_existing_ones(tmp_path, model, monkeypatch):
    monkeypatch.setattr(store_module, "MAX_ROWS", 2)
    with RiderStore(tmp_path / "riders.db") as store:
        store.record_trip("a", "t1", _trip_counts(model), model)
        store.record_trip("b", "t1", _trip_counts(model), model)
        with pytest.raises(RiderStoreError, match="full"):
            store.record_trip("c", "t1", _trip_counts(model), model)
        assert store.record_trip("a", "t2", _trip_counts(model), model)
        assert [r.trips for r in store.rows()] == [2, 1]


def test_newer_unknown_and_foreign_files_are_refused_with_one_line_and_left_unchanged(tmp_path, model):
    newer = tmp_path / "newer.db"
    RiderStore(newer).close()
    with sqlite3.connect(newer) as db:
        db.execute(f"PRAGMA user_version={store_module.SCHEMA_VERSION + 1}")
    foreign = tmp_path / "foreign.db"
    os.close(os.open(foreign, os.O_CREAT | os.O_WRONLY, 0o600))
    with sqlite3.connect(foreign) as db:
        db.execute("CREATE TABLE rider_counts (x)")
    garbage = tmp_path / "garbage.db"
    garbage.write_bytes(b"not a database at all" * 100)
    garbage.chmod(0o600)
    loose = tmp_path / "loose.db"
    RiderStore(loose).close()
    loose.chmod(0o644)
    cases = {
        newer: "newer than",
        foreign: "not a wbt_ros rider store",
        garbage: "not a rider store",
        loose: "mode 0644",
    }
    for path, reason in cases.items():
        before = _sha(path)
        with pytest.raises(RiderStoreError) as err:
            RiderStore(path)
        message = str(err.value)
        assert reason in message and str(path) in message and "\n" not in message
        assert _sha(path) == before
    with pytest.raises(RiderStoreError, match="no rider store"):
        RiderStore(tmp_path / "absent.db", readonly=True)
    assert not (tmp_path / "absent.db").exists()


def _survivors(path: Path) -> tuple[str, dict[str, int]]:
    with RiderStore(path, readonly=True) as store:
        rows = store.rows()
        for row in rows:  # a sound row is its trip count times the all-ones trip
            assert np.array_equal(row.counts, np.full(row.counts.shape, float(row.trips))), row.rider_id
        return store.integrity(), {r.rider_id: r.trips for r in rows}


@pytest.mark.slow
def test_kill_9_during_trip_end_writes_never_corrupts_and_loses_at_most_that_trip(tmp_path):
    path = tmp_path / "riders.db"
    rng = np.random.default_rng(0)
    acknowledged = 0
    kills = 40
    for _ in range(kills):
        child = subprocess.Popen(
            [sys.executable, str(HERE / "rider_store_writer.py"), str(path)],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        assert child.stdout is not None
        ready = child.stdout.readline()
        assert ready.startswith("ready"), ready + child.stderr.read()
        assert int(ready.split()[1]) >= acknowledged
        time.sleep(float(rng.uniform(0.0, 0.15)))
        child.send_signal(signal.SIGKILL)
        out, _ = child.communicate()
        lines = [line for line in out.splitlines() if line.startswith("committed")]
        if lines:
            acknowledged = int(lines[-1].split()[1])
        integrity, trips = _survivors(path)
        assert integrity == "ok"
        total = sum(trips.values())
        # every acknowledged trip is there; at most the one being written when killed is extra
        # (committed, not yet acknowledged) -- nothing half-written
        assert acknowledged <= total <= acknowledged + 1, (acknowledged, total)
        acknowledged = total
    assert acknowledged > kills  # the writers really were writing when killed
