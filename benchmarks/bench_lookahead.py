#!/usr/bin/env python3
"""Latency of one recommendation by planning horizon H (what the node calls per output).

    .venv/bin/python benchmarks/bench_lookahead.py             # --horizons 1,2,3,4 --n 2000 --json OUT

Times ``BeliefTracker.recommend()`` on the shipped model (objective tradeoff, C = 0.1) from
beliefs reached by random event sequences, for each horizon and both models of later
intentions (marginalised / stated), with the contributor of later events random (P = 0.5)
and the study's alternation as a known schedule.  Also the batched form used by
``wbt simulate`` (recommendations per second for 4096 beliefs at once).  Target: <= 1 ms
per recommendation at H = 3.  One run on a shared machine: say so beside the figures.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np
from engine_setup import one_blas_thread, parse_args, shipped_model, write_json

from wbt_ros.engine import BeliefTracker, Contributor, RobotAction, ScooterAction
from wbt_ros.engine.lookahead import Planning, lookahead_utilities


def beliefs(model, rng, n):
    tr = BeliefTracker(model)
    out = []
    for _ in range(n):
        if rng.random() < 0.3:
            tr.reset()
        tr.apply(Contributor("robot"))
        tr.apply(RobotAction(int(rng.integers(2))))
        tr.apply(Contributor("scooter"))
        out.append(tr.belief)
        tr.apply(ScooterAction(int(rng.integers(2))))
    return out


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--horizons", default="1,2,3,4")
    p.add_argument("--n", type=int, default=2000, help="recommendations timed per setting")
    args = parse_args(p)
    model, cm, rng = shipped_model()
    bs = beliefs(model, rng, args.n)
    rows = []
    print(f"{'H':>2}  {'contributors':<22} {'later intentions':<16} {'median':>9} {'p99':>9}   batched (4096)")
    with one_blas_thread():
        for h in (int(x) for x in args.horizons.split(",")):
            for who, kw in (
                ("random P(scooter)=0.5", {"p_scooter": 0.5}),
                ("schedule robot,scooter", {"schedule": ("robot", "scooter")}),
            ):
                for intentions in ("marginalised", "stated"):
                    if h == 1 and (intentions == "stated" or "schedule" in who):
                        continue  # identical to the myopic rule
                    plan = Planning(h, intentions=intentions, **kw)
                    tr = BeliefTracker(model, "tradeoff", 0.1, planning=plan)
                    tr.apply(Contributor("scooter"))
                    times = np.empty(len(bs))
                    for n, b in enumerate(bs):
                        tr.belief = b
                        t0 = time.perf_counter()
                        tr.recommend()
                        times[n] = time.perf_counter() - t0
                    wt = np.stack([b.wt for b in bs[:4096]] * (4096 // len(bs[:4096]) + 1))[:4096]
                    wo = np.stack([b.wo for b in bs[:4096]] * (4096 // len(bs[:4096]) + 1))[:4096]
                    t0 = time.perf_counter()
                    lookahead_utilities(cm, wt, wo, "tradeoff", 0.1, None, plan)
                    rate = 4096 / (time.perf_counter() - t0)
                    med, p99 = np.median(times) * 1e3, np.percentile(times, 99) * 1e3
                    rows.append(
                        {
                            "horizon": h,
                            "contributors": who,
                            "intentions": intentions,
                            "median_ms": round(med, 4),
                            "p99_ms": round(p99, 4),
                            "batched_per_s": round(rate),
                        }
                    )
                    print(f"{h:>2}  {who:<22} {intentions:<16} {med:7.3f} ms {p99:7.3f} ms   {rate:10,.0f}/s")
    print("target: <= 1 ms per recommendation at H = 3 (BLAS held to 1 thread)")
    write_json(args.json, rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
