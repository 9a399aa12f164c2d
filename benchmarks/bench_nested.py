#!/usr/bin/env python3
"""Time of ``wbt select --nested`` (5 outer folds x 3 repeats, each a 5 x 20 inner selection),
and the convergence tolerance's effect on the selection's scores.

    WBT_STUDY_DATA=/path/to/study2023 .venv/bin/python benchmarks/bench_nested.py [--processes 1 2]
    WBT_STUDY_DATA=/path/to/study2023 .venv/bin/python benchmarks/bench_nested.py --tolerances 1e-6 1e-8 1e-10

Default mode: the nested run with the shipped selection as the optimistic row, once per
``--processes`` value; prints wall and CPU seconds (this process and its workers), the load
average before and after, and checks that every run's choices and log-losses are the same.
Target: <= 60 s wall on the 2-core machine when it is quiet.  The machine is shared: under load
the wall time says little (other agents' processes take the cores), the CPU seconds much more.

``--tolerances``: one non-nested selection (``wbt select``'s 5 x 20 folds, seed 1) per
tolerance; for each, the CPU seconds, the choices, and the largest change of any candidate's
held-out score (nats per repeat) against the tightest tolerance given -- the justification of
:data:`wbt_ros.fitting.estimators.family_tables.FIT_TOL`.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def _events(data: str):
    from wbt_ros.fitting.data.study_data import load_events

    return load_events(data)


def _cpu() -> float:
    from wbt_ros.fitting.selection.outer_runs import cpu_seconds

    return cpu_seconds()


def nested_runs(args) -> dict:
    from wbt_ros.fitting.selection import cpd_selection as SEL
    from wbt_ros.fitting.selection.nested import NestedConfig, nested_selection
    from wbt_ros.model import load_model
    from wbt_ros.paths import SELECTED_MODEL

    df = _events(args.data)
    shipped = SEL.choices_from_model(load_model(SELECTED_MODEL))
    runs, reference = [], None
    for n in args.processes:
        load_before = os.getloadavg()
        t0, c0 = time.perf_counter(), _cpu()
        res = nested_selection(df, NestedConfig(processes=n, progress=not args.quiet), shipped)
        wall, cpu = time.perf_counter() - t0, _cpu() - c0
        key = (res["choices"], {m: {t: v["log_loss"] for t, v in d.items()} for m, d in res["models"].items()})
        same = reference is None or key == reference
        reference = reference or key
        runs.append(
            {
                "processes": n,
                "wall_seconds": round(wall, 1),
                "cpu_seconds": round(cpu, 1),
                "seconds_per_selection": res["meta"]["seconds_per_selection"],
                "load_before": [round(x, 2) for x in load_before],
                "load_after": [round(x, 2) for x in os.getloadavg()],
                "same_result_as_first": same,
            }
        )
        print(json.dumps(runs[-1]), flush=True)
    return {"mode": "nested", "cpus": os.cpu_count(), "runs": runs}


def tolerance_runs(args) -> dict:
    from threadpoolctl import threadpool_limits

    from wbt_ros.fitting.data.event_arrays import EventArrays
    from wbt_ros.fitting.selection import cpd_selection as SEL

    ev = EventArrays.from_log(_events(args.data))
    scores, rows = {}, []
    for tol in sorted(args.tolerances, reverse=True):
        c0 = _cpu()
        with threadpool_limits(limits=1):
            sel = SEL.select(ev, 5, 20, 1, tol=tol)
        cpu = _cpu() - c0
        scores[tol] = {(c.section, c.spec.variable, cand): mean for c in sel["cpds"] for cand, mean, _, _ in c.scores}
        rows.append(
            {
                "tolerance": tol,
                "cpu_seconds": round(cpu, 1),
                "choices": {k: v.label() for k, v in SEL.choices_of(sel).items()},
            }
        )
    tight = min(args.tolerances)
    ref = scores[tight]
    # per CPD: the margin of the best candidate over the runner-up at the tightest tolerance (what
    # a tolerance's error must stay below for the choice not to move)
    margins = {}
    for cpd in {k[:2] for k in ref}:
        top = sorted((v for k, v in ref.items() if k[:2] == cpd), reverse=True)
        margins[cpd] = top[0] - top[1] if len(top) > 1 else float("inf")
    for row in rows:
        diffs = {k: abs(v - ref[k]) for k, v in scores[row["tolerance"]].items()}
        worst = max(diffs, key=diffs.get)
        row["max_score_change_vs_tightest"] = diffs[worst]
        row["worst_candidate"] = f"{worst[0]}/{worst[1]}: {worst[2].label()}"
        row["smallest_margin_best_vs_runner_up"] = min(margins.values())
        row["max_change_among_top5_per_cpd"] = max(
            diffs[k] for cpd in margins for k in sorted((k for k in ref if k[:2] == cpd), key=lambda k: -ref[k])[:5]
        )
        row["same_choices_as_tightest"] = row["choices"] == next(r["choices"] for r in rows if r["tolerance"] == tight)
        print(json.dumps({k: v for k, v in row.items() if k != "choices"}), flush=True)
    return {"mode": "tolerances", "tightest": tight, "runs": rows}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--data", default=os.environ.get("WBT_STUDY_DATA"), help="study folder (or $WBT_STUDY_DATA)")
    p.add_argument("--processes", type=int, nargs="+", default=[os.cpu_count() or 1])
    p.add_argument("--tolerances", type=float, nargs="+", help="sweep the fit tolerance instead (one selection each)")
    p.add_argument("--json", help="also write the results here")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    args = p.parse_args(argv)
    if not args.data:
        p.error("the study data is needed: --data PATH or $WBT_STUDY_DATA")
    out = tolerance_runs(args) if args.tolerances else nested_runs(args)
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
