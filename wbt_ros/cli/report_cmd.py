"""``wbt report``: regenerate docs/REPRODUCTION.md and docs/figures/ (paper vs ours)."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from ..paths import REPO_ROOT, STUDY_DATA_ENV
from . import CLIError
from .common import (
    add_data_argument,
    add_model_argument,
    add_processes_argument,
    data_in_command,
    load_data,
    shipped_or_given,
)

HELP = "regenerate docs/REPRODUCTION.md and docs/figures/: every paper figure beside ours"
DESCRIPTION = (
    HELP
    + """.

Runs the evaluation (as `wbt evaluate`), the paper's statistics (as `wbt stats`), draws Figs. 5
and 6 from --model (as `wbt plot`) and writes the report, which names this command, the data's
sha256 and the seed. Existing outputs are refused unless --force.
"""
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_data_argument(p)
    add_model_argument(p)
    p.add_argument(
        "--out",
        default=str(REPO_ROOT / "docs" / "REPRODUCTION.md"),
        metavar="MD",
        help="report file (default: docs/REPRODUCTION.md); figures go to its figures/ folder",
    )
    p.add_argument("--folds", type=int, default=5, help="folds per repeat (default 5)")
    p.add_argument("--repeats", type=int, default=100, help="cross-validation repeats (default 100)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument(
        "--selected",
        default="params/selected_model.yaml",
        metavar="MODEL.yaml",
        help="second model (from `wbt select`) reported beside --model (default "
        "params/selected_model.yaml; 'none' to leave section 7 out)",
    )
    p.add_argument(
        "--nested",
        action="store_true",
        help="also run the nested selection (the selection repeated inside 5 outer folds x 3 repeats, in "
        "--processes worker processes; time: docs/performance.md) and lead section 7 with it",
    )
    add_processes_argument(p)
    p.add_argument("--force", action="store_true", help="replace an existing report and figures")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def _label(path, root) -> str:
    path = Path(path).resolve()
    try:
        return str(path.relative_to(root))
    except ValueError:
        return str(path)


def _command_and_selected(args, model_label: str):
    """The ``wbt report`` command line the report prints, the selected model (None for
    ``--selected none``) and its label."""
    from ..model import load_model

    data_arg = data_in_command(args, args.data)
    command = (
        f"wbt report --data {data_arg} --model {model_label} --folds {args.folds} --repeats {args.repeats} "
        f"--seed {args.seed}"
    )
    if os.path.abspath(args.out) != str(REPO_ROOT / "docs" / "REPRODUCTION.md"):
        command += f" --out {args.out}"
    if str(args.selected).lower() == "none":
        return command + " --selected none", None, None
    sel_path = shipped_or_given(args.selected)
    selected_label = _label(sel_path, REPO_ROOT)
    if selected_label != "params/selected_model.yaml":
        command += f" --selected {selected_label}"
    return command, load_model(sel_path), selected_label


def run(args) -> int:
    # imported on use: keeps numpy out of `wbt --help`
    from ..fitting.estimators.structures import Prior
    from ..fitting.evaluation.evaluate import EvaluationConfig
    from ..fitting.report.reproduction import make_report
    from ..model import load_model

    data_label = f"${STUDY_DATA_ENV}" if args.data is None else str(args.data)
    if args.repeats < 1:
        raise CLIError(f"--repeats must be >= 1, got {args.repeats}")
    model = load_model(args.model)
    data, events = load_data(args)
    out_md = Path(args.out)
    model_label = _label(args.model, REPO_ROOT)
    command, selected_model, selected_label = _command_and_selected(args, model_label)
    if args.nested:
        command += " --nested"
    prior = Prior("bdeu", ess=20.0)
    meta_prior = model.metadata.get("prior") or {}
    if meta_prior.get("type") == "dirichlet":
        prior = Prior("dirichlet", alpha=float(meta_prior.get("alpha", 1.0)))
    elif meta_prior.get("type") == "bdeu":
        prior = Prior("bdeu", ess=float(meta_prior.get("equivalent_sample_size", 20.0)))
    config = EvaluationConfig(
        folds=args.folds, repeats=args.repeats, seed=args.seed, prior=prior, progress=not args.quiet
    )
    try:
        paths = make_report(
            events,
            data,
            data_label,
            model,
            model_label,
            out_md,
            out_md.parent / "figures",
            config,
            command,
            force=args.force,
            selected_model=selected_model,
            selected_label=selected_label,
            nested=_nested_config(args, selected_model),
        )
    except ValueError as exc:
        if selected_model is None:
            raise
        raise CLIError(f"{selected_label}: {exc}") from None
    for p in paths:
        print(f"wrote {p}")
    return 0


def _nested_config(args, selected_model):
    """The nested selection's settings: the selected model's own selection settings inside."""
    if not args.nested or selected_model is None:
        return None
    from ..fitting.selection.nested import NestedConfig

    meta = selected_model.metadata.get("selection", {})
    return NestedConfig(
        inner_folds=int(meta.get("folds", 5)),
        inner_repeats=int(meta.get("repeats", 20)),
        inner_seed=int(meta.get("seed", 1)),
        seed=args.seed,
        progress=not args.quiet,
        processes=args.processes,
    )
