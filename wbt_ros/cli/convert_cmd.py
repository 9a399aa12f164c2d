"""``wbt convert``: the study CSV (or a tidy log) to the documented tidy event log CSV."""

from __future__ import annotations

import argparse
from pathlib import Path

from . import CLIError
from .common import add_data_argument, load_data

HELP = "convert the study data to the tidy event log (one row per event)"
DESCRIPTION = (
    HELP
    + """.

Reads main_survey_done.csv (give the study folder or the file; default $WBT_STUDY_DATA) and
writes the tidy event log described in docs/fitting.md (section "Data and fitting"). A tidy log is
accepted as input too (it is validated and rewritten). Refuses to replace OUT unless --force.
"""
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.formatter_class = argparse.RawDescriptionHelpFormatter
    add_data_argument(p)
    p.add_argument("--out", required=True, metavar="EVENTS.csv", help="tidy event log to write")
    p.add_argument("--force", action="store_true", help="replace OUT if it exists")


def run(args) -> int:
    # imported on use: keeps numpy out of `wbt --help`
    from ..fitting.data.event_log import write_event_log

    out = Path(args.out)
    if out.exists() and not args.force:
        raise CLIError(f"{out}: exists; pass --force to replace it")
    _, events = load_data(args)
    write_event_log(events, out, overwrite=args.force)
    print(f"wrote {out}: {len(events)} events of {events['participant'].nunique()} participants")
    return 0
