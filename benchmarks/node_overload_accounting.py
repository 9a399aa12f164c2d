"""Every message accounted for under overload (issue 28 item 6): three producer processes send
``--rate`` messages/s combined (default 20,000) for ``--duration`` s (default 10) to one node,
and the node's counters must add up: ``sent = accepted + rejected + duplicates + dropped by
the middleware`` (``inputs_dropped_by_middleware``, node/input_drops.py).  ``--against DIR``
also runs DIR's node (e.g. a checkout of main, whose keep-last inputs lose messages no counter
sees).  Exit 1 when this checkout's node leaves any message unaccounted.

    .venv/bin/python benchmarks/node_overload_accounting.py [--rate 20000] [--duration 10] [--against ../main]

Figures (with the load average) in docs/performance.md, "Overload: every message accounted for".
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from node_contention import load_average  # noqa: E402
from node_multi_producer import run_multi_producer  # noqa: E402
from node_setup import REPO_ROOT  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rate", type=float, default=20_000.0, help="messages/s, three producers combined")
    parser.add_argument("--duration", type=float, default=10.0, help="seconds of sending")
    parser.add_argument("--jitter-ms", type=float, default=50.0, help="max delay of a message after its stamp")
    parser.add_argument("--against", metavar="DIR", help="also run DIR's node")
    parser.add_argument(
        "--executor", choices=("events", "single_threaded"), default="events", help="the node's executor"
    )
    parser.add_argument("--std-msgs", action="store_true", help="the five std_msgs topics, not interaction/events")
    cli = parser.parse_args()
    args = argparse.Namespace(
        mp_rate=cli.rate,
        duration=cli.duration,
        jitter_ms=cli.jitter_ms,
        state_file=False,
        executor=cli.executor,
        query_costs="",
    )
    from wbt_ros.paths import DEFAULT_MODEL

    codes = [("this checkout", REPO_ROOT)] + ([("--against", Path(cli.against).resolve())] if cli.against else [])
    print(
        f"{cli.rate:.0f} msg/s from 3 producers for {cli.duration:g} s, "
        f"{'std_msgs' if cli.std_msgs else 'typed'}, executor {cli.executor}; load average {load_average()}",
        flush=True,
    )
    print(
        "| node | sent | accepted | rejected | duplicates | lost by the middleware (counted) | in no counter "
        "| published late by the producers (worst) | load before / after |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|---:|---|")
    failed = False
    with tempfile.TemporaryDirectory(prefix="wbt-overload-") as tmp:
        for label, code in codes:
            ns = f"/overload{os.getpid()}_{len(label)}"
            r = run_multi_producer(ns, str(DEFAULT_MODEL), args, Path(tmp), cli.std_msgs, code, idle_s=30.0)
            unaccounted = r["lost"] - r["dropped"]
            print(
                f"| {label} | {r['messages']} | {r['accepted']} | {r['rejected']} | {r['duplicates']} | "
                f"{r['dropped']} | {unaccounted} ({unaccounted / r['messages']:.1%}) | "
                f"{r['producers_late']} ({r['producers_worst_ms'] / 1e3:.1f} s) | "
                f"{r['load_before'].split()[0]} / {r['load_after'].split()[0]} |",
                flush=True,
            )
            failed |= label == "this checkout" and unaccounted != 0
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
