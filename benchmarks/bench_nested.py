#!/usr/bin/env python3
"""Time of ``wbt select --nested`` (5 outer folds x 3 repeats, each a 5 x 20 inner selection),
and the convergence tolerance's effect on the selection's scores.

    WBT_STUDY_DATA=/path/to/study2023 .venv/bin/python benchmarks/bench_nested.py [--processes 1 2]
    WBT_STUDY_DATA=/path/to/study2023 .venv/bin/python benchmarks/bench_nested.py --tolerances 1e-6 1e-8 1e-10
    WBT_STUDY_DATA=/path/to/study2023 .venv/bin/python benchmarks/bench_nested.py --against /tmp/main --processes 2

Default mode: the nested run with the shipped selection as the optimistic row, once per
``--processes`` value; prints wall and CPU seconds (this process and its workers), the load
average before and after, and checks that every run's choices and log-losses are the same.
Target: <= 60 s wall on the 2-core machine when it is quiet.  The machine is shared: under load
the wall time says little (other agents' processes take the cores), the CPU seconds much more.

``--against DIR``: the same nested run of another checkout (e.g. ``git archive main | tar -x -C
DIR``), alternating with this one in one invocation, each in its own process (``--rounds``
times): wall and CPU seconds of both, their ratios (this / other) and whether the choices are the
same and by how much any log-loss differs -- the project's benchmark rule (ratios against the
previous main in the same invocation; under load the ratio says more than either figure).

``--tolerances``: one non-nested selection (``wbt select``'s 5 x 20 folds, seed 1) per
tolerance; for each, the CPU seconds, the choices, and the largest change of any candidate's
held-out score (nats per repeat) against the tightest tolerance given -- the justification of
:data:`wbt_ros.fitting.estimators.family_tables.FIT_TOL`.

``--tolerances ... --nested``: the whole nested run (``--processes``' first value) per tolerance
instead: wall and CPU seconds, the load, every outer fold's choices and every model's nested
log-loss (nats per event), and against the tightest tolerance how many outer-fold choices differ
and the largest log-loss difference -- what the tolerance does to the figures the report prints.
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
        if args.results:
            Path(args.results).write_text(json.dumps({"choices": key[0], "models": key[1]}))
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


def _one_run(root: Path, args, n: int) -> dict:
    """One nested run of the checkout at ``root`` in a fresh process: its bench's JSON."""
    import subprocess
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "run.json"
        cmd = [sys.executable, str(Path(__file__).resolve()), "--code", str(root), "--data", args.data]
        cmd += ["--processes", str(n), "--quiet", "--json", str(out), "--results", str(Path(tmp) / "res.json")]
        subprocess.run(cmd, check=True, cwd=tmp, stdout=subprocess.DEVNULL)
        run = json.loads(out.read_text())["runs"][0]
        run["result"] = json.loads((Path(tmp) / "res.json").read_text())
        return run


def against_runs(args) -> dict:
    """Alternating nested runs of this checkout and ``--against``'s (module doc)."""
    other = Path(args.against).resolve()
    if not (other / "wbt_ros" / "fitting" / "selection" / "nested.py").is_file():
        raise SystemExit(f"--against {other}: no wbt_ros/fitting/selection/nested.py there")
    rows = []
    for n in args.processes:
        for r in range(args.rounds):
            pair = {name: _one_run(root, args, n) for name, root in (("other", other), ("this", ROOT))}
            a, b = pair["this"], pair["other"]
            ra, rb = a.pop("result"), b.pop("result")
            diffs = [abs(ra["models"][m][t] - rb["models"][m][t]) for m in ra["models"] for t in ra["models"][m]]
            row = {
                "processes": n,
                "round": r,
                "this": a,
                "other": b,
                "wall_ratio": round(a["wall_seconds"] / b["wall_seconds"], 3),
                "cpu_ratio": round(a["cpu_seconds"] / b["cpu_seconds"], 3),
                "same_choices": ra["choices"] == rb["choices"],
                "max_log_loss_difference": max(diffs),
            }
            rows.append(row)
            print(json.dumps(row), flush=True)
    return {"mode": "against", "other": str(other), "cpus": os.cpu_count(), "runs": rows}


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


