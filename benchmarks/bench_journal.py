#!/usr/bin/env python3
"""How to keep the node's state durable: our framed journal against SQLite in WAL mode.

    .venv/bin/python benchmarks/bench_journal.py                # 10 s per store
    .venv/bin/python benchmarks/bench_journal.py --duration 3
    .venv/bin/python benchmarks/bench_journal.py --against ../main  # the node's journal step, both

The node's write pattern: ~1,000 accepted inputs/s, each a ~250-byte record (an event dict of
``StampedEvent.to_dict()`` plus the receive time), committed in groups of 5-20 (one executor
wake-up each) with one flush to disk per group, paced in real time.  Stores:

* ``journal``: ``wbt_ros.durable.DurableState`` (length + CRC32 framed records, one
  ``pwrite`` + ``fdatasync`` per commit, the file growing with each commit);
* ``journal, prealloc``: the same into space preallocated with zeros 256 KiB at a time;
* ``sqlite FULL``: SQLite (standard library) in WAL mode, ``synchronous=FULL`` (the WAL is
  fsynced at each commit: as durable as the journal), one transaction per group;
* ``sqlite NORMAL``: the same with ``synchronous=NORMAL`` (no fsync at commit: survives a
  process kill, not a power loss), for reference.

Prints, per store: µs per commit (p50, p99, max), records/s achieved, bytes the process
handed to ``write`` and bytes it caused to be written to storage (``/proc/self/io``), per
record; then the cost of one snapshot of a 250-entry reorder history (a real
``Timeline.state_dict()``), written and the journal truncated (SQLite: one transaction), over
``--snapshots`` repetitions; then the journal behind ``GroupCommitter`` (its own thread): the
caller's cost per group and the time until the group is durable.  Stores alternate
``--rounds`` times (the machine is shared).  The load average is printed before and after.

``--against DIR`` times instead **the node's journal step** in this checkout and in DIR (another
checkout, e.g. a ``git archive`` of main), alternately ``--rounds`` times, each in a subprocess
with its checkout first on ``sys.path``: wake-ups of ``--group`` typed inputs (ids of 10
characters, the source the node writes) paced to ``--rate`` inputs/s for ``--duration`` s, each
journalled through the node's ``BeliefStore`` (a real state file, fsync on, the committer's
thread running) as that checkout's input path does it -- here ``BeliefStore.journal`` (one call:
records, framing, queueing, the snapshot decision), before it ``insert_batch_records`` then
``submit`` then ``snapshot_if_due``.  Printed: the caller's thread CPU time
(``time.thread_time_ns``: the committer's thread and other processes do not count) per input and
per wake-up, and the SHA-256 of the journal's bytes after its binding record, which must be the
same for both (the format is unchanged).  Not a test.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import sqlite3
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve()
#: The checkout measured: this one, or ``--child DIR``'s (``--against``).
ROOT = Path(sys.argv[sys.argv.index("--child") + 1]) if "--child" in sys.argv[:-1] else HERE.parents[1]
sys.path.insert(0, str(ROOT))

from wbt_ros.durable import DurableState, Limits  # noqa: E402


def _io() -> tuple[int, int]:
    """(bytes passed to write(2), bytes sent to storage) by this process so far."""
    f = dict(line.split(": ") for line in Path("/proc/self/io").read_text().splitlines())
    return int(f["wchar"]), int(f["write_bytes"])


def _event_records(n: int, rng: np.random.Generator) -> list[dict]:
    """Records as the node would journal them: an event's dict and the receive time (ns)."""
    from wbt_ros.engine.events import Contributor, RiderIntention, RobotAction, ScooterAction
    from wbt_ros.timeline import StampedEvent

    kinds = [Contributor("robot"), RobotAction(1), Contributor("scooter"), RiderIntention(0), ScooterAction(1)]
    t0 = time.time_ns()
    out = []
    for k in range(n):
        se = StampedEvent(t0 + k * 1_000_000, kinds[k % 5], "trip-0001", "other-7", "planner", "interaction/events")
        out.append({"event": se.to_dict(), "now_ns": t0 + k * 1_000_000 + int(rng.integers(0, 50_000_000))})
    return out


