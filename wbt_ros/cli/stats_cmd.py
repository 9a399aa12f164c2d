"""``wbt stats``: the paper's Welch t-tests and correlation on the study data, beside the paper's."""

from __future__ import annotations

import argparse
from pathlib import Path

from . import CLIError
from .common import add_data_argument, load_data

HELP = "recompute the paper's significance tests (Welch t, Pearson r) beside the paper's figures"
DESCRIPTION = (
    HELP
    + """.

--data is the study folder / main_survey_done.csv or a tidy event log (default:
$WBT_STUDY_DATA). Which events each test uses is documented in wbt_ros/fitting/paper/stats.py and
docs/fitting.md (section "Statistics"). --json OUT also writes the results as JSON (refuses to
replace OUT unless --force).
"""
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.formatter_class = argparse.RawDescriptionHelpFormatter
    add_data_argument(p)
    p.add_argument("--json", default=None, metavar="OUT", help="also write the results as JSON")
    p.add_argument("--force", action="store_true", help="replace the --json file if it exists")


def run(args) -> int:
    # imported on use: keeps numpy, json (~2 ms each) out of `wbt --help`
    import json

    from ..fitting.paper.stats import format_table, paper_tests
    from ..model.model_file import write_atomic

    if args.json and Path(args.json).exists() and not args.force:
        raise CLIError(f"{args.json}: exists; pass --force to replace it")
    data, events = load_data(args)
    results = paper_tests(events)
    print(f"data: {data} ({events['participant'].nunique()} participants, {len(events)} events)\n")
    print(format_table(results))
    if args.json:
        doc = {
            "data": str(data),
            "participants": int(events["participant"].nunique()),
            "events": int(len(events)),
            "tests": [r.as_dict() for r in results],
        }
        text = json.dumps(doc, indent=2, allow_nan=True) + "\n"
        write_atomic(Path(args.json), text)
        print(f"\nwrote {args.json}")
    return 0
