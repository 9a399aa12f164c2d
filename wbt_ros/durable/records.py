"""The journal's bytes: a header naming its generation, then length + CRC32 framed records.

File layout (all integers little-endian)::

    header  = b"WBTJRNL1" | generation: u64 | crc32(first 16 bytes): u32 | 4 zero bytes   (24 bytes)
    record  = length: u32 | crc32(length bytes + payload): u32 | payload (``length`` bytes)

A payload is one JSON document (UTF-8, compact), at most :data:`MAX_RECORD_BYTES` unless the
caller sets a smaller cap.  The CRC covers the length too, so a flipped length is caught.

:func:`scan` tells a *torn tail* from *corruption*.  A process killed in the middle of an
append leaves its last record short (fewer bytes than its length says) or, after a power
loss, zeros or garbage where the last record should be: whatever fails to check *and has
nothing valid after it* is a torn tail, dropped.  A record that fails its check with valid
records after it, or a bad header, is corruption: one line, the caller quarantines.
"""

from __future__ import annotations

import json
import struct
import zlib
from dataclasses import dataclass
from typing import Any

MAGIC = b"WBTJRNL1"
HEADER = struct.Struct("<8sQI4x")  # magic, generation, crc32 of magic + generation
FRAME = struct.Struct("<II")  # payload length, crc32(length bytes + payload)
HEADER_BYTES = HEADER.size
FRAME_BYTES = FRAME.size
#: Largest payload of one record (bytes).  An event dict is ~250 bytes; 64 KiB leaves room
#: for bounded text fields without letting one record be a snapshot in disguise.  A wake-up's
#: batch (up to 512 inputs, ~660 bytes each with 64-character ids) does not always fit one:
#: ``timeline_log.insert_batch_payloads`` cuts it into records that do.
MAX_RECORD_BYTES = 64 * 1024


class JournalCorrupt(ValueError):
    """The journal (or a snapshot) cannot be trusted: one line saying where and why."""


def encode_header(generation: int) -> bytes:
    head = MAGIC + struct.pack("<Q", generation)
    return HEADER.pack(MAGIC, generation, zlib.crc32(head))


def decode_header(data: bytes, where: str) -> int:
    """The generation in ``data``'s header; JournalCorrupt if it is not a journal header."""
    if len(data) < HEADER_BYTES:
        raise JournalCorrupt(f"{where}: journal header truncated ({len(data)} of {HEADER_BYTES} bytes)")
    magic, generation, crc = HEADER.unpack_from(data)
    if magic != MAGIC:
        raise JournalCorrupt(f"{where}: not a wbt_ros journal (magic {magic!r})")
    if zlib.crc32(data[:16]) != crc:
        raise JournalCorrupt(f"{where}: journal header checksum mismatch")
    return int(generation)


class EncodedRecord(dict):
    """A record that already holds its compact JSON (``payload``, the bytes ``json.dumps(record,
    separators=(",", ":"), allow_nan=False)`` gives): :func:`encode_payload` writes those bytes
    instead of encoding the record again.  Its maker (``timeline_log.insert_batch_records``, which
    encodes each input to size the record anyway) must not change it afterwards; a copy
    (``{**record, ...}``) is a plain dict and is encoded as usual.  (The node journals the
    payloads alone, framed by :func:`frame`.)"""

    __slots__ = ("payload",)

    def __init__(self, record: dict[str, Any], payload: bytes):
        super().__init__(record)
        self.payload = payload


def encode_payload(record: dict[str, Any], max_bytes: int = MAX_RECORD_BYTES) -> bytes:
    """One record's framed bytes; ValueError (one line) if it is not JSON or too large."""
    if type(record) is EncodedRecord:
        payload = record.payload
    else:
        try:
            payload = json.dumps(record, separators=(",", ":"), allow_nan=False).encode("utf-8")
        except (TypeError, ValueError) as exc:
            raise ValueError(f"journal record is not plain JSON ({exc})") from None
    return frame(payload, max_bytes)


def frame(payload: bytes, max_bytes: int = MAX_RECORD_BYTES) -> bytes:
    """A payload already encoded (a record's compact JSON) framed: length, CRC32, payload;
    ValueError (one line) if it is larger than ``max_bytes``."""
    if len(payload) > max_bytes:
        raise ValueError(f"journal record of {len(payload)} bytes exceeds the cap of {max_bytes} bytes")
    length = struct.pack("<I", len(payload))
    return FRAME.pack(len(payload), zlib.crc32(length + payload)) + payload


def _not_json(name: str) -> Any:
    raise ValueError(f"{name} is not JSON")


def parse_json(data: bytes) -> Any:
    """Strict JSON (no NaN/Infinity, which ``json.dumps(allow_nan=False)`` never writes);
    ValueError with the type and a bounded message for anything else, deep nesting included."""
    try:
        return json.loads(data.decode("utf-8"), parse_constant=_not_json)
    except Exception as exc:  # noqa: BLE001 -- RecursionError, UnicodeDecodeError, ...: all "not JSON"
        raise ValueError(f"{exc.__class__.__name__}: {' '.join(str(exc).split())[:200]}") from None