class _Journal:
    def __init__(self, work: Path, preallocate: bool = True):
        self.name = "journal, prealloc" if preallocate else "journal"
        self.store = DurableState(work / "state.json", Limits(preallocate_bytes=256 * 1024 if preallocate else 0))
        self.store.recover()

    def commit(self, records: list[dict]) -> None:
        self.store.append(*records)
        self.store.commit()

    def snapshot(self, state: dict) -> None:
        self.store.snapshot(state)

    def close(self) -> None:
        self.store.close()


class _Sqlite:
    def __init__(self, work: Path, synchronous: str):
        self.name = f"sqlite {synchronous}"
        self.db = sqlite3.connect(work / f"state_{synchronous}.db", isolation_level=None)
        self.db.execute("PRAGMA journal_mode=WAL")
        self.db.execute(f"PRAGMA synchronous={synchronous}")
        self.db.execute("CREATE TABLE journal (seq INTEGER PRIMARY KEY, record BLOB NOT NULL)")
        self.db.execute("CREATE TABLE snapshot (id INTEGER PRIMARY KEY CHECK (id = 0), state BLOB NOT NULL)")

    def commit(self, records: list[dict]) -> None:
        rows = [(json.dumps(r, separators=(",", ":")).encode(),) for r in records]
        self.db.execute("BEGIN")
        self.db.executemany("INSERT INTO journal (record) VALUES (?)", rows)
        self.db.execute("COMMIT")

    def snapshot(self, state: dict) -> None:
        body = json.dumps(state, separators=(",", ":")).encode()
        self.db.execute("BEGIN")
        self.db.execute("INSERT OR REPLACE INTO snapshot (id, state) VALUES (0, ?)", (body,))
        self.db.execute("DELETE FROM journal")
        self.db.execute("COMMIT")

    def close(self) -> None:
        self.db.close()


def run_commits(store, records: list[dict], rate: float, rng: np.random.Generator) -> dict:
    """Commit groups of 5-20 records paced to ``rate`` records/s; time each commit."""
    times, done, pos = [], 0, 0
    w0, s0 = _io()
    start = time.perf_counter()
    while pos < len(records):
        group = records[pos : pos + int(rng.integers(5, 21))]
        due = start + (pos + len(group)) / rate
        pause = due - time.perf_counter()
        if pause > 0:
            time.sleep(pause)
        t = time.perf_counter_ns()
        store.commit(group)
        times.append(time.perf_counter_ns() - t)
        pos += len(group)
        done += len(group)
    wall = time.perf_counter() - start
    w1, s1 = _io()
    us = np.asarray(times) / 1e3
    return {
        "commits": len(times),
        "records_per_s": done / wall,
        "p50_us": float(np.percentile(us, 50)),
        "p99_us": float(np.percentile(us, 99)),
        "max_us": float(us.max()),
        "write_bytes_per_record": (w1 - w0) / done,
        "storage_bytes_per_record": (s1 - s0) / done,
    }


