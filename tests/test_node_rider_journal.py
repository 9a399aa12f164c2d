"""A rider's consecutive trips over a kill -9 with the snapshot + journal, on a real node (rclpy,
a process, a state file and a rider store file): killed after trip 2's start and after trip 1's
store write, the restarted node replays trip 2's start from the journal and must run trip 2 on
the model of the first run (the rider store it reads at the restart already holds trip 1: it
must not count it twice), and must not write trip 1 again.  Expected numbers come from
wbt_ros/riders and the engine computed here, never from the node.  The ROS-free version, every
kill point and the snapshot cases: tests/test_rider_journal.py."""

from __future__ import annotations

import signal
import time

import numpy as np
import pytest

pytest.importorskip("wbt_msgs.msg", reason="wbt_msgs is not built here (python3 bootstrap.py setup builds it)")

from ros_fixtures import (  # noqa: E402,F401
    WAIT_S,
    model_files,
    node_test_params,
    probe_factory,
    process_factory,
    ros,
    unique_namespace,
    wait_until,
)
from test_node_riders import offline_counts, store_counts  # noqa: E402
from test_node_typed import TypedProbe, int_value  # noqa: E402
from test_rider_trips import TRIP  # noqa: E402
from wbt_ros.engine import BeliefTracker, CompiledModel  # noqa: E402
from wbt_ros.riders import rider_model  # noqa: E402
from wbt_ros.riders.store import RiderStore  # noqa: E402
from wbt_ros.timeline import StampedEvent  # noqa: E402

#: Wide enough that an event sent on a loaded machine is never too late (every event must count).
WINDOW_S = 0.5


def test_kill_9_after_trip_2_started_and_trip_1_was_written_restarts_on_the_same_model(
    model_files, process_factory, ros, tmp_path
):
    path, model = model_files[0]
    db, state = tmp_path / "riders.db", tmp_path / "belief.json"
    population = CompiledModel.from_model(model)
    ns = unique_namespace("rj")
    params = dict(
        model_file=path, rider_store=db, state_file=state, reorder_window_s=WINDOW_S, diagnostics_period_s=0.1
    )

    first = process_factory(ns, **params)
    probe = TypedProbe(ros, ns)
    try:
        assert probe.connected(), first.log()
        for ev in TRIP:  # stamped as sent
            probe.send(StampedEvent(time.time_ns(), ev, "t1", producer="p", rider_id="alice"))
        time.sleep(WINDOW_S + 0.3)  # t1 final
        probe.send(StampedEvent(time.time_ns(), TRIP[0], "t2", producer="p", rider_id="alice"))
        assert wait_until(lambda: probe.states and probe.states[-1]["trip_id"] == "t2", WAIT_S), first.log()
        diag = probe.diagnostics_where(lambda d: int_value(d, "rider_trips_recorded") == 1)
        assert diag, "t1 is written once t2's first event is final"
        time.sleep(0.3)  # the journal of that wake-up is committed (its outputs were published)
        first.kill9()
    finally:
        probe.close()
    with RiderStore(db, readonly=True) as store:
        assert [(r.rider_id, r.trips, r.last_trip_id) for r in store.rows()] == [("alice", 1, "t1")]

    second = process_factory(ns, **params)
    probe2 = TypedProbe(ros, ns)
    try:
        assert probe2.connected(), second.log()
        assert "restored belief from" in second.log()
        for ev in TRIP[1:]:
            probe2.send(StampedEvent(time.time_ns(), ev, "t2", producer="p", rider_id="alice"))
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
        time.sleep(0.3)
        counts = store_counts(db, model)
        assert counts is not None and counts.trips == 1  # t1 not written again by the replay
    finally:
        probe2.close()
        second.stop(signal.SIGINT)
