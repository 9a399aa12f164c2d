"""Argument helpers shared by subcommands."""

from __future__ import annotations

import argparse
import os
import shlex
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ..objectives import OBJECTIVES
from ..paths import DEFAULT_MODEL, PARAMS_DIR, STUDY_DATA_ENV, study_data_dir
from . import CLIError


def add_model_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--model",
        default=str(DEFAULT_MODEL),
        help="model file (default: the shipped fitted model, params/default_model.yaml)",
    )


def add_decision_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--objective",
        choices=OBJECTIVES,
        default="wellbeing",
        help="what the recommendation maximises (default: wellbeing)",
    )
    p.add_argument(
        "--yield-cost",
        type=float,
        default=0.0,
        metavar="C",
        help="cost C >= 0 of yielding, used by --objective tradeoff (default 0)",
    )


def add_data_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--data",
        default=None,
        metavar="PATH",
        help="study folder or CSV, or a tidy event log (default: $WBT_STUDY_DATA)",
    )


#: How a recorded command line names data read through ``$WBT_STUDY_DATA`` (no ``--data``): the
#: variable, expanded by the shell that runs the line, so it runs on another machine as here.
DATA_FROM_ENV = f'"${STUDY_DATA_ENV}"'


def data_in_command(args, data) -> str:
    """``--data``'s value as a recorded command line spells it, shell-quoted: the variable when
    the data came from it, else the path as resolved (``data``)."""
    return DATA_FROM_ENV if args.data is None else shlex.quote(str(data))


def data_path(args):
    """``--data`` or ``$WBT_STUDY_DATA``; a one-line CLIError when neither is given."""
    path = study_data_dir(args.data)
    if path is None:
        raise CLIError(f"no data: give --data PATH or set ${STUDY_DATA_ENV}")
    return path


def load_data(args):
    """(path, tidy event DataFrame) from ``--data``; loader faults become one-line CLIErrors."""
    # imported on use: keeps numpy out of `wbt --help`
    from ..fitting.data.event_log import EventLogError
    from ..fitting.data.study_data import load_events

    path = data_path(args)
    try:
        events = load_events(path)
    except EventLogError as exc:
        raise CLIError(str(exc)) from None
    if len(events) == 0:  # fitting nothing would give an all-uniform "fitted" model
        raise CLIError(f"{path}: no events (only a header): nothing to fit, evaluate or convert")
    return path, events


def on_study(
    args, estimate: Callable[[Any], dict], header: Callable[[dict], str], table: Callable[[dict], list[str]]
) -> tuple[Any, dict]:
    """(tidy events, result) of ``estimate(events)`` on ``--data``'s study (``wbt off-policy``,
    ``wbt policy --asking``), printed as ``header(result["meta"])`` and the ``table(result)``
    lines; data it cannot use (its ValueError) is a one-line CLIError."""
    _, df = load_data(args)
    try:
        res = estimate(df)
    except ValueError as exc:
        raise CLIError(str(exc)) from None
    print(header(res["meta"]))
    print("\n".join(table(res)))
    return df, res


def shipped_or_given(name) -> Path:
    """A file named on the command line; ``params/<file>`` falls back to the shipped params
    directory (the repository's, or the installed package data) when not found as given."""
    path = Path(name)
    if path.exists() or path.is_absolute():
        return path
    parts = path.parts
    if len(parts) == 2 and parts[0] == "params":
        return PARAMS_DIR / parts[1]
    return path


def _processes(text: str) -> int:
    """``--processes``: an integer in [1, 64] (refused with the bound otherwise)."""
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer in [1, 64], got {text!r}") from None
    if not 1 <= n <= 64:
        raise argparse.ArgumentTypeError(f"must be in [1, 64], got {n}")
    return n


def add_processes_argument(p: argparse.ArgumentParser) -> None:
    """Worker processes of the nested selection's outer folds (default: the machine's CPUs)."""
    default = max(1, min(os.cpu_count() or 1, 64))
    p.add_argument(
        "--processes",
        type=_processes,
        default=default,
        help="worker processes for the nested selection's outer folds, 1-64 (default: the machine's CPUs); "
        "the result does not depend on it",
    )
