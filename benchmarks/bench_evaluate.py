#!/usr/bin/env python3
"""Wall time of ``wbt evaluate``'s work: 5-fold x 100-repeat grouped CV on the study data.

    .venv/bin/python benchmarks/bench_evaluate.py [--data PATH] [--repeats 100] [--folds 5]
    .venv/bin/python benchmarks/bench_evaluate.py --against /path/to/other/checkout [--rounds 2]

Uses ``--data`` or ``$WBT_STUDY_DATA`` (the study folder); without either, a synthetic log of
299 riders x 4 events sampled from a random model (said so in the output).  Times, separately,
loading the data, the model-only run (paper protocol, one-step and open-loop metrics, all
structure log-likelihoods), the full run with the baselines (persistence, majority, logistic
regression, Beta reputation) and the full run plus the second model's CPD families
(``params/selected_model.yaml``, refitted on every fold), and prints each stage's own share
(the difference to the stage before).  Target: full run with families <= 10 s on the 2-core
machine, one process.

The machine is shared, so expect noise: the load average is printed before and after, and so is
the process's CPU time, which other users' load inflates far less than wall time (the work is
single-threaded: BLAS is held to one thread).  ``--against DIR`` times another checkout's
``wbt_ros`` (e.g. main) in a subprocess, alternating with this one ``--rounds`` times, so both are
measured under the same conditions, and prints the ratios (each checkout refits its own
``params/selected_model.yaml``).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
STAGES = ("model only", "model + baselines", "+ selected families")


def _load(args):
    if args.data:
        from wbt_ros.fitting.data.study_data import load_events

        return load_events(args.data), f"study data {args.data}"
    from wbt_ros.fitting.data.synthetic import sample_event_log
    from wbt_ros.model import random_model

    rng = np.random.default_rng(0)
    return sample_event_log(random_model(rng), 299, rng), (
        "synthetic (no --data / $WBT_STUDY_DATA): 299 riders x 4 events from a random model"
    )


def measure(args) -> dict:
    """One timing of every stage in this process (``wbt_ros`` from ``args.code`` or this checkout)."""
    sys.path.insert(0, str(Path(args.code).resolve() if args.code else ROOT))
    # what evaluate() imports lazily, loaded before timing (as in a warm process)
    import scipy.optimize  # noqa: F401
    import scipy.special  # noqa: F401
    import sklearn.linear_model  # noqa: F401

    from wbt_ros.fitting.evaluation.evaluate import EvaluationConfig, evaluate
    from wbt_ros.fitting.selection.cpd_selection import choices_from_model
    from wbt_ros.model import load_model

    t0, c0 = time.perf_counter(), time.process_time()
    df, source = _load(args)
    out = {
        "source": source,
        "code": str(Path(sys.modules["wbt_ros"].__file__).parents[1]),
        "load": (time.perf_counter() - t0, time.process_time() - c0),
        "load_before": os.getloadavg()[0],
    }
    # each checkout's own second model (its families are what that checkout's evaluate refits)
    choices = choices_from_model(load_model(Path(args.code or ROOT) / "params" / "selected_model.yaml"))
    for label, baselines, selected in zip(STAGES, (False, True, True), (None, None, choices)):
        t0, c0 = time.perf_counter(), time.process_time()
        result = evaluate(
            df,
            EvaluationConfig(
                folds=args.folds, repeats=args.repeats, seed=args.seed, baselines=baselines, selected=selected
            ),
        )
        out[label] = (time.perf_counter() - t0, time.process_time() - c0)
    out["participants"], out["events"] = result["meta"]["participants"], result["meta"]["events"]
    out["load_after"] = os.getloadavg()[0]
    return out


def report(m: dict, args, title: str) -> None:
    print(f"{title}: {args.folds}-fold x {args.repeats} repeats, {m['source']}  [wbt_ros from {m['code']}]")
    print(
        f"  {m['participants']} participants, {m['events']} events; python {platform.python_version()}, "
        f"{os.cpu_count()} CPUs, load average {m['load_before']:.2f} before, {m['load_after']:.2f} after"
    )
    print(f"  load data            {m['load'][0]:7.2f} s wall, {m['load'][1]:6.2f} s CPU")
    previous = (0.0, 0.0)
    for label in STAGES:
        wall, cpu = m[label]
        per = wall / args.repeats
        print(
            f"  {label:<20} {wall:7.2f} s wall, {cpu:6.2f} s CPU  ({per * 1000:.0f} ms per repeat); "
            f"this stage alone {wall - previous[0]:6.2f} s wall, {cpu - previous[1]:6.2f} s CPU"
        )
        previous = (wall, cpu)
    total = m["load"][0] + m[STAGES[-1]][0]
    verdict = "OK" if total <= 10.0 else "OVER"
    print(
        f"  total (load + full + families) {total:7.2f} s wall, {m['load'][1] + m[STAGES[-1]][1]:6.2f} s CPU; "
        f"target <= 10 s wall: {verdict}"
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default=os.environ.get("WBT_STUDY_DATA"))
    parser.add_argument("--folds", type=int, default=5)
    parser.add_argument("--repeats", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--against", metavar="DIR", help="another checkout to time alternately (e.g. main)")
    parser.add_argument("--rounds", type=int, default=2, help="alternations with --against (default 2)")
    parser.add_argument("--code", metavar="DIR", help=argparse.SUPPRESS)  # where wbt_ros is imported from
    parser.add_argument("--json", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.json:
        print(json.dumps(measure(args)))
        return 0
    if not args.against:
        report(measure(args), args, "bench_evaluate")
        return 0
    base = [
        sys.executable,
        __file__,
        "--json",
        "--folds",
        str(args.folds),
        "--repeats",
        str(args.repeats),
        "--seed",
        str(args.seed),
    ] + (["--data", args.data] if args.data else [])
    runs: dict[str, list] = {"this": [], "against": []}
    for _ in range(args.rounds):
        for key, code in (("against", args.against), ("this", str(ROOT))):
            proc = subprocess.run(base + ["--code", code], capture_output=True, text=True)
            if proc.returncode:
                raise SystemExit(f"bench_evaluate: timing {code} failed:\n{proc.stderr.strip()}")
            line = proc.stdout
            runs[key].append(json.loads(line.strip().splitlines()[-1]))
    for key, title in (("against", f"against {args.against}"), ("this", "this checkout")):
        for n, m in enumerate(runs[key]):
            report(m, args, f"{title}, round {n + 1}")
    for label in STAGES:
        ratio_wall = [t[label][0] / a[label][0] for t, a in zip(runs["this"], runs["against"])]
        ratio_cpu = [t[label][1] / a[label][1] for t, a in zip(runs["this"], runs["against"])]
        print(
            f"  ratio this / against, {label:<20} wall "
            + ", ".join(f"{r:.2f}" for r in ratio_wall)
            + "; CPU "
            + ", ".join(f"{r:.2f}" for r in ratio_cpu)
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
