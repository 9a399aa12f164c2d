#!/usr/bin/env python3
"""Fleet scale: ``wbt fit`` and ``wbt filter`` over a partitioned log, serial vs a Dask LocalCluster.

    .venv/bin/python benchmarks/bench_fleet.py [--events 10000000] [--partitions 100] [--workers 2]
        [--dir /tmp/wbt_fleet_bench] [--json OUT]

Writes ``--events`` synthetic events sampled from the shipped model itself (the study's
sequence, 4 events per rider) as ``--partitions`` Parquet files ``scooter=SSS/day=DD.parquet``,
one partition generated and written at a time.  Then four phases, each in a fresh process:
the fleet fit (count per partition, sum, fit once) and the fleet filter (the batched engine per
partition, one Parquet table per partition), each serially in one process and on a
LocalCluster of ``--workers`` worker processes (one thread each).  Per phase: wall time,
events/s, seconds per partition per worker, CPU seconds per partition (the process's, or the
workers' summed: what a partition costs on an idle core), the tasks' own wall times (Dask's
task stream), the peak resident memory of the process (serial) or of each worker and of the
client (Dask).  The partitions are streamed: a process holds one partition
(plus its result) at a time, never the whole set.  Checks: the Dask model equals the serial one
bit for bit, and every Dask table equals the serial table byte for byte.  Last, the exactness
figures of docs/fitting.md: the first 8 partitions filtered as one whole frame against their
partition tables (values that differ, largest difference in ulp), with one BLAS thread and with
the default BLAS threads.

The machine this was written on has 2 cores, shared with other sessions: the figures show
correctness and the overhead of the cluster, not a speed-up.  The load average is printed
before and after.  The per-partition cost is what sizes a cluster: (partitions x seconds per
partition) / workers, plus the start-up printed here.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

PHASES = ("serial-fit", "dask-fit", "serial-filter", "dask-filter")
EVENTS_PER_RIDER = 4  # the study's sequence (fitting.data.synthetic.STUDY_SEQUENCE)


def _cpu_s() -> float:
    return time.process_time()


def _rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # Linux: KiB


def generate(root: Path, events: int, partitions: int) -> float:
    """Write the partitions (skipped when a matching set is there); returns the seconds taken."""
    from wbt_ros.fitting.data.synthetic import sample_event_log
    from wbt_ros.fleet.partitions import write_partition
    from wbt_ros.fleet.seeds import block_seed
    from wbt_ros.model import load_model
    from wbt_ros.paths import DEFAULT_MODEL

    stamp = root / "generated.json"
    want = {"events": events, "partitions": partitions, "model": str(DEFAULT_MODEL)}
    if stamp.exists() and json.loads(stamp.read_text()) == want:
        return 0.0
    model = load_model(DEFAULT_MODEL)
    riders = events // EVENTS_PER_RIDER // partitions
    days = 10
    started = time.perf_counter()
    for p in range(partitions):
        prefix = f"s{p // days:03d}d{p % days:02d}-"
        df = sample_event_log(model, riders, np.random.default_rng(block_seed(0, p)), prefix=prefix, validate=False)
        write_partition(df, root / "logs" / f"scooter=s{p // days:03d}" / f"day={p % days:02d}.parquet")
    stamp.write_text(json.dumps(want))
    return time.perf_counter() - started


def phase(name: str, root: Path, workers: int) -> dict:
    """One phase in this process; prints its figures as JSON."""
    from wbt_ros.fleet.cluster import fleet_client
    from wbt_ros.fleet.filter import FilterSettings, filter_fleet
    from wbt_ros.fleet.fit import fit_fleet
    from wbt_ros.fleet.partitions import find_partitions
    from wbt_ros.model.model_file import save_model
    from wbt_ros.paths import DEFAULT_MODEL

    parts = find_partitions(root / "logs")
    kind, mode = name.split("-")[1], name.split("-")[0]
    out = root / name
    settings = FilterSettings(str(DEFAULT_MODEL))

    def work(client):
        if kind == "fit":
            model, total = fit_fleet(parts, client=client)
            save_model(model, out.with_suffix(".yaml"), overwrite=True)
            return total.events
        manifest = filter_fleet(parts, out, settings, client)
        return sum(m["rows"] for m in manifest)

    res: dict = {"phase": name, "partitions": len(parts)}
    wall, cpu = time.perf_counter(), time.process_time()
    if mode == "serial":
        res["events"] = work(None)
        res["seconds"] = time.perf_counter() - wall
        res["peak_rss_mb"] = {"process": _rss_mb()}
        res["cpu_s_per_partition"] = (time.process_time() - cpu) / len(parts)
    else:
        from distributed import get_task_stream

        with fleet_client(workers=workers) as client:
            res["startup_s"] = time.perf_counter() - wall
            base, cpu0 = client.run(_rss_mb), client.run(_cpu_s)
            started = time.perf_counter()
            with get_task_stream(client) as stream:
                res["events"] = work(client)
            res["seconds"] = time.perf_counter() - started
            peaks, cpu1 = client.run(_rss_mb), client.run(_cpu_s)
        compute = [ss["stop"] - ss["start"] for t in stream.data for ss in t["startstops"] if ss["action"] == "compute"]
        res["task_wall_s"] = {"median": float(np.median(compute)), "sum": float(np.sum(compute)), "n": len(compute)}
        res["cpu_s_per_partition"] = sum(cpu1[w] - cpu0[w] for w in cpu1) / len(parts)
        res["peak_rss_mb"] = {
            "workers": sorted(peaks.values()),
            "workers_at_start": sorted(base.values()),
            "client": _rss_mb(),
        }
    res["client_cpu_s"] = time.process_time() - cpu
    res["events_per_s"] = res["events"] / res["seconds"]
    res["seconds_per_partition"] = res["seconds"] / len(parts) * (workers if mode == "dask" else 1)
    return res


def _ulps(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.abs(a - b) / np.spacing(np.maximum(np.abs(a), np.abs(b)))


def exactness(root: Path, first: int = 8) -> dict:
    """The first ``first`` partitions as one frame through filter_log vs their partition tables."""
    import pandas as pd
    from threadpoolctl import threadpool_info, threadpool_limits

    from wbt_ros.fitting.data.batch_log import filter_log
    from wbt_ros.fleet.partitions import find_partitions, read_partition
    from wbt_ros.model import load_model
    from wbt_ros.paths import DEFAULT_MODEL

    model = load_model(DEFAULT_MODEL)
    parts = find_partitions(root / "logs")[:first]
    frames = [read_partition(p) for p in parts]
    tables = pd.concat([pd.read_parquet(root / "serial-filter" / f"part-{i:06d}.parquet") for i in range(first)])
    tables = tables.sort_values(["participant", "event"], kind="mergesort").reset_index(drop=True)
    out = {"partitions": first, "events": int(sum(len(f) for f in frames)), "blas": threadpool_info()}
    for label, limit in (("one_blas_thread", 1), ("default_blas_threads", None)):
        with threadpool_limits(limits=limit):
            whole = filter_log(pd.concat(frames, ignore_index=True), model)
            again = pd.concat([filter_log(f, model) for f in frames])
        again = again.sort_values(["participant", "event"], kind="mergesort").reset_index(drop=True)
        cols = {}
        for col in ("mean_w", "mean_t", "mean_wo", "eu_unyield", "eu_yield"):
            a, b = whole[col].to_numpy(), tables[col].to_numpy()
            both = ~(np.isnan(a) & np.isnan(b))
            u = _ulps(a[both], b[both])
            cols[col] = {"differ": int((u > 0).sum()), "max_ulp": float(u.max()), "of": int(both.sum())}
        same = np.array_equal(again[cols.keys()].to_numpy(), tables[cols.keys()].to_numpy(), equal_nan=True)
        out[label] = {
            "whole_vs_partitions": cols,
            "recommendations_differ": int((whole["recommended"] != tables["recommended"]).sum()),
            "per_partition_bit_identical_to_the_one_thread_tables": bool(same),
        }
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--events", type=int, default=10_000_000)
    ap.add_argument("--partitions", type=int, default=100)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--dir", default="/tmp/wbt_fleet_bench")
    ap.add_argument("--json", default=None, help="also write the figures as JSON")
    ap.add_argument("--phase", choices=PHASES, help=argparse.SUPPRESS)  # internal: one phase per process
    args = ap.parse_args()
    root = Path(args.dir)
    if args.phase:
        print(json.dumps(phase(args.phase, root, args.workers)))
        return 0
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, shared; load average {os.getloadavg()}")
    print(f"{args.events} events in {args.partitions} Parquet partitions under {root}; {args.workers} Dask workers")
    root.mkdir(parents=True, exist_ok=True)
    gen = generate(root, args.events, args.partitions)
    print(f"generated in {gen:.1f} s" if gen else "partitions already there (same settings)")
    results = {"load_before": os.getloadavg(), "cores": os.cpu_count(), "generate_s": gen}
    for name in PHASES:
        cmd = [sys.executable, __file__, "--phase", name, "--dir", str(root), "--workers", str(args.workers)]
        res = json.loads(
            subprocess.run(cmd, check=True, capture_output=True, text=True).stdout.strip().splitlines()[-1]
        )
        results[name] = res
        extra = f", start-up {res['startup_s']:.1f} s" if "startup_s" in res else ""
        extra += f", CPU {res['cpu_s_per_partition']:.2f} s per partition"
        print(
            f"{name:<14} {res['events']} events in {res['seconds']:.1f} s ({res['events_per_s']:,.0f} events/s, "
            f"{res['seconds_per_partition']:.2f} s per partition per worker{extra}); peak RSS MB {res['peak_rss_mb']}"
        )
    from wbt_ros.model import load_model

    a, b = load_model(root / "serial-fit.yaml"), load_model(root / "dask-fit.yaml")
    same_model = all(np.array_equal(a.cpds[s][v], b.cpds[s][v]) for s in a.cpds for v in a.cpds[s])
    files = sorted(p.name for p in (root / "serial-filter").glob("part-*"))
    same_files = all(
        (root / "serial-filter" / f).read_bytes() == (root / "dask-filter" / f).read_bytes() for f in files
    )
    results["dask_model_bit_identical"], results["dask_tables_byte_identical"] = same_model, same_files
    print(f"Dask model == serial model bit for bit: {same_model}; {len(files)} Dask tables == serial: {same_files}")
    results["exactness"] = exactness(root)
    for label in ("one_blas_thread", "default_blas_threads"):
        e = results["exactness"][label]
        worst = max(c["max_ulp"] for c in e["whole_vs_partitions"].values())
        differ = {k: c["differ"] for k, c in e["whole_vs_partitions"].items()}
        print(
            f"{label}: {results['exactness']['events']} events as one frame vs 8 partitions: "
            f"values differing {differ}, "
            f"max {worst:.0f} ulp, recommendations differing {e['recommendations_differ']}; partition run "
            f"bit-identical to the tables: {e['per_partition_bit_identical_to_the_one_thread_tables']}"
        )
    results["load_after"] = os.getloadavg()
    print(f"load average after: {results['load_after']}")
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2) + "\n")
    return 0 if same_model and same_files else 1


if __name__ == "__main__":
    sys.exit(main())