def run_committer(work: Path, records: list[dict], rate: float, rng: np.random.Generator) -> dict:
    """The same groups through ``GroupCommitter``: what the executor pays per wake-up (framing
    and queueing: ``submit``) and how long until the group is durable (its ``then`` runs)."""
    from wbt_ros.durable import GroupCommitter

    store = DurableState(work / "state.json")
    store.recover()
    committer = GroupCommitter(store, max_queued_bytes=8 << 20)
    submit_ns, durable_ns = [], []
    pos, start = 0, time.perf_counter()
    while pos < len(records):
        group = records[pos : pos + int(rng.integers(5, 21))]
        pause = start + (pos + len(group)) / rate - time.perf_counter()
        if pause > 0:
            time.sleep(pause)
        t = time.perf_counter_ns()
        committer.submit(group, lambda ok, t=t: durable_ns.append(time.perf_counter_ns() - t))
        submit_ns.append(time.perf_counter_ns() - t)
        pos += len(group)
    committer.close()
    sub, dur = np.asarray(submit_ns) / 1e3, np.asarray(durable_ns) / 1e6
    return {
        "groups": len(submit_ns),
        "flushes": store.commits,
        "submit_p50_us": float(np.percentile(sub, 50)),
        "submit_p99_us": float(np.percentile(sub, 99)),
        "durable_p50_ms": float(np.percentile(dur, 50)),
        "durable_p99_ms": float(np.percentile(dur, 99)),
    }


def history_state(n: int = 250) -> dict:
    """A real ``Timeline.state_dict()`` with ``n`` events in the reorder history."""
    from wbt_ros.engine import BeliefTracker, CompiledModel
    from wbt_ros.engine.events import Contributor, RiderIntention, RobotAction, ScooterAction
    from wbt_ros.model import load_model, random_model
    from wbt_ros.paths import DEFAULT_MODEL
    from wbt_ros.timeline import StampedEvent, Timeline

    model = load_model(DEFAULT_MODEL) if DEFAULT_MODEL.exists() else random_model(np.random.default_rng(0))
    tl = Timeline(BeliefTracker(CompiledModel.from_model(model)), reorder_window_s=1e6)
    kinds = [Contributor("robot"), RobotAction(1), Contributor("scooter"), RiderIntention(0), ScooterAction(1)]
    t0 = 10**18
    for k in range(n):
        tl.insert(StampedEvent(t0 + k * 1_000_000, kinds[k % 5], "trip-0001", "other-7", "planner"), t0)
    assert len(tl.entries) == n
    return tl.state_dict()


def time_snapshots(store, state: dict, n: int) -> dict:
    times = []
    w0, s0 = _io()
    for _ in range(n):
        t = time.perf_counter_ns()
        store.snapshot(state)
        times.append(time.perf_counter_ns() - t)
    w1, s1 = _io()
    ms = np.asarray(times) / 1e6
    return {
        "p50_ms": float(np.percentile(ms, 50)),
        "max_ms": float(ms.max()),
        "write_bytes": (w1 - w0) / n,
        "storage_bytes": (s1 - s0) / n,
    }


def _wakeup_items(n: int) -> list[tuple[Any, int]]:
    """``n`` typed inputs as the node journals them (``bench_input_path.py``'s), 1 ms apart."""
    from wbt_ros.engine.events import Contributor, RiderIntention, RiderReport, RobotAction
    from wbt_ros.timeline import StampedEvent

    t0 = 1_800_000_000_000_000_000
    kinds = [Contributor("robot"), RobotAction(1), Contributor("scooter"), RiderIntention(0), RiderReport(5.0, 3.0)]
    items = []
    for k in range(n):
        event = kinds[k % len(kinds)]
        who = "from 'perceptio1' (trip 'trip-00017', other 'car-000042')"
        shown = f"{type(event).__name__} at {(t0 + k) / 1e9:.3f} s {who}"
        se = StampedEvent(
            t0 + k * 1_000_000, event, "trip-00017", "car-000042", "perceptio1", f"interaction/events\0{shown}"
        )
        items.append((se, t0 + k * 1_000_000 + 5_000_000))
    return items


