#!/usr/bin/env python3
"""``python -m wbt_ros.node`` with the node's own callbacks timed (the bench harness, not the node).

    WBT_CALLBACK_TIMES=OUT python benchmarks/timed_node.py --ros-args ...   # as wbt-node

Used by ``bench_node.py --scene multi-producer``: the node runs exactly as ``wbt-node`` (the
checkout's ``wbt_ros`` first on ``PYTHONPATH``), except that before it starts, the decision
node's executor callbacks -- typed and std_msgs input (``_on_event``, ``_on_input``), the
wake-up task that inserts a batch, journals it and builds and publishes its outputs
(``_on_wake``) and the advance tick (``_on_advance``) -- are wrapped with a timer of the
executor thread's CPU time (``time.thread_time_ns``: on a loaded machine a callback preempted
by another process does not count its wait; the wall-clock p99 is kept beside it).  A call
inside another timed call (a tick running the pending wake-up) counts in the outer one only.
A thread writes, every 0.5 s, the count and total (ms) per callback to ``OUT`` (JSON, with that
thread's own CPU time so far: ``harness_cpu_s``) and appends the samples timed since its last
write to ``OUT.<callback>.q`` and ``OUT.<callback>.wall.q`` (int64 ns): each sample is written
once and nothing is sorted in the node's process (sorting every sample so far twice a second
took ~5 % of the node's CPU and held the GIL for milliseconds), and the figures survive the node
being terminated; :func:`callback_figures` reads them back with p50/p99.  The timers add ~1-2
µs a callback.  Publishing on the journal's committer thread (state file on) is outside these
callbacks.

``WBT_LAYER_TIMES=OUT2`` (``bench_node.py --layers``) also times the layers inside them --
:data:`LAYERS`, each call's thread CPU counted inclusively (a layer inside another counts in
both) -- and writes their call counts and totals (ms) to ``OUT2`` every 0.5 s: where a
callback's time goes, in the live node (each wrapper adds ~1 µs, so the figures are a little
high; a layer missing from a checkout is skipped), and the garbage collector's passes per
generation (``gc.gen0`` .. ``gc.gen2``, inside whichever callback allocated).
"""

from __future__ import annotations

import json
import os
import sys
import threading
import time
from array import array
from typing import Any

#: The callbacks timed: the node's input component's (``InputPath.on_*``) and, for a checkout from
#: before the node was built by composition (``--against``), the node's own ``_on_*`` methods.
CALLBACKS = ("on_event", "on_input", "on_wake", "on_advance", "_on_event", "_on_input", "_on_wake", "_on_advance")


#: The layers ``WBT_LAYER_TIMES`` times: (module, class or None, function).
LAYERS = (
    *(
        ("wbt_ros.node.input_path", "InputPath", f)
        for f in ("_drain", "_reading", "_take_event", "_enqueue", "_insert_items")
    ),
    ("wbt_ros.node.typed_input", "TypedInput", "read"),
    *(("wbt_ros.node.output_path", "OutputPath", f) for f in ("publish_after", "request", "_outputs")),
    ("wbt_ros.node.output_path", None, "_send"),
    ("wbt_ros.timeline.timeline", "Timeline", "insert_batch"),
    *(("wbt_ros.timeline.insertion", None, f) for f in ("rewind", "_insert", "commit", "outputs_after")),
)


def _install_layers(totals: dict[str, list[int]]) -> None:
    """Wrap each of :data:`LAYERS` present in this checkout with an inclusive thread-CPU total."""
    import importlib

    for module_name, cls, name in LAYERS:
        try:
            owner: Any = importlib.import_module(module_name)
        except ImportError:
            continue
        owner = getattr(owner, cls, None) if cls else owner
        original = getattr(owner, name, None) if owner is not None else None
        if original is None:
            continue
        total = totals.setdefault(f"{module_name.rsplit('.', 1)[1]}.{name}", [0, 0])

        def timed(*args: Any, _f: Any = original, _t: list[int] = total, **kw: Any) -> Any:
            t0 = time.thread_time_ns()
            try:
                return _f(*args, **kw)
            finally:
                _t[0] += 1
                _t[1] += time.thread_time_ns() - t0

        setattr(owner, name, timed)


def _install_gc_times(totals: dict[str, list[int]]) -> None:
    """Count the cyclic garbage collector's passes and their thread CPU per generation
    (``gc.gen0`` .. ``gc.gen2`` in the layer totals): a pass runs inside whichever callback
    allocated past the threshold, so it is part of that callback's time, not a layer of its own."""
    import gc

    started: dict[int, int] = {}

    def on_gc(phase: str, info: dict[str, int]) -> None:
        key = threading.get_ident()
        if phase == "start":
            started[key] = time.thread_time_ns()
            return
        t0 = started.pop(key, None)
        if t0 is not None:
            total = totals.setdefault(f"gc.gen{info['generation']}", [0, 0])
            total[0] += 1
            total[1] += time.thread_time_ns() - t0

    gc.callbacks.append(on_gc)


