"""The rider store: per rider, the summed expected counts of completed trips, in one SQLite file.

Why SQLite (standard library): one file, transactions, a crash in the middle of a write
leaves the previous state (the journal rolls it back on the next open), and
``PRAGMA integrity_check`` says whether a file is sound.

**Journal: rollback (``journal_mode=DELETE``), ``synchronous=FULL``**, not WAL.  Writes are
rare (one per trip end) and tiny, and readers few, so WAL's concurrent readers buy nothing;
a rollback-journal store is exactly one file at rest (WAL keeps ``-wal`` and ``-shm`` beside
it, which need shared memory, must travel with a copy and break on network file systems).
``FULL`` fsyncs the journal and the database at every commit, so a committed trip survives a
power cut, and a kill -9 at any instant loses at most the trip being written
(``tests/test_rider_store.py`` kills writers hundreds of times and checks).

**Rows**: one per (rider id, population-model fingerprint): its trip count, its counts (the
:data:`~wbt_ros.riders.counts.PERSONALISED_CPDS` tables flattened, float64 little-endian),
their layout, the id of the last trip added (a trip-end write repeated for the same trip id
is not added twice) and the time of the last update (UTC, ISO 8601).  **Counts of another
model are never used**: a rider's counts belong to the model their trips were smoothed
under; under a new model the rider starts from that model's population CPDs and builds a new
row, and the old row stays (listed, exportable, forgotten with the rider) until forgotten.

**Bounds**: rider ids as :mod:`.rider_id` (64 characters); at most :data:`MAX_ROWS` rows (a
new rider beyond it is refused with one line; existing riders keep updating).  A row is
about 9 kB (1098 counts for the paper's model), so the file stays under about 100 MB.
**Schema**: ``PRAGMA user_version`` = :data:`SCHEMA_VERSION` and a ``meta`` table naming the
kind; a newer or unknown file is refused with one line and never written.  Schema 2 added the
forget ledger (:mod:`.forget_ledger`: a forget reaches a running node and the trip ends it
still holds); a schema-1 store gets it when first opened writable, and reads as never
forgotten in until then.  **Mode 0600**: a
new store is created with ``os.open(..., 0o600)`` before SQLite opens it (never chmod after;
SQLite gives its journal the database's mode); an existing store readable or writable by
group or others is refused.
"""

from __future__ import annotations

import json
import os
import sqlite3
import stat
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from ..model.model_file import WBTModel
from . import forget_ledger
from .counts import PERSONALISED_CPDS, RiderCounts, count_shapes
from .rider_id import check_rider_id

SCHEMA_VERSION = 2
#: The first schema (no forget ledger), migrated to 2 when opened writable.
_SCHEMA_WITHOUT_LEDGER = 1
KIND = "wbt_ros/rider_store"
#: Most rows (rider x model) a store holds; at about 9 kB each, about 90 MB.
MAX_ROWS = 10_000
#: Seconds a write waits for another process's lock before giving up (one line, nothing written).
BUSY_TIMEOUT_S = 2.0
_MODE = 0o600

_SCHEMA = (
    "CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL)",
    "CREATE TABLE rider_counts ("
    " rider_id TEXT NOT NULL,"
    " fingerprint TEXT NOT NULL,"
    " trips INTEGER NOT NULL CHECK (trips >= 0),"
    " layout TEXT NOT NULL,"
    " counts BLOB NOT NULL,"
    " last_trip_id TEXT NOT NULL,"
    " last_update TEXT NOT NULL,"
    " PRIMARY KEY (rider_id, fingerprint))",
)


class RiderStoreError(ValueError):
    """The store cannot be opened or written; the message is one line naming the file.

    ``transient``: it may work later -- the file is locked by another process beyond the busy
    timeout, or cannot be reached (a missing directory, an I/O error): the node retries.  Not
    transient: the file is not a rider store, has another schema or mode, or the store is full."""

    def __init__(self, message: str, transient: bool = False) -> None:
        super().__init__(message)
        self.transient = transient


class RiderForgotten(RiderStoreError):
    """A trip end of a rider forgotten after the trip started: not written (never retried)."""


