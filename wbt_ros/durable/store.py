"""Durable node state: a snapshot file plus an append-only journal of the inputs since it.

Chosen by measurement (``benchmarks/bench_journal.py``, figures in docs/performance.md):
our own length + CRC32 framed journal, one ``write`` + ``fdatasync`` per group commit, beat
SQLite in WAL mode with ``synchronous=FULL`` on the 2-core VM for the node's pattern (about
1,000 records of ~250 bytes a second, committed in groups of 5-20), wrote fewer bytes, and
needs no page cache of its own; SQLite's one advantage -- the snapshot and the truncation in
one transaction -- is had here by naming generations (below), which costs two renames.

Files, beside each other (the node never creates directories):

* ``PATH`` -- the latest snapshot: one JSON header line ``{"kind": "wbt_ros/durable_snapshot",
  "schema_version": 1, "covers_generation": G, "bytes": n, "crc32": c, "store_id": ..,
  "model_fingerprint": ..}`` then ``n`` bytes of the state document (JSON; whatever dict the
  caller gave, today ``Timeline.state_dict()``), written atomically (temporary file, fsync,
  rename, fsync of the directory; format in :mod:`.snapshot_file`).  Reading and judging both
  at a restart is :mod:`.recovery`'s.
* ``PATH.journal`` -- generation ``G + 1``: its binding record (the store id and model
  fingerprint, below), then every record committed since that snapshot (format in :mod:`.records`).
* ``PATH.lock`` -- the owner's advisory lock and pid (:mod:`.lock`): one process per state file.

**Binding.**  The snapshot header also holds ``"store_id"`` (16 random hex digits, made at the
first snapshot of a state file and kept by every later one) and ``"model_fingerprint"``; the
journal's first record is ``{"op": "journal_header", "store_id": .., "model_fingerprint": ..}``.
Every fresh state file starts at the same generation numbers, so without them a journal of
another node (another model) beside a snapshot would be replayed into it.  At :meth:`recover`,
a journal whose store id is not the snapshot's, or whose model is not the restoring node's, is
moved aside (``.bad-<UTC time>``) and the snapshot restored alone, with a warning
(:attr:`Recovered.warnings`); so is a snapshot whose journal is missing (records committed
after it may be missing).  Files written before bindings (no store id) restore as before and
:attr:`Recovered.unbound` asks the caller to snapshot at once, which binds them.

**Faults.**  A journal removed or replaced under the node (its directory removed) fails every
commit until a snapshot succeeds: :meth:`snapshot` with ``covers_pending`` writes the state
after the failed records too and re-creates the journal (and the lock file) once the
directory is writable again.  A directory that cannot be written at :meth:`recover` (read-only
mount, permissions) restores all the same, read-only: :attr:`read_only` says why, commits
fail with "cannot write" until a snapshot succeeds.

A snapshot covering generation G is written first, then a fresh journal of generation G + 1
replaces the old one.  A crash between the two leaves the snapshot and the journal of
generation G, whose records the snapshot already holds: they are discarded on restart, never
applied twice.  A crash before the snapshot's rename leaves the old snapshot and the
journal, both intact.  Restart = snapshot + the records of the journal after it.

Migration: a ``PATH`` holding the single-file checkpoint of ``engine/checkpoint.py`` (kind
``wbt_ros/belief_checkpoint``) is read as the first snapshot (generation -1), its document
returned as parsed.  The node's snapshots are that same document (``{"kind":
"wbt_ros/belief_checkpoint", "schema_version": 1, **Timeline.state_dict()}``), so one
validation (``timeline.validate_checkpoint``) serves both.  It is
rewritten in the new format at the first :meth:`DurableState.snapshot`.

This layer checks bytes, not meaning: it returns parsed documents and records, and the
caller validates them (the checkpoint validation of issue 17).  Every failure is one line:
:class:`~.records.JournalCorrupt` for files that cannot be trusted (the caller quarantines
them), :class:`JournalError` for a write that failed or a bound exceeded.  Memory is bounded
by ``max_journal_bytes`` + ``max_snapshot_bytes`` + ``max_pending_bytes``.
"""

from __future__ import annotations

import errno
import json
import os
import secrets
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .disk import move_aside, pwrite_all, replace_atomically, same_file
from .lock import StateLock
from .records import HEADER_BYTES, MAX_RECORD_BYTES, binding_record, encode_header, encode_payload
from .recovery import Recovered, read_state_files
from .snapshot_file import SNAPSHOT_KIND, encode_snapshot

