"""The fleet fit: count every CPD per partition, sum the counts, fit once.

Every CPD's posterior mean depends on the data only through its counts ``N[x, u]``
(docs/fitting.md, "Priors"), and a transition never crosses a partition (each participant
lies in one), so the counts of the whole log are the sums of the partitions' counts.  Counts
are integers, held exactly in float64 up to 2**53, so the sum is exact in any order and the
fitted model is bit for bit the serial fit's (``tests/test_fleet.py``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..files import file_sha256
from ..fitting.estimators import transitions as tr
from ..fitting.estimators.fit import prior_description, pseudo_count
from ..model.definition import SECTIONS
from ..model.model_file import WBTModel
from .partitions import Partition, PartitionError, absolute, read_partition


@dataclass
class FleetCounts:
    """Counts of every fitted CPD (``counts[section][variable]``, the CPD's tensor layout),
    training-table rows (``transitions``), events, the participants seen (their 64-bit hashes,
    :func:`participant_hashes`) and each partition's (sha256, path)."""

    counts: dict[str, dict[str, np.ndarray]]
    transitions: dict[str, int]
    events: int
    participants: np.ndarray = field(repr=False)
    files: list[tuple[str, str]] = field(default_factory=list)  # (sha256, path) per partition

    def add(self, other: FleetCounts) -> None:
        """Add ``other``'s counts, rows, events and files in place (exact: integer counts); the
        participants are joined once by :func:`sum_counts` (not here: that would copy them per add)."""
        for section, by_var in other.counts.items():
            for variable, tensor in by_var.items():
                self.counts[section][variable] += tensor
        for key, value in other.transitions.items():
            self.transitions[key] += value
        self.events += other.events
        self.files += other.files


def partition_counts(partition: Partition) -> FleetCounts:
    """The counts of one partition (read, validated, counted; only the counts leave the worker)."""
    df = read_partition(partition)
    built = {builder: builder(df) for builder in dict.fromkeys(tr.SOURCES.values())}  # each table once
    counts = {
        section: {
            spec.variable: tr.count_tensor(tr.cpd_rows(built[tr.SOURCES[(section, spec.variable)]], spec), spec)
            for spec in specs
            if spec.fitted
        }
        for section, specs in SECTIONS.items()
    }
    measured = {  # transitions.transition_counts, from the tables built above
        "initial": (tr.initial_states, tr.INITIAL_COLUMNS),
        "r_dbn": (tr.r_transitions, tr.R_COLUMNS),
        "o_dbn": (tr.o_transitions, tr.O_COLUMNS),
        "r_dbn_wO": (tr.r_other_transitions, tr.R_OTHER_COLUMNS),
        "o_dbn_wO": (tr.o_other_transitions, tr.O_OTHER_COLUMNS),
    }
    transitions = {k: int(built[b][list(cols)].notna().all(axis=1).sum()) for k, (b, cols) in measured.items()}
    pids = np.unique(participant_hashes(df["participant"]))
    files = [(file_sha256(partition.path), partition.path)]
    return FleetCounts(counts, transitions, int(len(df)), pids, files)


def participant_hashes(ids) -> np.ndarray:
    """64-bit hashes of participant ids (pandas' stable hash_array): what the workers send back
    for the one-partition-per-participant check instead of the ids themselves (8 bytes each).
    Two different ids share a hash with probability about n**2 / 2**65 (n = participants; 2e-7
    for 2.5 M), which would refuse a valid log, never accept an invalid one."""
    import pandas as pd

    return pd.util.hash_array(np.asarray(ids, dtype=object).astype(str).astype(object))


def sum_counts(parts: list[FleetCounts], paths: list[str] | None = None) -> FleetCounts:
    """The partitions' counts summed in partition order; a participant in two partitions is
    refused (its transitions across the boundary would be lost)."""
    if not parts:
        raise PartitionError("no partitions to sum")
    first = parts[0]
    total = FleetCounts(
        {s: {v: t.copy() for v, t in by_var.items()} for s, by_var in first.counts.items()},
        dict(first.transitions),
        first.events,
        first.participants,
        list(first.files),
    )
    for part in parts[1:]:
        total.add(part)
    # every partition's hashes at once: 8 bytes per participant in the client (20 MB for 2.5 M)
    ids, seen = np.unique(np.concatenate([part.participants for part in parts]), return_counts=True)
    if (seen > 1).any():
        pid = ids[np.argmax(seen > 1)]
        where = ""
        if paths is not None:
            where = ": " + ", ".join(p for p, part in zip(paths, parts) if np.isin(pid, part.participants))
        raise PartitionError(
            f"a participant appears in {int(seen[seen > 1][0])} partitions{where} (keep each trip in one)"
        )
    total.participants = ids
    return total


def model_from_counts(
    counts: dict[str, dict[str, np.ndarray]], prior: str = "bdeu", alpha: float | None = None, ess: float | None = None
) -> WBTModel:
    """Posterior-mean CPDs from counts: ``fit.fit_counts``'s formula, term for term."""
    description = prior_description(prior, alpha, ess)  # validates the prior and its strength
    prior = description["type"]
    cpds: dict[str, dict[str, np.ndarray]] = {}
    for section, specs in SECTIONS.items():
        cpds[section] = {}
        for spec in specs:
            if spec.fitted:
                posterior = counts[section][spec.variable] + pseudo_count(spec, prior, alpha, ess)
                cpds[section][spec.variable] = posterior / posterior.sum(axis=0, keepdims=True)
    return WBTModel(cpds=cpds, metadata={"prior": description, "estimator": "counts"})


def fit_fleet(
    partitions: list[Partition],
    prior: str = "bdeu",
    alpha: float | None = None,
    ess: float | None = None,
    client=None,
    progress: bool = False,
) -> tuple[WBTModel, FleetCounts]:
    """Map :func:`partition_counts` over ``partitions`` (on ``client``, or here), reduce, fit once."""
    from .cluster import map_partitions

    tables = [p for p in partitions if p.kind != "bag"]
    if len(tables) != len(partitions):
        raise PartitionError("wbt fit reads tidy event logs (Parquet/CSV); a bag holds no measured answers")
    parts = map_partitions(partition_counts, [absolute(p) for p in tables], client, progress, "wbt fit")
    for part, table in zip(parts, tables):  # the listing (and its sha256) names the paths as given
        part.files = [(digest, table.path) for digest, _ in part.files]
    total = sum_counts(parts, [p.path for p in tables])
    return model_from_counts(total.counts, prior, alpha, ess), total


def data_sha256(files: list[tuple[str, str]]) -> str:
    """sha256 of the ``sha256sum``-style listing of the partitions (one line each, path order)."""
    import hashlib

    listing = "".join(f"{digest}  {path}\n" for digest, path in sorted(files, key=lambda f: f[1]))
    return hashlib.sha256(listing.encode("utf-8")).hexdigest()
