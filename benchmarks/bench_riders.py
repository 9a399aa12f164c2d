#!/usr/bin/env python3
"""Per-rider personalisation: the trip-end update and the rider-model compile at trip start.

    .venv/bin/python benchmarks/bench_riders.py [--repeats 200] [--events 10,100]

* **trip-end update**: ``smooth_trip`` (exact forward-backward over the trip's 36 joint
  states, expected counts of every rider CPD) for trips of ``--events`` events (alternating
  robot/scooter, half the intentions stated, a self-report after every third event), plus
  adding the counts to the rider's sum (``RiderCounts.add``);
* **rider-model compile**: ``rider_model`` (population pseudo-counts + the rider's counts)
  and ``CompiledModel.from_model`` (the matrices the engine uses): what stands between a
  trip's first event and its first recommendation when a rider store is on;
* for scale, ``CompiledModel.from_model`` of the population model alone (what the node does
  today at start-up).

In the node's context (``wbt_ros/node/rider_path.py``'s ``RiderLink`` on a ``Timeline``, a rider
store file in a temporary directory, the rider with 20 trips in it):

* **trip start**: ``Timeline.insert`` of a trip's first event for the rider -- the store read
  (the counts cache emptied first), the posterior, the compile and the event itself -- against
  the same insert for a rider with no history (the population's model);
* **trip end on the writer thread**: the SQLite transaction (``synchronous=FULL``: fsynced), as
  ``TripWriter`` times it (the smoothing is the trip-end update above, on the executor);
* **checkpoint**: ``json.dumps(timeline.state_dict())`` mid-trip on the rider's model (the fold
  carries what the model was built from) against a trip on the population model, and its size.

Median and 90th percentile over ``--repeats`` runs (wall clock, one process); the machine is
shared, so the load average is printed before and after.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
import time
from pathlib import Path

import numpy as np
from engine_setup import shipped_model  # puts the repository on sys.path

from wbt_ros.engine import BeliefTracker, CompiledModel
from wbt_ros.engine.events import RobotAction
from wbt_ros.node.rider_path import RiderLink
from wbt_ros.riders import ROBOT, SCOOTER, Trip, TripStep, report_likelihood, rider_model, smooth_trip, zero_counts
from wbt_ros.riders.store import RiderStore
from wbt_ros.riders.trip_writer import EndedTrip
from wbt_ros.timeline import StampedEvent, Timeline


def make_trip(rng: np.random.Generator, events: int) -> Trip:
    steps = []
    for k in range(events):
        after = report_likelihood(float(rng.uniform(1, 7)), float(rng.uniform(1, 7))) if k % 3 == 2 else None
        if k % 2 == 0:
            steps.append(TripStep(ROBOT, int(rng.integers(2)), after=after))
        else:
            intention = int(rng.integers(2)) if rng.random() < 0.5 else None
            steps.append(TripStep(SCOOTER, int(rng.integers(2)), intention, after=after))
    return Trip(tuple(steps))


def timed(fn, repeats: int) -> tuple[float, float]:
    """(median, 90th percentile) in milliseconds."""
    fn()  # warm-up
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    ms = np.asarray(times) * 1e3
    return float(np.median(ms)), float(np.percentile(ms, 90))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=200)
    parser.add_argument("--events", default="10,100", help="comma-separated trip lengths")
    args = parser.parse_args()
    load_before = os.getloadavg()[0]
    model, cm, rng = shipped_model(0)
    history = zero_counts(model)
    for _ in range(20):  # a rider with 20 trips of history
        history = history.add(smooth_trip(cm, make_trip(rng, 10)).counts)
    print(
        f"model: params/default_model.yaml; {platform.python_implementation()} {platform.python_version()}, "
        f"{os.cpu_count()} CPUs"
    )
    for events in (int(e) for e in args.events.split(",")):
        trip = make_trip(rng, events)
        med, p90 = timed(lambda trip=trip: history.add(smooth_trip(cm, trip).counts), args.repeats)
        print(f"trip-end update, {events:4d} events: median {med:7.3f} ms, p90 {p90:7.3f} ms")
    med, p90 = timed(lambda: CompiledModel.from_model(rider_model(model, history, 10.0)), args.repeats)
    print(f"rider-model compile (20 trips of history): median {med:7.3f} ms, p90 {p90:7.3f} ms")
    med, p90 = timed(lambda: CompiledModel.from_model(model), args.repeats)
    print(f"population compile alone (for scale):      median {med:7.3f} ms, p90 {p90:7.3f} ms")
    node_context(cm, history, rng, args.repeats)
    print(f"load average {load_before:.2f} before, {os.getloadavg()[0]:.2f} after")
    return 0


def node_context(cm: CompiledModel, history, rng: np.random.Generator, repeats: int) -> None:
    """The same work where the node does it: trip start in the timeline, trip end on the writer."""
    with tempfile.TemporaryDirectory() as tmp:
        db = Path(tmp) / "riders.db"
        with RiderStore(db) as store:
            for rider in ("alice", "alma"):  # two riders with 20 trips of history each
                store.record_trip(rider, "h", history, cm.model)
        tl = Timeline(BeliefTracker(cm), 0.25)
        link = RiderLink(
            {"rider_id": "", "rider_store": str(db), "rider_strength": 1.0}, cm, tl.tracker.report_likelihood
        )
        link.attach(tl)
        # trip starts only: what the calls commit is not handed to the link, so no trip ends (writes)
        stamp = [10**9]

        def start(rider: str) -> None:
            stamp[0] += 10**9
            link.models.cache._counts.clear()  # a rider's first trip since start-up: the store is read
            tl.insert(StampedEvent(stamp[0], RobotAction(1), f"t{stamp[0]}", producer="p", rider_id=rider), stamp[0])

        turn = [0]

        def riders(with_history: bool) -> str:  # alternating / fresh: no trip directly follows the same rider's
            turn[0] += 1
            return ("alice", "alma")[turn[0] % 2] if with_history else f"new{turn[0]}"

        for history_, label in ((True, "rider with history "), (False, "rider without history")):
            med, p90 = timed(lambda h=history_: start(riders(h)), repeats)
            print(f"node trip start, {label}: median {med:7.3f} ms, p90 {p90:7.3f} ms (insert of its first event)")
        times = []  # a trip directly after the same rider's 10-event trip (still in the window): its counts too
        for _ in range(repeats):
            start("alice")
            for k in range(10):
                tl.insert(StampedEvent(stamp[0] + k + 1, RobotAction(k % 2), producer="p"), stamp[0] + k + 1)
            began = time.perf_counter()
            start("alice")
            times.append((time.perf_counter() - began) * 1e3)
        print(
            f"node trip start, directly after the same rider's 10-event trip: median {np.median(times):7.3f} ms, "
            f"p90 {np.percentile(times, 90):7.3f} ms (its counts smoothed in)"
        )
        for rider, label in (("alice", "rider's model"), ("nobody", "population model")):
            start(rider)
            for k in range(4):
                tl.insert(StampedEvent(stamp[0] + k + 1, RobotAction(k % 2), producer="p"), stamp[0] + k + 1)
            tl.advance(stamp[0] + 5 * 10**8)  # the trip so far is final: the checkpoint's base state
            med, p90 = timed(lambda: json.dumps(tl.state_dict()), repeats)
            size = len(json.dumps(tl.state_dict()))
            print(f"checkpoint mid-trip on the {label}: median {med:7.3f} ms, p90 {p90:7.3f} ms, {size} bytes")
        for events in (10, 100):
            times = []
            for k in range(max(repeats // 10, 5)):
                counts = smooth_trip(cm, make_trip(rng, events)).counts  # on the executor (the rows above)
                link.writer.submit(EndedTrip("alice", f"e{events}-{k}", counts))
                link.writer.drain(30.0)
                times.append(link.writer.last_update_s * 1e3)
            med, p90 = float(np.median(times)), float(np.percentile(times, 90))
            print(
                f"node trip end on the writer thread, {events:3d} events: median {med:7.3f} ms, p90 {p90:7.3f} ms "
                f"(the fsynced SQLite transaction, {len(times)} trips)"
            )
        assert link.writer.failed == 0, link.writer.last_error
        link.close()


if __name__ == "__main__":
    raise SystemExit(main())
