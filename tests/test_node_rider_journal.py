"""A rider's consecutive trips over a kill -9 with the snapshot + journal, on a real node (rclpy,
a process, a state file and a rider store file): killed after trip 2's start and after trip 1's
store write, the restarted node replays trip 2's start from the journal and must run trip 2 on
the model of the first run (the rider store it reads at the restart already holds trip 1: it
must not count it twice), and must not write trip 1 again.  Expected numbers come from
wbt_ros/riders and the engine computed here, never from the node.  The ROS-free version, every
kill point and the snapshot cases: tests/test_rider_journal.py.

On the test's /clock (both runs, one clock that never steps back): the events are stamped on it
and made final by moving it past the window, so no reorder window runs on a loaded machine's
wall time."""

from __future__ import annotations

import signal

import numpy as np
import pytest

pytest.importorskip("wbt_msgs.msg", reason="wbt_msgs is not built here (python3 bootstrap.py setup builds it)")

from node_launch import int_value, launch, model_files, ros  # noqa: E402,F401
from rider_node import MS, offline_counts, store_counts  # noqa: E402
from ros_fixtures import WAIT_S, unique_namespace, wait_until  # noqa: E402,F401
from test_rider_trips import TRIP  # noqa: E402
from wbt_ros.engine import BeliefTracker, CompiledModel  # noqa: E402
from wbt_ros.riders import rider_model  # noqa: E402
from wbt_ros.riders.store import RiderStore  # noqa: E402
from wbt_ros.timeline import StampedEvent  # noqa: E402

#: The reorder window on the sim clock (s): the test moves the clock past it to make events final.
WINDOW_S = 0.5


def _stamped(probe, events, trip_id):
    """``events`` stamped 1 ms apart ending before the probe's /clock (applied at once: none ahead)."""
    t = probe.clock.now_ns - 50 * MS
    return [StampedEvent(t + k * MS, ev, trip_id, producer="p", rider_id="alice") for k, ev in enumerate(events)]


def test_kill_9_after_trip_2_started_and_trip_1_was_written_restarts_on_the_same_model(model_files, tmp_path, launch):
    path, model = model_files[0]
    db, state = tmp_path / "riders.db", tmp_path / "belief.json"
    population = CompiledModel.from_model(model)
    ns = unique_namespace("rj")
    params = dict(
        model_file=path, rider_store=db, state_file=state, reorder_window_s=WINDOW_S, diagnostics_period_s=0.1
    )

    first, probe = launch(ns, sim=True, **params)
    clock = probe.clock  # the second run's too
    try:
        for se in _stamped(probe, TRIP, "t1"):
            probe.send(se)
        assert wait_until(lambda: probe.states and probe.states[-1]["events_applied"] == 3, WAIT_S), first.log()
        clock.advance(WINDOW_S + 0.1)
        t1_final = probe.diagnostics_where(  # t1's events are final: none held in the reorder window
            lambda d: int_value(d, "inputs_held") == 0 and int_value(d, "inputs_accepted") >= len(TRIP)
        )
        assert t1_final, first.log()
        probe.send(StampedEvent(clock.now_ns, TRIP[0], "t2", producer="p", rider_id="alice"))
        assert wait_until(lambda: probe.states and probe.states[-1]["trip_id"] == "t2", WAIT_S), first.log()
        clock.advance(WINDOW_S + 0.1)  # t2's first event final: t1 ends
        diag = probe.diagnostics_where(lambda d: int_value(d, "rider_trips_recorded") == 1)
        assert diag, "t1 is written once t2's first event is final"
        # no wait: the journal of t2's wake-up is committed, since the node publishes a wake-up's
        # outputs only once its records are durable (wbt_ros/node/belief_store.py), and t2's state arrived
        first.kill9()
    finally:
        probe.close()
    with RiderStore(db, readonly=True) as store:
        assert [(r.rider_id, r.trips, r.last_trip_id) for r in store.rows()] == [("alice", 1, "t1")]

    second, probe2 = launch(ns, sim=True, clock=clock, **params)
    try:
        assert "restored belief from" in second.log()
        for se in _stamped(probe2, TRIP[1:], "t2"):  # after t2's first event, within the window
            probe2.send(se)
        # t2 on alice's model from t1's evidence counted once (the first run's), not store + t1 again
        personal = BeliefTracker(CompiledModel.from_model(rider_model(model, offline_counts(population), 1.0)))
        twice = BeliefTracker(
            CompiledModel.from_model(
                rider_model(model, offline_counts(population).add(offline_counts(population)), 1.0)
            )
        )
        for event in TRIP:
            personal.apply(event)
            twice.apply(event)
        assert np.abs(personal.belief.w - twice.belief.w).max() > 1e-6  # the test can tell them apart
        done = wait_until(
            lambda: (
                probe2.states and np.abs(np.asarray(probe2.states[-1]["p_wellbeing"]) - personal.belief.w).max() < 1e-12
            ),
            WAIT_S,
        )
        got = np.asarray(probe2.states[-1]["p_wellbeing"]) if probe2.states else None
        assert done, f"restarted belief {got} != {personal.belief.w} (twice: {twice.belief.w})\n{second.log()}"
        # the restarted node says it wrote no trip (a status after the belief above): t1 not written again
        seen = len(probe2.diags)
        quiet = wait_until(lambda: any(int_value(d, "rider_trips_recorded") == 0 for d in probe2.diags[seen:]), WAIT_S)
        assert quiet, second.log()
        counts = store_counts(db, model)
        assert counts is not None and counts.trips == 1  # t1 not written again by the replay
    finally:
        probe2.close()
        second.stop(signal.SIGINT)
