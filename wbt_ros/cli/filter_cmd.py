"""``wbt filter``: every partition of a fleet log through the engine, one table per partition."""

from __future__ import annotations

import argparse
from pathlib import Path

from . import CLIError
from .common import add_decision_arguments, add_model_argument
from .dask_option import add_dask_argument

HELP = "filter a fleet's logs (Parquet/CSV partitions) or replay its bags to tables, one per partition"
DESCRIPTION = (
    HELP
    + """.

--data is a directory (searched recursively), a glob or one file: tidy event logs as Parquet
or CSV (each trip in one partition) and recorded bags (.mcap files, rosbag2 folders). A log
partition goes through the batched engine (one row per event: participant, event, belief
means after it, expected utilities, the recommendation); a bag through the offline replay
(wbt replay's CSV, one row per message). OUT gets part-NNNNNN.parquet|csv per partition and
manifest.csv (partition, source, kind, rows, file). With --dask the partitions run on Dask
workers; the files are bit for bit those of the serial run (docs/fitting.md, "Fleet scale").
Refuses a non-empty OUT unless --force.
"""
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.formatter_class = argparse.RawDescriptionHelpFormatter
    p.add_argument("--data", required=True, metavar="DIR|GLOB", help="the fleet log's partitions (see above)")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory (one table per partition)")
    add_model_argument(p)
    add_decision_arguments(p)
    p.add_argument(
        "--answers-as-reports",
        action="store_true",
        help="feed each event's measured well-being/trust back as a rider self-report (log partitions)",
    )
    p.add_argument("--report-sd", type=float, default=0.5, help="self-report likelihood width in bins (0.5)")
    p.add_argument(
        "--format",
        choices=("parquet", "csv"),
        default="parquet",
        help="table format of log partitions (default parquet)",
    )
    add_dask_argument(p)
    p.add_argument("--force", action="store_true", help="write into a non-empty OUT (same-named files are replaced)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args) -> int:
    # imported on use: keeps numpy, pandas, dask out of `wbt --help`
    from ..fleet.filter import FilterSettings, filter_fleet
    from ..fleet.partitions import find_partitions
    from .dask_option import SERIAL, dask_client, fleet_errors

    out = Path(args.out)
    if out.exists() and (not out.is_dir() or (any(out.iterdir()) and not args.force)):
        raise CLIError(f"{out}: exists and is not an empty directory; pass --force to write into it")
    if args.yield_cost < 0:
        raise CLIError(f"--yield-cost must be >= 0, got {args.yield_cost}")
    if args.report_sd < 0:
        raise CLIError(f"--report-sd must be >= 0, got {args.report_sd}")
    if not Path(args.model).is_file():
        raise CLIError(f"{args.model}: model file not found")
    settings = FilterSettings(
        str(Path(args.model).resolve()),
        args.objective,
        args.yield_cost,
        args.answers_as_reports,
        args.report_sd,
        args.format,
    )
    try:
        partitions = find_partitions(args.data)
        with dask_client(SERIAL if args.dask is None else args.dask) as client:
            manifest = filter_fleet(partitions, out, settings, client, progress=not args.quiet)
    except fleet_errors() as exc:
        raise CLIError(str(exc)) from None
    rows = sum(m["rows"] for m in manifest)
    print(f"wrote {out}: {len(manifest)} partition table(s), {rows} rows, manifest.csv")
    return 0
