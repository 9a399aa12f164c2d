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

Median and 90th percentile over ``--repeats`` runs (wall clock, one process); the machine is
shared, so the load average is printed before and after.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np
from engine_setup import shipped_model  # puts the repository on sys.path

from wbt_ros.engine import CompiledModel
from wbt_ros.riders import ROBOT, SCOOTER, Trip, TripStep, report_likelihood, rider_model, smooth_trip, zero_counts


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
    print(f"load average {load_before:.2f} before, {os.getloadavg()[0]:.2f} after")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
