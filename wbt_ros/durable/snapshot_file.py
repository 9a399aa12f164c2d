"""The snapshot file's bytes: one JSON header line, then the state document.

``{"kind": "wbt_ros/durable_snapshot", "schema_version": 1, "covers_generation": G, "bytes": n,
"crc32": c, "store_id": "<16 hex digits>", "model_fingerprint": "<hex>"}`` then ``n`` bytes of
JSON.  ``store_id`` and ``model_fingerprint`` bind the snapshot to its journal (``store.py``);
a header without them (written before issue 28) still reads, its store id None.  A file
holding the single-file checkpoint of ``engine/checkpoint.py`` (kind
``wbt_ros/belief_checkpoint``) reads as the first snapshot (generation -1, ``migrated``).
"""

from __future__ import annotations

import json
import zlib
from pathlib import Path
from typing import Any, NamedTuple

from .disk import read_bounded
from .records import JournalCorrupt, parse_json, store_id_problem

SNAPSHOT_KIND = "wbt_ros/durable_snapshot"
SNAPSHOT_SCHEMA = 1
#: The kind of engine/checkpoint.py's single-file checkpoint, migrated as the first snapshot.
LEGACY_CHECKPOINT_KIND = "wbt_ros/belief_checkpoint"


class SnapshotRead(NamedTuple):
    state: dict[str, Any] | None  # None: no snapshot file
    covers: int  # the journal generation it covers (-1: none, or a legacy checkpoint)
    migrated: bool  # a legacy single-file checkpoint
    store_id: str | None  # None: none yet, or written before store ids


def read_snapshot(path: Path, cap: int) -> SnapshotRead:
    """The snapshot at ``path`` (at most ``cap`` bytes of body); JournalCorrupt (one line) if
    it cannot be trusted."""
    if not path.exists():
        return SnapshotRead(None, -1, False, None)
    data = read_bounded(path, cap + 4096)
    where = str(path)
    line, sep, body = data.partition(b"\n")
    try:
        head = parse_json(line) if sep else None
    except ValueError:
        head = None
    if isinstance(head, dict) and head.get("kind") == SNAPSHOT_KIND:
        state = _body(head, body, where)
        store_id = head.get("store_id")
        if store_id is not None and store_id_problem(store_id):
            raise JournalCorrupt(f"{where}: snapshot {store_id_problem(store_id)}")
        return SnapshotRead(state, head["covers_generation"], False, store_id)
    try:
        legacy = parse_json(data)
    except ValueError as exc:
        raise JournalCorrupt(f"{where}: neither a snapshot nor a checkpoint ({exc})") from None
    if not isinstance(legacy, dict) or legacy.get("kind") != LEGACY_CHECKPOINT_KIND:
        raise JournalCorrupt(f"{where}: neither a wbt_ros snapshot nor a wbt_ros belief checkpoint")
    if legacy.get("schema_version") != 1:
        raise JournalCorrupt(f"{where}: checkpoint schema {legacy.get('schema_version')!r}, expected 1")
    return SnapshotRead(legacy, -1, True, None)


def _body(head: dict, body: bytes, where: str) -> dict[str, Any]:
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


def encode_snapshot(body: bytes, covers: int, store_id: str | None, model_fingerprint: str) -> bytes:
    """The file's bytes for the state document ``body`` (compact JSON) covering generation ``covers``."""
    head = {
        "kind": SNAPSHOT_KIND,
        "schema_version": SNAPSHOT_SCHEMA,
        "covers_generation": covers,
        "bytes": len(body),
        "crc32": zlib.crc32(body),
        "store_id": store_id,
        "model_fingerprint": model_fingerprint,
    }
    return json.dumps(head, separators=(",", ":")).encode() + b"\n" + body
