"""``wbt off-policy``: importance-sampling / doubly robust estimates of policies on the study."""

from __future__ import annotations

import argparse
from pathlib import Path

from . import CLIError
from .common import add_data_argument, add_model_argument, on_study

HELP = "off-policy evaluation on the study: w and t each policy would have produced (IS, WIS, DR)"
DESCRIPTION = (
    HELP
    + """.

The study assigned the scooter's actions at random by design (P(yield) = 1/2 per decision), so the
riders' answers can be reweighted to estimate other policies: the CIM under each objective (fitted
on the other folds' riders), the look-ahead, follow the stated intention, always yield / unyield,
the study's own assignment, and the CIM of --model (in-sample). The held-out fold models refit
--model's own CPD families when its file records them (a `wbt select` model), else counts with
its prior. Per decision (one decision
changed) and at the trip end (the policy taking every decision); 95 % rider-bootstrap intervals
and paired differences to the study's random assignment. The same section is in `wbt report`.
"""
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.formatter_class = argparse.RawDescriptionHelpFormatter
    add_data_argument(p)
    add_model_argument(p)
    p.add_argument("--folds", type=int, default=5, help="held-out folds by rider (default 5)")
    p.add_argument("--seed", type=int, default=0, help="fold assignment and bootstrap seed (default 0)")
    p.add_argument("--bootstrap", type=int, default=2000, help="bootstrap resamples of riders (default 2000)")
    p.add_argument(
        "--propensity",
        type=float,
        default=0.5,
        help="design P(scooter yields) of every logged decision (default 0.5, the study's)",
    )
    p.add_argument("--yield-cost", type=float, default=0.0, metavar="C", help="C of the trade-off CIM (default 0)")
    p.add_argument("--horizon", type=int, default=3, help="horizon of the look-ahead policy (default 3)")
    p.add_argument("--json", metavar="OUT", help="also write the results as JSON")
    p.add_argument("--force", action="store_true", help="replace an existing --json file")


def _header(m: dict) -> str:
    """The line above the table: the data, the design and the resampling (``m``: the result's meta)."""
    return (
        f"{m['riders']} riders, {m['decisions']} scooter decisions; design propensity {m['propensity']:g} "
        f"(logged yield share {m['logged_yield_share']:.3f}); {m['folds']}-fold held out, seed {m['seed']}, "
        f"{m['bootstrap']} bootstrap resamples; outcomes on [0, 1]"
    )


def run(args) -> int:
    # imported on use: keeps numpy, json/wbt_ros.fitting (~2 ms each) out of `wbt --help`
    import json

    from ..engine.lookahead import MAX_HORIZON
    from ..fitting.off_policy.config import OPEConfig
    from ..fitting.off_policy.decisions import every_decision_stated
    from ..fitting.off_policy.estimates import evaluate_policies
    from ..fitting.report.off_policy_section import findings, table_lines
    from ..model import load_model
    from ..model.model_file import write_atomic

    if args.json and Path(args.json).exists() and not args.force:
        raise CLIError(f"{args.json}: exists; pass --force to replace it")
    if args.folds < 2:
        raise CLIError(f"--folds must be >= 2, got {args.folds}")
    if args.bootstrap < 10:
        raise CLIError(f"--bootstrap must be >= 10, got {args.bootstrap}")
    if not 0.0 < args.propensity < 1.0:
        raise CLIError(f"--propensity must be in (0, 1), got {args.propensity}")
    if not 1 <= args.horizon <= MAX_HORIZON:
        raise CLIError(f"--horizon must be in [1, {MAX_HORIZON}], got {args.horizon}")
    if not 0.0 <= args.yield_cost <= 2.0:
        raise CLIError(f"--yield-cost must be in [0, 2], got {args.yield_cost}")
    model = load_model(args.model)
    cfg = OPEConfig(
        folds=args.folds,
        seed=args.seed,
        bootstrap=args.bootstrap,
        propensity=args.propensity,
        yield_cost=args.yield_cost,
        horizon=args.horizon,
    )
    df, res = on_study(args, lambda events: evaluate_policies(events, model, cfg), _header, table_lines)
    print()
    print("\n".join(findings(res, every_decision_stated(df))))
    if args.json:
        write_atomic(Path(args.json), json.dumps(res, indent=2) + "\n")
        print(f"\nwrote {args.json}")
    return 0