@dataclass(frozen=True)
class RiderRow:
    """One stored row: a rider's counts under one population model."""

    rider_id: str
    fingerprint: str
    trips: int
    layout: list[tuple[str, str, tuple[int, ...]]]
    counts: np.ndarray
    last_trip_id: str
    last_update: str

    def tables(self) -> dict[str, list[Any]]:
        """``"section/variable"`` -> the counts table (nested lists, tensor layout)."""
        out, start = {}, 0
        for section, variable, shape in self.layout:
            size = int(np.prod(shape))
            out[f"{section}/{variable}"] = self.counts[start : start + size].reshape(shape).tolist()
            start += size
        return out

    def as_dict(self, with_counts: bool = True) -> dict[str, Any]:
        out: dict[str, Any] = {
            "rider_id": self.rider_id,
            "model_fingerprint": self.fingerprint,
            "trips": self.trips,
            "last_trip_id": self.last_trip_id,
            "last_update": self.last_update,
        }
        if with_counts:
            out["expected_counts"] = self.tables()
        return out


def _layout(model: WBTModel) -> list[tuple[str, str, tuple[int, ...]]]:
    shapes = count_shapes(model)
    return [(section, variable, shapes[(section, variable)]) for section, variable in PERSONALISED_CPDS]


class RiderStore:
    """An open rider store.  ``create``: make the file (mode 0600) when it does not exist;
    ``readonly``: never create and never write rows (the CLI's ``list``/``show``/``export``);
    SQLite may still roll back a crashed write's journal on opening, as it must."""

    def __init__(
        self,
        path: str | os.PathLike,
        *,
        create: bool = True,
        readonly: bool = False,
        busy_timeout_s: float = BUSY_TIMEOUT_S,
        any_thread: bool = False,
    ) -> None:
        self.path = Path(path)
        new = not self.path.exists()
        if new and (readonly or not create):
            raise RiderStoreError(f"{self.path}: no rider store here")
        if new:
            try:
                os.close(os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_EXCL, _MODE))
            except OSError as exc:
                raise RiderStoreError(
                    f"{self.path}: cannot create the rider store ({exc.strerror})", transient=True
                ) from None
        else:
            self._check_mode()
        # read-write even for a read-only use: after a crash mid-write the first reader must
        # be able to roll the hot journal back (a mode=ro connection cannot)
        try:
            self._db = sqlite3.connect(
                f"{self.path.resolve().as_uri()}?mode=rw",
                uri=True,
                timeout=busy_timeout_s,
                isolation_level=None,
                check_same_thread=not any_thread,  # any_thread: the caller never uses it from two at once
            )
        except sqlite3.Error as exc:
            raise RiderStoreError(f"{self.path}: cannot open the rider store ({exc})", transient=True) from None
        self.readonly = readonly
        try:
            self._db.execute("PRAGMA journal_mode=DELETE")
            self._db.execute("PRAGMA synchronous=FULL")
            if self._empty():  # new, or its creation was interrupted before the schema committed
                if readonly:
                    raise RiderStoreError(f"{self.path}: an empty rider store (no schema yet)")
                self._create_schema()
            self._check_schema()
        except sqlite3.OperationalError as exc:  # locked, busy, I/O: the file may be fine
            self._db.close()
            raise RiderStoreError(f"{self.path}: rider store unavailable ({exc})", transient=True) from None
        except sqlite3.DatabaseError as exc:
            self._db.close()
            raise RiderStoreError(f"{self.path}: not a rider store ({exc})") from None
        except RiderStoreError:
            self._db.close()
            raise

    def _check_mode(self) -> None:
        try:
            st = self.path.stat()
        except OSError as exc:
            raise RiderStoreError(
                f"{self.path}: cannot read the rider store ({exc.strerror})", transient=True
            ) from None
        if not stat.S_ISREG(st.st_mode):
            raise RiderStoreError(f"{self.path}: not a regular file")
        if st.st_mode & 0o077:
            raise RiderStoreError(
                f"{self.path}: mode {stat.S_IMODE(st.st_mode):04o} lets others read rider data; "
                f"refused (chmod 600 it if that was not intended)"
            )

    def _empty(self) -> bool:
        version = self._db.execute("PRAGMA user_version").fetchone()[0]
        (tables,) = self._db.execute("SELECT COUNT(*) FROM sqlite_master").fetchone()
        return version == 0 and tables == 0

    def _create_schema(self) -> None:
        with self._transaction():
            for statement in _SCHEMA:
                self._db.execute(statement)
            self._db.execute("INSERT INTO meta VALUES ('kind', ?)", (KIND,))
            self._db.execute("INSERT INTO meta VALUES ('created', ?)", (_now(),))
            forget_ledger.create(self._db)
            self._db.execute(f"PRAGMA user_version={SCHEMA_VERSION}")

    def _check_schema(self) -> None:
        version = self._db.execute("PRAGMA user_version").fetchone()[0]
        if version > SCHEMA_VERSION:
            raise RiderStoreError(
                f"{self.path}: rider store schema {version} is newer than this wbt_ros reads ({SCHEMA_VERSION}); "
                f"refused, nothing written"
            )
        tables = {r[0] for r in self._db.execute("SELECT name FROM sqlite_master WHERE type='table'")}
        kind = None
        if "meta" in tables:
            row = self._db.execute("SELECT value FROM meta WHERE key='kind'").fetchone()
            kind = row[0] if row else None
        if version not in (SCHEMA_VERSION, _SCHEMA_WITHOUT_LEDGER) or kind != KIND or "rider_counts" not in tables:
            raise RiderStoreError(
                f"{self.path}: not a wbt_ros rider store (schema {version}, kind {kind!r}); refused, nothing written"
            )
        if version == _SCHEMA_WITHOUT_LEDGER and not self.readonly:
            with self._transaction():  # schema 1 -> 2: the forget ledger, nothing else changes
                forget_ledger.create(self._db)
                self._db.execute(f"PRAGMA user_version={SCHEMA_VERSION}")

    @contextmanager
    def _transaction(self) -> Iterator[None]:
        """BEGIN IMMEDIATE .. COMMIT (ROLLBACK on any exception): all of a write or none."""
        try:
            self._db.execute("BEGIN IMMEDIATE")
        except sqlite3.OperationalError as exc:
            raise RiderStoreError(
                f"{self.path}: rider store busy or read-only ({exc}); nothing written", transient=True
            ) from None
        try:
            yield
            self._db.execute("COMMIT")
        except sqlite3.OperationalError as exc:  # COMMIT itself busy, or the disk full
            if self._db.in_transaction:
                self._db.execute("ROLLBACK")
            raise RiderStoreError(
                f"{self.path}: rider store write failed ({exc}); nothing written", transient=True
            ) from None
        except BaseException:
            self._db.execute("ROLLBACK")
            raise

    # -- reading ---------------------------------------------------------------------------
    def counts(self, rider_id: str, model: WBTModel) -> RiderCounts | None:
        """The rider's counts under ``model`` (None: no completed trip under this model)."""
        check_rider_id(rider_id)
        row = self._db.execute(
            "SELECT trips, layout, counts FROM rider_counts WHERE rider_id=? AND fingerprint=?",
            (rider_id, model.fingerprint()),
        ).fetchone()
        if row is None:
            return None
        trips, layout, blob = row
        if json.loads(layout) != [[s, v, list(shape)] for s, v, shape in _layout(model)]:
            raise RiderStoreError(f"{self.path}: rider {rider_id}'s counts have another layout than this model's")
        return RiderCounts.from_vector(model, np.frombuffer(blob, dtype="<f8"), int(trips))

    def last_trip_id(self, rider_id: str, model: WBTModel) -> str | None:
        """The id of the last trip added to the rider's row under ``model`` (None: no row)."""
        check_rider_id(rider_id)
        row = self._db.execute(
            "SELECT last_trip_id FROM rider_counts WHERE rider_id=? AND fingerprint=?",
            (rider_id, model.fingerprint()),
        ).fetchone()
        return None if row is None else str(row[0])

    def rows(self, rider_id: str | None = None) -> list[RiderRow]:
        """Every row (or the rider's), ordered by rider id and last update."""
        query = "SELECT rider_id, fingerprint, trips, layout, counts, last_trip_id, last_update FROM rider_counts"
        params: tuple[str, ...] = ()
        if rider_id is not None:
            check_rider_id(rider_id)
            query += " WHERE rider_id=?"
            params = (rider_id,)
        out = []
        for rid, fp, trips, layout, blob, last_trip, last_update in self._db.execute(
            query + " ORDER BY rider_id, last_update", params
        ):
            shapes = [(s, v, tuple(shape)) for s, v, shape in json.loads(layout)]
            out.append(RiderRow(rid, fp, int(trips), shapes, np.frombuffer(blob, dtype="<f8"), last_trip, last_update))
        return out

    def forget_generation(self) -> int:
        """The store's forget generation (:mod:`.forget_ledger`; 0: never forgotten in)."""
        return forget_ledger.generation(self._db)

    def forgotten_at(self, rider_id: str) -> int:
        """The forget generation of the rider's last forget (0: never forgotten)."""
        check_rider_id(rider_id)
        return forget_ledger.forgotten_at(self._db, rider_id)

    def integrity(self) -> str:
        """``PRAGMA integrity_check``'s answer (``ok`` for a sound file)."""
        return "; ".join(r[0] for r in self._db.execute("PRAGMA integrity_check"))

    # -- writing ---------------------------------------------------------------------------
    def record_trip(
        self, rider_id: str, trip_id: str, trip: RiderCounts, model: WBTModel, started_at: int | None = None
    ) -> bool:
        """Add one completed trip's counts to the rider's row under ``model``, in one transaction.

        ``trip_id`` (same bounds, may be empty = unknown): a repeat of the last trip added is
        not added again (False).  ``started_at``: the forget generation seen when the trip
        started; a rider forgotten after it raises :class:`RiderForgotten` (nothing written).
        Raises RiderStoreError (nothing written) when the store is full, busy beyond
        :data:`BUSY_TIMEOUT_S` or read-only.
        """
        self._writable()
        check_rider_id(rider_id)
        if trip_id:
            check_rider_id(trip_id, "trip id")
        trip.check(model)
        layout = json.dumps([[s, v, list(shape)] for s, v, shape in _layout(model)])
        fingerprint = model.fingerprint()
        with self._transaction():
            if started_at is not None and forget_ledger.forgotten_at(self._db, rider_id) > started_at:
                raise RiderForgotten(f"rider forgotten after trip {trip_id!r} started; not written")
            row = self._db.execute(
                "SELECT trips, counts, last_trip_id FROM rider_counts WHERE rider_id=? AND fingerprint=?",
                (rider_id, fingerprint),
            ).fetchone()
            if row is None:
                (n_rows,) = self._db.execute("SELECT COUNT(*) FROM rider_counts").fetchone()
                if n_rows >= MAX_ROWS:
                    raise RiderStoreError(
                        f"{self.path}: rider store full ({MAX_ROWS} rows); rider {rider_id} not added"
                    )
                total = trip
            else:
                if trip_id and row[2] == trip_id:
                    return False
                total = RiderCounts.from_vector(model, np.frombuffer(row[1], dtype="<f8"), int(row[0])).add(trip)
            self._db.execute(
                "INSERT OR REPLACE INTO rider_counts VALUES (?, ?, ?, ?, ?, ?, ?)",
                (rider_id, fingerprint, total.trips, layout, total.to_vector().tobytes(), trip_id, _now()),
            )
        return True

    def forget(self, rider_id: str) -> int:
        """Delete every row of the rider (all models); returns how many.  The freed pages are
        overwritten (``secure_delete``) so the counts do not linger in the file.  The forget
        goes into the ledger in the same transaction, whether or not the rider had a row (a
        node may hold its first trip's end, not written yet): a running node drops what it
        holds of the rider, and no trip end from before it is written afterwards."""
        self._writable()
        check_rider_id(rider_id)
        self._db.execute("PRAGMA secure_delete=ON")
        with self._transaction():
            cursor = self._db.execute("DELETE FROM rider_counts WHERE rider_id=?", (rider_id,))
            forget_ledger.record(self._db, rider_id)
        return cursor.rowcount

    def _writable(self) -> None:
        if self.readonly:
            raise RiderStoreError(f"{self.path}: opened read-only")

    def close(self) -> None:
        self._db.close()

    def __enter__(self) -> RiderStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _now() -> str:
    return datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%S.%fZ")
