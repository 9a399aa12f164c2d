"""What the node journals about its ``Timeline``, and how a restart replays it.

The timeline is a deterministic function of the calls made on it, so the journal holds the
calls, not their results: ``{"op": "insert", "event": StampedEvent.to_dict(), "now_ns": N}``
for every :meth:`Timeline.insert` (rejected ones too: a too-old event still counts in
``too_old``), ``{"op": "insert_batch", "items": [[event, now_ns], ...]}`` for every
:meth:`Timeline.insert_batch`, ``{"op": "advance", "now_ns": N}`` for every
:meth:`Timeline.advance` (timeouts fire and entries are committed there), ``{"op":
"reset"}`` for ``~/reset`` and, before the call they belong to, the rider layer's
``{"op": "trip_model", ...}`` for each model it built for a trip (``riders/trip_models.py``: a
replayed trip start gets that model, not one read from the rider store as it is at the
restart) and ``{"op": "trip_end", ...}`` for each trip end it queued (a replayed trip end the
store already has is not written again: ``node/rider_path.py``).  A snapshot is
the checkpoint document (``{"kind": "wbt_ros/belief_checkpoint", "schema_version": 1,
**Timeline.state_dict()}``), so ``timeline.validate_checkpoint`` checks a
snapshot and a legacy single-file checkpoint alike.  Restart = load the snapshot, then make
the journal's calls again in order: the same state as the uninterrupted run, bit for bit
(tested with kill -9 at random points of a reordered stream, ``tests/test_durable_timeline.py``).

**A batch in records.**  One wake-up's batch (at most ``MAX_BATCH_INPUTS`` = 512 inputs) does
not always fit one record (``records.MAX_RECORD_BYTES`` = 64 KiB): a typed RiderReport with
both scores and 64-character trip, rider, other and producer ids, as the node journals it
(source ``interaction/events``), is 473 bytes of compact JSON, so 512 of them are about 242 kB in
4 records, 138 in the first; with 10-character ids 257 bytes, 253 a record
(``benchmarks/journal_record_size.py`` prints these; a std_msgs input's source also carries its
value after a NUL).  The node therefore journals
a batch with :func:`insert_batch_records`, which cuts it into consecutive records that each fit
(an input alone always fits: with its ``source`` at the bound ``StampedEvent.from_dict`` reads
back, 1,000 characters each escaped as a surrogate pair, it is 12,377 bytes).  Replaying the
parts one after the other is the same as the one batch: ``insert_batch`` gives the state and
rejections of inserting each input in order, so where a batch is cut changes nothing
(``tests/test_timeline_batch.py``).  Each input is encoded once: the text that measures it is
the record's (:func:`insert_batch_records`), written straight from the event's fields
(:func:`_pair_text`: the bytes ``json.dumps`` of ``[se.to_dict(), now_ns]`` gives, without the
dict; ``tests/test_durable_timeline.py`` compares them for every kind).

**One call per wake-up.**  The node hands a wake-up's calls to the journal in one call,
:func:`journal_calls`: the records it made (the rider layer's, an advance, a reset), the batch's
inputs, the outputs to send once they are on disk, and the timeline to snapshot when a snapshot
is wanted or due; it frames, queues (``GroupCommitter``) and decides the snapshot there, so the
node's path crosses into ``wbt_ros.durable`` once and the committer's thread goes from the
flush to the publishes (``benchmarks/bench_trace.py``).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from json.encoder import encode_basestring_ascii
from typing import Any

from ..engine.checkpoint import CHECKPOINT_KIND, CHECKPOINT_SCHEMA
from ..engine.tracker import EventRejected
from ..timeline import KIND_RANK, MAX_BATCH_INPUTS, InsertResult, StampedEvent, Timeline
from .committer import GroupCommitter, Sends, Then
from .records import MAX_RECORD_BYTES, EncodedRecord, JournalCorrupt, frame
from .recovery import Recovered


def insert_record(se: StampedEvent, now_ns: int) -> dict[str, Any]:
    return {"op": "insert", "event": se.to_dict(), "now_ns": int(now_ns)}


def insert_batch_record(items: Sequence[tuple[StampedEvent, int]]) -> dict[str, Any]:
    """One :meth:`Timeline.insert_batch` call (it may exceed a record: see :func:`insert_batch_records`)."""
    return {"op": "insert_batch", "items": [[se.to_dict(), int(now_ns)] for se, now_ns in items]}


#: Bytes of ``{"op":"insert_batch","items":[]}``, the record around its items.
_BATCH_ENVELOPE = len(json.dumps(insert_batch_record([]), separators=(",", ":")))


def insert_batch_records(
    items: Sequence[tuple[StampedEvent, int]], max_bytes: int = MAX_RECORD_BYTES
) -> list[dict[str, Any]]:
    """``items`` as consecutive :func:`insert_batch_record` records whose compact JSON each fits
    ``max_bytes`` (and holds at most ``MAX_BATCH_INPUTS`` inputs); replayed in order they equal
    one ``insert_batch`` of ``items``.  ValueError (one line) for an input that alone is larger.

    Each input is encoded once (:func:`_pair_text`): the text that sizes it is also the
    record's, joined into the record's compact JSON (the same bytes ``json.dumps`` of the whole
    record gives: a list's JSON is its items' JSON joined by ``,``), which the journal then
    writes as is (:class:`~.records.EncodedRecord`).  The node journals the bytes alone
    (:func:`insert_batch_payloads`); this form, with the dicts, is for tools and tests."""
    texts = [_pair_text(se, now_ns) for se, now_ns in items]
    pairs = [[se.to_dict(), int(now_ns)] for se, now_ns in items]
    return [
        EncodedRecord({"op": "insert_batch", "items": pairs[a:b]}, _batch_payload(texts[a:b]))
        for a, b in _cuts(texts, max_bytes)
    ]


def insert_batch_payloads(items: Sequence[tuple[StampedEvent, int]], max_bytes: int = MAX_RECORD_BYTES) -> list[bytes]:
    """The compact JSON of :func:`insert_batch_records`' records, the same bytes, without
    making the records' dicts (what the node journals)."""
    texts = [_pair_text(se, now_ns) for se, now_ns in items]
    return [_batch_payload(texts[a:b]) for a, b in _cuts(texts, max_bytes)]


