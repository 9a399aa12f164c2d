"""``wbt convert``: the study CSV (or a tidy log) to the documented tidy event log CSV."""

from __future__ import annotations

import argparse

HELP = "convert the study data to the tidy event log (one row per event)"
DESCRIPTION = HELP + """.

Reads main_survey_done.csv (give the study folder or the file; default $WBT_STUDY_DATA) and
writes the tidy event log described in the README (section "Data and fitting"). A tidy log is
accepted as input too (it is validated and rewritten). Refuses to replace OUT unless --force.
"""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.formatter_class = argparse.RawDescriptionHelpFormatter
    p.add_argument("--data", default=None, metavar="PATH",
                   help="study folder or CSV, or a tidy event log (default: $WBT_STUDY_DATA)")
    p.add_argument("--out", required=True, metavar="EVENTS.csv", help="tidy event log to write")
    p.add_argument("--force", action="store_true", help="replace OUT if it exists")


def data_path(args):
    from ..paths import STUDY_DATA_ENV, study_data_dir
    from . import CLIError

    path = study_data_dir(args.data)
    if path is None:
        raise CLIError(f"no data: give --data PATH or set ${STUDY_DATA_ENV}")
    return path


def run(args) -> int:
    from pathlib import Path

    from ..fitting.event_log import EventLogError, write_event_log
    from ..fitting.study_data import load_events
    from . import CLIError

    out = Path(args.out)
    if out.exists() and not args.force:
        raise CLIError(f"{out}: exists; pass --force to replace it")
    try:
        events = load_events(data_path(args))
    except EventLogError as exc:
        raise CLIError(str(exc)) from None
    write_event_log(events, out, overwrite=args.force)
    print(f"wrote {out}: {len(events)} events of {events['participant'].nunique()} participants")
    return 0
