"""`wbt riders forget` reaches a running node (real rclpy, a real rider store file; issue 28
item 5): the trip in progress when its rider is forgotten is never written, the rider's next
trip runs on the population model, and only what came after the forget is stored.  Expected
numbers come from wbt_ros/riders and the engine computed here, never from the node."""

from __future__ import annotations

import signal
import time

import numpy as np
import pytest

pytest.importorskip("wbt_msgs.msg", reason="wbt_msgs is not built here (python3 bootstrap.py setup builds it)")

from node_launch import TypedProbe, int_value, launch, model_files, ros  # noqa: E402,F401
from rider_node import alice_rode_once, assert_counts_close, store_counts, trip_end_kept_then_kill_9  # noqa: E402
from ros_fixtures import WAIT_S, unique_namespace, wait_until  # noqa: E402,F401
from wbt_ros.engine import BeliefTracker, CompiledModel  # noqa: E402
from wbt_ros.engine.events import RobotAction  # noqa: E402
from wbt_ros.riders import rider_model, smooth_trip  # noqa: E402
from wbt_ros.riders.session import TripRecorder  # noqa: E402
from wbt_ros.riders.store import RiderStore  # noqa: E402
from wbt_ros.timeline import StampedEvent  # noqa: E402


def _event(trip_id: str, rider_id: str, action: int) -> StampedEvent:
    return StampedEvent(time.time_ns(), RobotAction(action), trip_id, producer="p", rider_id=rider_id)


def _send_on_sim_time(probe: TypedProbe, trip_id: str, rider_id: str, action: int) -> None:
    """Send one robot action stamped at the probe's /clock, wait until it is applied, then move the
    clock past the 0.1 s window so that the previous trip ends (``alice_rode_once``'s node)."""
    probe.send(StampedEvent(probe.clock.now_ns, RobotAction(action), trip_id, producer="p", rider_id=rider_id))
    assert wait_until(lambda: probe.states and probe.states[-1]["trip_id"] == trip_id, WAIT_S)
    probe.clock.advance(0.2)


def _w_after_robot_action_0(compiled: CompiledModel) -> np.ndarray:
    tracker = BeliefTracker(compiled)
    tracker.robot_action(0)
    return tracker.belief.w


def test_a_forget_drops_the_trip_in_progress_and_the_next_trip_runs_on_the_population_model(
    model_files, launch, tmp_path
):
    path, model = model_files[0]
    db = tmp_path / "riders.db"
    population = CompiledModel.from_model(model)
    probe = alice_rode_once(launch, model_files, db, "rf")  # alice's trip t1
    try:
        _send_on_sim_time(probe, "b2", "bob", 1)  # t1 ends: written
        assert probe.diagnostics_where(lambda d: int_value(d, "rider_trips_recorded") == 1)
        first = store_counts(db, model)
        assert first is not None and first.trips == 1
        _send_on_sim_time(probe, "t3", "alice", 0)  # alice's next trip, on her model
        personal = _w_after_robot_action_0(CompiledModel.from_model(rider_model(model, first, 1.0)))
        np.testing.assert_allclose(probe.states[-1]["p_wellbeing"], personal, rtol=0, atol=1e-12)

        with RiderStore(db) as store:  # what `wbt riders forget alice` does, from another connection
            assert store.forget("alice") == 1

        _send_on_sim_time(probe, "b4", "bob", 1)  # t3 ends: it started before the forget, never written
        diag = probe.diagnostics_where(lambda d: int_value(d, "rider_trips_forgotten") == 1)
        assert diag, str(probe.diags[-1]["values"]) if probe.diags else None
        _send_on_sim_time(probe, "t5", "alice", 0)  # the next trip: the population model
        crowd = _w_after_robot_action_0(population)
        np.testing.assert_allclose(probe.states[-1]["p_wellbeing"], crowd, rtol=0, atol=1e-12)
        assert np.abs(crowd - personal).max() > 1e-6  # the forgotten trip had moved it

        _send_on_sim_time(probe, "b6", "bob", 1)  # t5 ends: alice's new history is t5 alone
        assert wait_until(lambda: store_counts(db, model) is not None, WAIT_S)
        recorder = TripRecorder()
        recorder.apply(RobotAction(0))
        assert_counts_close(store_counts(db, model), smooth_trip(population, recorder.trip()).counts)
        diag = probe.diagnostics_where(lambda d: int_value(d, "rider_trips_recorded") >= 3)  # bob's b2, b4; t5
        assert diag and int_value(diag, "rider_trips_forgotten") == 1
        assert diag["values"]["rider_write_failures"] == "0"
    finally:
        probe.close()


def test_a_trip_end_kept_in_the_journal_is_not_written_after_its_rider_is_forgotten(model_files, tmp_path, launch):
    db = tmp_path / "riders.db"
    ns, params, _ = trip_end_kept_then_kill_9(launch, model_files, tmp_path, "rj")  # t1's end in the journal
    with RiderStore(db) as store:  # forgotten while no node runs
        assert store.forget("alice") == 0
    second, probe = launch(ns, **params)
    try:
        diag = probe.diagnostics_where(lambda d: int_value(d, "rider_trips_forgotten") == 1, timeout=20.0)
        assert diag and int_value(diag, "rider_trips_recorded") == 0, second.log()
        probe.send(_event("b3", "bob", 1))  # later trips are written as ever: bob's t2 ends
        diag = probe.diagnostics_where(lambda d: int_value(d, "rider_trips_recorded") == 1, timeout=20.0)
        assert diag, second.log()
        with RiderStore(db, readonly=True) as store:
            assert [r.rider_id for r in store.rows()] == ["bob"]
    finally:
        probe.close()
        second.stop(signal.SIGINT)
