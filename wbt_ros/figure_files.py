"""The files a figure command writes: a PNG and, beside it, the CSV of the plotted numbers.

Shared by the paper figures (``wbt plot``, :mod:`wbt_ros.fitting.report.figures`) and the trade-off
curve (``wbt simulate --sweep``, :mod:`wbt_ros.simulation.figure`).  Both files are written
atomically and an existing one is replaced only with ``force``; the PNG carries fixed metadata,
so the same numbers give the same bytes (reviewable diffs of docs/figures).  matplotlib (the
'fit' extra) is imported only when a figure is drawn.
"""

from __future__ import annotations

import csv
import io
import os
from pathlib import Path
from typing import Any

from .files import atomic_path, write_atomic


def csv_text(rows: list[dict]) -> str:
    """The rows as CSV, floats written with ``repr`` (they read back exactly)."""
    out = io.StringIO()
    writer = csv.DictWriter(out, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in row.items()})
    return out.getvalue()


def outputs_for(png: str | os.PathLike) -> tuple[Path, Path]:
    """(the PNG, the CSV beside it) for a figure path, which must end in ``.png``."""
    png = Path(png)
    if png.suffix.lower() != ".png":
        raise ValueError(f"{png}: the figure must be a .png file")
    return png, png.with_suffix(".csv")


def check_outputs(png: str | os.PathLike, force: bool) -> tuple[Path, Path]:
    """:func:`outputs_for`, refusing files that exist unless ``force`` (checked before drawing)."""
    png, csv_path = outputs_for(png)
    for p in (png, csv_path):
        if p.exists() and not force:
            raise FileExistsError(f"{p}: exists; pass --force to replace it")
    return png, csv_path


def pyplot() -> Any:
    """matplotlib's pyplot on the file-only Agg backend (no display needed)."""
    import matplotlib  # the 'fit' extra, and ~0.3 s: only when a figure is drawn

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # after use("Agg"), as matplotlib requires

    return plt


def save_png(fig: Any, path: Path) -> None:
    with atomic_path(path) as tmp:
        # fixed metadata: the same model gives the same bytes (reviewable diffs of docs/figures)
        fig.savefig(tmp, format="png", dpi=110, metadata={"Software": None})


def finish_figure(fig: Any, png: Path, csv_path: Path, rows: list[dict]) -> tuple[Path, Path]:
    """Lay out, save and close ``fig``, then write the plotted ``rows`` beside it as CSV."""
    fig.tight_layout()
    save_png(fig, png)
    pyplot().close(fig)
    write_atomic(csv_path, csv_text(rows))
    return png, csv_path
