"""The multi-producer scene of ``bench_node.py``: three producer processes (planner, perception,
HMI roles) send full interaction cycles with per-message jitter, once on the typed
``interaction/events`` and once on the five std_msgs topics; the node's recommendations and
diagnostics say what was rejected, lost and how late."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

from node_contention import cpu_hogs, cpu_seconds, load_average, thread_cpu_seconds
from node_multi_producer_report import print_floor_ratios, print_layers, print_ratios, print_run, print_table
from node_setup import REPO_ROOT, node_command, percentile_ms, rss_mb, spawn_role, wait_ready
from timed_node import callback_figures

TIMED_NODE = Path(__file__).resolve().parent / "timed_node.py"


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
                    "window_ns": int(reorder_window_s() * 1e9),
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


def reorder_window_s() -> float:
    """The node's reorder_window_s (its default: the bench does not set it)."""
    from wbt_ros.node.parameters import SPECS

    return float(next(spec.default for spec in SPECS if spec.name == "reorder_window_s"))


def producer_lateness(producers: list[subprocess.Popen]) -> tuple[int, float]:
    """From each producer's "done" line (tests/event_producer.py): how many events the
    producers themselves published more than the reorder window after their stamp (starved of
    CPU: the node rightly rejects them as too old), and the largest publish - stamp (ms)."""
    over, worst = 0, 0.0
    for p in producers:
        line = p.stdout.read() if p.stdout else ""
        m = re.search(r"published - stamp max ([0-9.]+) ms, ([0-9]+) over the window", line)
        if m:
            worst, over = max(worst, float(m.group(1))), over + int(m.group(2))
    return over, worst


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
        p.wait(timeout=duration + 90)  # tests/event_producer.py ACK_WAIT_S: 45
    rss.append(rss_mb(node_pid)[0])
    return start, rss


def run_multi_producer(
    namespace: str,
    model: str,
    args,
    work: Path,
    std_msgs: bool,
    code: Path = REPO_ROOT,
    idle_s: float = 5.0,
    variant: tuple[str, ...] = (),
) -> dict:
    """One run of the scene against the node of checkout ``code`` (``variant``: more parameters), a
    fresh ``state_file`` when ``args.state_file``; its CPU read from /proc just before and after the
    producers send, the counts once nothing has moved for ``idle_s``."""
    plans, opens, n = multi_producer_plans(args.mp_rate, args.duration, args.jitter_ms)
    state_file = str(work / f"state_{namespace.strip('/')}.json") if args.state_file else ""
    params = ["diagnostics_period_s:=1.0"] + ([f"state_file:={state_file}"] if state_file else [])
    params += [f"query_costs:={args.query_costs}"] if args.query_costs else []
    params += list(variant)
    times = work / f"callbacks_{namespace.strip('/')}.json"
    layers = work / f"layers_{namespace.strip('/')}.json"
    node, command = _start_node(namespace, model, args, code, params, times, layers)
    out = work / f"mp_{namespace.strip('/')}.json"
    sub = spawn_role("mp_subscriber", namespace, "--out", str(out), "--idle-s", str(idle_s))
    producers: list[subprocess.Popen] = []
    load_before = load_average()
    try:
        wait_ready(sub)
        try:
            producers = _start_producers(plans, namespace, std_msgs, work)
        except SystemExit as exc:
            if node.poll() is not None:  # a parameter it refused, most often: its own line says which
                raise SystemExit(
                    f"bench_node: the node exited ({node.returncode}) before the producers connected; "
                    f"run `{' '.join(command[:3])} ... {' '.join(params)}` to see why"
                ) from exc
            raise
        cpu0, threads0 = cpu_seconds(node.pid), thread_cpu_seconds(node.pid)
        start, rss = _run_producers(producers, node.pid, args.duration)
        sub.wait(timeout=120 + 10 * idle_s)
        cpu, threads = cpu_seconds(node.pid) - cpu0, thread_cpu_seconds(node.pid)
        producers_late, producers_worst_ms = producer_lateness(producers)
    finally:
        for p in producers:
            if p.poll() is None:
                p.kill()
        node.terminate()
        try:
            node.wait(timeout=30)
        except subprocess.TimeoutExpired:  # still working through an overload's backlog: the counts are in
            node.kill()
            node.wait()
    got = json.loads(out.read_text())
    _check_node_ran_with(got, model, args.executor, state_file)
    if bool(args.query_costs) != ("queries_published" in got["diag"]):  # on means the node's query component ran
        raise SystemExit(f"bench_node: query_costs {args.query_costs!r} but the node's diagnostics say otherwise")
    r = _results(got, opens, start, n, rss)
    r.update(load_before=load_before, load_after=load_average())
    r.update(producers_late=producers_late, producers_worst_ms=producers_worst_ms)
    _add_node_costs(r, got, n, cpu, {k: v - threads0.get(k, 0.0) for k, v in threads.items()}, times, layers)
    return r


