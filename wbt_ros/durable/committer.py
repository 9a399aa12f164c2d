"""Group commit on a thread of its own: the executor never waits for a disk flush.

One fdatasync costs 6-8 ms on the shared 2-core VM (``benchmarks/bench_journal.py``,
docs/performance.md), far above the node's 0.5 ms callback budget, and at 1,000 inputs/s a
flush per input cannot keep up.  So the executor :meth:`GroupCommitter.submit`\\ s each
wake-up's records with what to do once they are on disk (publish their outputs) and goes on;
this thread appends every batch queued by the time it is free, flushes them with **one**
commit, then runs each batch's ``then(ok)`` in submission order.  Batches queued while a flush
is in progress share the next one, so the flush rate, not the input rate, is bounded by the
disk, and an output is published only after the input that caused it is durable.

A snapshot (:meth:`submit_snapshot`) is a barrier in the same queue: the records submitted
before it are committed first, so the state handed over (computed on the executor after those
records) is exactly the state after them.  The queue is bounded (``max_queued_bytes``):
:meth:`submit` returns False when full, and the caller reports it (nothing blocks the
executor).  A failed commit calls ``then(False)`` for its batches and :attr:`last_error` says
why in one line; the store keeps their records pending and the next commit retries them.  A
snapshot is written even after a failed commit: its state is the state after the failed
records too, so once it is on disk they are dropped (``covers_pending``), and a journal that
was lost (its directory removed, then re-created) is made again: the caller retries a failed
snapshot (``node/belief_store.py``: once a second) until the disk is back.

What to do once a batch is on disk comes in two parts: ``sends``, (function, argument) pairs
called in order whatever the outcome (the node's pre-built publishes: ``(publisher.publish,
message)``), then ``then(ok)`` (the caller's accounting).  The sends come first so an output
waits for nothing but the flush, and the hand-back to the caller's code is off that path.
"""

from __future__ import annotations

import threading
from collections import deque
from collections.abc import Callable, Sequence
from typing import Any

from .store import DurableState, JournalError

Then = Callable[[bool], None]
#: What a batch's outputs are, once it is on disk: (function, argument) pairs, called in order.
Sends = Sequence[tuple[Callable[[Any], object], Any]]


class GroupCommitter:
    """Owns ``store`` (already :meth:`~DurableState.recover`\\ ed) until :meth:`close`."""

    def __init__(self, store: DurableState, max_queued_bytes: int = 1 << 20):
        self.store = store
        self.max_queued_bytes = max_queued_bytes
        self.last_error: str | None = None
        self.refused = 0  # submits refused because the queue was full
        self._queue: deque[tuple[str, Any, Then | None, int]] = deque()
        self._queued_bytes = 0
        self._cond = threading.Condition()
        self._closing = False
        self._thread = threading.Thread(target=self._run, name="wbt-journal", daemon=True)
        self._thread.start()

    def submit(self, records: list[dict[str, Any]], then: Then | None = None, sends: Sends = ()) -> bool:
        """Queue one wake-up's records; ``sends`` then ``then(ok)`` run on this committer's
        thread once they are on disk (ok) or their commit failed.  The records are framed here,
        on the caller's thread: ValueError (one line, nothing queued) for a record the journal
        refuses; False (nothing queued) if the queue is full."""
        return self.submit_encoded(self.store.encode(records), len(records), then, sends)

    def submit_encoded(self, frames: bytes, count: int, then: Then | None = None, sends: Sends = ()) -> bool:
        """:meth:`submit` for ``count`` records already framed (``DurableState.encode``,
        ``records.frame``)."""
        with self._cond:
            if self._closing:
                raise JournalError("journal committer is closed")
            if self._queued_bytes + len(frames) > self.max_queued_bytes:
                self.refused += 1
                return False
            self._queue.append(("records", (frames, count, sends), then, len(frames)))
            self._queued_bytes += len(frames)
            self._cond.notify()
        return True

    def submit_snapshot(self, state: dict[str, Any], then: Then | None = None) -> None:
        """Snapshot ``state`` after every batch submitted before it (a barrier)."""
        with self._cond:
            self._queue.append(("snapshot", state, then, 0))
            self._cond.notify()

    def close(self, timeout_s: float = 10.0) -> None:
        """Commit what is queued, stop the thread, close the store."""
        with self._cond:
            self._closing = True
            self._cond.notify()
        self._thread.join(timeout_s)
        self.store.close()

    def _take(self) -> list[tuple[str, Any, Then | None, int]] | None:
        """Every queued batch up to and including the first snapshot; None once closed and empty."""
        with self._cond:
            while not self._queue and not self._closing:
                self._cond.wait()
            if not self._queue:
                return None
            items = []
            while self._queue:
                item = self._queue.popleft()
                items.append(item)
                self._queued_bytes -= item[3]
                if item[0] == "snapshot":
                    break
            return items

    def _run(self) -> None:
        while (items := self._take()) is not None:
            batches = [item for item in items if item[0] == "records"]
            ok = True
            try:
                for _, (frames, count, _), _, _ in batches:
                    self.store.append_encoded(frames, count)
                self.store.commit()
            except (JournalError, ValueError) as exc:  # pending kept by the store: retried next time
                ok, self.last_error = False, str(exc)
            for _, (_, _, sends), then, _ in batches:
                if sends:
                    self._send(sends)
                self._call(then, ok)
            if items[-1][0] != "snapshot":
                if ok:
                    self.last_error = None
                continue
            _, state, then, _ = items[-1]
            try:  # even after a failed commit: the state is that after the failed records too
                self.store.snapshot(state, covers_pending=True)
                ok, self.last_error = True, None
            except JournalError as exc:
                ok, self.last_error = False, str(exc)
            self._call(then, ok)

    def _send(self, sends: Sends) -> None:
        """Run a batch's sends in order; one that raises (e.g. the context shutting down) ends
        that batch's sends and is reported, never the thread."""
        try:
            for send, arg in sends:
                send(arg)
        except Exception as exc:  # noqa: BLE001 -- the caller's code: keep committing whatever it does
            self.last_error = f"journal: sending a batch's outputs raised {exc.__class__.__name__}: {str(exc)[:200]}"

    def _call(self, then: Then | None, ok: bool) -> None:
        """Run a batch's ``then``; an exception it raises is reported, never ends the thread."""
        if then is None:
            return
        try:
            then(ok)
        except Exception as exc:  # noqa: BLE001 -- the caller's code: keep committing whatever it does
            self.last_error = f"journal: a then() callback raised {exc.__class__.__name__}: {str(exc)[:200]}"
