#!/usr/bin/env python3
"""Engine cost per event of a reordered stream: ``Timeline.insert`` one by one against
``Timeline.insert_batch`` in wake-up batches, same run.

    .venv/bin/python benchmarks/bench_timeline_batch.py     # --seconds 10 --rounds 3 --json OUT

The scene is ``bench_node.py --scene multi-producer``'s without ROS: full interaction cycles
(contributor robot, other's action, contributor scooter, intention, scooter action) at 1,000
events/s from three producers (planner, perception, HMI roles), each message arriving 0-50 ms
after its stamp (uniform), the receive clock = its arrival; reorder window 0.25 s, the shipped
model, BLAS held to one thread.  ``loop`` inserts each event alone; ``batch N`` inserts N
consecutive arrivals with one ``insert_batch`` (each with its own arrival clock, so both end in
the same state: checked, bit for bit, and printed).  Figures: µs of CPU per event over the
whole stream (the mean), and the median and p99 over calls of (call time / events in it);
the entries each way applied (re-applications included) per event; the loop's total time
over each batch size's (the speedup).  The modes run in turn, ``--rounds`` times, in a
rotating order, so load drifts hit them alike; the figures are the median round.  Then a
restart's replay of the stream's journal (``durable/timeline_log.py``, once): one ``insert``
record per input (what a node journalling each input writes) against
``insert_batch_records`` of wake-ups of 20, both from parsed records.  The machine is shared:
the load average is printed beside the figures, before and after.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time

import numpy as np
from engine_setup import one_blas_thread, shipped_model, write_json  # puts the repository on sys.path

from wbt_ros.durable import Recovered
from wbt_ros.durable.timeline_log import insert_batch_records, insert_record, restore
from wbt_ros.engine import BeliefTracker
from wbt_ros.engine.events import Contributor, RiderIntention, RobotAction, ScooterAction
from wbt_ros.engine.tracker import EventRejected
from wbt_ros.timeline import StampedEvent, Timeline

S = 1_000_000_000
T0 = 1_735_689_600 * S
BATCH_SIZES = (1, 5, 20, 100)


def reordered_stream(rate: float, seconds: float, jitter_ms: float, seed: int) -> list[tuple[StampedEvent, int]]:
    """(event, arrival ns) in arrival order: full cycles at ``rate``/s, each 0-``jitter_ms`` late."""
    rng = np.random.default_rng(seed)
    spacing = int(S / rate)
    out = []
    for k in range(int(rate * seconds)):
        cycle = k % 5
        a = int(rng.integers(2))
        event = [Contributor("robot"), RobotAction(a), Contributor("scooter"), RiderIntention(a), ScooterAction(a)][
            cycle
        ]
        producer = ["planner", "perception", "planner", "hmi", "planner"][cycle]
        stamp = T0 + k * spacing
        se = StampedEvent(stamp, event, "trip", "bot", producer)
        out.append((se, stamp + int(rng.integers(0, int(jitter_ms * 1e6) + 1))))
    out.sort(key=lambda x: (x[1], x[0].stamp_ns))
    return out


def run_mode(compiled, items, window_s: float, size: int | None) -> dict:
    """One pass over ``items``: ``size`` None = the loop of inserts."""
    tl = Timeline(BeliefTracker(compiled, "tradeoff", 0.1), reorder_window_s=window_s)
    per_event_us, rewinds = [], 0
    clock = time.process_time_ns
    start = clock()
    if size is None:
        for se, now in items:
            t = clock()
            try:
                tl.insert(se, now)
            except EventRejected:
                pass
            per_event_us.append((clock() - t) / 1e3)
    else:
        for k in range(0, len(items), size):
            group = items[k : k + size]
            t = clock()
            result = tl.insert_batch(group)
            per_event_us.append((clock() - t) / 1e3 / len(group))
            rewinds += result.rewinds
    total = clock() - start
    return {
        "us_per_event": total / 1e3 / len(items),
        "median_us": float(np.median(per_event_us)),
        "p99_us": float(np.percentile(per_event_us, 99)),
        "applied_per_event": tl.applied / len(items),
        "rewinds": rewinds,
        "reorders": tl.reorders,
        "too_old": tl.too_old,
        "state": json.dumps(tl.state_dict(), sort_keys=True),
    }


def replay_ms(compiled, window_s: float, records: list[dict]) -> tuple[float, str]:
    """CPU ms to restore a fresh timeline from ``records`` (no snapshot), and its state."""
    tl = Timeline(BeliefTracker(compiled, "tradeoff", 0.1), reorder_window_s=window_s)
    start = time.process_time_ns()
    restore(tl, Recovered(None, records), "bench")
    return (time.process_time_ns() - start) / 1e6, json.dumps(tl.state_dict(), sort_keys=True)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--seconds", type=float, default=10.0, help="stream length (s of stamps; default 10)")
    p.add_argument("--rate", type=float, default=1000.0, help="events per second (default 1000)")
    p.add_argument("--jitter-ms", type=float, default=50.0, help="most lateness of an arrival (default 50)")
    p.add_argument("--window-s", type=float, default=0.25, help="reorder window (default 0.25)")
    p.add_argument("--rounds", type=int, default=3, help="passes of every mode (default 3)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", metavar="OUT", help="also write the figures to this JSON file")
    args = p.parse_args(argv)
    _, compiled, _ = shipped_model()
    items = reordered_stream(args.rate, args.seconds, args.jitter_ms, args.seed)
    modes: list[int | None] = [None, *BATCH_SIZES]
    load_before = os.getloadavg()
    print(
        f"{len(items)} events at {args.rate:g}/s, 3 producers, 0-{args.jitter_ms:g} ms late, window "
        f"{args.window_s:g} s; python {platform.python_version()}, {platform.machine()}, {os.cpu_count()} CPUs "
        f"(shared); load average before {' '.join(f'{x:.2f}' for x in load_before)}",
        flush=True,
    )
    runs: dict[str, list[dict]] = {}
    with one_blas_thread():
        for r in range(args.rounds):
            for size in modes[r % len(modes) :] + modes[: r % len(modes)]:
                runs.setdefault("loop" if size is None else f"batch {size}", []).append(
                    run_mode(compiled, items, args.window_s, size)
                )
        per_input = [json.loads(json.dumps(insert_record(se, now))) for se, now in items]
        batched = [r for k in range(0, len(items), 20) for r in insert_batch_records(items[k : k + 20])]
        batched = json.loads(json.dumps(batched))
        replays = {
            name: replay_ms(compiled, args.window_s, recs)
            for name, recs in [("insert", per_input), ("insert_batch", batched)]
        }
    load_after = os.getloadavg()
    loop_state = runs["loop"][0]["state"]
    loop_us = statistics.median(x["us_per_event"] for x in runs["loop"])
    print(
        f"{'mode':>10} {'µs/event':>9} {'median':>8} {'p99':>8} {'applied/ev':>10} {'rewinds':>8} "
        f"{'speedup':>8}  same state"
    )
    figures = {}
    for name, results in runs.items():
        mid = sorted(results, key=lambda x: x["us_per_event"])[len(results) // 2]
        same = all(x["state"] == loop_state for x in results)
        fig = {k: v for k, v in mid.items() if k != "state"} | {"speedup": loop_us / mid["us_per_event"], "same": same}
        figures[name] = fig
        print(
            f"{name:>10} {fig['us_per_event']:9.1f} {fig['median_us']:8.1f} {fig['p99_us']:8.1f} "
            f"{fig['applied_per_event']:10.2f} {fig['rewinds']:8d} {fig['speedup']:7.2f}x  {'yes' if same else 'NO'}"
        )
    (ins_ms, ins_state), (bat_ms, bat_state) = replays["insert"], replays["insert_batch"]
    same_replay = ins_state == bat_state == loop_state
    print(
        f"journal replay of {len(items)} inputs: {len(per_input)} insert records {ins_ms:.0f} ms, "
        f"{len(batched)} insert_batch records {bat_ms:.0f} ms ({ins_ms / bat_ms:.2f}x); "
        f"same state as the loop: {'yes' if same_replay else 'NO'}"
    )
    figures["replay"] = {"insert_ms": ins_ms, "insert_batch_ms": bat_ms, "records": len(batched), "same": same_replay}
    print(
        f"reorders {figures['loop']['reorders']}, too old {figures['loop']['too_old']}; "
        f"load average after {' '.join(f'{x:.2f}' for x in load_after)}"
    )
    write_json(
        args.json,
        {"args": vars(args), "load_before": load_before, "load_after": load_after, "figures": figures},
    )
    return 0 if all(f["same"] for f in figures.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