def _labels_and_losses(res: dict) -> tuple[list[dict], dict]:
    """A nested result's outer-fold choices (CPD -> label per rule, repeat, fold) and every model's
    log-loss per target (nats per scored event)."""
    losses = {m: {t: v["log_loss"] for t, v in d.items()} for m, d in res["models"].items()}
    return res["choices"], losses


def nested_tolerance_runs(args) -> dict:
    """One whole nested run per tolerance, each compared with the tightest (module doc)."""
    from wbt_ros.fitting.selection import cpd_selection as SEL
    from wbt_ros.fitting.selection.nested import NestedConfig, nested_selection
    from wbt_ros.model import load_model
    from wbt_ros.paths import SELECTED_MODEL

    df = _events(args.data)
    shipped = SEL.choices_from_model(load_model(SELECTED_MODEL))
    rows, results = [], {}
    for tol in sorted(args.tolerances, reverse=True):
        load_before = os.getloadavg()
        t0, c0 = time.perf_counter(), _cpu()
        cfg = NestedConfig(processes=args.processes[0], progress=not args.quiet, tol=tol)
        res = nested_selection(df, cfg, shipped)
        wall, cpu = time.perf_counter() - t0, _cpu() - c0
        results[tol] = _labels_and_losses(res)
        rows.append(
            {
                "tolerance": tol,
                "inner_tolerance": res["meta"]["inner_tolerance"],  # what the inner selections ran at
                "processes": cfg.processes,
                "wall_seconds": round(wall, 1),
                "cpu_seconds": round(cpu, 1),
                "load_before": [round(x, 2) for x in load_before],
                "load_after": [round(x, 2) for x in os.getloadavg()],
                "log_loss": results[tol][1],
            }
        )
        print(json.dumps({k: v for k, v in rows[-1].items() if k != "log_loss"}), flush=True)
    tight = min(args.tolerances)
    ref_choices, ref_losses = results[tight]
    for row in rows:
        choices, losses = results[row["tolerance"]]
        cpds = [k for k in ref_choices[0] if k not in ("rule", "repeat", "fold")]
        # one row per (rule, outer repeat, outer fold); a choice is one CPD's label in one row
        row["outer_choices"] = len(choices) * len(cpds)
        row["outer_choices_differing"] = sum(a[k] != b[k] for a, b in zip(choices, ref_choices) for k in cpds)
        row["max_log_loss_difference_vs_tightest"] = max(
            abs(losses[m][t] - ref_losses[m][t]) for m in losses for t in losses[m]
        )
        print(json.dumps({k: v for k, v in row.items() if k != "log_loss"}), flush=True)
    return {"mode": "nested tolerances", "cpus": os.cpu_count(), "tightest": tight, "runs": rows}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--data", default=os.environ.get("WBT_STUDY_DATA"), help="study folder (or $WBT_STUDY_DATA)")
    p.add_argument("--processes", type=int, nargs="+", default=[os.cpu_count() or 1])
    p.add_argument("--tolerances", type=float, nargs="+", help="sweep the fit tolerance instead (one selection each)")
    p.add_argument("--nested", action="store_true", help="--tolerances: the whole nested run per tolerance")
    p.add_argument("--json", help="also write the results here")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--against", help="another checkout to time alternately with this one (ratios)")
    p.add_argument("--rounds", type=int, default=1, help="--against: pairs of runs per --processes value (1-10)")
    p.add_argument("--results", help=argparse.SUPPRESS)  # --against's child runs: choices and log-losses
    p.add_argument("--code", help=argparse.SUPPRESS)  # --against's child runs: the checkout whose wbt_ros runs
    args = p.parse_args(argv)
    if args.code:
        sys.path.insert(0, str(Path(args.code).resolve()))  # before any wbt_ros import (all are lazy)
    if not args.data:
        p.error("the study data is needed: --data PATH or $WBT_STUDY_DATA")
    if not 1 <= args.rounds <= 10:
        p.error(f"--rounds must be in [1, 10], got {args.rounds}")
    if args.against:
        out = against_runs(args)
    else:
        if args.nested and not args.tolerances:
            p.error("--nested goes with --tolerances (the plain run is already nested)")
        if args.tolerances:
            out = nested_tolerance_runs(args) if args.nested else tolerance_runs(args)
        else:
            out = nested_runs(args)
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