def _start_node(
    namespace: str, model: str, args, code: Path, params: list[str], times: Path, layers: Path
) -> tuple[subprocess.Popen, list[str]]:
    """The node of checkout ``code`` under the timing harness (timed_node.py: its callbacks to
    ``times``, with ``--layers`` its layers to ``layers``), and its command line."""
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join(filter(None, [str(code), os.environ.get("PYTHONPATH")])),
        "WBT_CALLBACK_TIMES": str(times),
    }
    if getattr(args, "layers", False):
        env["WBT_LAYER_TIMES"] = str(layers)
    command = node_command(namespace, model, args.executor, *params)
    command[1:3] = [str(TIMED_NODE)]  # python -m wbt_ros.node, its callbacks timed (timed_node.py)
    node = subprocess.Popen(command, cwd=code, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return node, command


def _add_node_costs(r: dict, got: dict, n: int, cpu: float, threads: dict, times: Path, layers: Path) -> None:
    """The node's CPU (less the harness's dump thread, timed_node.py: it runs in the node's
    process), per input sent and processed, its callbacks', layers' and threads', and what its
    diagnostics say of storage, queries and decision ids."""
    timed = callback_figures(str(times))
    harness = timed.get("harness_cpu_s", 0.0)
    cpu -= harness
    r.update(cpu_s=cpu, cpu_us_per_input=cpu / n * 1e6, harness_cpu_s=harness)
    # per input the node took (accepted or rejected): under load many are never processed, and
    # CPU per input sent then falls with the loss (a node that drops more looks cheaper)
    r["cpu_us_per_processed"] = cpu / max(1, n - r["lost"]) * 1e6
    r["checkpoint"] = got["diag"].get("checkpoint", "")
    r["queries"] = got["diag"].get("queries_published", "off")
    r["ids_skipped"] = got["diag"].get("decision_ids_skipped", "0")  # the node's own count of the same promise
    r["storage"] = storage(r["checkpoint"])
    r["callback"] = timed.get("callbacks", {})
    r["callback_us_per_input"] = sum(c["total_ms"] for c in r["callback"].values()) * 1e3 / max(1, n - r["lost"])
    r["layers"] = json.loads(layers.read_text()) if layers.exists() else {}
    r["threads"] = {k: v for k, v in threads.items() if v > 0}


def storage(checkpoint: str) -> str:
    """What the node's /diagnostics "checkpoint" value says it writes: the journal (issue 18:
    "ok: PATH (journal: N commits, ...)"), the single-file checkpoint of before ("ok: PATH (N
    writes)") or nothing ("disabled")."""
    if checkpoint == "disabled":
        return "none"
    if "(journal:" in checkpoint:
        return "snapshot + journal"
    if checkpoint.endswith(" writes)"):
        return "single-file checkpoint"
    return f"unknown ({checkpoint[:80]})"


def _check_node_ran_with(got: dict, model: str, executor: str, state_file: str) -> None:
    """What the bench prints must be what the node ran with: its parameters (from its
    get_parameters service) and its /diagnostics "checkpoint" and "model_file" values."""
    params, diag = got.get("params", {}), got["diag"]
    want = {"executor": executor, "state_file": state_file, "model_file": model}
    if params != want:
        raise SystemExit(f"bench_node: the node runs with {params}, not {want}")
    checkpoint = str(diag.get("checkpoint", ""))
    ok = checkpoint.startswith(f"ok: {state_file} ") if state_file else checkpoint == "disabled"
    if not ok or diag.get("model_file") != model:
        raise SystemExit(
            f"bench_node: the node's diagnostics say checkpoint {checkpoint!r}, model {diag.get('model_file')!r}"
        )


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
        "duplicates": int(d.get("duplicates_dropped", 0)),
        # what the middleware lost, counted by the node (the key appears once it is not 0; an
        # older node has none); ``lost`` minus it is what no counter saw
        "dropped": _count(d, "inputs_dropped_by_middleware"),
        "accepted_diag": accepted,
        "decisions": len(opens),
        "decisions_without_recommendation": len(opens) - sum(1 for k in range(len(opens)) if k + 1 in first),
        "p50_ms": percentile_ms(latency, 50) if latency else float("nan"),
        "p99_ms": percentile_ms(latency, 99) if latency else float("nan"),
        "p50_from_stamp_ms": percentile_ms(raw, 50) if raw else float("nan"),
        "p99_from_stamp_ms": percentile_ms(raw, 99) if raw else float("nan"),
        "rss_mb": rss,
        "last_rejection": d.get("last_rejection", ""),
    }


