"""Partitioned fleet logs: find the partitions of a directory or glob, read one at a time.

A partition is one file of the tidy event log (docs/fitting.md, "Tidy event log") -- Parquet
(``.parquet``, read with pyarrow) or CSV (``.csv``) -- or one recorded bag (an ``.mcap`` file or
a rosbag2 folder, i.e. a folder holding ``metadata.yaml``), typically one per scooter and day::

    logs/scooter=s01/day=2026-12-01.parquet     logs/s01/2026-12-01.csv     bags/trip-0042/

Rules: every participant (trip) lies in one partition (the fleet fit checks it: a transition
never crosses a partition boundary); the partitions are taken in sorted path order, which
fixes the order of every reduction (results do not depend on how many workers ran them).
Bounds: at most :data:`MAX_PARTITIONS` partitions, each file at most
:data:`MAX_PARTITION_BYTES` (a partition is read whole by one worker); beyond either the
search stops with one :class:`PartitionError` line and nothing is read.
"""

from __future__ import annotations

import glob
import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from ..fitting.data.event_log import COLUMNS, EventLogError, read_event_log, validate_events

MAX_PARTITIONS = 100_000
MAX_PARTITION_BYTES = 1 << 30  # 1 GiB: ~20 M events as CSV, more as Parquet
TABLE_KINDS = ("parquet", "csv")
BAG_KIND = "bag"
_SUFFIX_KIND = {".parquet": "parquet", ".csv": "csv", ".mcap": BAG_KIND}


class PartitionError(ValueError):
    """The partition spec finds nothing usable, too much, or a partition cannot be read (one line)."""


@dataclass(frozen=True, order=True)
class Partition:
    """One partition: its path and kind (``parquet``, ``csv`` or ``bag``)."""

    path: str
    kind: str


def _kind(path: Path) -> str | None:
    if path.is_dir():
        return BAG_KIND if (path / "metadata.yaml").is_file() else None
    return _SUFFIX_KIND.get(path.suffix.lower())


def _walk(root: Path) -> Iterator[Path]:
    """Partition paths under ``root`` (a rosbag2 folder is one partition: not descended into)."""
    for here, dirs, files in os.walk(root):
        base = Path(here)
        if base != root and (base / "metadata.yaml").is_file():
            dirs.clear()
            yield base
            continue
        dirs.sort()
        for name in sorted(files):
            yield base / name


def absolute(partition: Partition) -> Partition:
    """``partition`` with an absolute path: what is sent to a Dask worker, whose working
    directory is not the client's (a relative ``--data`` read there: "cannot read Parquet")."""
    return Partition(os.path.abspath(partition.path), partition.kind)


def find_partitions(spec: str | os.PathLike, kinds=TABLE_KINDS + (BAG_KIND,)) -> list[Partition]:
    """The partitions named by ``spec``: a file, a directory (searched recursively) or a glob
    (``**`` allowed), sorted by path; only ``kinds`` are kept (others are ignored)."""
    text = os.fspath(spec)
    root = Path(text)
    candidates: Iterator[Path]
    if any(c in text for c in "*?["):
        candidates = (Path(p) for p in glob.iglob(text, recursive=True))
    elif root.is_dir() and not (root / "metadata.yaml").is_file():
        candidates = _walk(root)
    elif root.exists():
        candidates = iter([root])
    else:
        raise PartitionError(f"{text}: no such file or directory")
    found = []
    for path in candidates:
        kind = _kind(path)
        if kind is None or kind not in kinds:
            continue
        if path.is_file() and path.stat().st_size > MAX_PARTITION_BYTES:
            raise PartitionError(
                f"{path}: {path.stat().st_size} bytes, above the {MAX_PARTITION_BYTES}-byte partition bound"
            )
        found.append(Partition(str(path), kind))
        if len(found) > MAX_PARTITIONS:
            raise PartitionError(f"{text}: more than {MAX_PARTITIONS} partitions")
    if not found:
        raise PartitionError(f"{text}: no partitions ({', '.join(kinds)}) found")
    return sorted(found)


def read_partition(partition: Partition):
    """One table partition as the validated in-memory tidy log (``EventLogError`` names the file)."""
    if partition.kind == "csv":
        return read_event_log(partition.path)
    if partition.kind != "parquet":
        raise PartitionError(f"{partition.path}: a {partition.kind} partition is not a tidy event log")
    import pyarrow.parquet as pq  # the 'fleet' extra

    try:
        table = pq.read_table(partition.path, columns=list(COLUMNS))
    except (OSError, ValueError, KeyError) as exc:  # pyarrow's ArrowInvalid is a ValueError
        raise EventLogError(f"{partition.path}:0: cannot read Parquet ({str(exc).splitlines()[0]})") from None
    return normalise_events(table.to_pandas(), where=partition.path)


