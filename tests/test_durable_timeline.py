"""Restart = snapshot + journal gives the uninterrupted run's timeline bit for bit: a
node-like writer process (tests/timeline_writer.py) driving a reordered stream is killed with
SIGKILL at 20 random points; after each restart the state equals an in-process run of the same
inputs one by one, and every input reported committed is there -- with the writer inserting and
journalling each input, and with it inserting each wake-up as one ``insert_batch`` journalled in
several records (so a kill can tear a batch between them).  (The same through the ROS node, real
rclpy, is issue 18 item 4, once the node journals.)"""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from wbt_ros.durable import DurableState, JournalCorrupt, Recovered
from wbt_ros.durable.records import MAX_RECORD_BYTES, encode_payload
from wbt_ros.durable.timeline_log import (
    advance_record,
    apply_record,
    insert_batch_payloads,
    insert_batch_record,
    insert_batch_records,
    insert_record,
    restore,
    snapshot_document,
)
from wbt_ros.engine.events import (
    CONTRIBUTORS,
    Contributor,
    DecisionTimeout,
    RiderIntention,
    RiderReport,
    RobotAction,
    ScooterAction,
)
from wbt_ros.timeline import MAX_BATCH_INPUTS, MAX_STAMP_NS, StampedEvent

sys.path.insert(0, str(Path(__file__).resolve().parent))
from timeline_writer import fresh_timeline, stream  # noqa: E402

WRITER = Path(__file__).resolve().parent / "timeline_writer.py"


def _reference(n: int):
    """The uninterrupted run over the first ``n`` inputs (in process)."""
    tl = fresh_timeline()
    for se, now_ns in stream()[:n]:
        apply_record(tl, insert_record(se, now_ns))
    return tl


def _state(tl) -> str:
    return json.dumps(tl.state_dict(), sort_keys=True)  # floats by repr: equal text = equal bits


def _recovered(path: Path):
    store = DurableState(path)
    got = store.recover()
    store.close()
    tl = fresh_timeline()
    restore(tl, got, str(path))
    n = got.records[-1]["i"] + 1 if got.records else (got.snapshot or {}).get("test_inputs", 0)
    return tl, n, got


@pytest.mark.parametrize("mode", ["insert", "insert_batch"])
def test_kill_9_at_20_points_of_a_reordered_stream_restarts_bit_identical(tmp_path, mode):
    path = tmp_path / "state.json"
    rng = random.Random(20)
    committed, snapshots_seen, mid_stream = 0, 0, 0
    for kill in range(20):
        proc = subprocess.Popen([sys.executable, str(WRITER), str(path), mode], stdout=subprocess.PIPE, text=True)
        assert proc.stdout is not None
        assert int(proc.stdout.readline().split()[1]) >= committed
        deadline = time.monotonic() + rng.uniform(0.05, 0.4)
        while time.monotonic() < deadline:
            line = proc.stdout.readline()
            if not line or line.startswith("done"):
                break
            committed = int(line.split()[1])
        os.kill(proc.pid, signal.SIGKILL)
        for line in proc.stdout:
            if line.startswith("committed"):
                committed = int(line.split()[1])
        proc.wait()
        tl, n, got = _recovered(path)
        snapshots_seen += got.snapshot is not None
        mid_stream += 0 < n < len(stream())
        assert n >= committed, f"kill {kill}: input {committed - 1} was committed, restart has {n}"
        assert _state(tl) == _state(_reference(n)), f"kill {kill}: restart after {n} inputs differs"
        committed = n
        if n == len(stream()):
            break
    proc = subprocess.run([sys.executable, str(WRITER), str(path), mode], capture_output=True, text=True, timeout=300)
    assert proc.stdout.strip().endswith("done")
    tl, n, _ = _recovered(path)
    assert n == len(stream()) and snapshots_seen > 0 and mid_stream >= 5
    final = _reference(n)
    assert tl.tracker.belief.wt.tobytes() == final.tracker.belief.wt.tobytes()
    assert tl.tracker.belief.wo.tobytes() == final.tracker.belief.wo.tobytes()
    assert tl.reorders == final.reorders > 0  # the stream really was reordered


