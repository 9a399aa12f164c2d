"""What ``bench_node.py --scene multi-producer`` prints (``node_multi_producer``): each run's line,
its layers and threads (``--layers``), the runs side by side, and the per-round ratios against the
other nodes of the invocation (``--against``, ``--variant``)."""

from __future__ import annotations

import statistics
from pathlib import Path


def callback_cell(r: dict) -> str:
    """CPU p50 / p99 µs of each timed callback that ran (timed_node.py; wall p99 in brackets),
    e.g. ``wake 61 / 240 (900)``."""
    short = {"_on_event": "event", "_on_input": "std input", "_on_wake": "wake", "_on_advance": "tick"}
    short.update({k.lstrip("_"): v for k, v in short.items()})
    cells = [
        f"{short.get(k, k)} {c['p50_us']:.0f} / {c['p99_us']:.0f} ({c.get('wall_p99_us', float('nan')):.0f})"
        for k, c in r["callback"].items()
        if c["count"]
    ]
    return ", ".join(cells) or "not measured"


def verdict(ratios: list[float]) -> str:
    """What per-round ratios (this checkout / the other, same round) say: a tie unless every
    round points the same way, and nothing from one round (a lone pair moves with the host)."""
    if len(ratios) < 2:
        return "one round: no verdict (--rounds 2 or more)"
    if all(x < 1 for x in ratios):
        return "this checkout lower in every round"
    if all(x > 1 for x in ratios):
        return "this checkout higher in every round"
    return "a tie (the rounds disagree)"


def print_ratios(runs: list, keys: list[tuple[int, bool]], labels: list[str]) -> None:
    """Per round, the node CPU per input of each other node (``--against``, ``--variant``) against
    this checkout's run of the same round: alternate runs share the machine's state of the moment
    (a lone figure moves by about ±30 % with the host, docs/performance.md), so only these pairs
    compare.  The verdict says a tie unless every round points the same way."""
    for k in range(1, len(labels)):
        for std_msgs in sorted({s for _, s in keys}):
            ours = [r for (_, r), key in zip(runs, keys) if key == (0, std_msgs)]
            theirs = [r for (_, r), key in zip(runs, keys) if key == (k, std_msgs)]
            for what, field in (("node CPU", "cpu_us_per_input"), ("callbacks", "callback_us_per_input")):
                ratios = [a[field] / b[field] for a, b in zip(ours, theirs) if b[field] > 0]
                if not ratios:
                    continue
                print(
                    f"{what} per input, this checkout / {labels[k]} ({'std' if std_msgs else 'typed'}), per round: "
                    f"{' '.join(f'{x:.2f}' for x in ratios)}; median {statistics.median(ratios):.2f}; "
                    f"{verdict(ratios)}",
                    flush=True,
                )


def print_floor_ratios(runs: list, keys: list[tuple[int, bool]], labels: list[str], floors: list[float]) -> None:
    """``--floor``: per round, each node's CPU per input (typed) over the receive floor measured
    in the same round (an empty raw subscriber on the same producers, µs per message): a figure
    that moves less with the host than either alone, since both pay the same middleware."""
    print("receive floor per round (us per message): " + " ".join(f"{f:.0f}" for f in floors), flush=True)
    for k, label in enumerate(labels):
        ours = [r for (_, r), key in zip(runs, keys) if key == (k, False)]
        ratios = [r["cpu_us_per_input"] / f for r, f in zip(ours, floors) if f > 0]
        if ratios:
            print(
                f"node CPU per input over the receive floor, {label} (typed), per round: "
                f"{' '.join(f'{x:.2f}' for x in ratios)}; median {statistics.median(ratios):.2f}",
                flush=True,
            )


def print_table(runs: list, args) -> None:
    """The runs side by side (one column each), as docs/performance.md shows them."""

    def ms(r, key):
        return f"{r[key]:.1f}" if r["decisions_without_recommendation"] == 0 else "n/a"

    rows = [
        ("valid events lost (rejected + never processed)", lambda r: f"{r['rejected'] + r['lost']}"),
        ("  of which rejected as too old", lambda r: f"{r['too_old']}"),
        (
            "  of which lost by the middleware, counted / in no counter",
            lambda r: f"{r['dropped']} / {r['lost'] - r['dropped']}",
        ),
        (
            "  events the producers published > reorder window after their stamp (max ms)",
            lambda r: f"{r['producers_late']} ({r['producers_worst_ms']:.0f})",
        ),
        ("decisions without a recommendation", lambda r: f"{r['decisions_without_recommendation']}"),
        ("  decision ids skipped (node's diagnostics)", lambda r: str(r.get("ids_skipped", "n/a"))),
        (
            "stamp-to-recommendation p50 / p99 ms",
            lambda r: f"{ms(r, 'p50_from_stamp_ms')} / {ms(r, 'p99_from_stamp_ms')}",
        ),
        ("send-to-recommendation p50 / p99 ms", lambda r: f"{ms(r, 'p50_ms')} / {ms(r, 'p99_ms')}"),
        ("node CPU per input (us)", lambda r: f"{r['cpu_us_per_input']:.0f}"),
        ("node CPU per input processed (us)", lambda r: f"{r['cpu_us_per_processed']:.0f}"),
        ("node callback CPU per input processed (us, in-process)", lambda r: f"{r['callback_us_per_input']:.0f}"),
        ("node callback CPU p50 / p99 (wall p99) us", callback_cell),
        ("storage (node's diagnostics)", lambda r: r["storage"]),
        ("queries published (node's diagnostics)", lambda r: str(r["queries"])),
        ("node RSS MB (first / last)", lambda r: f"{r['rss_mb'][0]:.0f} / {r['rss_mb'][-1]:.0f}"),
        (
            "load average before / after (1 min)",
            lambda r: f"{r['load_before'].split()[0]} / {r['load_after'].split()[0]}",
        ),
    ]
    print(
        f"\n{args.duration:g} s, {args.mp_rate:.0f} msg/s, 3 producers, jitter 0-{args.jitter_ms:g} ms; "
        f"state file {'on' if args.state_file else 'off'}; CPU hogs {args.cpu_hog}; executor {args.executor}",
        flush=True,
    )
    print("| measure | " + " | ".join(name.strip() for name, _ in runs) + " |")
    print("|---|" + "---:|" * len(runs))
    for label, cell in rows:
        print(f"| {label} | " + " | ".join(cell(r) for _, r in runs) + " |", flush=True)