def _count(diag: dict, key: str) -> int:
    """A diagnostics count (0 when absent or not a number: "not reported by this RMW")."""
    value = str(diag.get(key, "0"))
    return int(value) if value.isdigit() else 0


def scene_multi_producer(args, model: str, work: Path) -> int:
    codes: list[tuple[str, Path, tuple[str, ...]]] = [("this checkout", REPO_ROOT, ())]
    codes += [("--against", Path(args.against).resolve(), ())] if args.against else []
    codes += [(f"this checkout {v}", REPO_ROOT, _variant_params(v)) for v in args.variant]
    print(
        f"multi-producer scene: 3 producer processes (planner, perception, hmi), {args.mp_rate:.0f} messages/s "
        f"combined, jitter 0..{args.jitter_ms:g} ms per message, {args.duration:g} s per run; "
        f"state file: {'on' if args.state_file else 'off'}; CPU hogs: {args.cpu_hog}; "
        f"executor: {args.executor}; load average {load_average()}",
        flush=True,
    )
    interfaces = {"typed": (False,), "std": (True,), "both": (False, True)}[args.interfaces]
    runs: list[tuple[str, dict]] = []
    keys: list[tuple[int, bool]] = []  # (which node of ``codes``, std_msgs) of each run
    floors: list[float] = []  # --floor: each round's empty raw subscriber, µs per message
    with cpu_hogs(args.cpu_hog):
        for round_ in range(args.rounds):
            for k, (label, code, variant) in enumerate(codes):
                for std_msgs in interfaces:
                    ns = f"{args.namespace}_{'std' if std_msgs else 'typed'}_{round_}_{k}"
                    r = run_multi_producer(ns, model, args, work, std_msgs, code, variant=variant)
                    print_run(r, std_msgs, label if len(codes) > 1 else "", code)
                    if args.layers:
                        print_layers(r)
                    runs.append((f"{label} {'std' if std_msgs else 'typed'} #{round_ + 1}", r))
                    keys.append((k, std_msgs))
            if args.floor:
                floors.append(_receive_floor(args, work))
    print_table(runs, args)
    print_ratios(runs, keys, [label for label, _, _ in codes])
    if args.floor:
        print_floor_ratios(runs, keys, [label for label, _, _ in codes], floors)
    return 0


def _receive_floor(args, work: Path) -> float:
    """The round's receive floor: an empty raw subscriber on this scene's producers, spun as the
    node spins (the executor's own loop), µs per message."""
    from bench_receive_floor import describe, measure  # it imports this module's producers

    m = measure("raw_until", args.duration, work, rate=args.mp_rate, jitter_ms=args.jitter_ms)
    print(f"receive floor, {describe(m)}", flush=True)
    return m["us_per_message"]


def _variant_params(variant: str) -> tuple[str, ...]:
    """``--variant``'s ``a:=1,b:=2`` as node parameters; one bounded line for anything else."""
    params = tuple(p.strip() for p in variant.split(",") if p.strip())
    for p in params:
        name, sep, value = p.partition(":=")
        if not sep or not name.isidentifier() or not value:
            raise SystemExit(f"bench_node: --variant {variant[:80]!r}: expected NAME:=VALUE[,NAME:=VALUE]")
    return params