__all__ = ["SNAPSHOT_KIND", "DurableState", "JournalError", "Limits", "Recovered"]

#: Preallocation step of the journal (bytes of zeros written ahead of the records).  Off by
#: default: measured on the 2-core VM it did not make a commit's fdatasync measurably cheaper
#: and multiplied the bytes sent to storage (docs/performance.md); kept as an option to
#: measure on other disks (``bench_journal.py`` runs both).
PREALLOCATE_BYTES = 0
#: errno values that mean "this directory or file cannot be written", not "this file is bad".
_NOT_WRITABLE = (errno.EACCES, errno.EPERM, errno.EROFS)


class JournalError(OSError):
    """A write or fsync failed, or a bound was exceeded: one line; nothing half-written stays."""


@dataclass
class Limits:
    """Bounds, in bytes (and seconds for the snapshot interval)."""

    max_record_bytes: int = MAX_RECORD_BYTES
    max_pending_bytes: int = 1 << 20  # appended but not committed
    max_journal_bytes: int = 16 << 20  # commit refused beyond (take a snapshot first)
    max_snapshot_bytes: int = 32 << 20
    snapshot_every_bytes: int = 1 << 20  # snapshot_due once the journal is this long ...
    snapshot_every_s: float = 30.0  # ... or a record is this old
    preallocate_bytes: int = PREALLOCATE_BYTES  # the journal grows by zeros in these steps (0: by appends)


