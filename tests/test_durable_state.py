"""wbt_ros.durable: snapshots + a checksummed journal (round trips, torn tails, corruption,
crash points between snapshot and truncation, the legacy checkpoint, bounds, kill -9)."""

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

from wbt_ros.durable import DurableState, JournalCorrupt, JournalError, Limits
from wbt_ros.durable.records import HEADER_BYTES
from wbt_ros.engine.checkpoint import write_checkpoint

WRITER = Path(__file__).resolve().parent / "journal_writer.py"


def _records(start: int, n: int) -> list[dict]:
    seqs = range(start, start + n)
    return [{"seq": k, "event": {"kind": "RobotAction", "action": k % 2}, "now_ns": 10**18 + k} for k in seqs]


def _reopen(path: Path, limits: Limits | None = None):
    store = DurableState(path, limits)
    return store, store.recover()


def test_round_trip_groups_and_snapshot(tmp_path):
    path = tmp_path / "state.json"
    store, got = _reopen(path)
    assert got.snapshot is None and got.records == []
    store.append(*_records(0, 5))
    store.append(*_records(5, 3))
    assert store.commit() > 0 and store.commits == 1  # one flush for both appends
    store.close()
    store, got = _reopen(path)
    assert got.records == _records(0, 8) and got.snapshot is None
    state = {"belief": [0.25, 0.75], "history": _records(0, 8)}
    store.snapshot(state)
    store.append(*_records(8, 4))
    store.commit()
    store.close()
    store, got = _reopen(path)
    assert got.snapshot == state and got.records == _records(8, 4) and not got.migrated
    store.close()


def test_torn_tail_is_dropped_and_appending_continues(tmp_path):
    path = tmp_path / "state.json"
    store, _ = _reopen(path)
    store.append(*_records(0, 10))
    store.commit()
    end = store.journal_bytes  # the file is longer: zeros preallocated after the records
    store.close()
    journal = path.with_name("state.json.journal")
    whole = journal.read_bytes()[:end]
    for cut in (1, 5, 9, 40):  # inside the frame, inside the payload
        journal.write_bytes(whole[:-cut])
        store, got = _reopen(path)
        assert got.records == _records(0, 9) and got.torn_bytes > 0
        store.append(*_records(9, 2))
        store.commit()
        store.close()
        store, got = _reopen(path)
        assert got.records == _records(0, 11) and got.torn_bytes == 0
        store.close()
        journal.write_bytes(whole)


def test_zeros_after_the_last_record_are_free_space(tmp_path):
    path = tmp_path / "state.json"
    store, _ = _reopen(path)
    store.append(*_records(0, 4))
    store.commit()
    store.close()
    journal = path.with_name("state.json.journal")
    journal.write_bytes(journal.read_bytes() + b"\0" * 300)
    store, got = _reopen(path)  # zeros are free space (preallocated, or a power loss's), not a torn record
    assert got.records == _records(0, 4) and got.torn_bytes == 0
    store.append(*_records(4, 2))
    store.commit()
    store.close()
    _, got = _reopen(path)
    assert got.records == _records(0, 6)


def test_bad_crc_in_the_middle_is_corruption(tmp_path):
    path = tmp_path / "state.json"
    store, _ = _reopen(path)
    for k in range(5):
        store.append(*_records(k * 4, 4))
        store.commit()
    store.close()
    journal = path.with_name("state.json.journal")
    data = bytearray(journal.read_bytes())
    data[HEADER_BYTES + 40] ^= 0x01  # a payload byte of the first record
    journal.write_bytes(bytes(data))
    with pytest.raises(JournalCorrupt) as exc:
        _reopen(path)
    line = str(exc.value)
    assert "\n" not in line and "record 0" in line and "checksum mismatch" in line
    moved = DurableState(path).quarantine()
    assert [m.name.split(".bad-")[0] for m in moved] == ["state.json.journal"]
    store, got = _reopen(path)  # afresh
    assert got.snapshot is None and got.records == []
    store.close()


def test_bad_last_record_is_a_torn_tail_not_corruption(tmp_path):
    path = tmp_path / "state.json"
    store, _ = _reopen(path)
    store.append(*_records(0, 6))
    store.commit()
    end = store.journal_bytes
    store.close()
    journal = path.with_name("state.json.journal")
    data = bytearray(journal.read_bytes())
    data[end - 3] ^= 0x40
    journal.write_bytes(bytes(data))
    store, got = _reopen(path)
    assert got.records == _records(0, 5) and got.torn_bytes > 0
    store.close()


