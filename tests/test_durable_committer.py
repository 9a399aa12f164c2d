"""wbt_ros.durable.GroupCommitter: outputs after the flush, in order; snapshots as barriers; a
bounded queue; a failed flush reported to every batch it held."""

from __future__ import annotations

import threading

import pytest

from wbt_ros.durable import DurableState, GroupCommitter, Limits
from wbt_ros.durable.records import scan


def _records(start: int, n: int) -> list[dict]:
    return [{"seq": k, "pad": "x" * 100} for k in range(start, start + n)]


def _reopen(path, limits=None):
    store = DurableState(path, limits)
    return store, store.recover()


def test_group_committer_publishes_after_the_flush_in_order_and_snapshots_as_a_barrier(tmp_path):
    path = tmp_path / "state.json"
    store, _ = _reopen(path)
    committer = GroupCommitter(store)
    done: list[tuple[int, bool]] = []

    def then(k):
        return lambda ok: done.append((k, ok))

    for k in range(40):
        assert committer.submit(_records(k * 5, 5), then(k))
        if k == 19:
            committer.submit_snapshot({"upto": 99}, then(-1))
    committer.close()
    assert [k for k, _ in done] == list(range(20)) + [-1] + list(range(20, 40))
    assert all(ok for _, ok in done)
    assert store.commits <= 40  # batches queued during a flush shared it (how many: the disk's speed)
    _, got = _reopen(path)
    assert got.snapshot == {"upto": 99} and got.records == _records(100, 100)


def test_group_committer_bounds_and_failures(tmp_path):
    store, _ = _reopen(tmp_path / "state.json", Limits(max_record_bytes=1000))
    committer = GroupCommitter(store, max_queued_bytes=5000)
    with pytest.raises(ValueError, match="exceeds the cap"):
        committer.submit([{"pad": "x" * 2000}])
    entered, gate = threading.Event(), threading.Event()
    good = store._sync

    def held(fd):  # the first flush waits until the test has queued behind it
        entered.set()
        gate.wait(10)
        good(fd)

    def full(fd):
        raise OSError(28, "No space left on device")

    store._sync = held
    assert committer.submit([{"pad": "x" * 900}])
    assert entered.wait(10)  # the committer thread is inside the held flush
    results: list[bool] = []
    accepted = [committer.submit([{"pad": "x" * 900}], results.append) for _ in range(8)]
    assert accepted.count(False) == 3 and committer.refused == 3  # 5000 bytes: 5 of ~910 queued at most
    store._sync = full
    gate.set()
    committer.close()
    assert results == [False] * 5 and "No space left" in str(committer.last_error)


def test_a_batch_sends_its_outputs_once_on_disk_then_tells_the_caller(tmp_path):
    path = tmp_path / "state.json"
    store, _ = _reopen(path)
    committer = GroupCommitter(store)
    seen: list[tuple[str, object]] = []

    def on_disk(arg):  # the records of the batch are readable by a restart when its sends run
        on_file = scan((tmp_path / "state.json.journal").read_bytes(), "journal").records[1:]  # after the binding
        seen.append(("send", (arg, len(on_file) >= 3)))  # batches queued behind it may share its flush

    def boom(arg):
        raise RuntimeError("context shut down")

    assert committer.submit(_records(0, 3), lambda ok: seen.append(("then", ok)), [(on_disk, "a"), (seen.append, 1)])
    assert committer.submit(_records(3, 1), lambda ok: seen.append(("then", ok)), [(boom, None), (seen.append, 2)])
    assert committer.submit(_records(4, 1), lambda ok: seen.append(("then", ok)))
    committer.close()
    assert seen == [("send", ("a", True)), 1, ("then", True), ("then", True), ("then", True)]
    assert "RuntimeError: context shut down" not in str(committer.last_error)  # reported, then cleared by a commit
    _, got = _reopen(path)
    assert got.records == _records(0, 5)
