"""Argument helpers shared by subcommands."""

from __future__ import annotations

import argparse

from ..paths import DEFAULT_MODEL


def add_model_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument("--model", default=str(DEFAULT_MODEL),
                   help="model file (default: the shipped fitted model, params/default_model.yaml)")


def add_decision_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--objective", choices=("wellbeing", "trust", "tradeoff"), default="wellbeing",
                   help="what the recommendation maximises (default: wellbeing)")
    p.add_argument("--yield-cost", type=float, default=0.0, metavar="C",
                   help="cost C >= 0 of yielding, used by --objective tradeoff (default 0)")
