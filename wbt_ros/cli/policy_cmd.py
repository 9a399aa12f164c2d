"""``wbt policy``: the decision rule of a model with no evidence (the paper's policy analysis)."""

from __future__ import annotations

import argparse
from pathlib import Path

from . import CLIError, policy_asking
from .common import add_decision_arguments, add_model_argument

HELP = "print expected utilities, value of information and policy tables of a model"
DESCRIPTION = (
    HELP
    + """.

For the first scooter decision with no evidence (the model's initial state) it prints:
  * EU(unyield), EU(yield) and the recommended action for --objective / --yield-cost;
  * the value of information (expected utility gain) of observing w[k-1], t[k-1] or i[k];
  * the optimal action for each known bin of the previous well-being w[k-1] and for each
    known rider intention;
  * a cost sweep for the trade-off objective U = w + wO - C (C from 0 to 1 in steps of 0.05):
    the action with no evidence and per w[k-1] bin (the paper's Fig. 6).
Ties recommend yield.

--asking F.png (with --data or $WBT_STUDY_DATA) adds the study's value of asking: at every
logged decision with a stated intention, the recommendation with the intention observed against
with it marginalised from the belief, how often they differ and the realised value of having
asked (EU of the informed minus the uninformed decision, both under the informed belief), beside
the value of information expected before the answer; wellbeing, trust and tradeoff at
--yield-cost; rider-bootstrap intervals.
"""
)

COST_STEP = 0.05


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.formatter_class = argparse.RawDescriptionHelpFormatter
    add_model_argument(p)
    add_decision_arguments(p)
    p.add_argument("--json", metavar="OUT", help="also write the same tables to OUT (JSON)")
    p.add_argument("--force", action="store_true", help="replace existing --json / --asking files")
    policy_asking.add_arguments(p)


def policy_report(model, objective: str, yield_cost: float) -> dict:
    """Everything ``wbt policy`` prints, as plain JSON-ready data."""
    # imported on use: keeps numpy out of `wbt --help`
    import numpy as np

    from ..engine import CompiledModel, prior
    from ..engine import decision as D
    from ..model.definition import ACTION_STATES, VARIABLES

    cm = CompiledModel.from_model(model)
    b = prior(cm)
    rec = D.recommend(cm, b, objective, yield_cost)
    costs = np.round(np.arange(0.0, 1.0 + 1e-9, COST_STEP), 10)
    sweep = D.policy_cost_sweep(cm, b, costs)
    bins = list(VARIABLES["w"][1])
    name = lambda a: ACTION_STATES[a] if a >= 0 else "impossible"  # noqa: E731
    return {
        "model_fingerprint": cm.fingerprint,
        "objective": objective,
        "yield_cost": float(yield_cost),
        "no_evidence": {
            "expected_utility": {"unyield": float(rec.expected_utility[0]), "yield": float(rec.expected_utility[1])},
            "action": rec.action_name,
        },
        "value_of_information": D.value_of_information(cm, b, objective, yield_cost),
        "policy_by_w_bin": {bins[x]: name(a) for x, a in enumerate(D.policy_by_bin(cm, b, "w", objective, yield_cost))},
        "policy_by_intention": {
            ACTION_STATES[i]: name(a) for i, a in D.policy_by_intention(cm, b, objective, yield_cost).items()
        },
        "tradeoff_cost_sweep": [
            {
                "yield_cost": float(c),
                "no_evidence": name(int(sweep["none"][n])),
                "by_w_bin": {bins[x]: name(int(a)) for x, a in enumerate(sweep["by_w_bin"][n])},
            }
            for n, c in enumerate(costs)
        ],
    }


def report_lines(rep: dict, model_path: str) -> list[str]:
    eu = rep["no_evidence"]["expected_utility"]
    lines = [
        f"model: {model_path}  (fingerprint {rep['model_fingerprint'][:12]})",
        f"objective: {rep['objective']}  yield_cost: {rep['yield_cost']:g}",
        "",
        "no evidence (first scooter decision):",
        f"  EU(unyield) = {eu['unyield']:.6f}   EU(yield) = {eu['yield']:.6f}   -> {rep['no_evidence']['action']}",
        "",
        "value of information (expected utility gain from observing before deciding):",
    ]
    lines += [f"  {var:<7} {v:.6f}" for var, v in rep["value_of_information"].items()]
    lines += ["", "optimal action given the previous well-being w[k-1]:"]
    lines += [f"  w[k-1] = {b}: {a}" for b, a in rep["policy_by_w_bin"].items()]
    lines += ["", "optimal action given the rider's intention i[k]:"]
    lines += [f"  i[k] = {i}: {a}" for i, a in rep["policy_by_intention"].items()]
    bins = list(rep["policy_by_w_bin"])
    short = {"yield": "Y", "unyield": "U", "impossible": "-"}
    lines += [
        "",
        "trade-off U = w + wO - C (C = cost of yielding); Y = yield, U = unyield:",
        f"  {'C':>5}  {'none':>4}  " + " ".join(f"w={b}" for b in bins),
    ]
    for row in rep["tradeoff_cost_sweep"]:
        lines.append(
            f"  {row['yield_cost']:5.2f}  {short[row['no_evidence']]:>4}  "
            + " ".join(f"{short[row['by_w_bin'][b]]:>5}" for b in bins)
        )
    return lines


def run(args) -> int:
    # imported on use: keeps numpy, json (~2 ms each) out of `wbt --help`
    import json

    from ..engine.decision import check_objective
    from ..model import load_model
    from ..model.model_file import write_atomic

    if args.json and Path(args.json).exists() and not args.force:
        raise CLIError(f"{args.json}: exists; pass --force to replace it")
    try:
        check_objective(args.objective, args.yield_cost)
    except ValueError as exc:
        raise CLIError(str(exc)) from None
    policy_asking.check(args)
    model = load_model(args.model)
    rep = policy_report(model, args.objective, args.yield_cost)
    print("\n".join(report_lines(rep, args.model)))
    if args.json:
        write_atomic(Path(args.json), json.dumps({"model": str(args.model), **rep}, indent=2) + "\n")
        print(f"\nwrote {args.json}")
    if args.asking:
        policy_asking.run(args, model)
    return 0
