"""A busy rider store never stops the node (real rclpy, real SQLite; issue 28, item 4): a store
locked by another process at start-up starts the node on the population model with a warning,
and the trip end written while it is locked is retried until the lock is gone."""

from __future__ import annotations

import signal
import sqlite3
import time

import numpy as np
import pytest

pytest.importorskip("wbt_msgs.msg", reason="wbt_msgs is not built here (python3 bootstrap.py setup builds it)")

from node_launch import int_value, launch, model_files, ros  # noqa: E402,F401
from rider_node import offline_counts, store_counts, trip_end_kept_then_kill_9, trip_events  # noqa: E402
from ros_fixtures import WAIT_S, node_test_params, unique_namespace, wait_until  # noqa: E402,F401
from wbt_ros.engine import CompiledModel  # noqa: E402
from wbt_ros.engine.events import RobotAction  # noqa: E402
from wbt_ros.riders.store import RiderStore  # noqa: E402
from wbt_ros.timeline import StampedEvent  # noqa: E402


def test_a_store_locked_at_start_up_starts_the_node_and_the_trip_end_is_written_once_free(
    model_files, launch, tmp_path
):
    path, model = model_files[0]
    db = tmp_path / "riders.db"
    RiderStore(db).close()
    other = sqlite3.connect(db, isolation_level=None)
    other.execute("BEGIN EXCLUSIVE")  # another process writing: every reader and writer waits
    params = node_test_params(model_files, rider_store=str(db), reorder_window_s=0.1)
    try:
        node, probe = launch(unique_namespace("rb"), in_process=True, **params)
        riders = node.tracking.state.riders
        assert riders.unavailable and "locked" in riders.unavailable  # started all the same
        diag = probe.diagnostics_where(lambda d: d["level"] == "WARN")
        assert diag and diag["message"].startswith("rider store unavailable") and "locked" in diag["message"]
        for se in trip_events("t1", "alice"):
            probe.send(se)
        assert wait_until(lambda: probe.states and probe.states[-1]["events_applied"] == 3, WAIT_S)
        probe.send(StampedEvent(time.time_ns(), RobotAction(1), "t2", producer="p", rider_id="bob"))  # t1 ends
        diag = probe.diagnostics_where(lambda d: int_value(d, "rider_write_failures") >= 1, timeout=20.0)
        assert diag and "kept until written" in diag["values"]["rider_last_error"]
        assert int_value(diag, "rider_trips_recorded") == 0 and diag["level"] == "WARN"
        other.rollback()
        other.close()
        other = None
        diag = probe.diagnostics_where(lambda d: int_value(d, "rider_trips_recorded") == 1, timeout=30.0)
        assert diag, str(probe.diags[-1]["values"]) if probe.diags else None
        diag = probe.diagnostics_where(lambda d: d["level"] == "OK", timeout=15.0)  # reopened by itself
        assert diag and not riders.unavailable
        # the trip ran on the population model (the store could not be read) and is counted so
        counts = store_counts(db, model)
        want = offline_counts(CompiledModel.from_model(model))
        assert counts is not None and counts.trips == 1
        for key, table in want.tables.items():
            np.testing.assert_allclose(counts.tables[key], table, rtol=0, atol=1e-12)
    finally:
        if other is not None:
            other.rollback()
            other.close()


def test_a_trip_end_still_unwritten_at_a_kill_9_is_written_after_the_restart(model_files, tmp_path, launch):
    path, model = model_files[0]
    db = tmp_path / "riders.db"
    ns, params, log = trip_end_kept_then_kill_9(launch, model_files, tmp_path, "rk")
    assert "rider store: " in log and "kept until written" in log  # logged, not only counted
    with RiderStore(db, readonly=True) as store:
        assert store.last_trip_id("alice", model) is None  # never written by the first run
    second, probe = launch(ns, **params)
    try:
        diag = probe.diagnostics_where(lambda d: int_value(d, "rider_trips_recorded") == 1, timeout=20.0)
        assert diag, second.log()
        with RiderStore(db, readonly=True) as store:
            assert store.last_trip_id("alice", model) == "t1"
    finally:
        probe.close()
        second.stop(signal.SIGINT)
