"""wbt_ros.durable over the real file system: one owner per state file (the lock), snapshot and
journal bound by a store id and the model fingerprint, recovery once a removed directory is
back, a read-only directory restored read-only (issue 28, items 1-3)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from wbt_ros.durable import DurableState, JournalError
from wbt_ros.durable.committer import GroupCommitter
from wbt_ros.durable.lock import StateFileLocked

MODEL = "a" * 64


def _records(start: int, n: int) -> list[dict]:
    return [{"seq": k, "now_ns": 10**18 + k} for k in range(start, start + n)]


def _open(path: Path, model: str = MODEL) -> tuple[DurableState, object]:
    store = DurableState(path, fsync=False, model_fingerprint=model)
    return store, store.recover()


def _store_with(path: Path, model: str = MODEL) -> DurableState:
    """A state file with a snapshot and 3 journalled records."""
    store, _ = _open(path, model)
    store.snapshot({"n": 1})
    store.append(*_records(0, 3))
    store.commit()
    return store


def test_a_second_owner_is_refused_naming_the_holder_pid(tmp_path):
    path = tmp_path / "state.json"
    first, _ = _open(path)
    second = DurableState(path, fsync=False)
    with pytest.raises(StateFileLocked) as exc:
        second.recover()
    line = str(exc.value)
    assert "\n" not in line and f"process {os.getpid()}" in line and "state.json.lock" in line
    assert (tmp_path / "state.json.lock").read_text().strip() == str(os.getpid())
    first.close()  # released on close: the next owner gets it
    third, got = _open(path)
    assert got.snapshot is None
    third.close()


def test_the_lock_of_a_killed_process_does_not_block_a_restart(tmp_path):
    path = tmp_path / "state.json"
    code = (
        f"from wbt_ros.durable import DurableState; s = DurableState({str(path)!r}); s.recover(); "
        "print('locked', flush=True); input()"
    )
    proc = subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None and proc.stdout.readline().strip() == "locked"
        with pytest.raises(StateFileLocked, match=f"process {proc.pid}"):
            DurableState(path).recover()
    finally:
        proc.kill()
        proc.wait()
    store, _ = _open(path)  # the kernel released the dead holder's lock
    store.close()


def test_snapshot_and_journal_carry_the_store_id_and_model(tmp_path):
    path = tmp_path / "state.json"
    store = _store_with(path)
    store_id = store.store_id
    store.close()
    head = json.loads(path.read_bytes().partition(b"\n")[0])
    assert head["store_id"] == store_id and len(store_id) == 16 and head["model_fingerprint"] == MODEL
    assert store_id.encode() in path.with_name("state.json.journal").read_bytes()
    store, got = _open(path)
    assert store.store_id == store_id and got.snapshot == {"n": 1} and got.records == _records(0, 3)
    assert not got.warnings and not got.unbound
    store.close()
    other = tmp_path / "other.json"
    o = _store_with(other)
    assert o.store_id != store_id  # random per state file
    o.close()


def test_a_journal_of_another_store_is_quarantined_and_the_snapshot_restored(tmp_path):
    path, other = tmp_path / "state.json", tmp_path / "other.json"
    _store_with(path).close()
    o = _store_with(other)  # same generation numbers, another store
    o.append(*_records(100, 47))
    o.commit()
    o.close()
    shutil.copy(tmp_path / "other.json.journal", tmp_path / "state.json.journal")
    store, got = _open(path)
    assert got.snapshot == {"n": 1} and got.records == []
    assert len(got.warnings) == 1 and "journal of store" in got.warnings[0]
    assert "\n" not in got.warnings[0] and "not replayed" in got.warnings[0]
    assert len(list(tmp_path.glob("state.json.journal.bad-*"))) == 1
    store.append(*_records(3, 2))  # the fresh journal is this store's
    store.commit()
    store.close()
    store, got = _open(path)
    assert got.records == _records(3, 2) and not got.warnings
    store.close()


def test_a_journal_of_another_model_is_quarantined(tmp_path):
    path = tmp_path / "state.json"
    _store_with(path, model="b" * 64).close()
    store, got = _open(path, model=MODEL)
    assert got.records == [] and "model" in got.warnings[0] and "bbbbbbbbbbbb" in got.warnings[0]
    store.close()


def test_a_snapshot_without_its_journal_restores_with_a_warning(tmp_path):
    path = tmp_path / "state.json"
    _store_with(path).close()
    (tmp_path / "state.json.journal").unlink()
    store, got = _open(path)
    assert got.snapshot == {"n": 1} and "missing" in got.warnings[0] and "may be missing" in got.warnings[0]
    store.close()


def test_files_without_a_store_id_restore_and_are_bound_at_the_next_snapshot(tmp_path):
    path = tmp_path / "state.json"
    store = _store_with(path)
    store.close()
    # as the previous version wrote them: no ids in the header, no binding record
    line, _, body = path.read_bytes().partition(b"\n")
    head = json.loads(line)
    del head["store_id"], head["model_fingerprint"]
    path.write_bytes(json.dumps(head).encode() + b"\n" + body)
    journal = tmp_path / "state.json.journal"
    data = journal.read_bytes()
    binding_len = 8 + int.from_bytes(data[24:28], "little")
    journal.write_bytes(data[:24] + data[24 + binding_len :])
    store, got = _open(path)
    assert got.snapshot == {"n": 1} and got.records == _records(0, 3) and got.unbound and not got.warnings
    assert "before store ids" in got.describe()
    store.snapshot({"n": 2})
    store.close()
    store, got = _open(path)
    assert not got.unbound and "before store ids" not in got.describe()
    store.close()


def test_a_removed_directory_recovers_once_it_is_back(tmp_path):
    folder = tmp_path / "d"
    folder.mkdir()
    path = folder / "state.json"
    store, _ = _open(path)
    store.snapshot({"n": 0})
    committer = GroupCommitter(store)
    results: list[bool] = []
    assert committer.submit(_records(0, 2), results.append)
    _wait(lambda: results == [True])
    shutil.rmtree(folder)
    assert committer.submit(_records(2, 2), results.append)
    _wait(lambda: len(results) == 2)
    assert results[1] is False and "removed or replaced" in (committer.last_error or "")
    committer.submit_snapshot({"n": 4}, results.append)  # the directory is still gone
    _wait(lambda: len(results) == 3)
    assert results[2] is False and committer.last_error
    folder.mkdir()
    committer.submit_snapshot({"n": 4}, results.append)  # the state after all four records
    _wait(lambda: len(results) == 4)
    assert results[3] is True and committer.last_error is None
    assert committer.submit(_records(4, 1), results.append)
    _wait(lambda: len(results) == 5)
    assert results[4] is True
    committer.close()
    store, got = _open(path)
    assert got.snapshot == {"n": 4} and got.records == _records(4, 1)
    store.close()


def test_failed_records_stay_pending_until_a_snapshot_holding_them_is_written(tmp_path):
    path = tmp_path / "state.json"
    store, _ = _open(path)
    store.append(*_records(0, 2))
    os.unlink(path.with_name("state.json.journal"))
    with pytest.raises(JournalError, match="removed or replaced"):
        store.commit()
    with pytest.raises(JournalError, match="uncommitted"):
        store.snapshot({"n": 2})  # not one that does not say it holds them
    store.snapshot({"n": 2}, covers_pending=True)
    assert store.commit() == 0  # nothing pending: the snapshot holds them
    store.close()
    store, got = _open(path)
    assert got.snapshot == {"n": 2} and got.records == []
    store.close()


def _wait(cond, timeout_s: float = 10.0) -> None:
    import time

    deadline = time.monotonic() + timeout_s
    while not cond():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.01)


READ_ONLY = textwrap.dedent(
    """
    import json, os, sys
    from wbt_ros.durable import DurableState, JournalError
    if os.getuid() == 0:  # root writes anywhere: be nobody (imports first: they may not be nobody's to read)
        os.setgid(65534); os.setuid(65534)
    s = DurableState(sys.argv[1], model_fingerprint="a" * 64)
    got = s.recover()
    out = {"snapshot": got.snapshot, "records": len(got.records), "read_only": s.read_only}
    s.append({"seq": 9})
    try:
        s.commit()
    except JournalError as exc:
        out["commit"] = str(exc)
    print(json.dumps(out))
    """
)


def test_a_read_only_directory_restores_and_says_cannot_write(tmp_path):
    folder = Path(f"/tmp/wbt-ro-{os.getpid()}")
    folder.mkdir(mode=0o755)
    try:
        path = folder / "state.json"
        _store_with(path).close()
        for p in folder.iterdir():
            p.chmod(0o644)
        folder.chmod(0o555)
        env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])}
        done = subprocess.run(
            [sys.executable, "-c", READ_ONLY, str(path)], capture_output=True, text=True, env=env, timeout=60
        )
        assert done.returncode == 0, done.stderr
        out = json.loads(done.stdout)
        assert out["snapshot"] == {"n": 1} and out["records"] == 3
        assert "cannot write" in out["read_only"] and "cannot write" in out["commit"]
        assert sorted(p.name for p in folder.iterdir()) == ["state.json", "state.json.journal", "state.json.lock"]
    finally:
        folder.chmod(0o755)
        shutil.rmtree(folder)


def test_a_lock_path_that_is_not_a_regular_file_refuses_the_state_file(tmp_path):
    path = tmp_path / "state.json"
    lock = tmp_path / "state.json.lock"
    os.mkfifo(lock)
    with pytest.raises(StateFileLocked, match="not a regular file"):
        DurableState(path).recover()
    lock.unlink()
    lock.symlink_to(tmp_path / "elsewhere")
    with pytest.raises(StateFileLocked, match="symbolic link"):
        DurableState(path).recover()
    assert not (tmp_path / "elsewhere").exists() and not path.exists()