@dataclass
class Scan:
    """What :func:`scan` found: the parsed records, where the valid part ends, and how many
    bytes of torn tail follow it (0 = the file ends cleanly)."""

    records: list[dict[str, Any]]
    valid_end: int
    torn_bytes: int


def scan(data: bytes, where: str, max_bytes: int = MAX_RECORD_BYTES, max_tail: int = 1 << 20) -> Scan:
    """Parse every record after the header; drop a torn tail; JournalCorrupt on anything else.

    ``max_tail`` (bytes) is the most one uncommitted group commit can leave behind: a failure
    further from the end than that cannot be a torn tail."""
    records: list[dict[str, Any]] = []
    # Zeros at the end are preallocated space (or a power loss's): no record ends in a zero
    # byte (a payload is JSON text), so they are cut first and are not a torn tail.
    pos, end = HEADER_BYTES, max(HEADER_BYTES, len(data.rstrip(b"\0")))
    data = data[:end]
    while pos < end:
        fault = _check(data, pos, max_bytes)
        if fault is None:
            length = FRAME.unpack_from(data, pos)[0]
            body = data[pos + FRAME_BYTES : pos + FRAME_BYTES + length]
            try:
                records.append(parse_json(body))
            except ValueError as exc:
                raise JournalCorrupt(
                    f"{where}: record {len(records)} at byte {pos} checks but is not JSON ({exc})"
                ) from None
            pos += FRAME_BYTES + length
            continue
        if end - pos <= max_tail and _nothing_valid_after(data, pos, max_bytes):
            return Scan(records, pos, end - pos)
        raise JournalCorrupt(f"{where}: record {len(records)} at byte {pos}: {fault}, and it is not the torn end")
    return Scan(records, pos, 0)


def _check(data: bytes, pos: int, max_bytes: int) -> str | None:
    """Why the record at ``pos`` is not valid (None = it is)."""
    if len(data) - pos < FRAME_BYTES:
        return "frame truncated"
    length, crc = FRAME.unpack_from(data, pos)
    if length == 0 or length > max_bytes:
        return f"length {length} outside 1..{max_bytes}"
    if pos + FRAME_BYTES + length > len(data):
        return "payload truncated"
    if zlib.crc32(data[pos : pos + 4] + data[pos + FRAME_BYTES : pos + FRAME_BYTES + length]) != crc:
        return "checksum mismatch"
    return None


#: Candidate records (a plausible length) checked after a failure before giving up as corrupt.
_MAX_CANDIDATES = 256


def _nothing_valid_after(data: bytes, pos: int, max_bytes: int) -> bool:
    """True when no valid record starts after the failed one at ``pos``: it is the torn end.

    The failed record's length cannot be trusted, but its true length is at most
    ``max_bytes``, so a record after it would start within ``FRAME_BYTES + max_bytes``:
    every offset there is tried (a bounded number of checksums), so a corrupt record in the
    middle is not mistaken for a torn tail."""
    candidates = 0
    for start in range(pos + 1, min(len(data) - FRAME_BYTES, pos + FRAME_BYTES + max_bytes) + 1):
        length = FRAME.unpack_from(data, start)[0]
        if length == 0 or length > max_bytes or start + FRAME_BYTES + length > len(data):
            continue
        candidates += 1
        if candidates > _MAX_CANDIDATES or _check(data, start, max_bytes) is None:
            return False
    return True


#: The first record of every journal: which store (the snapshot's random id) and model it
#: belongs to.  Not a timeline call: :meth:`~.store.DurableState.recover` takes it off.
BINDING_OP = "journal_header"
#: A store id: 16 hex digits (64 random bits), made once per state file at its first snapshot.
STORE_ID_CHARS = 16
#: Longest model fingerprint accepted in a header (a SHA-256 hex digest is 64).
MAX_FINGERPRINT_CHARS = 128


def binding_record(store_id: str, model_fingerprint: str) -> dict[str, Any]:
    return {"op": BINDING_OP, "store_id": store_id, "model_fingerprint": model_fingerprint}


def store_id_problem(value: Any) -> str | None:
    """Why ``value`` is not a store id (None: it is one)."""
    if not isinstance(value, str) or len(value) != STORE_ID_CHARS or value.strip("0123456789abcdef"):
        return f"store id {str(value)[:40]!r} is not {STORE_ID_CHARS} lower-case hex digits"
    return None


def take_binding(records: list[Any], where: str) -> tuple[dict[str, str] | None, list[Any]]:
    """(the journal's binding record, the timeline records after it); (None, records) for a
    journal written before bindings existed.  JournalCorrupt for a malformed binding."""
    if not records or not isinstance(records[0], dict) or records[0].get("op") != BINDING_OP:
        return None, records
    head = records[0]
    fingerprint = head.get("model_fingerprint")
    problem = store_id_problem(head.get("store_id"))
    if problem is None and (not isinstance(fingerprint, str) or len(fingerprint) > MAX_FINGERPRINT_CHARS):
        problem = f"model fingerprint is not a string of at most {MAX_FINGERPRINT_CHARS} characters"
    if problem is not None or set(head) != {"op", "store_id", "model_fingerprint"}:
        raise JournalCorrupt(f"{where}: journal header record malformed ({problem or 'unexpected keys'})")
    return head, records[1:]
