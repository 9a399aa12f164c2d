#!/usr/bin/env python3
"""Engine cost per input, this tree against another (``--against DIR``), in one invocation.

    .venv/bin/python benchmarks/bench_timeline_ab.py --against ../main   # --rounds 3 --seconds 2

The per-input figure moves with the machine's load, so two versions are compared only inside one
invocation: rounds alternate between the trees (a child process each, the tree's own
``benchmarks/bench_timeline_batch.py`` stream and ``Timeline``), and each figure is the minimum
over 5 passes (the least disturbed), then the median over rounds.  Streams: 1,000 events/s of
``bench_timeline_batch``'s multi-producer scene, in stamp order (no rewinds) and as they arrive
(0-50 ms late, 0.25 s window); modes: ``Timeline.insert`` one by one, and ``insert_batch`` of 1,
2, 20 and 100 consecutive arrivals (the node's wake-ups hold 1-2 inputs: batches are cut at
every decision edge).  Figures: µs of CPU per input; entries applied per input (re-applications
included, ``Timeline.applied``); µs per re-applied entry (the arrived stream's cost over the
in-order one's, per entry it applies beyond the in-order one's: what a rewind costs per entry);
whether both trees end each pass in the same ``state_dict`` (a digest, bit for bit); the load
average before and after.  ``--request rec|all`` passes the node's ``OutputRequest`` to every
``insert_batch`` (``rec``: nobody listens to the belief topics, the recommendation is read when
due, as in ``bench_node.py``'s scene; ``all``: every belief output too), so the outputs each
batch made due are read as the node reads them; the digest then covers them as well (each
output pickled on its own: two outputs holding the same object would pickle as one otherwise).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

CHILD = r"""
import hashlib, json, os, pickle, sys, time
sys.path[:0] = [os.getcwd(), os.path.join(os.getcwd(), "benchmarks")]
import bench_timeline_batch as b
from engine_setup import one_blas_thread, shipped_model
_, compiled, _ = shipped_model()
arrived = b.reordered_stream(1000, SECONDS, 50, 0)
in_order = [(se, se.stamp_ns) for se, _ in sorted(arrived, key=lambda x: x[0].stamp_ns)]
from wbt_ros.timeline import OutputRequest
REQUEST = None if WANTED is None else OutputRequest(*WANTED)
def run(items, size):
    tl = b.Timeline(b.BeliefTracker(compiled, "tradeoff", 0.1), reorder_window_s=0.25)
    outputs = []
    start = time.process_time_ns()
    if size is None:
        for se, now in items:
            tl.insert(se, now)
    elif REQUEST is None:
        for k in range(0, len(items), size):
            tl.insert_batch(items[k : k + size])
    else:
        for k in range(0, len(items), size):
            outputs.append(tl.insert_batch(items[k : k + size], REQUEST).outputs)
    us = (time.process_time_ns() - start) / 1e3 / len(items)
    digest = hashlib.sha256(json.dumps(tl.state_dict(), sort_keys=True).encode())
    for got in outputs:  # one by one: the values, not which of them are the same object
        digest.update(pickle.dumps(got, protocol=4))
    return us, tl.applied / len(items), digest.hexdigest()
out = {}
with one_blas_thread():
    for name, items in (("in order", in_order), ("arrived", arrived)):
        for size in (None, 1, 2, 20, 100):
            passes = [run(items, size) for _ in range(5)]
            out[f"{name}, {'insert' if size is None else f'batch {size}'}"] = [
                min(x[0] for x in passes), passes[0][1], passes[0][2]
            ]
print(json.dumps(out))
"""


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--against", required=True, metavar="DIR", help="the other tree (e.g. ../main)")
    p.add_argument("--rounds", type=int, default=3, help="rounds, each tree once a round (default 3)")
    p.add_argument("--seconds", type=float, default=2.0, help="stream length in s of stamps (default 2)")
    p.add_argument(
        "--request",
        choices=("none", "rec", "all"),
        default="none",
        help="the OutputRequest every insert_batch gets (default none: no outputs read)",
    )
    args = p.parse_args(argv)
    trees = {"this tree": Path(__file__).resolve().parents[1], "against": Path(args.against).resolve()}
    wanted = {"none": None, "rec": (False, False, False), "all": (True, True, True)}[args.request]
    code = CHILD.replace("SECONDS", repr(args.seconds)).replace("WANTED", repr(wanted))
    figures: dict[str, list[dict[str, float]]] = {name: [] for name in trees}
    load_before = os.getloadavg()
    for r in range(args.rounds):
        order = list(trees.items()) if r % 2 == 0 else list(reversed(trees.items()))
        for name, tree in order:
            done = subprocess.run([sys.executable, "-c", code], cwd=tree, capture_output=True, text=True, check=True)
            figures[name].append(json.loads(done.stdout.strip().splitlines()[-1]))
    load_after = os.getloadavg()
    print(
        f"{trees['this tree']} against {trees['against']}: {args.rounds} rounds, µs of CPU per input"
        f" (outputs read: {args.request})"
    )
    print(f"{'stream, mode':>22} {'this tree':>10} {'against':>10} {'ratio':>7} {'applied/in':>10}  same state")
    us = {name: {key: statistics.median(f[key][0] for f in runs) for key in runs[0]} for name, runs in figures.items()}
    applied = figures["this tree"][0]
    for key in applied:
        mine, other = us["this tree"][key], us["against"][key]
        same = len({f[key][2] for runs in figures.values() for f in runs}) == 1
        print(
            f"{key:>22} {mine:10.1f} {other:10.1f} {mine / other:7.2f} {applied[key][1]:10.2f}  "
            f"{'yes' if same else 'NO'}"
        )
    print("µs per re-applied entry (arrived - in order, over the extra entries applied; modes with >= 3):")
    for mode in ("insert", "batch 1", "batch 2", "batch 20", "batch 100"):
        extra = applied[f"arrived, {mode}"][1] - applied[f"in order, {mode}"][1]
        if extra < 3:  # a difference of a few µs over one entry or less says nothing at this noise
            continue
        per = {name: (u[f"arrived, {mode}"] - u[f"in order, {mode}"]) / extra for name, u in us.items()}
        print(f"{mode:>22} {per['this tree']:10.2f} {per['against']:10.2f} {per['this tree'] / per['against']:7.2f}")
    loads = [" ".join(f"{x:.2f}" for x in load) for load in (load_before, load_after)]
    print(f"load average before {loads[0]}, after {loads[1]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
