"""The rider store's forget ledger: which riders were forgotten, and when in the store's own count.

Why a ledger: ``wbt riders forget`` deletes a rider's rows, but a running node may still hold
that rider's counts (cached), a trip in progress on a model built from them, and trip ends
queued or retried for the writer, and a stopped node's journal may hold trip ends to queue
again at its restart.  Each of those must learn that the forget happened *after* it, so the
store keeps a **forget generation** (``meta.forget_generation``: 0 for a store never forgotten
in, raised by one at each forget) and, per forgotten rider, the generation of its last forget.
A node remembers the generation it had seen when each trip started (``node/rider_path.py``);
a trip end is written only if its rider was not forgotten after that (checked inside the
write's transaction: :func:`forgotten_at`), so no forget is undone by a write that was already
on its way.

**No rider id is kept.**  The ledger holds ``sha256(salt, rider id)`` (32 hex digits) with a
random per-store salt (``meta.forget_salt``), not the id: someone holding the file and a
candidate id can still tell that this id was forgotten, nothing more.  **Bound**: one row per
forgotten rider (forgetting again updates it), at most :data:`MAX_FORGOTTEN` rows (about 50
bytes each); beyond, the oldest forget's row goes (a trip end of that rider from before it,
still in a journal of a node stopped since, could then be written: said in docs/riders.md).

These functions run inside the store's transactions (``store.RiderStore``), on its connection.
"""

from __future__ import annotations

import hashlib
import secrets
import sqlite3

#: Forgotten riders remembered (one row each, about 50 bytes: about 5 MB at most).
MAX_FORGOTTEN = 100_000

TABLE = "CREATE TABLE forgotten (rider_key TEXT PRIMARY KEY, generation INTEGER NOT NULL)"


def create(db: sqlite3.Connection) -> None:
    """The ledger's table and meta keys (inside the caller's transaction)."""
    db.execute(TABLE)
    db.execute("INSERT INTO meta VALUES ('forget_salt', ?)", (secrets.token_hex(16),))
    db.execute("INSERT INTO meta VALUES ('forget_generation', '0')")


def generation(db: sqlite3.Connection) -> int:
    """The store's forget generation (0: never forgotten in; a store without a ledger is 0)."""
    row = db.execute("SELECT value FROM meta WHERE key='forget_generation'").fetchone()
    return 0 if row is None else int(row[0])


def _key(db: sqlite3.Connection, rider_id: str) -> str | None:
    row = db.execute("SELECT value FROM meta WHERE key='forget_salt'").fetchone()
    if row is None:
        return None
    return hashlib.sha256(row[0].encode("ascii") + b"\0" + rider_id.encode("utf-8")).hexdigest()[:32]


def forgotten_at(db: sqlite3.Connection, rider_id: str) -> int:
    """The generation of the rider's last forget (0: never forgotten)."""
    key = _key(db, rider_id)
    if key is None:
        return 0
    row = db.execute("SELECT generation FROM forgotten WHERE rider_key=?", (key,)).fetchone()
    return 0 if row is None else int(row[0])


def record(db: sqlite3.Connection, rider_id: str) -> int:
    """Raise the generation and note the rider's forget at it (inside the forget's transaction);
    the new generation."""
    key = _key(db, rider_id)
    assert key is not None, "a writable store has its ledger (created or migrated on opening)"
    gen = generation(db) + 1
    db.execute("UPDATE meta SET value=? WHERE key='forget_generation'", (str(gen),))
    db.execute("INSERT OR REPLACE INTO forgotten VALUES (?, ?)", (key, gen))
    db.execute(
        "DELETE FROM forgotten WHERE rider_key IN (SELECT rider_key FROM forgotten ORDER BY generation DESC"
        " LIMIT -1 OFFSET ?)",
        (MAX_FORGOTTEN,),
    )
    return gen
