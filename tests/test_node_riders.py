"""Riders on a real node (rclpy, typed and std_msgs topics) with a real rider store file: a
rider's second trip runs on the posterior of the first trip's evidence, kill -9 around the
trip-end write loses at most that trip and never corrupts the store, and the rider_id
parameter names the rider of std_msgs inputs.  Expected numbers come from wbt_ros/riders and
the engine computed here, never from the node."""

from __future__ import annotations

import random
import signal
import time

import numpy as np
import pytest

pytest.importorskip("wbt_msgs.msg", reason="wbt_msgs is not built here (python3 bootstrap.py setup builds it)")

from lifecycle_msgs.msg import Transition  # noqa: E402

from node_launch import int_value, launch, model_files, ros  # noqa: E402,F401
from rider_node import MS, alice_rode_once, assert_counts_close, offline_counts, store_counts, trip_events  # noqa: E402
from ros_fixtures import WAIT_S, node_factory, node_test_params, probe_factory, unique_namespace, wait_until  # noqa: E402,F401
from test_node_lifecycle import managed  # noqa: E402,F401
from test_rider_trips import TRIP  # noqa: E402
from wbt_ros import contract  # noqa: E402
from wbt_ros.engine import BeliefTracker, CompiledModel  # noqa: E402
from wbt_ros.engine.events import RobotAction  # noqa: E402
from wbt_ros.riders import rider_model, smooth_trip  # noqa: E402
from wbt_ros.riders.session import TripRecorder  # noqa: E402
from wbt_ros.riders.store import RiderStore  # noqa: E402
from wbt_ros.timeline import StampedEvent  # noqa: E402


def test_a_riders_second_trip_runs_on_the_posterior_of_the_first(model_files, launch, tmp_path):
    path, model = model_files[0]
    db = tmp_path / "riders.db"
    probe = alice_rode_once(launch, model_files, db, "rd")
    try:
        probe.send(StampedEvent(probe.clock.now_ns, RobotAction(1), "t2", producer="p", rider_id="bob"))
        assert wait_until(lambda: probe.states[-1]["trip_id"] == "t2", WAIT_S)
        probe.clock.advance(0.2)  # bob's first event past the window: alice's t1 ends
        diag = probe.diagnostics_where(lambda d: int_value(d, "rider_trips_recorded") == 1)
        assert diag and diag["values"]["rider_write_failures"] == "0", (
            str(probe.diags[-1]["values"]) if probe.diags else None
        )
        population = CompiledModel.from_model(model)
        counts = store_counts(db, model)
        assert_counts_close(counts, offline_counts(population))
        probe.send(StampedEvent(probe.clock.now_ns, RobotAction(0), "t3", producer="p", rider_id="alice"))
        assert wait_until(lambda: probe.states[-1]["trip_id"] == "t3", WAIT_S)
        personal = BeliefTracker(CompiledModel.from_model(rider_model(model, counts, 1.0)))
        crowd = BeliefTracker(population)
        personal.robot_action(0)
        crowd.robot_action(0)
        got = np.asarray(probe.states[-1]["p_wellbeing"])
        np.testing.assert_allclose(got, personal.belief.w, rtol=0, atol=1e-12)
        assert np.abs(got - crowd.belief.w).max() > 1e-6  # the first trip's evidence moved it
        diag = probe.diagnostics_where(lambda d: d["values"]["model_fingerprint"] == personal.compiled.fingerprint)
        assert diag, "diagnostics name the rider's model while the trip runs on it"
    finally:
        probe.close()


def test_the_rider_id_parameter_names_the_rider_of_std_msgs_inputs(model_files, launch, tmp_path):
    params = node_test_params(model_files, rider_store=str(tmp_path / "riders.db"), rider_id="dora")
    node, probe = launch(unique_namespace("rp"), in_process=True, **params)
    try:
        probe.send(StampedEvent(time.time_ns(), RobotAction(1), producer="p"))  # names none: dora's
        assert wait_until(lambda: probe.states and probe.states[-1]["events_applied"] == 1, WAIT_S)
        assert node.tracking.state.timeline.fold.rider_id == "dora"
        probe.send(StampedEvent(time.time_ns(), RobotAction(1), producer="p", rider_id="eve"))
        diag = probe.diagnostics_where(lambda d: "names rider 'eve'" in d["values"]["last_rejection"])
        assert diag and int_value(diag, "interaction_events") == 1
    finally:
        probe.close()


