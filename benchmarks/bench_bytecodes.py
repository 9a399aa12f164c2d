#!/usr/bin/env python3
"""Bytecodes executed per input (or per re-applied entry), by function: where the interpreter's share goes.

    .venv/bin/python benchmarks/bench_bytecodes.py [--mode ordered|arrived] [--top 25]

``bench_rewind_instructions.py`` says how many instructions a version costs; this says which Python
functions execute the bytecodes, from ``sys.settrace`` opcode events (each executed bytecode once;
the trace itself makes the run ~50x slower, and the counts do not depend on the load).  The scenes
are that bench's ``--request rec``: the multi-producer stream (1,000 events/s, 0-50 ms late, 0.25 s
window) inserted as the node does (``insert_batch`` of one with the recommendation's
``OutputRequest``), in stamp order or as it arrives (then ~7.5 entries applied per input: the
rewinds' share), 200 inputs of warm-up and 800 counted.  Numpy's and the C runtime's own work is not
counted here (callgrind's is).
"""

from __future__ import annotations

import argparse
import collections
import os
import sys

sys.path[:0] = [os.path.dirname(os.path.dirname(os.path.abspath(__file__))), os.path.dirname(__file__)]

import bench_timeline_batch as b  # noqa: E402
from engine_setup import one_blas_thread, shipped_model  # noqa: E402

from wbt_ros.timeline import OutputRequest  # noqa: E402


def counted(work, units: int) -> tuple[float, list[tuple[float, str]]]:
    """(bytecodes per unit, [(per unit, "file:function")] most first) of ``work()``."""
    ops: collections.Counter = collections.Counter()

    def tracer(frame, event, arg):
        frame.f_trace_opcodes, frame.f_trace_lines = True, False
        if event == "opcode":
            ops[f"{os.path.basename(frame.f_code.co_filename)}:{frame.f_code.co_name}"] += 1
        return tracer

    sys.settrace(tracer)
    try:
        work()
    finally:
        sys.settrace(None)
    return sum(ops.values()) / units, [(n / units, name) for name, n in ops.most_common()]


def scene(mode: str):
    """(the work to count, its units) of ``mode`` (see the module docstring)."""
    _, compiled, _ = shipped_model()
    tl = b.Timeline(b.BeliefTracker(compiled, "tradeoff", 0.1), reorder_window_s=0.25)
    items = b.reordered_stream(1000, 1.0, 50, 0)
    if mode == "ordered":
        items = [(se, se.stamp_ns) for se, _ in sorted(items, key=lambda x: x[0].stamp_ns)]
    for se, now in items[:200]:
        tl.insert(se, now)
    request = OutputRequest(False, False, False)
    return (lambda: [tl.insert_batch([item], request) for item in items[200:]]), len(items) - 200


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--mode", choices=("ordered", "arrived"), default="ordered")
    p.add_argument("--top", type=int, default=25, help="functions listed (default 25)")
    args = p.parse_args(argv)
    with one_blas_thread():
        work, units = scene(args.mode)
        total, rows = counted(work, units)
    print(f"{args.mode}: {total:.0f} bytecodes per input")
    for per_unit, name in rows[: args.top]:
        print(f"{per_unit:8.1f}  {name}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
