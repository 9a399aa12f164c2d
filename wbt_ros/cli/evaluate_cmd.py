"""``wbt evaluate``: repeated participant-grouped cross-validation, paper protocol, baselines."""

from __future__ import annotations

import argparse
import shlex
from pathlib import Path

from . import CLIError
from .common import add_data_argument, data_in_command, load_data, shipped_or_given
from .dask_option import add_dask_argument

HELP = "cross-validate the model by participant: paper protocol, honest per-event metrics, baselines, structures"
DESCRIPTION = (
    HELP
    + """.

--data is the study folder / main_survey_done.csv or a tidy event log (default:
$WBT_STUDY_DATA). Each repeat splits the participants into --folds groups (no rider in both
train and test), refits every CPD on the training riders (count-based estimator, the same
formula as pgmpy's BayesianEstimator, pinned in the tests) and scores the test riders. Every
metric is printed as mean [2.5%, 97.5%] over repeats. JSON keys: see docs/REPRODUCTION.md and
docs/fitting.md ("Evaluation").

--dask runs every repeat as its own task, repeat r seeded by (--seed, r): the result depends
on the seed only, not on the number of workers (it equals --dask serial, not the one-stream
serial run: the same distribution over other folds).
"""
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_data_argument(p)
    p.add_argument("--folds", type=int, default=5, help="folds per repeat (default 5)")
    p.add_argument("--repeats", type=int, default=100, help="cross-validation repeats (default 100)")
    p.add_argument("--seed", type=int, default=0, help="random seed of the splits and protocol samples (default 0)")
    p.add_argument(
        "--prior",
        choices=("bdeu", "dirichlet"),
        default="bdeu",
        help="Dirichlet prior of the refits (default bdeu, as the shipped model)",
    )
    p.add_argument("--ess", type=float, default=None, help="BDeu equivalent sample size (default 20)")
    p.add_argument("--alpha", type=float, default=None, help="uniform Dirichlet pseudo-count (default 1)")
    p.add_argument("--no-baselines", action="store_true", help="skip the baselines (faster)")
    p.add_argument(
        "--selected",
        default="params/selected_model.yaml",
        metavar="MODEL.yaml",
        help="also refit and score this model's CPD families on the same folds (a model written by "
        "`wbt select`; default params/selected_model.yaml; 'none' to skip)",
    )
    p.add_argument("--json", default=None, metavar="OUT", help="also write the full results as JSON")
    p.add_argument("--force", action="store_true", help="replace the --json file if it exists")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    add_dask_argument(p)


def prior_from_args(args):
    # imported on use: keeps numpy out of `wbt --help`
    from ..fitting.estimators.structures import Prior

    if args.prior == "bdeu" and args.alpha is not None:
        raise CLIError("--alpha applies to --prior dirichlet; use --ess with bdeu")
    if args.prior == "dirichlet" and args.ess is not None:
        raise CLIError("--ess applies to --prior bdeu; use --alpha with dirichlet")
    try:
        return Prior(
            args.prior, ess=20.0 if args.ess is None else args.ess, alpha=1.0 if args.alpha is None else args.alpha
        )
    except ValueError as exc:
        raise CLIError(str(exc)) from None


def canonical_command(args, data) -> str:
    """The command that reproduces this result (every setting spelled out)."""
    parts = [
        "wbt",
        "evaluate",
        "--data",
        data_in_command(args, data),
        "--folds",
        str(args.folds),
        "--repeats",
        str(args.repeats),
        "--seed",
        str(args.seed),
        "--prior",
        args.prior,
    ]
    if args.ess is not None:
        parts += ["--ess", f"{args.ess:g}"]
    if args.alpha is not None:
        parts += ["--alpha", f"{args.alpha:g}"]
    if args.no_baselines:
        parts.append("--no-baselines")
    if args.selected != "params/selected_model.yaml":
        parts += ["--selected", shlex.quote(str(args.selected))]
    if args.dask is not None:
        parts += ["--dask", shlex.quote(args.dask)]
    return " ".join(parts)


def selected_choices(name):
    """The CPD families of ``--selected`` (None for 'none')."""
    # imported on use: keeps numpy out of `wbt --help`
    from ..fitting.selection.cpd_selection import choices_from_model
    from ..model import load_model

    if name is None or str(name).lower() == "none":
        return None
    path = shipped_or_given(name)
    try:
        return choices_from_model(load_model(path))
    except ValueError as exc:
        raise CLIError(f"{path}: {exc}") from None


def run(args) -> int:
    # imported on use: keeps numpy, json (~2 ms each) out of `wbt --help`
    import json

    from ..fitting.evaluation.evaluate import EvaluationConfig, evaluate
    from ..fitting.evaluation.summary import format_summary
    from ..model.model_file import write_atomic

    if args.json and Path(args.json).exists() and not args.force:
        raise CLIError(f"{args.json}: exists; pass --force to replace it")
    if args.repeats < 1:
        raise CLIError(f"--repeats must be >= 1, got {args.repeats}")
    prior = prior_from_args(args)
    data, events = load_data(args)
    n_participants = events["participant"].nunique()
    if not 2 <= args.folds <= n_participants:
        raise CLIError(f"--folds must be between 2 and the number of participants ({n_participants}), got {args.folds}")
    config = EvaluationConfig(
        folds=args.folds,
        repeats=args.repeats,
        seed=args.seed,
        prior=prior,
        baselines=not args.no_baselines,
        progress=not args.quiet,
        selected=selected_choices(args.selected),
    )
    if args.dask is not None:
        # imported on use: keeps dask ('fleet' extra) out of `wbt --help`
        from .fleet_runs import fleet_evaluate

        result = fleet_evaluate(args, events, config, data)
    else:
        result = evaluate(events, config, data_path=str(data))
    result["meta"]["command"] = canonical_command(args, data)
    print(format_summary(result))
    if args.json:
        write_atomic(Path(args.json), json.dumps(result, indent=2, allow_nan=True) + "\n")
        print(f"\nwrote {args.json}")
    return 0
