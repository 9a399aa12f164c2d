#!/usr/bin/env python3
"""Per-input cost of the pieces of the node's input path that need no ROS graph, in isolation.

    .venv/bin/python benchmarks/bench_input_path.py                     # this checkout
    .venv/bin/python benchmarks/bench_input_path.py --against ../main   # and ../main, alternately

Times, in one process per checkout (``--against DIR``: the same script in a subprocess with
DIR first on ``sys.path``, run alternately ``--rounds`` times, so both see the same load):

* **journal**: a wake-up of 20 inputs as the node journals them (ids of 10 characters, the
  source the node writes) cut into records by ``timeline_log.insert_batch_records`` and framed
  by ``records.encode_payload`` (what ``GroupCommitter.submit`` does on the executor): µs per
  input; the framed bytes' SHA-256 is printed so both checkouts can be seen to write the same;
* **decode**: ``msg_adapters.typed.stamped_event_from_message`` of one typed InteractionEvent
  (needs the built ``wbt_msgs``), µs per message;
* **recommend**: ``BeliefTracker.recommend()`` at H = 1 (objective tradeoff, C = 0.1, the
  rider's intention stated), µs per call;
* **query**: what ``wellbeing_trust/query`` adds to an input that makes a recommendation due
  while a decision is open and not yet asked about (``query_costs`` set): the online VOI of all
  four kinds, ``engine.query_value.tracker_query_value`` at H = 1 (tradeoff, C = 0.1, intention
  not stated), µs per call; nothing with ``query_costs`` empty (the component is absent).

Medians of ``--repeats`` timings of ``--n`` calls each, in CPU time of the process
(``time.process_time_ns``: a time slice lost to another process on a loaded machine does not
count, cache and frequency effects of the load still do).  Not a test: the machine is shared.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve()


def _median_us(fn: Any, n: int, repeats: int, per: int = 1) -> float:
    fn()
    runs = []
    for _ in range(repeats):
        t0 = time.process_time_ns()
        for _ in range(n):
            fn()
        runs.append((time.process_time_ns() - t0) / n / per / 1e3)
    return statistics.median(runs)


def measure(n: int, repeats: int) -> dict[str, Any]:
    import wbt_ros
    from wbt_ros.durable.records import encode_payload
    from wbt_ros.durable.timeline_log import insert_batch_records
    from wbt_ros.engine import BeliefTracker, Contributor, RiderIntention, RobotAction
    from wbt_ros.engine.events import RiderReport
    from wbt_ros.model import load_model
    from wbt_ros.paths import DEFAULT_MODEL
    from wbt_ros.timeline import StampedEvent

    out: dict[str, Any] = {"checkout": str(Path(wbt_ros.__file__).resolve().parents[1])}
    t0 = 1_800_000_000_000_000_000
    kinds = [Contributor("robot"), RobotAction(1), Contributor("scooter"), RiderIntention(0), RiderReport(5.0, 3.0)]
    items = []
    for k in range(20):
        event = kinds[k % len(kinds)]
        when = f"{(t0 + k) / 1e9:.3f} s"
        shown = f"{type(event).__name__} at {when} from 'perceptio1' (trip 'trip-00017', other 'car-000042')"
        se = StampedEvent(
            t0 + k * 1_000_000, event, "trip-00017", "car-000042", "perceptio1", f"interaction/events\0{shown}"
        )
        items.append((se, t0 + k * 1_000_000 + 5_000_000))

    def journal() -> bytes:
        return b"".join(encode_payload(r) for r in insert_batch_records(items))

    out["journal_sha256"] = hashlib.sha256(journal()).hexdigest()
    out["journal_us"] = _median_us(journal, max(1, n // 20), repeats, per=len(items))
    try:
        from wbt_msgs.msg import InteractionEvent

        from msg_adapters import typed

        msg = InteractionEvent(trip_id="trip-00017", other_id="car-000042", producer="perceptio1", kind=2, action=1)
        msg.header.stamp.sec, msg.header.stamp.nanosec = 1_800_000_000, 5
        out["decode_us"] = _median_us(lambda: typed.stamped_event_from_message(msg, "interaction/events"), n, repeats)
    except ImportError as exc:  # no wbt_msgs built
        out["decode_us"] = None
        out["decode_skipped"] = str(exc)
    tracker = BeliefTracker(load_model(DEFAULT_MODEL), "tradeoff", 0.1)
    for event in (Contributor("robot"), RobotAction(1), Contributor("scooter"), RiderIntention(1)):
        tracker.apply(event)
    out["recommend_us"] = _median_us(tracker.recommend, n, repeats)
    out["eu"] = tracker.recommend().expected_utility.tolist()
    try:  # a checkout without the online VOI (issue 32) has no query figure
        from wbt_ros.engine.query_value import QUERY_KINDS, tracker_query_value
    except ImportError:
        out["query_us"] = None
        return out
    asking = BeliefTracker(load_model(DEFAULT_MODEL), "tradeoff", 0.1)
    for event in (Contributor("robot"), RobotAction(1), Contributor("scooter")):  # open, intention not stated
        asking.apply(event)
    out["query_us"] = _median_us(lambda: tracker_query_value(asking, QUERY_KINDS), n, repeats)
    return out


def _child(root: Path, n: int, repeats: int) -> dict[str, Any]:
    path = os.pathsep.join(filter(None, [str(root), os.environ.get("PYTHONPATH", "")]))
    done = subprocess.run(
        [sys.executable, str(HERE), "--child", "--n", str(n), "--repeats", str(repeats)],
        env={**os.environ, "PYTHONPATH": path, "OPENBLAS_NUM_THREADS": "1"},
        capture_output=True,
        text=True,
        timeout=600,
    )
    line = next((x for x in done.stdout.splitlines() if x.startswith("FIGURES ")), None)
    if line is None:
        sys.exit(f"bench_input_path: {root}: no figures (exit {done.returncode}): {done.stderr.strip()[-2000:]}")
    return json.loads(line.removeprefix("FIGURES "))


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--against", metavar="DIR", help="another checkout, run alternately with this one")
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--n", type=int, default=2000, help="calls per timing")
    p.add_argument("--repeats", type=int, default=7, help="timings per figure (the median is printed)")
    p.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.child:
        print("FIGURES " + json.dumps(measure(args.n, args.repeats)), flush=True)
        return 0
    roots = [HERE.parents[1]] + ([Path(args.against).resolve()] if args.against else [])
    print(f"load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}", flush=True)
    print(
        f"{'round':>5}  {'checkout':<24} {'journal us/input':>16} {'decode us':>10} {'recommend us':>13} "
        f"{'query us':>9}  journal sha256"
    )
    for k in range(args.rounds):
        for root in roots:
            r = _child(root, args.n, args.repeats)
            decode = f"{r['decode_us']:.2f}" if r["decode_us"] is not None else "n/a"
            query = f"{r['query_us']:.2f}" if r.get("query_us") is not None else "n/a"
            print(
                f"{k + 1:>5}  {root.name:<24} {r['journal_us']:>16.2f} {decode:>10} {r['recommend_us']:>13.2f} "
                f"{query:>9}  "
                f"{r['journal_sha256'][:16]}  EU {r['eu']}",
                flush=True,
            )
    print(f"load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