def _cuts(texts: list[str], max_bytes: int) -> list[tuple[int, int]]:
    """Where a batch of inputs (their JSON ``texts``) is cut into records that fit ``max_bytes``
    and hold at most ``MAX_BATCH_INPUTS``: (start, end) of each."""
    cuts: list[tuple[int, int]] = []
    start, size = 0, _BATCH_ENVELOPE
    for i, text in enumerate(texts):
        n = len(text)  # ASCII (ensure_ascii): characters = bytes
        if _BATCH_ENVELOPE + n > max_bytes:
            raise ValueError(f"an input of {n} bytes does not fit a journal record of {max_bytes} bytes")
        if i > start and (size + 1 + n > max_bytes or i - start == MAX_BATCH_INPUTS):
            cuts.append((start, i))
            start, size = i, _BATCH_ENVELOPE
        size += n + (1 if i > start else 0)
    if texts:
        cuts.append((start, len(texts)))
    return cuts


#: ``json.dumps(x, separators=(",", ":"), allow_nan=False)`` as one reusable encoder.
_COMPACT = json.JSONEncoder(separators=(",", ":"), allow_nan=False)
#: json's own string encoder (the C one ``json.dumps`` uses with ``ensure_ascii``).
_string = encode_basestring_ascii


def _batch_payload(texts: list[str]) -> bytes:
    return f'{{"op":"insert_batch","items":[{",".join(texts)}]}}'.encode("ascii")


def _value(v: Any) -> str:
    """One JSON value as ``json.dumps`` writes it (strings and ints directly, the rest by json)."""
    t = type(v)
    if t is str:
        return _string(v)
    if t is int:
        return int.__repr__(v)
    return _COMPACT.encode(v)


def _pair_text(se: StampedEvent, now_ns: int) -> str:
    """The compact JSON of ``[se.to_dict(), int(now_ns)]``, written from the fields: the keys in
    ``StampedEvent.to_dict``'s order (``rider_id`` only when set, then the event's own fields),
    each value as json writes it.  An event of a kind the timeline does not order goes through
    ``to_dict``.  ValueError (one line) for a value that is not plain JSON (NaN, an object)."""
    e = se.event
    try:
        if type(e) not in KIND_RANK:
            return _COMPACT.encode([se.to_dict(), int(now_ns)])
        parts = [
            '[{"stamp_ns":',
            _value(se.stamp_ns),
            ',"kind":',
            _string(type(e).__name__),
            ',"trip_id":',
            _value(se.trip_id),
            ',"agent_id":',
            _value(se.agent_id),
            ',"producer":',
            _value(se.producer),
            ',"source":',
            _value(se.source),
        ]
        if se.rider_id:
            parts += (',"rider_id":', _value(se.rider_id))
        for key, v in e.__dict__.items():
            parts += (",", _string(key), ":", _value(v))
        parts += ("},", int.__repr__(int(now_ns)), "]")
    except (TypeError, ValueError) as exc:
        raise ValueError(f"journal record is not plain JSON ({exc})") from None
    return "".join(parts)