def _codes(values):
    """0/1 codes (-1 = empty) of an action column read from Parquet, or None if any value is
    not 0, 1, yield, unyield or empty (the row-by-row validator then names the bad row)."""
    import numpy as np
    import pandas as pd

    if pd.api.types.is_numeric_dtype(values.dtype):
        x = pd.to_numeric(values).to_numpy(dtype=float, na_value=np.nan)
        ok = np.isnan(x) | (x == 0) | (x == 1)
        return np.where(np.isnan(x), -1, x).astype(np.int64) if ok.all() else None
    mapped = values.map({"yield": 1, "unyield": 0, "": -1}, na_action="ignore")
    mapped = mapped.where(values.notna(), -1)
    return None if mapped.isna().any() else mapped.to_numpy(dtype=np.int64)


def normalise_events(df, where: str):
    """``event_log.validate_events(df, where)``, vectorised for well-formed partitions.

    Checks what the validator checks (columns, participants, events 0..n-1 in order with each
    participant's rows together, contributors, which action columns are filled, scores on 1..7)
    on whole columns; if any check fails it hands the frame to ``validate_events``, which raises
    the documented one-line error naming the first bad row.  Same result, same dtypes
    (``tests/test_fleet.py`` pins it to the validator).
    """
    import numpy as np
    import pandas as pd

    from ..fitting.data.event_log import ACTION_COLUMNS, SCORE_COLUMNS

    slow = lambda: validate_events(df, where=where)  # noqa: E731 - the exact error path
    if any(c not in df.columns for c in COLUMNS) or len(df) == 0:
        return slow()
    pid = df["participant"]
    if not all(isinstance(v, str) for v in pid.tolist()):
        return slow()
    pid = pid.str.strip()
    event = pd.to_numeric(df["event"], errors="coerce").to_numpy(dtype=float, na_value=np.nan)
    who = df["contributor"].astype(object).to_numpy()
    codes = [_codes(df[c]) for c in ACTION_COLUMNS]
    scores = [pd.to_numeric(df[c], errors="coerce").to_numpy(dtype=float, na_value=np.nan) for c in SCORE_COLUMNS]
    if any(c is None for c in codes) or (pid == "").any() or np.isnan(event).any():
        return slow()
    robot, scooter, intention = codes
    is_robot, is_scooter = who == "robot", who == "scooter"
    bad = ~(is_robot | is_scooter) | (event < 0) | (event != np.floor(event))
    bad |= is_robot & ((robot < 0) | (scooter >= 0) | (intention >= 0))
    bad |= is_scooter & ((scooter < 0) | (robot >= 0))
    for c, x in zip(SCORE_COLUMNS, scores):
        text_ok = df[c].isna() | pd.api.types.is_numeric_dtype(df[c].dtype)
        bad |= ~text_ok.to_numpy() | (~np.isnan(x) & ((x < 1) | (x > 7)))
    ids = pid.to_numpy(dtype=object)
    start = np.r_[True, ids[1:] != ids[:-1]]
    run_start = np.maximum.accumulate(np.where(start, np.arange(len(ids)), 0))
    if bad.any() or (event != np.arange(len(ids)) - run_start).any() or start.sum() != len(pd.unique(ids)):
        return slow()
    out = pd.DataFrame(
        {
            "participant": pd.array(ids, dtype=object),
            "event": event.astype(np.int64),
            "contributor": pd.array(who, dtype=object),
            **{c: pd.arrays.IntegerArray(np.maximum(x, 0), x < 0) for c, x in zip(ACTION_COLUMNS, codes)},
            **dict(zip(SCORE_COLUMNS, scores)),
        },
        columns=list(COLUMNS),
    )
    for col in ("participant", "contributor"):  # pandas 3 would infer its str dtype
        out[col] = out[col].astype(object)
    return out


def write_partition(df, path: str | os.PathLike) -> Path:
    """Write an in-memory tidy log as one partition, Parquet or CSV by the suffix (tests, benchmarks)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix.lower() == ".csv":
        from ..fitting.data.event_log import write_event_log

        return write_event_log(df, path)
    import pyarrow as pa  # the 'fleet' extra
    import pyarrow.parquet as pq

    pq.write_table(pa.Table.from_pandas(df[list(COLUMNS)], preserve_index=False), path)
    return path
