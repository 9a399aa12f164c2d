#!/usr/bin/env python3
"""Instructions per input and per re-applied entry, this tree against another, under callgrind.

    .venv/bin/python benchmarks/bench_rewind_instructions.py --against ../main   # needs valgrind

CPU time moves with the machine's load (the VM is shared); an instruction count does not, so
this compares two versions' engine work exactly, whatever else runs.  Each tree runs, in a child
under ``valgrind --tool=callgrind`` (counting only between the two marks of the child), the
multi-producer stream of ``bench_timeline_batch`` (1,000 events/s, 0-50 ms late, 0.25 s window,
``Timeline.insert`` one by one): once as it arrives and once in stamp order, 200 inputs of
warm-up and ``--seconds`` of stamps counted.  Figures: instructions (Ir) per input each way,
and per re-applied entry ((arrived - in order) / the entries the arrived stream applies beyond
one per input); the final ``state_dict`` digest of each tree, which must agree (bit for bit).
``--request rec|all``: each input as the node inserts it instead, ``insert_batch`` of one with
its ``OutputRequest`` (``rec``: the recommendation when due, nobody on the belief topics, as in
``bench_node.py``'s scene; ``all``: every belief output too), the outputs read counted and in
the digest (each output pickled on its own, so the digest says what the values are, not which
of them are the same object).  ``--refold``: instead, the instructions per entry of re-applying the
same entries in both trees (``fold_path.refold`` of the last 200 entries of a 3 s in-order stream, all
applied, 10 times): the per-entry cost without the rewinds a tree may skip.
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import tempfile
from pathlib import Path

CHILD = r"""
import hashlib, json, os, pickle, subprocess, sys
sys.path[:0] = [os.getcwd(), os.path.join(os.getcwd(), "benchmarks")]
import bench_timeline_batch as b
from engine_setup import one_blas_thread, shipped_model
_, compiled, _ = shipped_model()
items = b.reordered_stream(1000, 0.2 + SECONDS, 50, 0)
if ORDERED:
    items = [(se, se.stamp_ns) for se, _ in sorted(items, key=lambda x: x[0].stamp_ns)]
def toggle(on):
    subprocess.run(["callgrind_control", "-i", "on" if on else "off", str(os.getpid())], capture_output=True)
with one_blas_thread():
    tl = b.Timeline(b.BeliefTracker(compiled, "tradeoff", 0.1), reorder_window_s=0.25)
    for se, now in items[:200]:
        tl.insert(se, now)
    applied = tl.applied
    outputs = []
    if WANTED is None:
        toggle(True)
        for se, now in items[200:]:
            tl.insert(se, now)
        toggle(False)
    else:
        from wbt_ros.timeline import OutputRequest
        request = OutputRequest(*WANTED)
        toggle(True)
        for item in items[200:]:
            outputs.append(tl.insert_batch([item], request).outputs)
        toggle(False)
digest = hashlib.sha256(json.dumps(tl.state_dict(), sort_keys=True).encode())
for out in outputs:  # one by one: two outputs holding the same object pickle as one otherwise
    digest.update(pickle.dumps(out, protocol=4))
digest = digest.hexdigest()[:16]
print(json.dumps([len(items) - 200, tl.applied - applied, digest]))
"""

REFOLD_CHILD = r"""
import hashlib, json, os, subprocess, sys
sys.path[:0] = [os.getcwd(), os.path.join(os.getcwd(), "benchmarks")]
import bench_timeline_batch as b
from engine_setup import one_blas_thread, shipped_model
from wbt_ros.timeline.fold_path import refold
_, compiled, _ = shipped_model()
items = sorted(b.reordered_stream(1000, 3.0, 50, 0), key=lambda x: x[0].stamp_ns)
def toggle(on):
    subprocess.run(["callgrind_control", "-i", "on" if on else "off", str(os.getpid())], capture_output=True)
with one_blas_thread():
    tl = b.Timeline(b.BeliefTracker(compiled, "tradeoff", 0.1), reorder_window_s=0.25)
    for se, _ in items:
        tl.insert(se, se.stamp_ns)
    h = tl.history
    start = len(h.entries) - 200
    held = sum(e.rejection is not None for e in h.entries[start:])
    toggle(True)
    for _ in range(10):
        refold(h, start, None, tl.max_agents)
    toggle(False)