def test_crash_between_snapshot_and_new_journal_neither_loses_nor_doubles(tmp_path, monkeypatch):
    path = tmp_path / "state.json"
    store, _ = _reopen(path)
    store.append(*_records(0, 6))
    store.commit()

    def crash(generation):
        raise OSError(5, "simulated crash after the snapshot's rename")

    monkeypatch.setattr(store, "_new_journal", crash)
    with pytest.raises(JournalError):
        store.snapshot({"upto": 5})
    store.close()
    store, got = _reopen(path)
    assert got.snapshot == {"upto": 5} and got.records == [] and got.covered_records == 6
    store.append(*_records(6, 2))
    store.commit()
    store.close()
    store, got = _reopen(path)
    assert got.snapshot == {"upto": 5} and got.records == _records(6, 2) and got.covered_records == 0
    store.close()


def test_a_missing_journal_generation_is_corruption(tmp_path):
    path = tmp_path / "state.json"
    store, _ = _reopen(path)
    store.snapshot({"a": 1})
    old_journal = path.with_name("state.json.journal").read_bytes()
    store.snapshot({"a": 2})
    store.snapshot({"a": 3})
    store.close()
    path.with_name("state.json.journal").write_bytes(old_journal)  # generation 1, snapshot covers 2
    with pytest.raises(JournalCorrupt, match="does not follow the snapshot"):
        _reopen(path)


def test_legacy_checkpoint_is_migrated_as_the_first_snapshot(tmp_path):
    path = tmp_path / "belief.json"
    state = {"belief_wt": [0.5, 0.5], "timeline": {"history": []}}
    write_checkpoint(path, state)
    legacy = {"kind": "wbt_ros/belief_checkpoint", "schema_version": 1, **state}  # returned as parsed
    store, got = _reopen(path)
    assert got.migrated and got.snapshot == legacy and got.records == []
    store.append(*_records(0, 3))
    store.commit()
    store.close()
    store, got = _reopen(path)  # still the legacy file, plus the journal after it
    assert got.migrated and got.snapshot == legacy and got.records == _records(0, 3)
    store.snapshot({**legacy, "n": 3})
    store.close()
    store, got = _reopen(path)
    assert not got.migrated and got.snapshot == {**legacy, "n": 3} and got.records == []
    store.close()
    assert path.read_bytes().startswith(b'{"kind":"wbt_ros/durable_snapshot"')


@pytest.mark.parametrize(
    "content",
    [
        b"not json",
        b'{"kind": "something else"}',
        b'{"kind": "wbt_ros/belief_checkpoint", "schema_version": 9}',
        b"[1]",
        b'{"kind": "wbt_ros/belief_checkpoint", "schema_version": 1, "x": NaN}',
        b"[" * 100000 + b"]" * 100000,
    ],
)
def test_a_foreign_state_file_is_refused_with_one_line(tmp_path, content):
    path = tmp_path / "state.json"
    path.write_bytes(content)
    with pytest.raises(JournalCorrupt) as exc:
        _reopen(path)
    assert "\n" not in str(exc.value) and str(path) in str(exc.value)


def test_snapshot_body_checksum(tmp_path):
    path = tmp_path / "state.json"
    store, _ = _reopen(path)
    store.snapshot({"belief": [0.1, 0.9]})
    store.close()
    path.write_bytes(path.read_bytes().replace(b"0.9", b"0.8"))
    with pytest.raises(JournalCorrupt, match="does not match its header"):
        _reopen(path)


def test_bounds(tmp_path):
    limits = Limits(max_record_bytes=1000, max_pending_bytes=4000, max_journal_bytes=6000, max_snapshot_bytes=2000)
    path = tmp_path / "state.json"
    store, _ = _reopen(path, limits)
    with pytest.raises(ValueError, match="exceeds the cap of 1000 bytes"):
        store.append({"ok": 1}, {"pad": "x" * 1000})
    assert store.commit() == 0  # all or none: the small one was not buffered either
    with pytest.raises(ValueError, match="not plain JSON"):
        store.append({"x": float("nan")})
    for _ in range(4):
        store.append({"pad": "x" * 900})
    with pytest.raises(ValueError, match="without a commit"):
        store.append({"pad": "x" * 900})
    store.commit()
    store.append(*[{"pad": "x" * 900}] * 3)
    with pytest.raises(JournalError, match="snapshot first"):
        store.commit()
    with pytest.raises(JournalError, match="uncommitted"):
        store.snapshot({})
    store._pending.clear()
    store._pending_records = 0
    with pytest.raises(JournalError, match="exceeds 2000"):
        store.snapshot({"pad": "x" * 2000})
    store.close()
    journal = path.with_name("state.json.journal")
    journal.write_bytes(journal.read_bytes() + b"\1" * 300000)
    with pytest.raises(JournalCorrupt, match=r"more than the \d+ allowed"):
        _reopen(path, limits)


