"""What the rider tests on a real node share (tests/test_node_riders.py, test_node_rider_forget.py,
test_node_rider_store_busy.py, test_node_rider_journal.py): the trip they send, the counts it
should leave in a rider store (computed by wbt_ros/riders, never read from the node), and a node
on sim time on which alice has ridden once.  Needs rclpy and wbt_msgs (tests/node_launch.py)."""

from __future__ import annotations

import time

import numpy as np

from node_launch import int_value  # noqa: F401 (the rider tests' counter reader)
from ros_fixtures import WAIT_S, node_test_params, unique_namespace, wait_until
from test_rider_trips import TRIP
from wbt_ros.engine import CompiledModel
from wbt_ros.riders import smooth_trip
from wbt_ros.riders.session import TripRecorder
from wbt_ros.riders.store import RiderStore
from wbt_ros.timeline import StampedEvent

MS = 1_000_000
S = 1_000_000_000


def trip_events(trip_id: str, rider_id: str, t: int | None = None) -> list[StampedEvent]:
    """TRIP's events 1 ms apart from ``t`` (default: now, wall clock)."""
    t = time.time_ns() if t is None else t
    return [StampedEvent(t + k * MS, ev, trip_id, producer="p", rider_id=rider_id) for k, ev in enumerate(TRIP)]


def offline_counts(compiled: CompiledModel):
    """The trip's expected counts, smoothed under ``compiled`` (the model it ran on)."""
    recorder = TripRecorder()
    for event in TRIP:
        recorder.apply(event)
    return smooth_trip(compiled, recorder.trip()).counts


def store_counts(path, model, rider="alice"):
    """``rider``'s counts in the store file at ``path`` (None before it exists); checks integrity."""
    if not path.exists():
        return None
    with RiderStore(path, readonly=True) as store:
        assert store.integrity() == "ok"
        return store.counts(rider, model)


def assert_counts_close(got, want):
    assert got is not None and got.trips == want.trips
    for key, table in want.tables.items():
        np.testing.assert_allclose(got.tables[key], table, rtol=0, atol=1e-12)


def alice_rode_once(launch, model_files, db, prefix):
    """An in-process node on sim time with the rider store ``db``, and its probe (``probe.clock``
    its /clock, 1 s after alice's events: a trip ends once the next trip's first event is past the
    0.1 s window, so the test moves the clock for it); alice's trip t1 sent and applied.  The
    ``launch`` fixture closes the probe and the clock."""
    params = node_test_params(model_files, rider_store=str(db), reorder_window_s=0.1)
    _, probe = launch(unique_namespace(prefix), in_process=True, sim=True, **params)
    for se in trip_events("t1", "alice", probe.clock.now_ns - 50 * MS):
        probe.send(se)
    assert wait_until(lambda: probe.states and probe.states[-1]["events_applied"] == 3, WAIT_S)
    return probe


def trip_end_kept_then_kill_9(launch, model_files, tmp_path, prefix):
    """A ``wbt-node`` process with a state file and a rider store locked by another connection
    (``BEGIN EXCLUSIVE``): alice's trip t1 ends (bob's t2 starts) while the store is locked, so
    t1's end cannot be written and the journal keeps it; then kill -9 and the lock is released.
    Returns ``(namespace, params, the killed node's log)`` for the restart in the same namespace."""
    import sqlite3

    from wbt_ros.engine.events import RobotAction

    path, _ = model_files[0]
    db, state = tmp_path / "riders.db", tmp_path / "belief.json"
    RiderStore(db).close()
    other = sqlite3.connect(db, isolation_level=None)
    other.execute("BEGIN EXCLUSIVE")  # another process writing: every reader and writer waits
    ns = unique_namespace(prefix)
    params = dict(model_file=path, rider_store=db, state_file=state, reorder_window_s=0.1, diagnostics_period_s=0.1)
    try:
        first, probe = launch(ns, **params)
        for se in trip_events("t1", "alice"):
            probe.send(se)
        probe.send(StampedEvent(time.time_ns() + 10 * MS, RobotAction(1), "t2", producer="p", rider_id="bob"))
        diag = probe.diagnostics_where(lambda d: int_value(d, "rider_write_failures") >= 1, timeout=20.0)
        assert diag and int_value(diag, "rider_trips_recorded") == 0, first.log()
        first.kill9()
        probe.close()
        return ns, params, first.log()
    finally:
        other.rollback()
        other.close()
