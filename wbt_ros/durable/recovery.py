"""What a state file's snapshot and journal say at a restart, decided without writing anything.

Why apart from :mod:`.store`: reading and judging the files (which generation the snapshot
covers, whether the journal is this snapshot's and this model's, where its valid records end)
is one idea; keeping a live journal open, committing and snapshotting is another.
:func:`read_state_files` returns a :class:`Reading`: the :class:`Recovered` state for the
caller, plus what the store must do next (continue this journal from its valid end, or start
a new one, and set a foreign journal aside); ``DurableState.recover`` carries it out.  The
rules (the binding, the generations) are in :mod:`.store`'s docstring.
"""

from __future__ import annotations

import secrets
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .disk import read_bounded
from .records import HEADER_BYTES, JournalCorrupt, decode_header, encode_payload, scan, take_binding
from .snapshot_file import read_snapshot


@dataclass
class Recovered:
    """What ``DurableState.recover`` read: the state to start from and what to re-apply."""

    snapshot: dict[str, Any] | None  # None: no snapshot (start from the prior)
    records: list[dict[str, Any]] = field(default_factory=list)  # in commit order
    migrated: bool = False  # the snapshot is a legacy single-file checkpoint
    torn_bytes: int = 0  # bytes of an interrupted append dropped from the journal's end
    covered_records: int = 0  # records of a journal the snapshot already held (discarded)
    unbound: bool = False  # written before store ids: the caller snapshots at once to bind them
    warnings: list[str] = field(default_factory=list)  # one line each: a foreign or missing journal

    def describe(self) -> str:
        what = "no snapshot" if self.snapshot is None else "legacy checkpoint" if self.migrated else "snapshot"
        text = f"{what} + {len(self.records)} journal record(s)"
        if self.torn_bytes:
            text += f"; dropped a torn last append of {self.torn_bytes} bytes"
        if self.covered_records:
            text += f"; {self.covered_records} record(s) already in the snapshot discarded"
        if self.unbound and self.snapshot is not None and not self.migrated:
            text += "; written before store ids (bound to one now)"
        return text


@dataclass
class Reading:
    """:func:`read_state_files`' answer.  ``generation``: the journal generation from now on
    (the snapshot's + 1); ``reopen``: continue the journal read, as (valid end, torn bytes,
    file length) -- None: start a new journal of ``generation``; ``foreign``: why the journal
    read must be set aside (None: it need not); ``base_bytes``: an empty journal's length."""

    result: Recovered
    store_id: str
    generation: int
    reopen: tuple[int, int, int] | None = None
    foreign: str | None = None
    base_bytes: int = HEADER_BYTES


def read_state_files(
    path: Path,
    journal_path: Path,
    max_snapshot_bytes: int,
    max_journal_read: int,
    max_record_bytes: int,
    max_pending_bytes: int,
    model_fingerprint: str,
) -> Reading:
    """Read ``path`` and ``journal_path`` (bounded) and decide.  JournalCorrupt (one line) if
    either cannot be trusted (the caller quarantines both)."""
    snapshot, covers, migrated, snap_id = read_snapshot(path, max_snapshot_bytes)
    result = Recovered(snapshot, migrated=migrated)
    generation = covers + 1
    if not journal_path.exists():
        if snapshot is not None and not migrated:
            result.warnings.append(
                f"{journal_path} is missing: restored the snapshot alone; records committed after it may be missing"
            )
        return Reading(result, _store_id(result, snap_id, None, snapshot is not None), generation)
    data = read_bounded(journal_path, max_journal_read)
    found_generation = decode_header(data, str(journal_path))
    found = scan(data, str(journal_path), max_record_bytes, max_pending_bytes)
    head, records = take_binding(found.records, str(journal_path))
    # an unbound journal the snapshot covers is the one it replaced (bound at its first snapshot)
    foreign = None
    if not (found_generation == covers and head is None):
        foreign = _foreign(head, snap_id, not migrated, model_fingerprint)
    if foreign is not None:
        return Reading(result, _store_id(result, snap_id, None, True), generation, foreign=foreign)
    store_id = _store_id(result, snap_id, head, True)
    if found_generation == covers:  # crashed after the snapshot, before the new journal
        result.covered_records = len(records)
        return Reading(result, store_id, generation)
    if found_generation != covers + 1:
        raise JournalCorrupt(
            f"{journal_path}: journal generation {found_generation} does not follow the snapshot's "
            f"({covers}): a snapshot or journal is missing"
        )
    result.records, result.torn_bytes = records, found.torn_bytes
    base = HEADER_BYTES if head is None else HEADER_BYTES + len(encode_payload(head))
    return Reading(result, store_id, generation, (found.valid_end, found.torn_bytes, len(data)), base_bytes=base)


def _foreign(head: dict[str, str] | None, snap_id: str | None, bound_snapshot: bool, model: str) -> str | None:
    """Why the journal is not this snapshot's and this model's (None: it is)."""
    if head is None:
        return "a journal without a store id beside a snapshot with one" if snap_id and bound_snapshot else None
    if snap_id is not None and head["store_id"] != snap_id:
        return f"journal of store {head['store_id']}, snapshot of store {snap_id}"
    theirs = head["model_fingerprint"]
    if model and theirs and theirs != model:
        return f"journal of model {theirs[:12]}, this node runs model {model[:12]}"
    return None


def _store_id(result: Recovered, snap_id: str | None, head: dict[str, str] | None, had_files: bool) -> str:
    """The store id from now on: the snapshot's, else the journal's, else a new one (files
    written before store ids are then ``unbound``: the caller snapshots at once)."""
    store_id = snap_id or (head["store_id"] if head is not None else None)
    result.unbound = store_id is None and had_files
    return store_id or secrets.token_hex(8)