def print_layers(r: dict) -> None:
    """``--layers``: each timed layer's calls and µs per call and per input processed (inclusive),
    then the node's CPU per thread."""
    processed = max(1, r["messages"] - r["lost"])
    for name, c in sorted(r["layers"].items(), key=lambda kv: -kv[1]["total_ms"]):
        if c["count"]:
            print(
                f"  {name:28s} {c['count']:8d} calls {c['total_ms'] * 1e3 / c['count']:8.1f} us/call "
                f"{c['total_ms'] * 1e3 / processed:8.1f} us/input",
                flush=True,
            )
    # the node process's threads (/proc, user + system; the executor's is the one named after
    # the script): what the callbacks above do not hold is the middleware's and rclpy's
    for name, cpu_s in sorted(r["threads"].items(), key=lambda kv: -kv[1]):
        print(f"  thread {name:21s} {cpu_s:8.2f} s CPU {cpu_s * 1e6 / processed:8.1f} us/input", flush=True)
    # /proc names every Python thread after the script: the harness's dump thread is in "python"
    print(f"  of it the harness's dump thread {r['harness_cpu_s'] * 1e6 / processed:8.1f} us/input", flush=True)
    # What the node would cost with an engine that took no time: its CPU per input processed
    # less the timeline's insert (inclusive: rewinds, appends, commit, outputs read).  Item 7's
    # target (issue 27) is out of the engine's reach whenever this alone is above it.
    insert = r["layers"].get("timeline.insert_batch")
    if insert and insert["count"]:
        engine_us = insert["total_ms"] * 1e3 / processed
        print(
            f"  without the timeline's insert: {r['cpu_us_per_processed'] - engine_us:.1f} us/input "
            f"(node {r['cpu_us_per_processed']:.1f} less insert_batch {engine_us:.1f})",
            flush=True,
        )


def print_run(r: dict, std_msgs: bool, label: str, code: Path) -> None:
    what = "std_msgs topics (stamped on arrival)" if std_msgs else "typed interaction/events"
    if label:
        what = f"[{label}: {code}] {what}"
    # Decision ids count the decisions the node opened: once one contributor 'scooter' is
    # rejected they no longer name the k-th decision sent, so latency is only meaningful
    # when every decision got its recommendation.
    timing = (
        f"send-to-recommendation p50 {r['p50_ms']:.2f} ms, p99 {r['p99_ms']:.2f} ms; "
        f"stamp-to-recommendation p50 {r['p50_from_stamp_ms']:.2f} ms, p99 {r['p99_from_stamp_ms']:.2f} ms"
        if r["decisions_without_recommendation"] == 0
        else "latency n/a (decisions lost)"
    )
    print(
        f"{what}: {r['messages']} messages, valid events lost {r['rejected'] + r['lost']}: rejected "
        f"{r['rejected']} (too old {r['too_old']}), never processed {r['lost']}; published by the producers "
        f"more than the reorder window after their stamp {r['producers_late']} (publish - stamp max "
        f"{r['producers_worst_ms']:.0f} ms); decisions {r['decisions']}, "
        f"without a recommendation {r['decisions_without_recommendation']}; {timing}; node CPU "
        f"{r['cpu_s']:.1f} s = {r['cpu_us_per_input']:.0f} us per input (the harness's dump thread's "
        f"{r['harness_cpu_s']:.2f} s not counted); node callbacks "
        f"{r['callback_us_per_input']:.0f} us per input, p50 / p99 us {callback_cell(r)}; node RSS "
        f"{' '.join(f'{x:.0f}' for x in r['rss_mb'])} MB; storage: {r['storage']}; checkpoint (node's "
        f"diagnostics): {r['checkpoint']}; load average before {r['load_before']}, after {r['load_after']}",
        flush=True,
    )
    if r["rejected"]:
        print(f"  last rejection: {r['last_rejection']}", flush=True)