def _dump_layers(path: str, totals: dict[str, list[int]]) -> None:
    while True:
        time.sleep(0.5)
        tmp = f"{path}.tmp"
        with open(tmp, "w") as fh:
            json.dump({k: {"count": n, "total_ms": t / 1e6} for k, (n, t) in list(totals.items())}, fh)
        os.replace(tmp, path)


def _percentile_us(ordered: list[int], q: float) -> float:
    """The ``q``-th percentile (µs) of ns values already sorted, nearest rank below (nan for none)."""
    return ordered[min(len(ordered) - 1, int(q / 100 * len(ordered)))] / 1e3 if ordered else float("nan")


def _samples_file(path: str, name: str) -> str:
    return f"{path}.{name.replace(':', '.')}.q"


def callback_figures(path: str) -> dict[str, Any]:
    """What :func:`_dump` wrote to ``path``: per callback its count, total (ms), p50 / p99 and
    wall-clock p99 (µs); ``harness_cpu_s`` the dump thread's CPU time (read in the bench's
    process; {} when the node never wrote)."""
    if not os.path.exists(path):
        return {}
    with open(path) as fh:
        doc = json.load(fh)
    figures: dict[str, Any] = {}
    for name, c in doc["callbacks"].items():
        got = {}
        for key in (name, f"{name}:wall"):
            values = array("q")
            if os.path.exists(_samples_file(path, key)):
                with open(_samples_file(path, key), "rb") as fh:
                    values.frombytes(fh.read())
            got[key] = sorted(values)  # once for all its percentiles
        figures[name] = {
            **c,
            "p50_us": _percentile_us(got[name], 50),
            "p99_us": _percentile_us(got[name], 99),
            "wall_p99_us": _percentile_us(got[f"{name}:wall"], 99),
        }
    return {"callbacks": figures, "harness_cpu_s": doc["harness_cpu_s"]}


def _install(cls: Any, times: dict[str, list[int]]) -> None:
    depth = threading.local()
    for name in CALLBACKS:
        original = getattr(cls, name, None)
        if original is None:
            continue
        samples = times.setdefault(name, [])
        walls = times.setdefault(f"{name}:wall", [])

        def timed(self: Any, *args: Any, _f: Any = original, _s: list[int] = samples, _w: list[int] = walls) -> Any:
            if getattr(depth, "n", 0):
                return _f(self, *args)
            depth.n = 1
            t0, w0 = time.thread_time_ns(), time.perf_counter_ns()
            try:
                return _f(self, *args)
            finally:
                _s.append(time.thread_time_ns() - t0)
                _w.append(time.perf_counter_ns() - w0)
                depth.n = 0

        setattr(cls, name, timed)


def _dump(path: str, times: dict[str, list[int]]) -> None:
    """Every 0.5 s: the samples since the last write appended to their files, the counts and
    totals (kept as they grow, never re-summed) and this thread's CPU to ``path``."""
    written: dict[str, int] = {}
    totals: dict[str, int] = {}
    while True:
        time.sleep(0.5)
        for name, s in list(times.items()):
            start, stop = written.get(name, 0), len(s)  # appended to, never shrunk
            if stop > start:
                new = array("q", s[start:stop])
                with open(_samples_file(path, name), "ab") as fh:
                    fh.write(new.tobytes())
                written[name] = stop
                totals[name] = totals.get(name, 0) + sum(new)
        doc = {
            "callbacks": {
                name: {"count": written.get(name, 0), "total_ms": totals.get(name, 0) / 1e6}
                for name in list(times)
                if not name.endswith(":wall")
            },
            "harness_cpu_s": time.thread_time(),
        }
        tmp = f"{path}.tmp"
        with open(tmp, "w") as fh:
            json.dump(doc, fh)
        os.replace(tmp, path)


def main() -> int:
    from wbt_ros.node import main as node_main
    from wbt_ros.node.decision_node import DecisionNode

    times: dict[str, list[int]] = {}
    _install(DecisionNode, times)
    try:
        from wbt_ros.node.input_path import InputPath
    except ImportError:  # an older checkout: the callbacks are the node's own
        pass
    else:
        if not hasattr(InputPath, "_on_event"):  # the mixin of an older checkout is DecisionNode's base
            _install(InputPath, times)
    layers = os.environ.get("WBT_LAYER_TIMES")
    if layers:
        totals: dict[str, list[int]] = {}
        _install_layers(totals)
        _install_gc_times(totals)
        threading.Thread(target=_dump_layers, args=(layers, totals), daemon=True, name="layer-times").start()
    out = os.environ.get("WBT_CALLBACK_TIMES")
    if out:
        threading.Thread(target=_dump, args=(out, times), daemon=True, name="callback-times").start()
    return node_main(list(sys.argv))


if __name__ == "__main__":
    raise SystemExit(main())
