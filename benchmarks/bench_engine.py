#!/usr/bin/env python3
"""Time per event (belief update + recommendation): the engine versus pgmpy doing the same work.

    /work/venv/bin/python benchmarks/bench_engine.py            # or: .venv/bin/python ...

One "event" is one robot or scooter event (its contributor message, the rider's intention
when known, the action) followed by the recommendation for the next scooter decision
(objective tradeoff, C = 0.1, which needs w and wO).  Three implementations run over the
same random event sequences:

* engine: ``BeliefTracker`` (numpy, exact recursive filter);
* pgmpy VE: ``VariableElimination`` on the network unrolled over the events so far plus the
  next scooter slice, queried after each event with all evidence so far, as a filter written
  with pgmpy would (``P(w_k, t_k, wO_k | evidence)`` plus, for each action, ``P(w, wO)`` of
  the next scooter slice with ``aR`` fixed);
* pgmpy BP: the same queries with ``BeliefPropagation`` (what the paper's authors' scripts
  use); only on the first ``--bp-max-events`` events of the first ``--bp-sequences``
  sequences, because pgmpy's junction tree of the unrolled network grows with its length.

Building the pgmpy networks and inference objects (once per event) is *not* timed (in pgmpy's favour).  Every
pgmpy expected utility is checked against the engine's (|difference| < 1e-9), so the three
really do the same work.  Uses params/default_model.yaml when it exists, else a random model
(and says which).  Figures are from one run; the machine is shared, so expect noise.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
import warnings
from pathlib import Path

import numpy as np
from engine_setup import model_or_random  # puts the repository on sys.path

from wbt_ros.engine import BeliefTracker, Contributor, RiderIntention, RobotAction, ScooterAction
from wbt_ros.model import BIN_VALUES
from wbt_ros.model.definition import ACTION_STATES

OBJECTIVE, YIELD_COST = "tradeoff", 0.1


def random_sequences(rng: np.random.Generator, count: int, max_len: int = 10) -> list[list[tuple]]:
    """Each event: ("robot", action) or ("scooter", action, intention or None)."""
    out = []
    for _ in range(count):
        seq = []
        for _ in range(int(rng.integers(1, max_len + 1))):
            if rng.random() < 0.5:
                seq.append(("robot", int(rng.integers(2))))
            else:
                intention = int(rng.integers(2)) if rng.random() < 0.5 else None
                seq.append(("scooter", int(rng.integers(2)), intention))
        out.append(seq)
    return out


def messages(event: tuple) -> list:
    if event[0] == "robot":
        return [Contributor("robot"), RobotAction(event[1])]
    msgs = [Contributor("scooter")]
    if event[2] is not None:
        msgs.append(RiderIntention(event[2]))
    return msgs + [ScooterAction(event[1])]


def time_engine(model, sequences, repeats: int) -> tuple[np.ndarray, list[list[np.ndarray]]]:
    tracker = BeliefTracker(model, objective=OBJECTIVE, yield_cost=YIELD_COST)
    per_seq_msgs = [[messages(ev) for ev in seq] for seq in sequences]
    samples, eus = [], []
    clock = time.perf_counter_ns
    for rep in range(repeats):
        for seq in per_seq_msgs:
            tracker.reset()
            seq_eu = []
            for msgs in seq:
                t0 = clock()
                for m in msgs:
                    tracker.apply(m)
                rec = tracker.recommend()
                samples.append(clock() - t0)
                if rep == 0:
                    seq_eu.append(rec.expected_utility)
            if rep == 0:
                eus.append(seq_eu)
    return np.array(samples) / 1e3, eus


def pgmpy_filter_network(model, seq, k: int):
    """Network unrolled over the first ``k`` events plus an unobserved scooter slice ``p``
    after slice ``k`` (the next decision)."""
    from wbt_ros.model.pgmpy_export import add_event_slice, unrolled_network

    net = unrolled_network(model, [ev[0] for ev in seq[:k]])
    add_event_slice(net, model, "scooter", k, "p")
    net.check_model()
    return net


def time_pgmpy(model, sequences, engine_eus, engine_kind: str, max_events: int | None = None) -> np.ndarray:
    from pgmpy.inference import BeliefPropagation, VariableElimination

    cls = VariableElimination if engine_kind == "VE" else BeliefPropagation
    samples = []
    clock = time.perf_counter_ns
    for seq, seq_eus in zip(sequences, engine_eus):
        kwargs = {"show_progress": False}
        evidence: dict = {}
        for k, (ev, eu_engine) in enumerate(zip(seq, seq_eus), start=1):
            if max_events is not None and k > max_events:
                break
            infer = cls(pgmpy_filter_network(model, seq, k))  # not timed
            t0 = clock()
            if ev[0] == "robot":
                evidence[f"aO_{k}"] = ACTION_STATES[ev[1]]
            else:
                evidence[f"aR_{k}"] = ACTION_STATES[ev[1]]
                if ev[2] is not None:
                    evidence[f"i_{k}"] = ACTION_STATES[ev[2]]
            infer.query([f"w_{k}", f"t_{k}", f"wO_{k}"], evidence=dict(evidence), **kwargs)  # the belief
            eu = np.empty(2)
            for a in (0, 1):
                phi = infer.query(["w_p", "wO_p"], evidence={**evidence, "aR_p": ACTION_STATES[a]}, **kwargs)
                order = [phi.variables.index(v) for v in ("w_p", "wO_p")]
                p = np.transpose(phi.values, order)
                eu[a] = p.sum(axis=1) @ BIN_VALUES + p.sum(axis=0) @ BIN_VALUES - (YIELD_COST if a else 0.0)
            samples.append(clock() - t0)
            if not np.abs(eu - eu_engine).max() <= 1e-9:  # also catches NaN
                raise SystemExit(f"pgmpy {engine_kind} and the engine disagree: {eu} vs {eu_engine}")
    return np.array(samples) / 1e3


def stats(us: np.ndarray) -> dict:
    return {"events": int(us.size), "median_us": float(np.median(us)), "p99_us": float(np.percentile(us, 99))}


def report(res: dict) -> None:
    """The table, the ratios and the targets."""
    import pgmpy

    print(f"{'implementation':<30} {'events':>7} {'median us':>11} {'p99 us':>11}")
    for label, key in (
        ("engine (BeliefTracker)", "engine"),
        (f"pgmpy {pgmpy.__version__} VariableElimination", "pgmpy_ve"),
        (f"pgmpy {pgmpy.__version__} BeliefPropagation", "pgmpy_bp"),
    ):
        s = res[key]
        print(f"{label:<30} {s['events']:>7} {s['median_us']:>11.1f} {s['p99_us']:>11.1f}")
    ratio_ve, ratio_bp = res["ratio_ve_over_engine"], res["ratio_bp_over_engine"]
    print(f"\nmedian ratio pgmpy VE / engine: {ratio_ve:,.0f}x")
    print(
        f"median ratio pgmpy BP / engine: {ratio_bp:,.0f}x "
        f"(same events: first {res['bp_max_events']} of {res['bp_sequences']} sequences)"
    )
    ok_abs, ok_rel = res["engine"]["median_us"] <= 20.0, ratio_ve >= 50.0
    print(
        f"targets: engine median <= 20 us: {'met' if ok_abs else 'NOT met'}; "
        f">= 50x faster than pgmpy VE: {'met' if ok_rel else 'NOT met'}; load average {res['load_average']:.1f}"
    )


def parse_args(argv) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--model", help="model file (default: params/default_model.yaml if present, else random)")
    ap.add_argument("--sequences", type=int, default=40, help="random sequences of 1..10 events (default 40)")
    ap.add_argument("--engine-repeats", type=int, default=100, help="engine passes over the sequences (default 100)")
    ap.add_argument("--bp-sequences", type=int, default=10, help="sequences timed with BeliefPropagation (default 10)")
    ap.add_argument(
        "--bp-max-events",
        type=int,
        default=3,
        help="BeliefPropagation only on each sequence's first N events (default 3): pgmpy's junction "
        "tree of the unrolled network grows with its length (16 variables per clique at 5 events)",
    )
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", metavar="OUT", help="also write the figures as JSON (refuses an existing file)")
    return ap.parse_args(argv)


def main(argv=None) -> int:
    args = parse_args(argv)
    if args.json and Path(args.json).exists():
        print(f"bench_engine: error: {args.json}: exists", file=sys.stderr)
        return 2
    warnings.filterwarnings("ignore", category=FutureWarning)
    # pgmpy's BP divides evidence-reduced messages, 0/0 included; every result is checked below.
    warnings.filterwarnings("ignore", category=RuntimeWarning, module=r"pgmpy\.")

    rng = np.random.default_rng(args.seed)
    model, model_desc = model_or_random(args.model, rng, "bench_engine")
    sequences = random_sequences(rng, args.sequences)
    n_events = sum(map(len, sequences))

    print(f"model: {model_desc}")
    print(
        f"machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
        f"numpy {np.__version__}"
    )
    print(
        f"work per event: update + recommendation ({OBJECTIVE}, C = {YIELD_COST}); "
        f"{args.sequences} sequences, {n_events} events\n"
    )

    eng_us, eng_eus = time_engine(model, sequences, args.engine_repeats)
    ve_us = time_pgmpy(model, sequences, eng_eus, "VE")
    nb = min(args.bp_sequences, len(sequences))
    bp_us = time_pgmpy(model, sequences[:nb], eng_eus[:nb], "BP", args.bp_max_events)
    res = {"engine": stats(eng_us), "pgmpy_ve": stats(ve_us), "pgmpy_bp": stats(bp_us)}
    # Ratios over the same events: BP ran on the first events of the first sequences only.
    mask = np.concatenate([np.arange(len(s)) < (args.bp_max_events if n < nb else 0) for n, s in enumerate(sequences)])
    eng_first = eng_us.reshape(args.engine_repeats, n_events)[:, mask]
    res.update(
        ratio_ve_over_engine=res["pgmpy_ve"]["median_us"] / res["engine"]["median_us"],
        ratio_bp_over_engine=res["pgmpy_bp"]["median_us"] / float(np.median(eng_first)),
        model=model_desc,
        cores=os.cpu_count(),
        sequences=args.sequences,
        engine_repeats=args.engine_repeats,
        bp_sequences=nb,
        bp_max_events=args.bp_max_events,
        load_average=os.getloadavg()[0],
    )
    report(res)
    if args.json:
        from wbt_ros.model.model_file import write_atomic

        write_atomic(Path(args.json), json.dumps(res, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