def test_a_fifo_is_refused_without_blocking(tmp_path):
    path = tmp_path / "state.json"
    os.mkfifo(path)
    with pytest.raises(JournalCorrupt, match="not a regular file"):
        _reopen(path)


def test_failed_flush_keeps_the_records_pending_and_the_file_clean(tmp_path):
    path = tmp_path / "state.json"
    store, _ = _reopen(path)
    store.append(*_records(0, 2))
    store.commit()

    def fail(fd):
        raise OSError(28, "No space left on device")

    good = store._sync
    store._sync = fail
    store.append(*_records(2, 3))
    with pytest.raises(JournalError, match="No space left"):
        store.commit()
    assert path.with_name("state.json.journal").stat().st_size == store.journal_bytes
    store._sync = good
    store.commit()  # the retry writes the same records once
    store.close()
    _, got = _reopen(path)
    assert got.records == _records(0, 5)


def test_snapshot_due_by_size(tmp_path):
    store, _ = _reopen(tmp_path / "s.json", Limits(snapshot_every_bytes=2000, snapshot_every_s=3600))
    assert not store.snapshot_due()
    store.append(*_records(0, 30))
    store.commit()
    assert store.snapshot_due()
    store.snapshot({"n": 30})
    assert not store.snapshot_due()
    store.close()


def _check_prefix(path: Path, committed: int, limits: Limits) -> int:
    """The reopened state is seq 0..m in order, m >= every seq reported committed; returns m."""
    store, got = _reopen(path, limits)
    store.close()
    upto = -1 if got.snapshot is None else got.snapshot["upto"]
    seqs = [r["seq"] for r in got.records]
    assert seqs == list(range(upto + 1, upto + 1 + len(seqs))), "records do not continue the snapshot"
    last = seqs[-1] if seqs else upto
    assert last >= committed, f"committed record {committed} lost (reopened up to {last})"
    return last


@pytest.mark.parametrize("preallocate", [0, 4096])
def test_kill_9_at_random_points_never_loses_a_committed_record(tmp_path, preallocate):
    path = tmp_path / "state.json"
    rng = random.Random(18)
    committed, kills = -1, 0
    for round_ in range(30):
        proc = subprocess.Popen(
            [sys.executable, str(WRITER), str(path), str(round_), str(preallocate)], stdout=subprocess.PIPE, text=True
        )
        assert proc.stdout is not None
        first = proc.stdout.readline().split()
        assert first[0] == "recovered" and int(first[1]) >= committed
        deadline = time.monotonic() + rng.uniform(0.02, 0.4)
        while time.monotonic() < deadline:
            line = proc.stdout.readline()
            if not line:
                break
            committed = int(line.split()[1])
        os.kill(proc.pid, signal.SIGKILL)
        for line in proc.stdout:  # lines printed before the kill: their commits returned
            if line.startswith("committed"):
                committed = int(line.split()[1])
        proc.wait()
        kills += proc.returncode == -signal.SIGKILL
        last = _check_prefix(path, committed, Limits(preallocate_bytes=preallocate))
        committed = max(committed, last)
    assert kills == 30 and committed > 100


def test_journal_record_is_plain_json_of_the_event_dict(tmp_path):
    from wbt_ros.engine.events import RobotAction
    from wbt_ros.timeline import StampedEvent

    se = StampedEvent(10**18, RobotAction(1), "trip", "bot", "planner", "interaction/events")
    store, _ = _reopen(tmp_path / "s.json")
    store.append({"event": se.to_dict(), "now_ns": 10**18 + 5})
    store.commit()
    store.close()
    _, got = _reopen(tmp_path / "s.json")
    assert StampedEvent.from_dict(got.records[0]["event"]) == se
    assert json.loads(json.dumps(got.records[0])) == got.records[0]


def test_preallocated_journal_round_trip_and_torn_tail(tmp_path):
    limits = Limits(preallocate_bytes=4096)
    path = tmp_path / "state.json"
    store, _ = _reopen(path, limits)
    for k in range(40):  # grows past several 4 KiB steps
        store.append(*_records(k * 5, 5))
        store.commit()
    end = store.journal_bytes
    store.close()
    journal = path.with_name("state.json.journal")
    assert journal.stat().st_size > end  # zeros ahead of the records
    data = bytearray(journal.read_bytes())
    data[end - 20 : end] = b"\0" * 20  # the last record's end never reached the disk
    journal.write_bytes(bytes(data))
    store, got = _reopen(path, limits)
    assert got.records == _records(0, 199) and got.torn_bytes > 0
    store.append(*_records(199, 1))
    store.commit()
    store.snapshot({"upto": 199})
    store.append(*_records(200, 1))
    store.commit()
    store.close()
    _, got = _reopen(path, limits)
    assert got.snapshot == {"upto": 199} and got.records == _records(200, 1) and got.torn_bytes == 0
