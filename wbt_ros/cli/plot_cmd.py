"""``wbt plot``: the paper's Fig. 5 (inference curves) and Fig. 6 (cost policy), each with its CSV."""

from __future__ import annotations

import argparse

from . import CLIError
from .common import add_model_argument

HELP = "plot the paper's Fig. 5 (inference over scooter events) or Fig. 6 (policy over yielding cost)"
DESCRIPTION = (
    HELP
    + """.

  wbt plot inference --out F.png   expected w, t, wO over --events consecutive scooter events from
                                   the prior, for yield/unyield x aligned/not aligned (3 panels)
  wbt plot policy --out F.png      optimal action (U = w + wO - C when yielding) over C in [0, 1],
                                   with no evidence and for each known w[k-1] bin

The numbers behind each figure are written beside it as F.csv. Existing outputs are refused
unless --force.
"""
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.formatter_class = argparse.RawDescriptionHelpFormatter
    p.add_argument("figure", choices=("inference", "policy"), help="which figure")
    add_model_argument(p)
    p.add_argument("--out", required=True, metavar="F.png", help="output PNG (its CSV goes to F.csv)")
    p.add_argument("--events", type=int, default=10, help="scooter events for 'inference' (default 10)")
    p.add_argument("--force", action="store_true", help="replace existing outputs")


def run(args) -> int:
    # imported on use: keeps numpy out of `wbt --help`
    from ..fitting.report.figures import plot_inference, plot_policy
    from ..model import load_model

    if args.events < 1:
        raise CLIError(f"--events must be >= 1, got {args.events}")
    model = load_model(args.model)
    try:
        if args.figure == "inference":
            png, csv_path = plot_inference(model, args.out, n_events=args.events, force=args.force)
        else:
            png, csv_path = plot_policy(model, args.out, force=args.force)
    except ValueError as exc:
        raise CLIError(str(exc)) from None
    print(f"wrote {png}\nwrote {csv_path}")
    return 0
