#!/usr/bin/env python3
"""Events per second: the batched filter (``engine/batch.py``) beside ``BeliefTracker``, same run.

    .venv/bin/python benchmarks/bench_batch.py                 # --trips N --events K --json OUT

One "event" is one robot or scooter event (half the scooter events with a stated intention)
including, for scooter events, the expected utilities of the decision (objective tradeoff,
C = 0.1), exactly what ``filter_trips`` computes; the tracker does the same work per trip
(contributor, intention, ``recommend()``, action).  BLAS is held to one thread (target: >= 1e6
events/s on one core).  Before timing, the batched beliefs are checked against the tracker's on
the first trips (|difference| < 1e-12), so both really compute the same numbers.  The machine
is shared: figures are from one run, say so beside them.
"""

from __future__ import annotations

import argparse
import platform
import sys
import time

import numpy as np
from engine_setup import one_blas_thread, parse_args, shipped_model, write_json

from wbt_ros.engine import BeliefTracker, Contributor, RiderIntention, RobotAction, ScooterAction
from wbt_ros.engine import batch as BT

OBJECTIVE, YIELD_COST = "tradeoff", 0.1


def trips(rng, n, k):
    kind = np.where(rng.random((n, k)) < 0.5, BT.ROBOT, BT.SCOOTER)
    action = rng.integers(0, 2, size=(n, k))
    intention = np.where(rng.random((n, k)) < 0.5, rng.integers(0, 2, size=(n, k)), -1)
    return BT.TripEvents.build(kind, action, intention)


def tracker_trip(tr, ev, row):
    tr.reset()
    for k in range(ev.shape[1]):
        if ev.kind[row, k] == BT.ROBOT:
            tr.apply(Contributor("robot"))
            tr.apply(RobotAction(int(ev.action[row, k])))
        else:
            tr.apply(Contributor("scooter"))
            if ev.intention[row, k] >= 0:
                tr.apply(RiderIntention(int(ev.intention[row, k])))
            tr.recommend()
            tr.apply(ScooterAction(int(ev.action[row, k])))


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--trips", type=int, default=100_000)
    p.add_argument("--events", type=int, default=10, help="events per trip")
    p.add_argument("--tracker-trips", type=int, default=2000, help="trips timed through BeliefTracker")
    p.add_argument("--repeats", type=int, default=3, help="batched runs; the best is reported")
    args = parse_args(p)
    model, cm, rng = shipped_model()
    ev = trips(rng, args.trips, args.events)
    tr = BeliefTracker(model, OBJECTIVE, YIELD_COST)
    with one_blas_thread():
        check = BT.filter_trips(cm, ev.take(np.arange(50)), OBJECTIVE, YIELD_COST)
        for row in range(50):
            tracker_trip(tr, ev, row)
            assert np.abs(check.wt[row] - tr.belief.wt).max() < 1e-12
        best = float("inf")
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            BT.filter_trips(cm, ev, OBJECTIVE, YIELD_COST)
            best = min(best, time.perf_counter() - t0)
        n_tr = min(args.tracker_trips, args.trips)
        t0 = time.perf_counter()
        for row in range(n_tr):
            tracker_trip(tr, ev, row)
        t_tracker = time.perf_counter() - t0
    batch_rate = args.trips * args.events / best
    tracker_rate = n_tr * args.events / t_tracker
    res = {
        "trips": args.trips,
        "events_per_trip": args.events,
        "batched_seconds": round(best, 4),
        "batched_events_per_s": round(batch_rate),
        "tracker_trips": n_tr,
        "tracker_seconds": round(t_tracker, 4),
        "tracker_events_per_s": round(tracker_rate),
        "speedup": round(batch_rate / tracker_rate, 1),
        "blas_threads": 1,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "machine": platform.machine(),
    }
    print(
        f"batched filter_trips : {args.trips} trips x {args.events} events in {best:.3f} s "
        f"-> {batch_rate:,.0f} events/s (best of {args.repeats}, 1 BLAS thread)"
    )
    print(
        f"BeliefTracker        : {n_tr} trips x {args.events} events in {t_tracker:.3f} s "
        f"-> {tracker_rate:,.0f} events/s"
    )
    print(f"speed-up             : {batch_rate / tracker_rate:.0f}x   (target: batched >= 1,000,000 events/s)")
    write_json(args.json, res)
    return 0


if __name__ == "__main__":
    sys.exit(main())
