#!/usr/bin/env python3
"""Cost per event and memory against the number of road users and trips ever seen (issue 17).

    .venv/bin/python benchmarks/bench_identities.py [--ids 100000] [--trips 50000] [--json OUT]

Four runs, each printing the mean and p99 µs per event of the first and the last 10 % of its
events and the process's resident memory (RSS, MB) after the first 10 % and at the end: flat
figures mean the cost and the memory do not grow with what was ever seen.

* engine, distinct ids: ``Timeline.insert`` of ``--ids`` robot events, each naming a new
  ``other_id`` (``max_other_agents`` 8: every event evicts one), 2 ms apart, each arriving
  with a random delay within the 0.25 s reorder window (so rewinds happen);
* engine, trips: ``--trips`` trips of two events each, every trip a new ``trip_id``;
* engine, tracked: 20,000 events over 1,000 road users tracked at once (``max_other_agents``
  1000) against 8, one in ten events arriving late (a rewind re-applies the later ones): the
  cost per event must not grow with the number tracked (no per-event copy of per-agent state);
* node: the same distinct ids and trips through a real ``DecisionNode`` (rclpy, in-process),
  each a real ``wbt_msgs/InteractionEvent`` stamped when sent and handed to its subscription
  callback (the DDS hop is not timed: it does not depend on the ids), with a checkpoint file
  written after every input (on tmpfs, ``/dev/shm``, when there is one); its size is printed.

The machine is shared: the 1-minute load average is printed beside the figures.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from engine_setup import one_blas_thread, write_json  # noqa: E402

from wbt_ros.engine import BeliefTracker, RobotAction  # noqa: E402
from wbt_ros.model import load_model  # noqa: E402
from wbt_ros.paths import DEFAULT_MODEL  # noqa: E402
from wbt_ros.timeline import StampedEvent, Timeline  # noqa: E402

S = 1_000_000_000
T0 = 1_800_000_000 * S


def rss_mb() -> float:
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return float("nan")


def summary(name: str, times_ns: np.ndarray, rss: tuple[float, float]) -> dict:
    tenth = max(len(times_ns) // 10, 1)
    first, last = times_ns[:tenth] / 1e3, times_ns[-tenth:] / 1e3
    row = {
        "run": name,
        "events": len(times_ns),
        "first_10pct_mean_us": float(first.mean()),
        "last_10pct_mean_us": float(last.mean()),
        "first_10pct_p99_us": float(np.percentile(first, 99)),
        "last_10pct_p99_us": float(np.percentile(last, 99)),
        "rss_after_10pct_mb": rss[0],
        "rss_end_mb": rss[1],
        "load_1min": os.getloadavg()[0],
    }
    print(
        f"{name:34s} {len(times_ns):7d} events  mean {row['first_10pct_mean_us']:7.1f} -> "
        f"{row['last_10pct_mean_us']:7.1f} us  p99 {row['first_10pct_p99_us']:7.1f} -> "
        f"{row['last_10pct_p99_us']:7.1f} us  RSS {rss[0]:6.1f} -> {rss[1]:6.1f} MB  (load {row['load_1min']:.2f})",
        flush=True,
    )
    return row


def timed(events: list, insert, prepare=None) -> tuple[np.ndarray, tuple[float, float]]:
    """Time ``insert(se, now)`` per (now, se) in order (``prepare(se)`` first, not timed); RSS
    after 10 % and at the end."""
    # preallocated: a growing list of Python ints would itself add ~36 bytes per event to RSS
    times, tenth, rss_10 = np.zeros(len(events), dtype=np.int64), max(len(events) // 10, 1), 0.0
    clock = time.perf_counter_ns
    for k, (now, item) in enumerate(events):
        if prepare is not None:
            prepare(item)
        t = clock()
        insert(item, now)
        times[k] = clock() - t
        if k + 1 == tenth:
            rss_10 = rss_mb()
    return times, (rss_10, rss_mb())


def arrivals(n: int, rng: np.random.Generator, late_every: int = 0) -> list[tuple[int, int]]:
    """(arrival ns, event index k) in arrival order for events stamped ``T0 + 2 ms * k``: a
    random delay within 2 ms, or every ``late_every``-th 30 ms late (a rewind).  Indices, not
    events: the inputs held in memory stay small, so RSS shows the timeline's state."""
    out = []
    for k in range(n):
        delay = 30_000_000 if late_every and k % late_every == 0 else int(rng.integers(0, 2_000_000))
        out.append((T0 + k * 2_000_000 + delay, k))
    out.sort()
    return out


def distinct_id(k: int) -> StampedEvent:
    return StampedEvent(T0 + k * 2_000_000, RobotAction(k % 2), agent_id=f"ped{k}", producer="p")