def journal_calls(
    committer: GroupCommitter,
    records: Sequence[dict[str, Any]],
    items: Sequence[tuple[StampedEvent, int]] = (),
    sends: Sends = (),
    then: Then | None = None,
    snapshot_of: Timeline | None = None,
    snapshot_wanted: bool = False,
    snapshot_then: Then | None = None,
) -> tuple[int | None, bool]:
    """One wake-up's timeline calls into the journal, in one call (module docstring): ``records``
    (made by the caller: the rider layer's, advances, a reset), then ``items`` (one
    ``insert_batch``, as :func:`insert_batch_payloads`), framed and queued behind what is queued;
    ``sends`` then ``then(ok)`` run on the committer's thread once they are on disk.  Then, with
    ``snapshot_of``, its snapshot is queued behind them when ``snapshot_wanted``, when the records
    could not be queued, or when the store says one is due.

    Returns (how many records were queued, or None when the full queue refused them -- the
    caller sends itself --; whether a snapshot was queued).  ValueError (one line, nothing
    queued, no snapshot) for a record the journal refuses; JournalError once the committer is
    closed."""
    store = committer.store
    frames = store.encode(list(records)) if records else b""
    count = len(records)
    if items:
        cap = store.limits.max_record_bytes
        payloads = insert_batch_payloads(items)
        frames += b"".join([frame(payload, cap) for payload in payloads])
        count += len(payloads)
    queued = committer.submit_encoded(frames, count, then, sends) if count or sends else True
    if snapshot_of is None or not (snapshot_wanted or not queued or store.snapshot_due()):
        return (count if queued else None), False
    committer.submit_snapshot(snapshot_document(snapshot_of), snapshot_then)
    return (count if queued else None), True


def advance_record(now_ns: int) -> dict[str, Any]:
    return {"op": "advance", "now_ns": int(now_ns)}


RESET_RECORD: dict[str, Any] = {"op": "reset"}
#: Records of the rider layer, journalled before the call they belong to: a model it built for
#: a trip (``riders/trip_models.trip_model_record``) and a trip end it queued for the rider store.
RIDER_OPS = ("trip_model", "trip_end")


def snapshot_document(timeline: Timeline) -> dict[str, Any]:
    """The snapshot of ``timeline``: the checkpoint document of ``engine/checkpoint.py``."""
    return {"kind": CHECKPOINT_KIND, "schema_version": CHECKPOINT_SCHEMA, **timeline.state_dict()}


def apply_record(timeline: Timeline, record: Any) -> None:
    """Make one journalled call again.  A rejection is the same as the first time (it was
    journalled because the call was made); ValueError/KeyError/TypeError for a malformed record."""
    op = record["op"]
    if op == "insert":
        try:
            _committed(timeline, timeline.insert(StampedEvent.from_dict(record["event"]), int(record["now_ns"])))
        except EventRejected:
            pass
    elif op == "insert_batch":
        raw = record["items"]
        if not isinstance(raw, list):
            raise ValueError("items is not a list")
        batch = timeline.insert_batch([(StampedEvent.from_dict(event), int(now_ns)) for event, now_ns in raw])
        _committed(timeline, batch.merged)
    elif op == "advance":
        _committed(timeline, timeline.advance(int(record["now_ns"])))
    elif op == "reset":
        riders = timeline.trip_models
        if riders is not None:  # as the node's ~/reset: the rider's trip ends first
            riders.end_trip_now(timeline)
        timeline.reset()
    elif op in RIDER_OPS:  # what the rider layer did in the call after it (node/rider_path.py)
        riders = timeline.trip_models
        if riders is None:
            raise ValueError("a trip ran on a rider's model and rider_store is off")
        riders.recover(record)
    else:
        raise ValueError(f"unknown op {str(op)[:40]!r}")


def _committed(timeline: Timeline, result: InsertResult) -> None:
    """What the call committed goes to the rider layer, as the node's input path hands it over."""
    riders = timeline.trip_models
    if riders is not None and result.committed:
        riders.record_committed(result.committed)


def restore(
    timeline: Timeline,
    recovered: Recovered,
    where: str,
    validate: Callable[[dict[str, Any]], dict[str, Any]] = lambda doc: doc,
) -> None:
    """Into a fresh ``timeline``: the snapshot (checked by ``validate``, which raises one line;
    ``Timeline.load_state`` raises CheckpointError) then the journal's calls.

    JournalCorrupt (one line) for a record that cannot be replayed; the timeline is then reset
    to the prior and the caller quarantines (``DurableState.quarantine``)."""
    if recovered.snapshot is not None:
        timeline.load_state(validate(recovered.snapshot), where)
    for index, record in enumerate(recovered.records):
        try:
            apply_record(timeline, record)
        except (KeyError, TypeError, ValueError) as exc:
            timeline.reset()
            raise JournalCorrupt(
                f"{where}: journal record {index} cannot be replayed ({exc.__class__.__name__}: {str(exc)[:200]})"
            ) from None