def test_kill_9_around_the_trip_end_write_loses_at_most_that_trip_and_never_corrupts_the_store(
    model_files, launch, tmp_path
):
    path, model = model_files[0]
    db = tmp_path / "riders.db"
    rng = random.Random(7)
    expected = None  # alice's counts as the store should hold them
    recorded = 0
    clock = None  # the test's /clock, one for every round (made by the first launch)
    for round_ in range(5):
        ns = unique_namespace("rk")
        node, probe = launch(
            ns, sim=True, clock=clock, model_file=path, rider_store=db, reorder_window_s=0.1, diagnostics_period_s=0.1
        )
        clock = probe.clock
        try:
            for se in trip_events(f"a{round_}", "alice", clock.now_ns - 50 * MS):
                probe.send(se)
            assert wait_until(lambda p=probe: p.states and p.states[-1]["events_applied"] == 3, WAIT_S), node.log()
            probe.send(StampedEvent(clock.now_ns, RobotAction(1), f"b{round_}", producer="p", rider_id="bob"))
            bob = f"b{round_}"  # applied (held in the window) before the clock moves past it
            assert wait_until(lambda p=probe, b=bob: p.states[-1]["trip_id"] == b, WAIT_S), node.log()
            clock.advance(0.2)  # bob's event final: alice's trip ends and its write starts
            time.sleep(rng.uniform(0.0, 0.15))  # kill before, during or after the write
            node.kill9()
        finally:
            probe.close()
        trip_model = CompiledModel.from_model(rider_model(model, expected, 1.0))  # alice's model this trip
        this_trip = offline_counts(trip_model)
        got = store_counts(db, model)
        if got is not None and got.trips == recorded + 1:
            expected = this_trip if expected is None else expected.add(this_trip)
            recorded += 1
        if expected is None:
            assert got is None
        else:
            assert_counts_close(got, expected)
        node.stop(signal.SIGKILL)
    print(f"kill -9 rounds: {recorded} of 5 trip ends written before the kill")
    assert db.stat().st_mode & 0o777 == 0o600


def test_a_riders_consecutive_trip_runs_on_the_trip_just_ended(model_files, launch, tmp_path):
    path, model = model_files[0]
    db = tmp_path / "riders.db"
    probe = alice_rode_once(launch, model_files, db, "rc")
    try:
        probe.send(StampedEvent(probe.clock.now_ns, RobotAction(0), "t2", producer="p", rider_id="alice"))
        assert wait_until(lambda: probe.states[-1]["trip_id"] == "t2", WAIT_S)
        probe.clock.advance(0.2)  # t2's first event past the window: t1 ends
        personal = BeliefTracker(
            CompiledModel.from_model(rider_model(model, offline_counts(CompiledModel.from_model(model)), 1.0))
        )
        personal.robot_action(0)
        np.testing.assert_allclose(probe.states[-1]["p_wellbeing"], personal.belief.w, rtol=0, atol=1e-12)
        diag = probe.diagnostics_where(lambda d: int_value(d, "rider_trips_recorded") == 1)
        assert diag, "t1 is written once t2's first event is final"
    finally:
        probe.close()