def trip_event(k: int) -> StampedEvent:
    """Two events per trip, every trip a new trip_id."""
    return StampedEvent(T0 + k * 2_000_000, RobotAction(k % 2), trip_id=f"trip{k // 2}", producer="p")


def tracked_id(k: int) -> StampedEvent:
    return StampedEvent(T0 + k * 2_000_000, RobotAction(k % 2), agent_id=f"bot{k % 1000}", producer="p")


def engine_runs(model, rng, n_ids: int, n_trips: int) -> list[dict]:
    rows = []
    runs = [
        (f"engine: {n_ids} distinct ids", distinct_id, n_ids, 8, 0),
        (f"engine: {n_trips} trips", trip_event, 2 * n_trips, 8, 0),
        ("engine: 1000 ids, max_other_agents 8", tracked_id, 20_000, 8, 10),
        ("engine: 1000 ids, max_other_agents 1000", tracked_id, 20_000, 1000, 10),
    ]
    for name, make, n, agents, late_every in runs:
        tl = Timeline(BeliefTracker(model, "tradeoff", 0.1), 0.25, 10.0, agents)
        times, rss = timed(arrivals(n, rng, late_every), lambda k, now, make=make, tl=tl: tl.insert(make(k), now))
        rows.append(summary(name, times, rss))
    return rows


def node_runs(n_ids: int, n_trips: int) -> list[dict]:
    import rclpy
    from rclpy.context import Context
    from rclpy.parameter import Parameter
    from wbt_msgs.msg import InteractionEvent

    from msg_adapters import typed
    from wbt_ros.node.decision_node import DecisionNode

    context = Context()
    rclpy.init(context=context)
    rows = []
    try:
        for name, make, n in (
            (f"node: {n_ids} distinct ids", distinct_id, n_ids),
            (f"node: {n_trips} trips", trip_event, 2 * n_trips),
        ):
            # tmpfs when there is one: the checkpoint is written after every input, and a disk's
            # fsync (milliseconds, noisy on a shared machine) would hide what this measures
            with tempfile.TemporaryDirectory(dir="/dev/shm" if Path("/dev/shm").is_dir() else None) as tmp:
                state = Path(tmp) / "belief.json"
                node = DecisionNode(
                    context=context,
                    namespace=f"/bench{os.getpid()}",
                    parameter_overrides=[Parameter("state_file", value=str(state))],
                )
                try:
                    msg = typed.interaction_event_msg(make(0))
                    assert isinstance(msg, InteractionEvent)

                    def stamp_now(k, msg=msg, make=make):  # the k-th event, stamped when sent (not timed)
                        se = make(k)
                        msg.trip_id, msg.other_id, msg.action = se.trip_id, se.agent_id, se.event.action
                        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(time.time_ns(), S)

                    times, rss = timed([(0, k) for k in range(n)], _callback(node, msg), stamp_now)
                    row = summary(name, times, rss)
                    row["checkpoint_bytes"] = state.stat().st_size
                    row["inputs_accepted"] = node.tracking.state.counters.accepted
                    row["inputs_rejected"] = node.tracking.state.counters.rejected
                    print(
                        f"{'':34s} checkpoint {row['checkpoint_bytes']} bytes, accepted {row['inputs_accepted']}, "
                        f"rejected {row['inputs_rejected']}",
                        flush=True,
                    )
                    rows.append(row)
                finally:
                    node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
    return rows


def _callback(node, msg):
    """``insert(k, now)`` for :func:`timed`: the node's typed subscription callback on ``msg``
    (one message object, refilled by ``stamp_now`` before each call: the node keeps no reference)."""
    return lambda _k, _now: node.tracking.inputs.on_event(msg)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--ids", type=int, default=100_000, help="distinct other_ids (default 100000)")
    ap.add_argument("--trips", type=int, default=50_000, help="distinct trip_ids (default 50000)")
    ap.add_argument("--no-node", action="store_true", help="engine runs only (no rclpy / wbt_msgs needed)")
    ap.add_argument("--json", metavar="OUT", help="also write the figures to this JSON file")
    args = ap.parse_args()
    model = load_model(DEFAULT_MODEL)
    rng = np.random.default_rng(0)
    print(f"python {sys.version.split()[0]}, {os.cpu_count()} CPUs, load {os.getloadavg()}", flush=True)
    with one_blas_thread():
        rows = engine_runs(model, rng, args.ids, args.trips)
        if not args.no_node:
            rows += node_runs(args.ids, args.trips)
    write_json(args.json, {"runs": rows, "median_load_1min": statistics.median(r["load_1min"] for r in rows)})
    return 0


if __name__ == "__main__":
    sys.exit(main())