def test_advance_and_reset_records_replay(tmp_path):
    inputs = stream(200)
    live = fresh_timeline()
    records = []
    for k, (se, now_ns) in enumerate(inputs):
        rec = insert_record(se, now_ns)
        apply_record(live, rec)
        records.append(rec)
        if k == 120:
            records.append({"op": "reset"})
            apply_record(live, records[-1])
    records.append(advance_record(inputs[-1][1] + 20 * 10**9))  # a decision timeout fires
    apply_record(live, records[-1])
    again = fresh_timeline()
    restore(again, Recovered(None, records), "test")
    assert _state(again) == _state(live) and live.fold.timeouts + live.tracker.events_processed > 0


@pytest.mark.parametrize(
    "bad", [{"op": "frob"}, {"op": "insert"}, {"op": "insert", "event": {"kind": "X"}, "now_ns": 1}]
)
def test_a_record_that_cannot_be_replayed_is_one_line(bad):
    tl = fresh_timeline()
    with pytest.raises(JournalCorrupt) as exc:
        restore(tl, Recovered(None, [insert_record(*stream(1)[0]), bad]), "state.json.journal")
    assert "record 1 cannot be replayed" in str(exc.value) and "\n" not in str(exc.value)
    assert tl.tracker.events_processed == 0


def test_the_snapshot_is_the_checkpoint_document():
    from wbt_ros.engine.checkpoint import CHECKPOINT_KIND

    tl = _reference(100)
    doc = snapshot_document(tl)
    assert doc["kind"] == CHECKPOINT_KIND and doc["schema_version"] == 1
    again = fresh_timeline()
    again.load_state(doc)
    assert _state(again) == _state(tl)


def test_snapshots_and_legacy_checkpoints_pass_the_checkpoint_validation(tmp_path):
    from wbt_ros.engine.checkpoint import write_checkpoint
    from wbt_ros.timeline import validate_checkpoint

    live = _reference(300)
    fp = live.tracker.compiled.fingerprint
    legacy = tmp_path / "belief.json"
    write_checkpoint(legacy, live.state_dict())  # the single-file checkpoint of today's node
    store = DurableState(legacy)
    got = store.recover()
    assert got.migrated
    records = [insert_record(se, now) for se, now in stream()[300:400]]
    store.append(*records)
    store.commit()
    store.snapshot(snapshot_document(_reference(400)))
    store.close()
    for_each = []
    for recovered in (got, DurableState(legacy).recover()):
        tl = fresh_timeline()
        restore(tl, recovered, str(legacy), lambda doc: validate_checkpoint(doc, fp, str(legacy)))
        if recovered is got:
            for rec in records:
                apply_record(tl, rec)
        for_each.append(_state(tl))
    assert for_each == [_state(_reference(400))] * 2


def _as_the_node_journals(se: StampedEvent, ids: str) -> StampedEvent:
    """``se`` with ``ids`` as trip, other and producer, and the source the node writes for a
    typed input (its topic, a NUL, ``typed.describe`` of the message)."""
    kind = type(se.event).__name__
    shown = f"{kind} at {se.stamp_ns / 1e9:.3f} s from {ids!r} (trip {ids!r}, other {ids!r})"
    return StampedEvent(se.stamp_ns, se.event, ids, ids, ids, f"interaction/events\0{shown}")


def test_a_full_batch_with_the_longest_ids_is_journalled_in_records_that_fit_and_replays_as_the_loop():
    ids = "x" * 64  # MAX_ID_CHARS
    items = [(_as_the_node_journals(se, ids), now) for se, now in stream(MAX_BATCH_INPUTS)]
    with pytest.raises(ValueError, match="exceeds the cap"):  # one record cannot hold it: the node splits
        encode_payload(insert_batch_record(items))
    records = insert_batch_records(items)
    assert 5 <= len(records) <= 7 and sum(len(r["items"]) for r in records) == MAX_BATCH_INPUTS
    assert all(len(encode_payload(r)) <= MAX_RECORD_BYTES + 8 for r in records)
    replayed, live, loop = fresh_timeline(), fresh_timeline(), fresh_timeline()
    restore(replayed, Recovered(None, records), "test")
    live.insert_batch(items)
    for se, now in items:
        apply_record(loop, insert_record(se, now))
    assert _state(replayed) == _state(live) == _state(loop) and loop.reorders > 0


