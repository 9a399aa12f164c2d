"""Replay results as text: the terminal table, CSV, and the JSON golden files.

The JSON form is the golden format of ``bag_replays/``: run settings (model fingerprint,
objective, yielding cost, report sd), the bag's SHA-256, and one row per input message as a
JSON array in :data:`~.replay.ROW_FIELDS` order.  Floats are written with ``repr`` so a
golden file round-trips the engine's float64 values exactly.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import os
from pathlib import Path
from typing import Any

from ..files import file_sha256 as _file_sha256
from ..files import write_atomic
from .replay import ROW_FIELDS, ReplayResult, ReplayRow

GOLDEN_FORMAT = "wbt_ros replay v1"

HEADER = (
    f"{'#':>3} {'time s':>7}  {'event':<30} {'w mean+-sd':>12} {'t mean+-sd':>12} {'wO mean+-sd':>12} "
    f"{'P(i=yield)':>10} {'EU unyield':>10} {'EU yield':>9}  recommend"
)


def format_row(
    index: int | str,
    time_s: float | None,
    event: str,
    means: tuple[float, float, float],
    sds: tuple[float, float, float],
    p_yield: float,
    eu: tuple[float, float],
    recommendation: str,
    note: str = "",
) -> str:
    """One table line (shared by ``wbt replay`` and ``wbt demo``)."""
    t = "" if time_s is None else f"{time_s:7.2f}"
    cells = " ".join(f"{m:.3f}+-{s:.3f}" for m, s in zip(means, sds))
    line = f"{index!s:>3} {t:>7}  {event:<30.30} {cells} {p_yield:10.3f} {eu[0]:10.4f} {eu[1]:9.4f}  {recommendation}"
    return line + (f"  [{note}]" if note else "")


def table_line(row: ReplayRow) -> str:
    note = f"rejected: {row.reason}" if row.status == "rejected" else ""
    return format_row(
        row.index,
        row.time_s,
        row.event,
        (row.mean_w, row.mean_t, row.mean_wO),
        (row.sd_w, row.sd_t, row.sd_wO),
        row.p_intention_yield,
        (row.eu_unyield, row.eu_yield),
        row.recommendation,
        note,
    )


def table(result: ReplayResult) -> str:
    lines = [HEADER, "-" * len(HEADER)] + [table_line(r) for r in result.rows]
    return "\n".join(lines) + "\n"


def _csv_cells(name: str, value: Any) -> tuple[list[str], list[Any]]:
    if isinstance(value, tuple):  # a marginal: one column per bin, p_w_0 .. p_w_5
        return [f"{name}_{k}" for k in range(len(value))], [repr(v) for v in value]
    return [name], [repr(value) if isinstance(value, float) else value]


def csv_text(result: ReplayResult) -> str:
    """One row per message; floats with ``repr`` (exact); marginals spread over 6 columns."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    for n, row in enumerate(result.rows):
        header, cells = [], []
        for name in ROW_FIELDS:
            h, c = _csv_cells(name, getattr(row, name))
            header += h
            cells += c
        if n == 0:
            writer.writerow(header)
        writer.writerow(cells)
    return buf.getvalue()


def file_sha256(path: str | os.PathLike) -> str:
    """SHA-256 of a file; of a bag folder, over its files' names and bytes in name order."""
    path = Path(path)
    if not path.is_dir():
        return _file_sha256(path)
    digest = hashlib.sha256()
    for item in sorted(p for p in path.iterdir() if p.is_file()):
        digest.update(item.name.encode() + b"\0" + hashlib.sha256(item.read_bytes()).digest())
    return digest.hexdigest()


def golden_document(result: ReplayResult, bag_name: str | None = None) -> dict[str, Any]:
    return {
        "format": GOLDEN_FORMAT,
        "bag": bag_name or result.bag.name,
        "bag_sha256": file_sha256(result.bag),
        "model_fingerprint": result.model_fingerprint,
        "objective": result.objective,
        "yield_cost": result.yield_cost,
        "report_sd_bins": result.report_sd_bins,
        "namespace": result.namespace,
        "columns": list(ROW_FIELDS),
        "rows": [[row.as_dict()[f] for f in ROW_FIELDS] for row in result.rows],
    }


def json_text(result: ReplayResult, bag_name: str | None = None) -> str:
    """Stable, diff-friendly JSON: settings first, then one row per line."""
    doc = golden_document(result, bag_name)
    rows = doc.pop("rows")
    head = "".join(f" {json.dumps(k)}: {json.dumps(v)},\n" for k, v in doc.items())
    body = ",\n".join("  " + json.dumps(r) for r in rows)
    return f'{{\n{head} "rows": [\n{body}\n ]\n}}\n'


def read_golden(path: str | os.PathLike) -> dict[str, Any]:
    """A golden/JSON replay file, with rows as dicts keyed by column."""
    doc = json.loads(Path(path).read_text(encoding="utf-8"))
    if doc.get("format") != GOLDEN_FORMAT:
        raise ValueError(f"{path}: not a {GOLDEN_FORMAT!r} file")
    doc["rows"] = [dict(zip(doc["columns"], r)) for r in doc["rows"]]
    return doc


def write_result(result: ReplayResult, path: str | os.PathLike, force: bool = False) -> Path:
    """``.csv`` or ``.json`` by suffix, atomically; refuses an existing file unless ``force``."""
    path = Path(path)
    if path.suffix.lower() not in (".csv", ".json"):
        raise ValueError(f"{path}: output must end in .csv or .json")
    if path.exists() and not force:
        raise FileExistsError(f"{path} exists; refusing to overwrite it (use --force)")
    write_atomic(path, csv_text(result) if path.suffix.lower() == ".csv" else json_text(result))
    return path