class DurableState:
    """Snapshot at ``path``, journal at ``path.journal``.  Call :meth:`recover` once, then per
    executor wake-up :meth:`append` the accepted inputs and :meth:`commit` once, before
    publishing; :meth:`snapshot` when :meth:`snapshot_due`.  ``fsync=False`` only for tests
    that do not test durability."""

    def __init__(
        self, path: str | os.PathLike, limits: Limits | None = None, fsync: bool = True, model_fingerprint: str = ""
    ):
        self.path = Path(path)
        self.model_fingerprint = model_fingerprint  # the model restoring and writing: a journal of another is foreign
        self.store_id: str | None = None  # set by recover(): the snapshot's, or a new one
        self.read_only: str | None = None  # why nothing can be written now (None: writable)
        self.lock = StateLock(self.path)
        self.journal_path = self.path.with_name(self.path.name + ".journal")
        self.limits = limits or Limits()
        self._sync = os.fdatasync if fsync else (lambda fd: None)
        self._fsync = fsync
        self._fd: int | None = None
        self._pending = bytearray()
        self._pending_records = 0
        self.generation = 0
        self.journal_bytes = 0  # committed length of the journal, header included
        self._base_bytes = HEADER_BYTES  # header + binding record: the length of an empty journal
        self._allocated = 0  # the file's length: zeros past journal_bytes
        self.journal_records = 0
        self._first_record_at: float | None = None
        self.commits = 0
        self.snapshots = 0
        self.bytes_written = 0

    # -- restart --------------------------------------------------------------------------
    def recover(self) -> Recovered:
        """Lock; read snapshot + journal; drop a torn tail; open the journal for appending.

        :class:`~.lock.StateFileLocked` (one line, nothing read) if another owner holds the
        lock.  JournalCorrupt (one line) if either file cannot be trusted: the caller
        quarantines both (:meth:`quarantine`) and starts from the prior.  A foreign or missing
        journal restores the snapshot alone (:attr:`Recovered.warnings`).  On any exception
        the lock is released."""
        self.read_only = None
        if not self.lock.acquire():
            self.read_only = f"cannot write {self.path.parent} (no lock file, and none can be made)"
        try:
            return self._recover()
        except BaseException:
            self.close()
            raise

    def _recover(self) -> Recovered:
        if self.read_only is None and not os.access(self.path.parent, os.W_OK):
            self.read_only = f"cannot write {self.path.parent} (no write permission)"
        lim = self.limits
        reading = read_state_files(
            self.path,
            self.journal_path,
            lim.max_snapshot_bytes,
            lim.max_journal_bytes + lim.max_pending_bytes + lim.preallocate_bytes,
            lim.max_record_bytes,
            lim.max_pending_bytes,
            self.model_fingerprint,
        )
        result, self.store_id, self.generation = reading.result, reading.store_id, reading.generation
        if reading.foreign is not None:
            result.warnings.append(self._set_aside_journal(reading.foreign))
        reopen = reading.reopen
        if reopen is None:
            self._writable(lambda: self._new_journal(reading.generation))
            return result
        self.journal_records, self._base_bytes = len(result.records), reading.base_bytes
        self._writable(lambda: self._reopen(*reopen))
        self._first_record_at = time.monotonic() if result.records else None
        return result

    def _reopen(self, valid_end: int, torn_bytes: int, length: int) -> None:
        self._fd = os.open(self.journal_path, os.O_WRONLY)
        if torn_bytes:  # zeros over it, so what is appended next is not followed by its rest
            pwrite_all(self._fd, bytes(torn_bytes), valid_end)
            self._sync(self._fd)
        self.journal_bytes, self._allocated = valid_end, length

    def _writable(self, write) -> None:  # noqa: ANN001 -- a thunk
        """Run ``write`` (open or create the journal); a directory or file that cannot be
        written leaves the store read-only (:attr:`read_only`), anything else raises."""
        if self.read_only is not None:
            return
        try:
            write()
        except OSError as exc:
            if exc.errno not in _NOT_WRITABLE:
                raise
            self._close_journal()
            self.read_only = f"cannot write {self.path.parent} ({exc.strerror or exc})"

    def _set_aside_journal(self, why: str) -> str:
        """Move a foreign journal to ``.bad-<UTC time>``; the one warning line."""
        line = f"{self.journal_path}: {why}: not replayed"
        if self.read_only is not None:
            return f"{line} (left in place: {self.read_only}); restored the snapshot alone"
        try:
            moved = move_aside(self.journal_path, time.strftime("%Y%m%dT%H%M%SZ", time.gmtime()))
        except OSError as exc:
            if exc.errno not in _NOT_WRITABLE:
                raise
            self.read_only = f"cannot write {self.path.parent} ({exc.strerror or exc})"
            return f"{line} (left in place: {self.read_only}); restored the snapshot alone"
        return f"{line}, moved to {moved}; restored the snapshot alone"

    # -- writing --------------------------------------------------------------------------
    def encode(self, records: list[dict[str, Any]]) -> bytes:
        """The framed bytes of ``records`` (thread-free: a caller may encode on its own thread
        and hand the bytes to :meth:`append_encoded`); ValueError (one line) if one is not plain
        JSON or exceeds ``max_record_bytes``."""
        return b"".join(encode_payload(r, self.limits.max_record_bytes) for r in records)

    def append(self, *records: dict[str, Any]) -> None:
        """Buffer ``records`` for the next :meth:`commit`.  All or none: ValueError (one line)
        if one is not plain JSON or exceeds a bound, and nothing is buffered."""
        self.append_encoded(self.encode(list(records)), len(records))

    def append_encoded(self, frames: bytes, count: int) -> None:
        """Buffer ``count`` records framed by :meth:`encode`; ValueError past ``max_pending_bytes``."""
        if len(self._pending) + len(frames) > self.limits.max_pending_bytes:
            raise ValueError(
                f"journal: {len(self._pending) + len(frames)} bytes appended without a commit, cap "
                f"{self.limits.max_pending_bytes}"
            )
        self._pending += frames
        self._pending_records += count

    def commit(self) -> int:
        """One write + fdatasync of everything appended since the last commit (group commit).

        Returns the bytes written.  On failure the journal is cut back to its last committed
        length, the records stay pending (the next commit retries) and JournalError says why."""
        if not self._pending:
            return 0
        if self._fd is None:
            why = self.read_only or "the journal was lost (removed or replaced)"
            raise JournalError(f"cannot write {self.journal_path}: {why}; checkpoints paused until a snapshot succeeds")
        if self.journal_bytes + len(self._pending) > self.limits.max_journal_bytes:
            raise JournalError(
                f"{self.journal_path}: journal would exceed {self.limits.max_journal_bytes} bytes; snapshot first"
            )
        try:
            # The node's policy: a journal removed or replaced (its directory gone) is a failed
            # commit, not records written into an unlinked file that no restart would read.
            if not same_file(self.journal_path, self._fd):
                self._close_journal()  # never written again: the next snapshot makes a new one
                raise OSError(f"{self.journal_path} was removed or replaced")
            end = self.journal_bytes + len(self._pending)
            step = self.limits.preallocate_bytes
            if step and end > self._allocated:  # grow by zeros: the commits after it rewrite data only
                grow = -(-(end - self._allocated) // step) * step
                pwrite_all(self._fd, bytes(grow), self._allocated)
                self._allocated += grow
            pwrite_all(self._fd, self._pending, self.journal_bytes)
            self._sync(self._fd)
        except OSError as exc:
            self._cut_back()
            raise JournalError(f"cannot write {self.journal_path}: {exc.strerror or exc}") from None
        n = len(self._pending)
        self.journal_bytes += n
        self.bytes_written += n
        self.journal_records += self._pending_records
        if self._first_record_at is None:
            self._first_record_at = time.monotonic()
        self._pending.clear()
        self._pending_records = 0
        self.commits += 1
        return n

    def _cut_back(self) -> None:
        if self._fd is None:
            return
        try:
            os.ftruncate(self._fd, self.journal_bytes)
            self._allocated = self.journal_bytes
        except OSError:
            pass  # the next recover() drops what is past the last valid record

    def snapshot_due(self) -> bool:
        """The journal is long enough, or old enough, that a snapshot should be taken now."""
        lim = self.limits
        if self.journal_bytes - self._base_bytes >= lim.snapshot_every_bytes:
            return True
        return self._first_record_at is not None and time.monotonic() - self._first_record_at >= lim.snapshot_every_s

    def snapshot(self, state: dict[str, Any], covers_pending: bool = False) -> int:
        """Write ``state`` (the state after every committed record) as the snapshot covering
        this journal, then start the next journal generation.  Commit first: pending records
        would otherwise be in neither -- unless ``covers_pending``: ``state`` is the state
        after them too (their commit failed), so once it is written they are dropped.  Returns
        the bytes written; JournalError on failure (the previous snapshot and journal then
        still restore the same state, and pending records stay pending)."""
        if self._pending and not covers_pending:
            raise JournalError(f"{self.path}: snapshot with {self._pending_records} uncommitted record(s)")
        try:
            body = json.dumps(state, separators=(",", ":"), allow_nan=False).encode("utf-8")
        except (TypeError, ValueError) as exc:
            raise JournalError(f"{self.path}: state is not plain JSON ({exc})") from None
        if len(body) > self.limits.max_snapshot_bytes:
            raise JournalError(f"{self.path}: snapshot of {len(body)} bytes exceeds {self.limits.max_snapshot_bytes}")
        if self.store_id is None:
            self.store_id = secrets.token_hex(8)
        data = encode_snapshot(body, self.generation, self.store_id, self.model_fingerprint)
        written = False
        try:
            self.lock.reacquire_if_replaced()  # the directory was re-created: its lock file too
            replace_atomically(self.path, data, self._fsync)
            written = True
            self._pending.clear()  # on disk now, in the snapshot
            self._pending_records = 0
            self._new_journal(self.generation + 1)
        except OSError as exc:
            if written:  # appending to the journal this snapshot covers would lose records
                self._close_journal()
            raise JournalError(f"cannot write {self.path}: {exc.strerror or exc}") from None
        self.read_only = None
        self.snapshots += 1
        self.bytes_written += len(data) + self._base_bytes
        return len(data) + self._base_bytes

    def _new_journal(self, generation: int) -> None:
        """Replace the journal by an empty one of ``generation`` (atomically) and open it."""
        if self.store_id is None:
            self.store_id = secrets.token_hex(8)
        start = encode_header(generation) + encode_payload(binding_record(self.store_id, self.model_fingerprint))
        replace_atomically(self.journal_path, start + bytes(self.limits.preallocate_bytes), self._fsync)
        self._close_journal()
        self._fd = os.open(self.journal_path, os.O_WRONLY)
        self._base_bytes = len(start)
        self.generation, self.journal_bytes, self.journal_records = generation, len(start), 0
        self._allocated = len(start) + self.limits.preallocate_bytes
        self._first_record_at = None

    def _close_journal(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def close(self) -> None:
        """Close the journal and release the lock (another node may take the state file now)."""
        self._close_journal()
        self.lock.release()

    def quarantine(self) -> list[Path]:
        """Move the snapshot and the journal aside to ``<name>.bad-<UTC time>[-n]`` (never
        overwriting); the caller then calls :meth:`recover` again to start afresh."""
        self._close_journal()  # the lock stays: the caller recovers again, as the same owner
        stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())
        return [move_aside(path, stamp) for path in (self.path, self.journal_path) if path.exists()]