def run_wakeups(work: Path, duration: float, rate: float, group: int) -> dict[str, Any]:
    """The node's journal step per wake-up, as this checkout's input path makes it (``--against``)."""
    from wbt_ros.durable.records import FRAME, HEADER_BYTES
    from wbt_ros.engine import BeliefTracker, CompiledModel
    from wbt_ros.model import load_model
    from wbt_ros.node.belief_store import BeliefStore
    from wbt_ros.paths import DEFAULT_MODEL
    from wbt_ros.timeline import Timeline

    def journal_step(store: Any, items: list, timeline: Any, sends: list) -> None:  # this checkout's
        store.journal([], items, sends, timeline)

    try:
        from wbt_ros.durable.timeline_log import journal_calls  # noqa: F401 -- one call per wake-up
    except ImportError:  # before it: the records, the submit, the snapshot check (main e8aea82)
        from wbt_ros.durable.timeline_log import insert_batch_records

        def journal_step(store: Any, items: list, timeline: Any, sends: list) -> None:
            if not store.submit(insert_batch_records(items), sends[0][0]):
                sends[0][0]()
            store.snapshot_if_due(timeline)

    compiled = CompiledModel.from_model(load_model(DEFAULT_MODEL))
    # no snapshot after the first: the journal then holds every wake-up's bytes (hashed below)
    limits = Limits(max_journal_bytes=256 << 20, snapshot_every_bytes=256 << 20, snapshot_every_s=1e9)
    store = BeliefStore(work / "belief.json", limits=limits)
    timeline, _ = store.restore(lambda: Timeline(BeliefTracker(compiled)))
    items = _wakeup_items(int(rate * duration))
    sent: list[int] = []
    sends = [(lambda *_: sent.append(1), None)]  # what the node passes: one publish, here a counter
    cpu_ns, start = [], time.perf_counter()
    for pos in range(0, len(items), group):
        batch = items[pos : pos + group]
        pause = start + (pos + len(batch)) / rate - time.perf_counter()
        if pause > 0:
            time.sleep(pause)
        t = time.thread_time_ns()
        journal_step(store, batch, timeline, sends)
        cpu_ns.append(time.thread_time_ns() - t)
    store.close()
    data = (work / "belief.json.journal").read_bytes()
    pos = HEADER_BYTES + FRAME.size + FRAME.unpack_from(data, HEADER_BYTES)[0]  # after the binding record
    per_wakeup = np.asarray(cpu_ns) / 1e3
    return {
        "wakeups": len(cpu_ns),
        "sent": len(sent),
        "snapshots": store.state.snapshots if store.state else 0,
        "us_per_input": float(per_wakeup.sum() / len(items)),
        "wakeup_p50_us": float(np.percentile(per_wakeup, 50)),
        "wakeup_p99_us": float(np.percentile(per_wakeup, 99)),
        "journal_sha256": hashlib.sha256(data[pos:]).hexdigest(),
        "journal_bytes": len(data) - pos,
    }


def _child(root: Path, args: argparse.Namespace) -> dict[str, Any]:
    cmd = [sys.executable, str(HERE), "--duration", str(args.duration), "--rate", str(args.rate)]
    cmd += ["--group", str(args.group), "--child", str(root)]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    line = next((x for x in done.stdout.splitlines() if x.startswith("WAKEUPS ")), None)
    if line is None:
        sys.exit(f"bench_journal: {root}: no figures (exit {done.returncode}): {done.stderr.strip()[-2000:]}")
    return json.loads(line.removeprefix("WAKEUPS "))