def test_a_batch_record_encoded_once_writes_the_bytes_of_encoding_the_whole_record():
    ids = "x" * 64
    items = [(_as_the_node_journals(se, ids), now) for se, now in stream(MAX_BATCH_INPUTS)]
    items.append((StampedEvent(MAX_STAMP_NS, RiderReport(3.3, None), "t", "o", "p", '\U0001f600\0"q"'), 1))
    records = insert_batch_records(items)
    assert len(records) >= 5
    for record in records:  # a plain copy is encoded by json.dumps: the same frame
        assert encode_payload(record) == encode_payload(dict(record))
        assert json.loads(record.payload) == json.loads(json.dumps(dict(record)))


def test_an_input_at_the_bounds_fits_one_record_alone():
    stamp = MAX_STAMP_NS
    se = StampedEvent(stamp, RiderReport(3.3333333333333335, 6.666666666666667), *["y" * 64] * 3, "\U0001f600" * 1000)
    assert StampedEvent.from_dict(se.to_dict()) == se  # the largest source a replay reads back
    (record,) = insert_batch_records([(se, stamp)] * 3, max_bytes=13_000)[:1]
    assert len(encode_payload(record)) <= 13_000 + 8 and len(record["items"]) == 1
    with pytest.raises(ValueError, match="does not fit"):
        insert_batch_records([(se, stamp)], max_bytes=12_000)


@pytest.mark.parametrize(
    "bad",
    [
        {"op": "insert_batch"},
        {"op": "insert_batch", "items": {"a": 1}},
        {"op": "insert_batch", "items": [[{"kind": "X"}, 1]]},
        {"op": "insert_batch", "items": [[1, 2, 3]]},
        {"op": "insert_batch", "items": [insert_batch_record(stream(1))["items"][0]] * (MAX_BATCH_INPUTS + 1)},
    ],
)
def test_a_batch_record_that_cannot_be_replayed_is_one_line(bad):
    tl = fresh_timeline()
    with pytest.raises(JournalCorrupt) as exc:
        restore(tl, Recovered(None, [insert_batch_record(stream(2)), bad]), "state.json.journal")
    assert "record 1 cannot be replayed" in str(exc.value) and "\n" not in str(exc.value)
    assert tl.tracker.events_processed == 0


_TEXT = st.text(st.characters(codec="utf-8"), max_size=12) | st.sampled_from(["", "x" * 64, '"\\\0\x1f\u2028é'])
_EVENTS = st.one_of(
    st.builds(Contributor, st.sampled_from(CONTRIBUTORS)),
    st.builds(RobotAction, st.sampled_from([0, 1])),
    st.builds(RiderIntention, st.sampled_from([0, 1])),
    st.builds(ScooterAction, st.sampled_from([0, 1])),
    st.builds(
        RiderReport,
        st.none() | st.floats(1, 7) | st.integers(1, 7),
        st.none() | st.floats(1, 7) | st.integers(1, 7),
    ),
    st.builds(DecisionTimeout, st.integers(1, MAX_STAMP_NS)),
)


@settings(max_examples=300, deadline=None)
@given(
    event=_EVENTS,
    stamp=st.integers(1, MAX_STAMP_NS),
    ids=st.tuples(_TEXT, _TEXT, _TEXT, _TEXT, _TEXT),
    now=st.integers(0, 2**63),
)
def test_an_input_written_from_its_fields_is_the_json_of_its_checkpoint_form(event, stamp, ids, now):
    trip, other, producer, source, rider = ids
    se = StampedEvent(stamp, event, trip, other, producer, source, rider)
    (payload,) = insert_batch_payloads([(se, now)])
    expected = json.dumps({"op": "insert_batch", "items": [[se.to_dict(), now]]}, separators=(",", ":"))
    assert payload == expected.encode("ascii")


def test_an_input_that_is_not_plain_json_is_one_line():
    with pytest.raises(ValueError, match="not plain JSON"):
        insert_batch_payloads([(StampedEvent(1, RiderReport(float("nan"), None)), 1)])
