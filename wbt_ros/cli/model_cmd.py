"""``wbt model``: check a model file, or export it to BIF / XMLBIF for other BN tools."""

from __future__ import annotations

import argparse
from pathlib import Path

from . import CLIError

HELP = "validate a model file and print its summary, or export it to BIF/XMLBIF"
DESCRIPTION = (
    HELP
    + """.

  wbt model check FILE                              validate and summarise (exit 2 if invalid)
  wbt model export FILE --format bif --out PREFIX   write PREFIX.r_dbn.bif and PREFIX.o_dbn.bif
                                                    (XMLBIF: PREFIX.r_dbn.xml, PREFIX.o_dbn.xml)

Each exported file is one complete two-slice network (initial CPDs on slice k-1, the R-DBN
or O-DBN transition CPDs on slice k) that pgmpy, GeNIe, SamIam or bnlearn can open.
"""
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.formatter_class = argparse.RawDescriptionHelpFormatter
    sub = p.add_subparsers(dest="model_action", metavar="ACTION", required=True)
    check = sub.add_parser("check", help="validate a model file and print a summary")
    check.add_argument("file", metavar="FILE", help="model file (YAML)")
    export = sub.add_parser("export", help="write both two-slice networks as BIF or XMLBIF files")
    export.add_argument("file", metavar="FILE", help="model file (YAML)")
    export.add_argument("--format", choices=("bif", "xmlbif"), default="bif", help="file format (default bif)")
    export.add_argument("--out", metavar="PREFIX", help="output prefix (default: FILE without its extension)")
    export.add_argument("--force", action="store_true", help="replace existing output files")


#: Longest metadata line printed (a model file may hold megabytes of metadata in one value).
METADATA_LINE_CHARS = 300


def _bounded(line: str) -> str:
    line = line.replace("\n", " ")
    if len(line) <= METADATA_LINE_CHARS:
        return line
    return f"{line[:METADATA_LINE_CHARS]}... ({len(line)} characters)"


def summary_lines(model, path: str) -> list[str]:
    """The human-readable summary printed by ``wbt model check``."""
    # imported on use: keeps numpy out of `wbt --help`
    from ..model.definition import SECTIONS
    from ..model.model_file import KIND

    lines = [
        f"model file: {path}",
        f"kind: {KIND}  schema_version: {model.schema_version}",
        f"fingerprint: {model.fingerprint()}",
        "metadata:",
    ]
    meta = {k: v for k, v in model.metadata.items() if k != "source_file"}
    lines += [_bounded(f"  {k}: {v}") for k, v in meta.items()] or ["  (none)"]
    lines.append("CPDs (rows = states, columns = parent configurations, last parent fastest):")
    for section, specs in SECTIONS.items():
        fitted = sum(s.fitted for s in specs)
        lines.append(
            f"  [{section}] {fitted} fitted" + (f", {len(specs) - fitted} fixed" if fitted < len(specs) else "")
        )
        for spec in model.specs(section):
            given = f" | {', '.join(spec.parents)}" if spec.parents else ""
            label = f"P({spec.variable}{given})"
            rows, cols = spec.table_shape
            if spec.fitted:
                table = model.table(section, spec.variable)
                family = model.families.get(f"{section}/{spec.variable}")
                how = ""
                if family:
                    used = ", ".join(family.get("parents", [])) or "no parents"
                    how = f"  ({family['family']} on {used})"
                lines.append(f"    {label:<34} {rows}x{cols:<3} min {table.min():.3g}  max {table.max():.3g}{how}")
            else:
                kind = "deterministic" if spec.parents else "uniform"
                lines.append(f"    {label:<34} {rows}x{cols:<3} fixed ({kind})")
    return lines


def run(args) -> int:
    # imported on use: keeps numpy out of `wbt --help`
    from ..model import load_model

    model = load_model(args.file)
    if args.model_action == "check":
        print("\n".join(summary_lines(model, args.file)))
        print("OK: valid model file")
        return 0

    try:  # pgmpy: the 'fit' extra (~1 s to import), only for export
        from ..model.pgmpy_export import write_bif, write_xmlbif
    except ImportError as exc:
        if not (exc.name or "").startswith("pgmpy"):
            raise
        raise CLIError("export needs pgmpy: pip install 'wbt_ros[fit]'") from None
    prefix = args.out if args.out else str(Path(args.file).with_suffix(""))
    writer = write_bif if args.format == "bif" else write_xmlbif
    paths = writer(model, prefix, overwrite=args.force)
    for section, path in paths.items():
        print(f"{section}: {path}")
    return 0
