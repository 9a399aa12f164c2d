"""The multi-producer scene of ``bench_node.py``: three producer processes (planner, perception,
HMI roles) send full interaction cycles with per-message jitter, once on the typed
``interaction/events`` and once on the five std_msgs topics; the node's recommendations and
diagnostics say what was rejected, lost and how late."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

from node_setup import REPO_ROOT, node_command, percentile_ms, rss_mb, spawn_role, wait_ready


def multi_producer_plans(rate: float, duration: float, jitter_ms: float, seed: int = 0):
    """Offsets of full cycles (contributor robot, other's action, contributor scooter,
    intention, scooter action) at ``rate`` messages/s, split by role, with per-message jitter."""
    import numpy as np

    rng = np.random.default_rng(seed)
    spacing = int(1e9 / rate)
    plans: dict[str, list] = {"planner": [], "perception": [], "hmi": []}
    opens = []  # (offset, jitter) of each decision's contributor 'scooter'
    k, t = 0, 0
    n_cycles = int(rate * duration) // 5
    for _cycle in range(n_cycles):
        cycle = [
            ("planner", {"kind": 1, "contributor": 0}),
            ("perception", {"kind": 2, "action": int(rng.integers(2))}),
            ("planner", {"kind": 1, "contributor": 1}),
            ("hmi", {"kind": 3, "action": int(rng.integers(2))}),
            ("planner", {"kind": 4, "action": int(rng.integers(2))}),
        ]
        for role, fields in cycle:
            jitter = int(rng.integers(0, int(jitter_ms * 1e6) + 1))
            plans[role].append({"offset_ns": t, "jitter_ns": jitter, **fields})
            if fields.get("kind") == 1 and fields.get("contributor") == 1:
                opens.append((t, jitter))
            t += spacing
            k += 1
    return plans, opens, k


def _start_producers(plans: dict, namespace: str, std_msgs: bool, work: Path) -> list[subprocess.Popen]:
    """One tests/event_producer.py a role, each with its plan; returns once all are connected."""
    from wbt_ros import contract

    producers = []
    for role, offsets in plans.items():
        plan = work / f"plan_{role}.json"
        plan.write_text(
            json.dumps(
                {
                    "topic": f"{namespace}/{contract.EVENTS}",
                    "namespace": namespace,
                    "producer": role,
                    "std_msgs": std_msgs,
                    "offsets": offsets,
                }
            )
        )
        producers.append(
            subprocess.Popen(
                [sys.executable, str(REPO_ROOT / "tests" / "event_producer.py"), str(plan)],
                cwd=REPO_ROOT,
                text=True,
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
            )
        )
    for p in producers:
        line = p.stdout.readline().strip() if p.stdout else ""
        if line != "connected":
            raise SystemExit(f"bench_node: producer did not connect ({line!r})")
    return producers


def _run_producers(producers: list[subprocess.Popen], node_pid: int, duration: float) -> tuple[int, list[float]]:
    """Start them together (0.5 s from now); the start (wall ns) and the node's RSS samples (MB)."""
    start = time.time_ns() + 500_000_000
    for p in producers:
        assert p.stdin is not None
        p.stdin.write(f"{start}\n")
        p.stdin.flush()
    rss = []
    end = time.monotonic() + duration + 5
    while time.monotonic() < end and any(p.poll() is None for p in producers):
        rss.append(rss_mb(node_pid)[0])
        time.sleep(min(5.0, duration / 6))
    for p in producers:
        p.wait(timeout=duration + 60)
    rss.append(rss_mb(node_pid)[0])
    return start, rss


def run_multi_producer(namespace: str, model: str, args, work: Path, std_msgs: bool) -> dict:
    plans, opens, n = multi_producer_plans(args.mp_rate, args.duration, args.jitter_ms)
    node = subprocess.Popen(
        node_command(namespace, model, args.executor, "diagnostics_period_s:=1.0"),
        cwd=REPO_ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    out = work / f"mp_{'std' if std_msgs else 'typed'}.json"
    sub = spawn_role("mp_subscriber", namespace, "--out", str(out), "--idle-s", "5")
    producers: list[subprocess.Popen] = []
    try:
        wait_ready(sub)
        producers = _start_producers(plans, namespace, std_msgs, work)
        start, rss = _run_producers(producers, node.pid, args.duration)
        sub.wait(timeout=120)
    finally:
        for p in producers:
            if p.poll() is None:
                p.kill()
        node.terminate()
        node.wait(timeout=10)
    return _results(json.loads(out.read_text()), opens, start, n, rss)


def _results(got: dict, opens: list, start: int, n: int, rss: list[float]) -> dict:
    """Counts from the node's last diagnostics, latency from each decision's first recommendation."""
    first: dict[int, int] = {}
    for decision, received in got["recs"]:
        first.setdefault(decision, received)
    latency = [first[k + 1] - (start + off + jit) for k, (off, jit) in enumerate(opens) if k + 1 in first]
    raw = [first[k + 1] - (start + off) for k, (off, _) in enumerate(opens) if k + 1 in first]
    d = got["diag"]
    accepted, rejected = int(d.get("inputs_accepted", 0)), int(d.get("inputs_rejected", 0))
    return {
        "messages": n,
        "accepted": accepted,
        "rejected": rejected,
        "too_old": int(d.get("inputs_too_old", 0)),
        "lost": n - accepted - rejected - int(d.get("duplicates_dropped", 0)),
        "decisions": len(opens),
        "decisions_without_recommendation": len(opens) - sum(1 for k in range(len(opens)) if k + 1 in first),
        "p50_ms": percentile_ms(latency, 50) if latency else float("nan"),
        "p99_ms": percentile_ms(latency, 99) if latency else float("nan"),
        "p99_from_stamp_ms": percentile_ms(raw, 99) if raw else float("nan"),
        "rss_mb": rss,
        "last_rejection": d.get("last_rejection", ""),
    }


def scene_multi_producer(args, model: str, work: Path) -> int:
    print(
        f"multi-producer scene: 3 producer processes (planner, perception, hmi), {args.mp_rate:.0f} messages/s "
        f"combined, jitter 0..{args.jitter_ms:g} ms per message, {args.duration:g} s per run",
        flush=True,
    )
    for std_msgs in (False, True):
        what = "std_msgs topics (stamped on arrival)" if std_msgs else "typed interaction/events"
        r = run_multi_producer(f"{args.namespace}_{'std' if std_msgs else 'typed'}", model, args, work, std_msgs)
        # Decision ids count the decisions the node opened: once one contributor 'scooter' is
        # rejected they no longer name the k-th decision sent, so latency is only meaningful
        # when every decision got its recommendation.
        timing = (
            f"send-to-recommendation p50 {r['p50_ms']:.2f} ms, p99 {r['p99_ms']:.2f} ms "
            f"(stamp-to-recommendation p99 {r['p99_from_stamp_ms']:.2f} ms)"
            if r["decisions_without_recommendation"] == 0
            else "latency n/a (decisions lost)"
        )
        print(
            f"{what}: {r['messages']} messages, valid rejected {r['rejected']} (too old {r['too_old']}), "
            f"never processed {r['lost']}; decisions {r['decisions']}, without a recommendation "
            f"{r['decisions_without_recommendation']}; {timing}; "
            f"node RSS {' '.join(f'{x:.0f}' for x in r['rss_mb'])} MB; load average {os.getloadavg()[0]:.1f}",
            flush=True,
        )
        if r["rejected"]:
            print(f"  last rejection: {r['last_rejection']}", flush=True)
    return 0