def against(args: argparse.Namespace) -> int:
    """``--against``: the node's journal step in both checkouts, alternately."""
    roots = [HERE.parents[1], Path(args.against).resolve()]
    print(
        f"the node's journal step: wake-ups of {args.group} typed inputs at {args.rate:.0f} inputs/s for "
        f"{args.duration:g} s, fsync on; caller's thread CPU; load average {_load()}",
        flush=True,
    )
    print(f"{'round':>5}  {'checkout':<24} {'us/input':>9} {'wake-up p50':>12} {'p99 us':>8} {'snapshots':>9}  journal")
    for k in range(args.rounds):
        for root in roots:
            r = _child(root, args)
            print(
                f"{k + 1:>5}  {root.name:<24} {r['us_per_input']:>9.2f} {r['wakeup_p50_us']:>12.1f} "
                f"{r['wakeup_p99_us']:>8.1f} {r['snapshots']:>9}  {r['journal_bytes']} bytes, sha256 "
                f"{r['journal_sha256'][:16]}",
                flush=True,
            )
    print(f"load average after: {_load()}", flush=True)
    return 0


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--duration", type=float, default=10.0, help="seconds of commits per store (default 10)")
    p.add_argument("--rate", type=float, default=1000.0, help="records/s (default 1000)")
    p.add_argument("--rounds", type=int, default=2, help="each store this many times, alternating (default 2)")
    p.add_argument("--snapshots", type=int, default=50, help="snapshots timed per store (default 50)")
    p.add_argument("--dir", help="where to write (default: a new temporary directory; same disk as /tmp)")
    p.add_argument("--against", metavar="DIR", help="the node's journal step here and in DIR (module docstring)")
    p.add_argument("--group", type=int, default=20, help="inputs per wake-up with --against (default 20)")
    p.add_argument("--child", metavar="ROOT", help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.child:
        with tempfile.TemporaryDirectory(dir=args.dir) as work:
            print("WAKEUPS " + json.dumps(run_wakeups(Path(work), args.duration, args.rate, args.group)), flush=True)
        return 0
    if args.against:
        return against(args)
    rng = np.random.default_rng(0)
    records = _event_records(int(args.rate * args.duration), rng)
    size = np.mean([len(json.dumps(r, separators=(",", ":"))) for r in records])
    state = history_state()
    state_bytes = len(json.dumps(state, separators=(",", ":")))
    print(
        f"{len(records)} records of {size:.0f} bytes (JSON) at {args.rate:.0f}/s in groups of 5-20, "
        f"one flush per group; snapshot of a 250-entry history: {state_bytes} bytes; "
        f"Python {sys.version.split()[0]}, SQLite {sqlite3.sqlite_version}; load average {_load()}",
        flush=True,
    )
    stores = (lambda w: _Journal(w, False), _Journal, lambda w: _Sqlite(w, "FULL"), lambda w: _Sqlite(w, "NORMAL"))
    for make in stores * args.rounds:
        with tempfile.TemporaryDirectory(dir=args.dir) as work:
            store = make(Path(work))
            r = run_commits(store, records, args.rate, np.random.default_rng(1))
            s = time_snapshots(store, state, args.snapshots)
            store.close()
        print(
            f"{store.name:>14}: {r['commits']} commits, {r['records_per_s']:.0f} records/s; per commit "
            f"p50 {r['p50_us']:.0f} us, p99 {r['p99_us']:.0f} us, max {r['max_us']:.0f} us; per record "
            f"{r['write_bytes_per_record']:.0f} bytes written, {r['storage_bytes_per_record']:.0f} to storage; "
            f"snapshot p50 {s['p50_ms']:.2f} ms (max {s['max_ms']:.2f}), {s['write_bytes']:.0f} bytes written, "
            f"{s['storage_bytes']:.0f} to storage",
            flush=True,
        )
    for _ in range(args.rounds):
        with tempfile.TemporaryDirectory(dir=args.dir) as work:
            c = run_committer(Path(work), records, args.rate, np.random.default_rng(1))
        print(
            f"journal + GroupCommitter: {c['groups']} groups in {c['flushes']} flushes; the caller's "
            f"submit p50 {c['submit_p50_us']:.0f} us, p99 {c['submit_p99_us']:.0f} us per group; submit to "
            f"durable p50 {c['durable_p50_ms']:.2f} ms, p99 {c['durable_p99_ms']:.2f} ms",
            flush=True,
        )
    print(f"load average after: {_load()}", flush=True)
    return 0


def _load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


if __name__ == "__main__":
    raise SystemExit(main())