def test_kill_9_mid_trip_on_a_riders_model_then_restart_continues_it_exactly(model_files, launch, tmp_path):
    path, model = model_files[0]
    db, state = tmp_path / "riders.db", tmp_path / "belief.json"
    population = CompiledModel.from_model(model)
    with RiderStore(db) as store:  # alice has ridden once already
        store.record_trip("alice", "t0", offline_counts(population), model)
    ns = unique_namespace("rr")
    # On the test's /clock (one clock across the restart, never stepping back): the events are
    # stamped on it and made final by moving it past the window, so an input the middleware
    # delivers late (a just-started node's subscription may match after the send) costs wall
    # time, never a refusal as older than the window.
    params = dict(model_file=path, rider_store=db, state_file=state, reorder_window_s=0.1, diagnostics_period_s=0.1)
    clocks = []

    def run(part, applied):
        node, probe = launch(ns, sim=True, clock=clocks[0] if clocks else None, **params)
        clocks.append(probe.clock)
        t = probe.clock.now_ns - 50 * MS  # before the clock: applied at once, none ahead
        for k, ev in enumerate(part):
            probe.send(StampedEvent(t + k * MS, ev, "t1", producer="p", rider_id="alice"))
        ok = wait_until(lambda: probe.states and probe.states[-1]["events_applied"] == applied, WAIT_S)
        return node, probe, ok

    first, probe1, ok = run(TRIP[:4], 1)
    try:
        assert ok, first.log()
        accepted = probe1.diagnostics_where(lambda d: int_value(d, "inputs_accepted") >= len(TRIP[:4]))
        assert accepted, first.log()
        clocks[0].advance(0.2)  # past the window: the first events are final
        # none held in the reorder window: in the checkpoint's base and trip record
        final = probe1.diagnostics_where(
            lambda d: int_value(d, "inputs_held") == 0 and int_value(d, "inputs_accepted") >= len(TRIP[:4])
        )
        assert final, first.log()
        first.kill9()
    finally:
        probe1.close()
    second, probe2, ok = run(TRIP[4:], 3)
    try:
        assert ok, second.log()
        assert "restored belief from" in second.log()
        personal = BeliefTracker(CompiledModel.from_model(rider_model(model, store_counts(db, model), 1.0)))
        crowd = BeliefTracker(population)
        for event in TRIP:
            personal.apply(event)
            crowd.apply(event)
        got = np.asarray(probe2.states[-1]["p_wellbeing"])
        np.testing.assert_allclose(got, personal.belief.w, rtol=0, atol=1e-12)
        assert np.abs(got - crowd.belief.w).max() > 1e-6  # on alice's model, not the population's
    finally:
        probe2.close()
        second.stop(signal.SIGINT)


def test_reset_ends_a_std_msgs_riders_trip_and_a_new_model_file_keeps_riders_on(
    model_files, node_factory, probe_factory, tmp_path
):
    """std_msgs inputs are the rider_id parameter's; ~/reset ends the trip (written at once);
    after a model_file change the rider layer serves the new model (its own rows)."""
    (path0, model0), (path1, model1) = model_files
    db = tmp_path / "riders.db"
    ns = unique_namespace("rs")
    probe = probe_factory(ns)
    node_factory(ns, **node_test_params(model_files, rider_store=str(db), rider_id="dora"))
    assert probe.connected()
    for model, path in ((model0, None), (model1, path1)):
        if path is not None:
            assert probe.set_parameters(model_file=str(path))[0].successful
        probe.send(contract.ROBOT_ACTION, "yield")
        probe.send(contract.ROBOT_ACTION, "unyield")
        assert probe.wait_diagnostics(lambda d: d["values"]["interaction_events"] == "2")
        assert probe.reset().success
        assert probe.wait_diagnostics(lambda d: d["values"].get("rider_trips_recorded") == "1")
        recorder = TripRecorder()
        for event in (RobotAction(1), RobotAction(0)):
            recorder.apply(event)
        want = smooth_trip(CompiledModel.from_model(model), recorder.trip()).counts
        with RiderStore(db, readonly=True) as store:
            assert_counts_close(store.counts("dora", model), want)


def test_the_managed_node_records_a_riders_trip_and_reopens_the_store_after_cleanup(managed, tmp_path):
    db = tmp_path / "riders.db"
    node, manager, probe, _ = managed(rider_store=db, rider_id="dora")
    for cycle in (1, 2):
        assert manager.transition(Transition.TRANSITION_CONFIGURE)
        assert manager.transition(Transition.TRANSITION_ACTIVATE)
        assert probe.connected()
        probe.send(contract.ROBOT_ACTION, "yield")
        assert probe.wait_diagnostics(lambda d: d["values"].get("interaction_events") == "1")
        assert probe.reset().success
        model = node.tracking.state.tracker.population.model
        counts = wait_until(lambda c=cycle, m=model: getattr(store_counts(db, m, "dora"), "trips", 0) == c, WAIT_S)
        assert counts, (cycle, store_counts(db, model, "dora"))
        assert manager.transition(Transition.TRANSITION_DEACTIVATE)
        assert manager.transition(Transition.TRANSITION_CLEANUP)  # the writer is stopped, the store closed
