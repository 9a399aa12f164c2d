"""Filter or replay every partition of a fleet log to a table, one output file per partition.

A tidy-log partition goes through :func:`wbt_ros.fitting.data.batch_log.filter_log` (the batched
engine: one belief row per event); a bag partition through
:func:`wbt_ros.bags.replay.replay_offline` (one row per input message, ``wbt replay``'s CSV).
Each worker writes its partition's table itself and returns only the row count, so no process
ever holds more than one partition: the output is ``OUT/part-NNNNNN.parquet|csv`` plus
``OUT/manifest.csv`` (partition index, source, rows, output file) written by the client; a
failed run changes nothing in ``OUT`` (:func:`filter_fleet`).
"""

from __future__ import annotations

import csv
import dataclasses
import functools
import io
import os
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

from ..files import atomic_path, write_atomic
from .partitions import BAG_KIND, Partition, absolute, read_partition

FORMATS = ("parquet", "csv")


@dataclass(frozen=True)
class FilterSettings:
    """What every partition is filtered with (the ``wbt filter`` options)."""

    model: str
    objective: str = "wellbeing"
    yield_cost: float = 0.0
    answers_as_reports: bool = False
    report_sd_bins: float = 0.5
    fmt: str = "parquet"


@dataclass(frozen=True)
class FilterJob:
    index: int
    partition: Partition
    out_dir: str
    settings: FilterSettings


@functools.lru_cache(maxsize=4)
def _compiled(path: str):
    """The compiled model, once per worker process (the path is the cache key)."""
    from ..engine.kernels import CompiledModel
    from ..model import load_model

    model = load_model(path)
    return model, CompiledModel.from_model(model)


def filter_partition(job: FilterJob) -> tuple[int, str]:
    """Filter or replay one partition and write its table; returns (rows, output file name)."""
    s = job.settings
    model, cm = _compiled(s.model)
    out = Path(job.out_dir)
    if job.partition.kind == BAG_KIND:
        from ..bags.replay import replay_offline
        from ..bags.replay_table import csv_text

        result = replay_offline(job.partition.path, model, s.objective, s.yield_cost, s.report_sd_bins)
        name = f"part-{job.index:06d}.csv"
        write_atomic(out / name, csv_text(result))
        return len(result.rows), name
    from ..fitting.data.batch_log import filter_log

    table = filter_log(
        read_partition(job.partition), cm, s.objective, s.yield_cost, s.answers_as_reports, s.report_sd_bins
    )
    name = f"part-{job.index:06d}.{s.fmt}"
    if s.fmt == "csv":
        write_atomic(out / name, table.to_csv(index=False, lineterminator="\n"))
    else:
        import pyarrow as pa  # the 'fleet' extra
        import pyarrow.parquet as pq

        with atomic_path(out / name) as tmp:
            pq.write_table(pa.Table.from_pandas(table, preserve_index=False), tmp)
    return len(table), name


def filter_fleet(
    partitions: list[Partition], out_dir, settings: FilterSettings, client=None, progress: bool = False
) -> list[dict]:
    """Map :func:`filter_partition` over ``partitions``; writes the manifest; returns its rows.

    The tables are written into a hidden ``.OUT.partial-*`` folder beside ``OUT`` and moved into
    ``OUT`` only when every partition has succeeded: a failed run (a bad partition, a lost
    worker) leaves ``OUT`` as it was and removes the partial folder.
    """
    from .cluster import map_partitions

    out = Path(out_dir)
    out.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{out.name}.partial-", dir=out.parent))
    try:
        # absolute paths: a worker's working directory is not ours (a remote cluster's is its own)
        settings = dataclasses.replace(settings, model=os.path.abspath(settings.model))
        jobs = [FilterJob(i, absolute(p), str(staging.resolve()), settings) for i, p in enumerate(partitions)]
        results = map_partitions(filter_partition, jobs, client, progress, "wbt filter")
        out.mkdir(exist_ok=True)
        for _, name in results:
            os.replace(staging / name, out / name)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    manifest = [
        {"partition": i, "source": p.path, "kind": p.kind, "rows": rows, "file": name}
        for i, (p, (rows, name)) in enumerate(zip(partitions, results))
    ]
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(manifest[0]), lineterminator="\n")
    writer.writeheader()
    writer.writerows(manifest)
    write_atomic(out / "manifest.csv", buf.getvalue())
    return manifest
