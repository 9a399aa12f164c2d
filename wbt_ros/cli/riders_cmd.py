"""``wbt riders``: what a rider store holds, and forgetting or exporting a rider."""

from __future__ import annotations

import argparse
import json

from . import CLIError

HELP = "list, show, forget or export the riders of a rider store (SQLite)"
DESCRIPTION = (
    HELP
    + """.

  wbt riders --store FILE list                    one line per rider and model: trips, last update
  wbt riders --store FILE show RIDER [--counts]   a rider's rows (and their expected counts)
  wbt riders --store FILE forget RIDER            delete everything about the rider (all models)
  wbt riders --store FILE export --out F.json     every rider (or --rider RIDER) as JSON

The store is the node's rider_store file; its format: docs/riders.md#the-rider-store.
"""
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.formatter_class = argparse.RawDescriptionHelpFormatter
    p.add_argument("--store", required=True, metavar="FILE", help="the rider store (SQLite file)")
    sub = p.add_subparsers(dest="riders_action", metavar="ACTION", required=True)
    sub.add_parser("list", help="one line per rider and model: trips, last trip id, last update")
    show = sub.add_parser("show", help="a rider's rows as JSON")
    show.add_argument("rider", metavar="RIDER", help="rider id")
    show.add_argument("--counts", action="store_true", help="include the expected counts per CPD")
    forget = sub.add_parser("forget", help="delete every row of a rider (all models)")
    forget.add_argument("rider", metavar="RIDER", help="rider id")
    export = sub.add_parser("export", help="write riders and their expected counts as JSON")
    export.add_argument(
        "--out", required=True, metavar="F.json", help="JSON file to write (.json: counts are nested tensors, no CSV)"
    )
    export.add_argument("--rider", metavar="RIDER", help="only this rider (default: every rider)")
    export.add_argument("--force", action="store_true", help="replace an existing output file")


def run(args) -> int:
    # imported on use: keeps numpy out of `wbt --help`
    from ..riders.store import SCHEMA_VERSION, RiderStore, RiderStoreError

    if args.riders_action == "export" and not args.out.lower().endswith(".json"):
        raise CLIError(
            f"--out {args.out}: must end in .json (the export is JSON: each rider's expected counts are "
            "nested per-CPD tensors, which a CSV cannot hold)"
        )
    try:
        with RiderStore(args.store, readonly=args.riders_action != "forget", create=False) as store:
            if args.riders_action == "list":
                rows = store.rows()
                print(f"{'rider':<24} {'trips':>6}  {'model':<12}  {'last trip':<24} last update (UTC)")
                for row in rows:
                    print(
                        f"{row.rider_id:<24} {row.trips:>6}  {row.fingerprint[:12]:<12}  "
                        f"{row.last_trip_id or '-':<24} {row.last_update}"
                    )
                print(f"{len({r.rider_id for r in rows})} riders, {len(rows)} rows")
            elif args.riders_action == "show":
                rows = store.rows(args.rider)
                if not rows:
                    raise CLIError(f"{args.store}: no rider {args.rider}")
                print(json.dumps([r.as_dict(with_counts=args.counts) for r in rows], indent=2))
            elif args.riders_action == "forget":
                n = store.forget(args.rider)
                print(f"rider {args.rider}: {n} rows deleted" if n else f"rider {args.rider}: not in the store")
            else:
                _export(store, args, SCHEMA_VERSION)
    except (RiderStoreError, ValueError) as exc:
        raise CLIError(str(exc)) from None
    return 0


def _export(store, args, schema_version: int) -> None:
    from pathlib import Path

    from ..files import write_atomic

    out = Path(args.out)
    if out.exists() and not args.force:
        raise FileExistsError(f"{out} exists (use --force to replace it)")
    rows = store.rows(args.rider)
    document = {
        "kind": "wbt_ros/rider_export",
        "store": str(args.store),
        "store_schema_version": schema_version,
        "counts_layout": "per CPD: tensor layout (card, *parent cards), parents in wbt_ros/model/definition.py order",
        "riders": [r.as_dict() for r in rows],
    }
    # readable by the owner only (0600, whatever the umask): it is rider data
    write_atomic(out, json.dumps(document, indent=1) + "\n", mode=0o600)
    print(f"wrote {out}: {len({r.rider_id for r in rows})} riders, {len(rows)} rows")
