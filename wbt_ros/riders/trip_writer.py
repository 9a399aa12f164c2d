"""The trip-end write, on its own thread: the node's executor only enqueues.

A trip that ended (its events final; smoothed under the model it ran on by the caller) is
added to the rider's row in one SQLite transaction (``store.RiderStore.record_trip``: a kill -9 at any
instant loses at most this trip's update and never corrupts the file).  The queue holds at
most :data:`MAX_PENDING_TRIPS` trips: a trip ending while it is full is dropped and counted
(the belief is untouched; that trip's evidence is lost), so neither memory nor the executor
ever waits on the disk.  Failures (store busy beyond its timeout, disk full, a bad trip) are
counted with the last reason, for ``/diagnostics``; the thread never dies on one.
"""

from __future__ import annotations

import dataclasses
import os
import queue
import threading
import time
from dataclasses import dataclass

from ..engine.text_bounds import bounded
from ..model.model_file import WBTModel
from .counts import RiderCounts
from .store import RiderStore
from .trip_models import CountsCache

#: Ended trips waiting for the writer; beyond, a trip end is dropped (counted).
MAX_PENDING_TRIPS = 16


@dataclass(frozen=True)
class EndedTrip:
    """A trip's counts (smoothed on the executor, where they also enter the next trips' models)
    and ``seq``, the cache's handle of them (None: not in the cache)."""

    rider_id: str
    trip_id: str
    counts: RiderCounts
    seq: int | None = None
    ticket: int = 0  # the writer's own handle of it


class TripWriter:
    """One writer thread and its own store connection (SQLite connections stay on one thread)."""

    def __init__(self, path: str | os.PathLike, population: WBTModel, cache: CountsCache | None = None) -> None:
        self.path, self.population, self.cache = path, population, cache
        self._queue: queue.Queue[EndedTrip | None] = queue.Queue(MAX_PENDING_TRIPS)
        #: The trips queued and not done yet, in order (for a snapshot: a restart queues them again).
        self._waiting: dict[int, EndedTrip] = {}
        self._lock = threading.Lock()
        self._next = 0
        self.written = 0  # trips added to a rider's row
        self.repeated = 0  # trips already recorded (same trip id): not added again
        self.failed = 0
        self.dropped = 0  # the queue was full
        self.last_error = ""
        #: Seconds of the last trip's smoothing and transaction (for diagnostics and the benchmark).
        self.last_update_s = 0.0
        self._thread = threading.Thread(target=self._run, name="wbt-rider-store", daemon=True)
        self._thread.start()

    def submit(self, ended: EndedTrip) -> bool:
        """Enqueue a trip end without waiting (False: the queue was full, the trip dropped)."""
        with self._lock:
            self._next += 1
            ended = dataclasses.replace(ended, ticket=self._next)
            self._waiting[self._next] = ended
        try:
            self._queue.put_nowait(ended)
        except queue.Full:
            with self._lock:
                del self._waiting[ended.ticket]
            self.dropped += 1
            self.last_error = bounded(
                f"trip {ended.trip_id!r} of rider {ended.rider_id!r} not recorded: "
                f"{MAX_PENDING_TRIPS} trip ends already waiting for the rider store"
            )
            return False
        return True

    def waiting(self) -> list[EndedTrip]:
        """The trips queued and not yet written (or failed), oldest first."""
        with self._lock:
            return list(self._waiting.values())

    @property
    def pending(self) -> int:
        return self._queue.qsize()

    def _run(self) -> None:
        store: RiderStore | None = None
        while True:
            job = self._queue.get()
            if job is None:
                break
            started = time.perf_counter()
            try:
                if store is None:
                    store = RiderStore(self.path)
                ok = store.record_trip(job.rider_id, job.trip_id, job.counts, self.population)
                self.written += ok
                self.repeated += not ok
                if self.cache is not None and job.seq is not None:
                    self.cache.written(job.rider_id, job.seq, ok)
            except Exception as exc:  # noqa: BLE001 -- the writer outlives any one trip
                if self.cache is not None and job.seq is not None:
                    self.cache.written(job.rider_id, job.seq, False)
                self.failed += 1
                self.last_error = bounded(
                    f"trip {job.trip_id!r} of rider {job.rider_id!r} not recorded: {exc.__class__.__name__}: {exc}"
                )
            finally:
                with self._lock:
                    self._waiting.pop(job.ticket, None)
                self.last_update_s = time.perf_counter() - started
                self._queue.task_done()
        if store is not None:
            store.close()

    def drain(self, timeout_s: float) -> bool:
        """Wait up to ``timeout_s`` for the queued trips to be written (True: all done)."""
        deadline = time.monotonic() + timeout_s
        while self._queue.unfinished_tasks and time.monotonic() < deadline:
            time.sleep(0.005)
        return not self._queue.unfinished_tasks

    def close(self, timeout_s: float = 2.0) -> None:
        """Write what is queued (at most ``timeout_s``), then stop the thread."""
        self.drain(timeout_s)
        try:
            self._queue.put(None, timeout=max(timeout_s, 0.01))
        except queue.Full:
            return  # still writing: the daemon thread ends with the process
        self._thread.join(timeout_s)
