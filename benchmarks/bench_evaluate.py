#!/usr/bin/env python3
"""Wall time of ``wbt evaluate``'s work: 5-fold x 100-repeat grouped CV on the study data.

    /work/venv/bin/python benchmarks/bench_evaluate.py [--data PATH] [--repeats 100] [--folds 5]

Uses ``--data`` or ``$WBT_STUDY_DATA`` (the study folder); without either, a synthetic log of
299 riders x 4 events sampled from a random model (said so in the output).  Times, separately,
loading the data, the model-only run (paper protocol, one-step and open-loop metrics, all
structure log-likelihoods) and the full run with the baselines (persistence, majority,
logistic regression, Beta reputation) and the full run plus the second model's CPD families
(``params/selected_model.yaml``, refitted on every fold).  Target: full run with families <= 10 s
on the 2-core machine.  One run each; the machine is shared, so expect noise: the load average is
printed, and so is the process's CPU time, which other users' load inflates far less than wall time
(the work is single-threaded: BLAS is held to one thread).
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default=os.environ.get("WBT_STUDY_DATA"))
    parser.add_argument("--folds", type=int, default=5)
    parser.add_argument("--repeats", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    # what evaluate() imports lazily, loaded before timing (as in a warm process)
    import scipy.optimize  # noqa: F401
    import sklearn.linear_model  # noqa: F401

    from wbt_ros.fitting.evaluate import EvaluationConfig, evaluate

    t0 = time.perf_counter()
    if args.data:
        from wbt_ros.fitting.study_data import load_events
        df = load_events(args.data)
        source = f"study data {args.data}"
    else:
        from wbt_ros.fitting.synthetic import sample_event_log
        from wbt_ros.model import random_model
        rng = np.random.default_rng(0)
        df = sample_event_log(random_model(rng), 299, rng)
        source = "synthetic (no --data / $WBT_STUDY_DATA): 299 riders x 4 events from a random model"
    load_s = time.perf_counter() - t0

    from wbt_ros.fitting.selection import choices_from_model
    from wbt_ros.model import load_model
    from wbt_ros.paths import SELECTED_MODEL

    choices = choices_from_model(load_model(SELECTED_MODEL))
    timings, cpu = {}, {}
    for label, baselines, selected in (("model only", False, None), ("model + baselines", True, None),
                                       ("+ selected families", True, choices)):
        t0, c0 = time.perf_counter(), time.process_time()
        result = evaluate(df, EvaluationConfig(folds=args.folds, repeats=args.repeats, seed=args.seed,
                                               baselines=baselines, selected=selected))
        timings[label] = time.perf_counter() - t0
        cpu[label] = time.process_time() - c0

    print(f"bench_evaluate: {args.folds}-fold x {args.repeats} repeats, {source}")
    print(f"  {result['meta']['participants']} participants, {result['meta']['events']} events; "
          f"python {platform.python_version()}, {os.cpu_count()} CPUs, load average "
          f"{os.getloadavg()[0]:.2f}")
    print(f"  load data            {load_s:7.2f} s")
    for label, seconds in timings.items():
        per = seconds / args.repeats
        print(f"  {label:<20} {seconds:7.2f} s wall, {cpu[label]:6.2f} s CPU  ({per * 1000:.0f} ms per repeat, "
              f"{per / args.folds * 1000:.1f} ms per fold)")
    total = load_s + timings["+ selected families"]
    verdict = "OK" if total <= 10.0 else "OVER"
    print(f"  total (load + full + families) {total:7.2f} s  target <= 10 s: {verdict} "
          f"(load average now {os.getloadavg()[0]:.2f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
