"""Durable node state: a snapshot file plus an append-only journal of the inputs since it.

Chosen by measurement (``benchmarks/bench_journal.py``, figures in docs/performance.md):
our own length + CRC32 framed journal, one ``write`` + ``fdatasync`` per group commit, beat
SQLite in WAL mode with ``synchronous=FULL`` on the 2-core VM for the node's pattern (about
1,000 records of ~250 bytes a second, committed in groups of 5-20), wrote fewer bytes, and
needs no page cache of its own; SQLite's one advantage -- the snapshot and the truncation in
one transaction -- is had here by naming generations (below), which costs two renames.

Files, beside each other (the node never creates directories):

* ``PATH`` -- the latest snapshot: one JSON header line ``{"kind": "wbt_ros/durable_snapshot",
  "schema_version": 1, "covers_generation": G, "bytes": n, "crc32": c}`` then ``n`` bytes of
  the state document (JSON; whatever dict the caller gave, today ``Timeline.state_dict()``),
  written atomically (temporary file, fsync, rename, fsync of the directory).
* ``PATH.journal`` -- generation ``G + 1``: every record committed since that snapshot
  (format in :mod:`.records`).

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

import json
import os
import time
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..files import FileRefused, read_regular_file
from .records import (
    HEADER_BYTES,
    MAX_RECORD_BYTES,
    JournalCorrupt,
    decode_header,
    encode_header,
    encode_payload,
    parse_json,
    scan,
)

SNAPSHOT_KIND = "wbt_ros/durable_snapshot"
SNAPSHOT_SCHEMA = 1
#: The kind of engine/checkpoint.py's single-file checkpoint, migrated as the first snapshot.
LEGACY_CHECKPOINT_KIND = "wbt_ros/belief_checkpoint"
#: Preallocation step of the journal (bytes of zeros written ahead of the records).  Off by
#: default: measured on the 2-core VM it did not make a commit's fdatasync measurably cheaper
#: and multiplied the bytes sent to storage (docs/performance.md); kept as an option to
#: measure on other disks (``bench_journal.py`` runs both).
PREALLOCATE_BYTES = 0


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


@dataclass
class Recovered:
    """What :meth:`DurableState.recover` read: the state to start from and what to re-apply."""

    snapshot: dict[str, Any] | None  # None: no snapshot (start from the prior)
    records: list[dict[str, Any]] = field(default_factory=list)  # in commit order
    migrated: bool = False  # the snapshot is a legacy single-file checkpoint
    torn_bytes: int = 0  # bytes of an interrupted append dropped from the journal's end
    covered_records: int = 0  # records of a journal the snapshot already held (discarded)

    def describe(self) -> str:
        what = "no snapshot" if self.snapshot is None else "legacy checkpoint" if self.migrated else "snapshot"
        text = f"{what} + {len(self.records)} journal record(s)"
        if self.torn_bytes:
            text += f"; dropped a torn last append of {self.torn_bytes} bytes"
        if self.covered_records:
            text += f"; {self.covered_records} record(s) already in the snapshot discarded"
        return text


class DurableState:
    """Snapshot at ``path``, journal at ``path.journal``.  Call :meth:`recover` once, then per
    executor wake-up :meth:`append` the accepted inputs and :meth:`commit` once, before
    publishing; :meth:`snapshot` when :meth:`snapshot_due`.  ``fsync=False`` only for tests
    that do not test durability."""

    def __init__(self, path: str | os.PathLike, limits: Limits | None = None, fsync: bool = True):
        self.path = Path(path)
        self.journal_path = self.path.with_name(self.path.name + ".journal")
        self.limits = limits or Limits()
        self._sync = os.fdatasync if fsync else (lambda fd: None)
        self._fsync = fsync
        self._fd: int | None = None
        self._pending = bytearray()
        self._pending_records = 0
        self.generation = 0
        self.journal_bytes = 0  # committed length of the journal, header included
        self._allocated = 0  # the file's length: zeros past journal_bytes
        self.journal_records = 0
        self._first_record_at: float | None = None
        self.commits = 0
        self.snapshots = 0
        self.bytes_written = 0

    # -- restart --------------------------------------------------------------------------
    def recover(self) -> Recovered:
        """Read snapshot + journal; drop a torn tail; open the journal for appending.

        JournalCorrupt (one line) if either cannot be trusted: the caller quarantines both
        (:meth:`quarantine`) and starts from the prior."""
        snapshot, covers, migrated = self._read_snapshot()
        result = Recovered(snapshot, migrated=migrated)
        if not self.journal_path.exists():
            self._new_journal(covers + 1)
            return result
        lim = self.limits
        data = _read_bounded(self.journal_path, lim.max_journal_bytes + lim.max_pending_bytes + lim.preallocate_bytes)
        generation = decode_header(data, str(self.journal_path))
        found = scan(data, str(self.journal_path), self.limits.max_record_bytes, self.limits.max_pending_bytes)
        if generation == covers:  # crashed after the snapshot, before the new journal
            result.covered_records = len(found.records)
            self._new_journal(covers + 1)
            return result
        if generation != covers + 1:
            raise JournalCorrupt(
                f"{self.journal_path}: journal generation {generation} does not follow the snapshot's "
                f"({covers}): a snapshot or journal is missing"
            )
        result.records, result.torn_bytes = found.records, found.torn_bytes
        self.generation, self.journal_records = generation, len(found.records)
        self._fd = os.open(self.journal_path, os.O_WRONLY)
        if found.torn_bytes:  # zeros over it, so what is appended next is not followed by its rest
            _pwrite_all(self._fd, bytes(found.torn_bytes), found.valid_end)
            self._sync(self._fd)
        self.journal_bytes, self._allocated = found.valid_end, len(data)
        self._first_record_at = time.monotonic() if found.records else None
        return result

    def _read_snapshot(self) -> tuple[dict[str, Any] | None, int, bool]:
        """(state, generation it covers, migrated); (None, -1, False) when there is none."""
        if not self.path.exists():
            return None, -1, False
        data = _read_bounded(self.path, self.limits.max_snapshot_bytes + 4096)
        where = str(self.path)
        line, sep, body = data.partition(b"\n")
        try:
            head = parse_json(line) if sep else None
        except ValueError:
            head = None
        if isinstance(head, dict) and head.get("kind") == SNAPSHOT_KIND:
            return self._snapshot_body(head, body, where), head["covers_generation"], False
        try:
            legacy = parse_json(data)
        except ValueError as exc:
            raise JournalCorrupt(f"{where}: neither a snapshot nor a checkpoint ({exc})") from None
        if not isinstance(legacy, dict) or legacy.get("kind") != LEGACY_CHECKPOINT_KIND:
            raise JournalCorrupt(f"{where}: neither a wbt_ros snapshot nor a wbt_ros belief checkpoint")
        if legacy.get("schema_version") != 1:
            raise JournalCorrupt(f"{where}: checkpoint schema {legacy.get('schema_version')!r}, expected 1")
        return legacy, -1, True

    def _snapshot_body(self, head: dict, body: bytes, where: str) -> dict[str, Any]:
        if head.get("schema_version") != SNAPSHOT_SCHEMA:
            raise JournalCorrupt(f"{where}: snapshot schema {head.get('schema_version')!r}, expected {SNAPSHOT_SCHEMA}")
        fields: list[Any] = [head.get("covers_generation"), head.get("bytes"), head.get("crc32")]
        if not all(type(x) is int for x in fields) or not -1 <= fields[0] < 2**62:  # not bool either
            raise JournalCorrupt(f"{where}: snapshot header fields malformed")
        if len(body) != fields[1] or zlib.crc32(body) != fields[2]:
            raise JournalCorrupt(f"{where}: snapshot body does not match its header (length or checksum)")
        try:
            state = parse_json(body)
        except ValueError as exc:
            raise JournalCorrupt(f"{where}: snapshot body is not JSON ({exc})") from None
        if not isinstance(state, dict):
            raise JournalCorrupt(f"{where}: snapshot body is not a JSON object")
        return state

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
            raise JournalError(f"{self.journal_path}: journal not open (recover() first)")
        if self.journal_bytes + len(self._pending) > self.limits.max_journal_bytes:
            raise JournalError(
                f"{self.journal_path}: journal would exceed {self.limits.max_journal_bytes} bytes; snapshot first"
            )
        try:
            # The node's policy: a journal removed or replaced (its directory gone) is a failed
            # commit, not records written into an unlinked file that no restart would read.
            if not os.path.samestat(os.stat(self.journal_path), os.fstat(self._fd)):
                raise OSError(f"{self.journal_path} was removed or replaced")
            end = self.journal_bytes + len(self._pending)
            step = self.limits.preallocate_bytes
            if step and end > self._allocated:  # grow by zeros: the commits after it rewrite data only
                grow = -(-(end - self._allocated) // step) * step
                _pwrite_all(self._fd, bytes(grow), self._allocated)
                self._allocated += grow
            _pwrite_all(self._fd, self._pending, self.journal_bytes)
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
        try:
            assert self._fd is not None
            os.ftruncate(self._fd, self.journal_bytes)
            self._allocated = self.journal_bytes
        except OSError:
            pass  # the next recover() drops what is past the last valid record

    def snapshot_due(self) -> bool:
        """The journal is long enough, or old enough, that a snapshot should be taken now."""
        lim = self.limits
        if self.journal_bytes - HEADER_BYTES >= lim.snapshot_every_bytes:
            return True
        return self._first_record_at is not None and time.monotonic() - self._first_record_at >= lim.snapshot_every_s

    def snapshot(self, state: dict[str, Any]) -> int:
        """Write ``state`` (the state after every committed record) as the snapshot covering
        this journal, then start the next journal generation.  Commit first: pending records
        would otherwise be in neither.  Returns the bytes written; JournalError on failure
        (the previous snapshot and journal then still restore the same state)."""
        if self._pending:
            raise JournalError(f"{self.path}: snapshot with {self._pending_records} uncommitted record(s)")
        try:
            body = json.dumps(state, separators=(",", ":"), allow_nan=False).encode("utf-8")
        except (TypeError, ValueError) as exc:
            raise JournalError(f"{self.path}: state is not plain JSON ({exc})") from None
        if len(body) > self.limits.max_snapshot_bytes:
            raise JournalError(f"{self.path}: snapshot of {len(body)} bytes exceeds {self.limits.max_snapshot_bytes}")
        head = {
            "kind": SNAPSHOT_KIND,
            "schema_version": SNAPSHOT_SCHEMA,
            "covers_generation": self.generation,
            "bytes": len(body),
            "crc32": zlib.crc32(body),
        }
        data = json.dumps(head, separators=(",", ":")).encode() + b"\n" + body
        try:
            self._replace(self.path, data)
            self._new_journal(self.generation + 1)
        except OSError as exc:
            raise JournalError(f"cannot write {self.path}: {exc.strerror or exc}") from None
        self.snapshots += 1
        self.bytes_written += len(data) + HEADER_BYTES
        return len(data) + HEADER_BYTES

    def _new_journal(self, generation: int) -> None:
        """Replace the journal by an empty one of ``generation`` (atomically) and open it."""
        self._replace(self.journal_path, encode_header(generation) + bytes(self.limits.preallocate_bytes))
        self.close()
        self._fd = os.open(self.journal_path, os.O_WRONLY)
        self.generation, self.journal_bytes, self.journal_records = generation, HEADER_BYTES, 0
        self._allocated = HEADER_BYTES + self.limits.preallocate_bytes
        self._first_record_at = None

    def _replace(self, target: Path, data: bytes) -> None:
        """Temporary file beside ``target``, fsync, rename onto it, fsync the directory."""
        tmp = target.with_name(f".{target.name}.{os.getpid()}.tmp")
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o666)
        try:
            _write_all(fd, data)
            if self._fsync:
                os.fsync(fd)
        finally:
            os.close(fd)
        try:
            os.replace(tmp, target)
        except OSError:
            tmp.unlink(missing_ok=True)
            raise
        if self._fsync:
            dfd = os.open(target.parent, os.O_RDONLY)
            try:
                os.fsync(dfd)
            finally:
                os.close(dfd)

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def quarantine(self) -> list[Path]:
        """Move the snapshot and the journal aside to ``<name>.bad-<UTC time>[-n]`` (never
        overwriting); the caller then calls :meth:`recover` again to start afresh."""
        self.close()
        stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())
        moved = []
        for path in (self.path, self.journal_path):
            if path.exists():
                target, n = path.with_name(f"{path.name}.bad-{stamp}"), 1
                while target.exists():
                    target, n = path.with_name(f"{path.name}.bad-{stamp}-{n}"), n + 1
                os.rename(path, target)
                moved.append(target)
        return moved


def _pwrite_all(fd: int, data: bytes | bytearray, offset: int) -> None:
    view = memoryview(data)
    while view:
        n = os.pwrite(fd, view, offset)
        view, offset = view[n:], offset + n


def _write_all(fd: int, data: bytes | bytearray) -> None:
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view) :]


def _read_bounded(path: Path, cap: int) -> bytes:
    """The bytes of regular file ``path`` (never blocks on a FIFO), JournalCorrupt beyond ``cap``
    or when it cannot be read (:func:`wbt_ros.files.read_regular_file` does the reading)."""
    try:
        return read_regular_file(path, cap)
    except FileRefused as exc:
        raise JournalCorrupt(str(exc)) from None
    except OSError as exc:
        raise JournalCorrupt(f"{path}: cannot open ({exc.strerror or exc})") from None
