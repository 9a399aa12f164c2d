"""What the node will call: the trip recorder beside the tracker, the trip's model at its
start and the trip-end write (ROS-free)."""

from __future__ import annotations

import numpy as np

from wbt_ros.engine import BeliefTracker, CompiledModel
from wbt_ros.engine.events import Contributor, DecisionTimeout, RiderIntention, RiderReport, RobotAction, ScooterAction
from wbt_ros.model import load_model
from wbt_ros.paths import DEFAULT_MODEL, SELECTED_MODEL
from wbt_ros.riders import smooth_trip
from wbt_ros.riders.session import RiderSession, TripRecorder

EVENTS = [
    RiderReport(wellbeing=6.0),
    RobotAction(1),
    RiderReport(trust=2.0),
    Contributor("scooter"),
    RiderIntention(0),
    RiderReport(wellbeing=3.0, trust=3.0),
    ScooterAction(1),
    Contributor("robot"),
    RobotAction(0),
    Contributor("scooter"),
    ScooterAction(0),
    RiderReport(wellbeing=5.0),
    Contributor("scooter"),
    RiderIntention(1),
    ScooterAction(1),
]


def test_the_recorded_trip_smooths_to_the_trackers_filtered_belief():
    for path in (DEFAULT_MODEL, SELECTED_MODEL):  # the paper's model and one whose intention reads ip[k]
        cm = CompiledModel.from_model(load_model(path))
        tracker, recorder = BeliefTracker(cm), TripRecorder()
        for event in EVENTS:
            tracker.apply(event)
            recorder.apply(event)
        trip = recorder.trip()
        assert len(trip.steps) == 5 and not recorder.truncated
        np.testing.assert_allclose(smooth_trip(cm, trip).posteriors[-1], tracker.belief.wt, atol=1e-12)


def test_a_timed_out_decision_ends_what_is_recorded():
    recorder = TripRecorder()
    for event in (RobotAction(1), Contributor("scooter"), DecisionTimeout(0), RobotAction(0)):
        recorder.apply(event)
    assert recorder.truncated and len(recorder.trip().steps) == 1


def test_a_riders_second_trip_runs_on_the_first_trips_evidence(tmp_path):
    population = load_model(DEFAULT_MODEL)
    session = RiderSession(tmp_path / "riders.db", population, 1.0)
    first = session.trip_model("rider-7")
    assert first is session.population_compiled  # no history: the population's own object
    recorder = TripRecorder()
    for event in EVENTS:
        recorder.apply(event)
    assert session.end_trip("rider-7", "trip-1", first, recorder.trip())
    assert not session.end_trip("rider-7", "trip-1", first, recorder.trip())  # the same trip again
    second = session.trip_model("rider-7")
    assert second.fingerprint != population.fingerprint()
    assert session.trip_model(None) is session.population_compiled
    assert session.trip_model("someone-else") is session.population_compiled
    # the second trip's counts belong to the population model too, and add up
    assert session.end_trip("rider-7", "trip-2", second, recorder.trip())
    assert session.store.counts("rider-7", population).trips == 2
    session.close()
