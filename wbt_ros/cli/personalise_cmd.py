"""``wbt personalise study``: per-rider personalisation measured on the study, held out by rider."""

from __future__ import annotations

import argparse
import json
import sys

from .common import add_data_argument

HELP = "measure per-rider personalisation on the study (first ride personalises, second is scored)"
DESCRIPTION = (
    HELP
    + """.

  wbt personalise study --data "$WBT_STUDY_DATA" --seed 0 --figure docs/figures/personalisation_study.png

Held out by rider: the population model is fitted on the other riders, each rider's model is
personalised on their first ride (observed: actions and stated intentions; measured: also every
measurement) at a strength chosen inside the training riders, and the second ride is scored one
step ahead against the population model and per-rider persistence. See docs/riders.md.
"""
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.formatter_class = argparse.RawDescriptionHelpFormatter
    sub = p.add_subparsers(dest="personalise_action", metavar="ACTION", required=True)
    study = sub.add_parser("study", help="held-out personalisation on the study's two rides per rider")
    add_data_argument(study)
    study.add_argument("--folds", type=int, default=5, help="outer folds by rider (default 5)")
    study.add_argument("--inner-folds", type=int, default=5, help="inner folds choosing the strength (default 5)")
    study.add_argument("--seed", type=int, default=0, help="fold and bootstrap seed (default 0)")
    study.add_argument("--bootstrap", type=int, default=2000, help="rider bootstrap resamples (default 2000)")
    study.add_argument("--json", metavar="OUT", help="also write the results as JSON")
    study.add_argument("--figure", metavar="F.png", help="also draw the figure (and F.csv beside it)")
    study.add_argument("--force", action="store_true", help="replace existing --json / --figure files")
    study.add_argument("--quiet", action="store_true", help="no progress lines")


def run(args) -> int:
    # imported on use: keeps numpy and pandas out of `wbt --help`
    from pathlib import Path

    from ..files import write_atomic
    from ..fitting.personalisation.study import per_rider_scores, summarise
    from ..fitting.personalisation.study_figure import study_figure
    from ..fitting.report.personalisation_section import table_lines  # the report's table, as printed
    from . import CLIError
    from .common import load_data

    if args.json and Path(args.json).exists() and not args.force:
        raise FileExistsError(f"{args.json}: exists; pass --force to replace it")
    if not 2 <= args.inner_folds or not 2 <= args.folds or args.bootstrap < 1:
        raise CLIError("--folds and --inner-folds must be >= 2 and --bootstrap >= 1")
    path, df = load_data(args)

    def progress(done: int, total: int) -> None:
        if not args.quiet:
            print(f"fold {done}/{total}", file=sys.stderr, flush=True)

    try:
        per_rider = per_rider_scores(df, args.folds, args.inner_folds, args.seed, progress)
    except ValueError as exc:
        raise CLIError(f"{path}: {exc}") from None
    summary = summarise(per_rider, args.bootstrap, args.seed)
    summary["meta"] = {"seed": args.seed, "folds": args.folds, "inner_folds": args.inner_folds, "data": str(path)}
    print("\n".join(table_lines(summary)))
    print(f"strength chosen per outer fold (None = population): {json.dumps(summary['strengths'])}")
    if args.json:
        write_atomic(args.json, json.dumps(summary, indent=1) + "\n")
    if args.figure:
        study_figure(summary, args.figure, args.force)
    return 0