digest = hashlib.sha256(json.dumps(tl.state_dict(), sort_keys=True).encode()).hexdigest()[:16]
print(json.dumps([2000, held, digest]))
"""


def callgrind(tree: Path, code: str) -> tuple[int, list]:
    """(instructions counted, the child's last line as JSON) of ``code`` run in ``tree`` under callgrind."""
    with tempfile.TemporaryDirectory() as tmp:
        cmd = ["valgrind", "--tool=callgrind", "--trace-children=yes", "--instr-atstart=no",
               f"--callgrind-out-file={tmp}/cg.%p", sys.executable, "-c", code]  # fmt: skip
        done = subprocess.run(cmd, cwd=tree, capture_output=True, text=True, check=True)
    collected = [int(n.replace(",", "")) for n in re.findall(r"Collected : ([\d,]+)", done.stderr)]
    return max(collected), json.loads(done.stdout.strip().splitlines()[-1])


def count(tree: Path, seconds: float, ordered: bool, wanted: tuple | None = None) -> tuple[int, int, int, str]:
    """(instructions, inputs, entries applied, state digest) of one child run in ``tree``
    (``wanted``: the OutputRequest's flags, None = ``Timeline.insert``)."""
    code = CHILD.replace("SECONDS", repr(seconds)).replace("ORDERED", repr(ordered)).replace("WANTED", repr(wanted))
    instructions, (inputs, applied, digest) = callgrind(tree, code)
    return instructions, inputs, applied, digest


def refold_main(trees: dict[str, Path]) -> int:
    """``--refold``: instructions per re-applied entry, the same entries in each tree."""
    digests = set()
    for name, tree in trees.items():
        instructions, (entries, held, digest) = callgrind(tree, REFOLD_CHILD)
        digests.add(digest)
        per_entry = instructions / entries / 1e3
        print(f"{name:>10}: {per_entry:6.1f} k per re-applied entry ({held} of 200 held); state {digest}")
    print("same state in both trees:", "yes" if len(digests) == 1 else "NO")
    return 0 if len(digests) == 1 else 1


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--against", required=True, metavar="DIR", help="the other tree (e.g. ../main)")
    p.add_argument("--seconds", type=float, default=0.8, help="stream counted, in s of stamps (default 0.8)")
    p.add_argument(
        "--request",
        choices=("none", "rec", "all"),
        default="none",
        help="none: Timeline.insert (default); rec/all: insert_batch of one with that OutputRequest",
    )
    p.add_argument(
        "--refold", action="store_true", help="the cost per entry of one refold, the same entries in both trees"
    )
    args = p.parse_args(argv)
    wanted = {"none": None, "rec": (False, False, False), "all": (True, True, True)}[args.request]
    trees = {"this tree": Path(__file__).resolve().parents[1], "against": Path(args.against).resolve()}
    if args.refold:
        print(f"{trees['this tree']} against {trees['against']}: instructions (callgrind Ir) of a refold")
        return refold_main(trees)
    print(
        f"{trees['this tree']} against {trees['against']}: instructions (callgrind Ir), load-independent"
        f" (outputs read: {args.request})"
    )
    digests = set()
    for name, tree in trees.items():
        arrived, inputs, applied, digest = count(tree, args.seconds, False, wanted)
        ordered, inputs_o, applied_o, digest_o = count(tree, args.seconds, True, wanted)
        digests.update((("arrived", digest), ("in order", digest_o)))
        per_entry = (arrived / inputs - ordered / inputs_o) / (applied / inputs - applied_o / inputs_o)
        print(
            f"{name:>10}: arrived {arrived / inputs / 1e3:7.1f} k/input ({applied / inputs:.2f} applied), "
            f"in order {ordered / inputs_o / 1e3:7.1f} k/input, {per_entry / 1e3:6.1f} k per re-applied entry; "
            f"state {digest}"
        )
    print("same state in both trees:", "yes" if len(digests) == 2 else "NO")
    return 0 if len(digests) == 2 else 1


if __name__ == "__main__":
    sys.exit(main())
