"""The trip-end write, on its own thread: the node's executor only enqueues.

A trip that ended (its events final; smoothed under the model it ran on by the caller) is
added to the rider's row in one SQLite transaction (``store.RiderStore.record_trip``: a kill -9 at any
instant loses at most this trip's update and never corrupts the file).  The queue holds at
most :data:`MAX_PENDING_TRIPS` trips: a trip ending while it is full is dropped and counted
(the belief is untouched; that trip's evidence is lost), so neither memory nor the executor
ever waits on the disk.  Failures are counted with the last reason, for ``/diagnostics``, and
logged (``log``, at most once per :data:`LOG_EVERY_S` with how many since); the thread never
dies on one.

**Retry.**  A transient failure (the store locked by another process beyond its busy timeout,
unreachable, a write that failed on the disk: ``RiderStoreError.transient``) is retried, the
same trip first (so a rider's trips reach the store in order), after :data:`RETRY_FIRST_S`
doubling up to :data:`RETRY_MAX_S`, for as long as the node runs.  Until it is written the trip
stays in :meth:`waiting`, so every snapshot holds it (with its counts) and a restart queues it
again (``node/rider_path.py``): it is kept in the journal until written.  Other failures (a bad
trip, a full store, another layout) are not retried: the trip is counted as failed and dropped.

**Forget.**  Each trip carries the store's forget generation seen when it started
(``started_at``, :mod:`.forget_ledger`; 0 when unknown, e.g. queued again at a restart); the
write checks it inside its transaction, so a trip of a rider forgotten after it started is
never written (``forgotten``), however long it waited or was retried.  :meth:`TripWriter.discard`
drops such trips at once when the node learns of the forget first.
"""

from __future__ import annotations

import base64
import dataclasses
import hashlib
import os
import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from ..engine.text_bounds import bounded
from ..model.model_file import WBTModel
from .counts import RiderCounts
from .store import BUSY_TIMEOUT_S, RiderForgotten, RiderStore, RiderStoreError
from .trip_models import CountsCache

#: Ended trips waiting for the writer; beyond, a trip end is dropped (counted).
MAX_PENDING_TRIPS = 16
#: Seconds before the first retry of a transient failure; doubled at each further one, up to
#: :data:`RETRY_MAX_S`.
RETRY_FIRST_S = 0.5
RETRY_MAX_S = 30.0
#: Seconds between two log lines about failed writes (one line stands for those between).
LOG_EVERY_S = 10.0


@dataclass(frozen=True)
class EndedTrip:
    """A trip's counts (smoothed on the executor, where they also enter the next trips' models)
    and ``seq``, the cache's handle of them (None: not in the cache); ``started_at``: the
    store's forget generation when the trip started (0: unknown -- written only if the rider
    was never forgotten)."""

    rider_id: str
    trip_id: str
    counts: RiderCounts
    seq: int | None = None
    started_at: int = 0
    ticket: int = 0  # the writer's own handle of it


class TripWriter:
    """One writer thread and its own store connection (SQLite connections stay on one thread)."""

    def __init__(
        self,
        path: str | os.PathLike,
        population: WBTModel,
        cache: CountsCache | None = None,
        log: Callable[[str, str], None] | None = None,
        busy_timeout_s: float = BUSY_TIMEOUT_S,
    ) -> None:
        self.path, self.population, self.cache = path, population, cache
        self.busy_timeout_s = busy_timeout_s  # seconds one attempt waits for another process's lock
        self._log = log  # log(level, line), from this thread
        self._stop = threading.Event()
        self._logged_at = -LOG_EVERY_S
        self._failures_logged = 0
        self._queue: queue.Queue[EndedTrip | None] = queue.Queue(MAX_PENDING_TRIPS)
        #: The trips queued and not done yet, in order (for a snapshot: a restart queues them again).
        self._waiting: dict[int, EndedTrip] = {}
        self._lock = threading.Lock()
        self._next = 0
        self.written = 0  # trips added to a rider's row
        self.repeated = 0  # trips already recorded (same trip id): not added again
        self.failed = 0  # failed attempts (a retried trip counts once per attempt)
        self.retrying = 0  # attempts of the trip being retried now (0: none)
        self.dropped = 0  # the queue was full
        self.forgotten = 0  # trips of a rider forgotten after they started: not written
        self._discarded: set[int] = set()  # tickets dropped by discard() before their turn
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
            try:
                store = self._write(job, store)
            finally:
                self._queue.task_done()
        if store is not None:
            store.close()

    def discard(self, rider_id: str, forgotten_at: int) -> int:
        """Drop the rider's trips that started before its forget at generation ``forgotten_at``
        (they are never written, even if one is being written now: the write checks too); how many."""
        with self._lock:
            gone = [t for t, e in self._waiting.items() if e.rider_id == rider_id and e.started_at < forgotten_at]
            for ticket in gone:
                del self._waiting[ticket]
                self._discarded.add(ticket)
        return len(gone)

    def _write(self, job: EndedTrip, store: RiderStore | None) -> RiderStore | None:
        """Write ``job``, retrying transient failures with backoff until written or closing;
        the store connection to use next (None: open a new one)."""
        delay = RETRY_FIRST_S
        while True:
            started = time.perf_counter()
            with self._lock:
                skip = job.ticket in self._discarded
                self._discarded.discard(job.ticket)
            if skip:
                self.forgotten += 1
                self._done(job, False)
                return store
            try:
                if store is None:
                    store = RiderStore(self.path, busy_timeout_s=self.busy_timeout_s)
                ok = store.record_trip(job.rider_id, job.trip_id, job.counts, self.population, job.started_at)
            except RiderForgotten:
                self.forgotten += 1
                self._done(job, False)
                return store
            except Exception as exc:  # noqa: BLE001 -- the writer outlives any one trip
                self.failed += 1
                transient = isinstance(exc, RiderStoreError) and exc.transient
                self.last_error = bounded(
                    f"trip {job.trip_id!r} of rider {job.rider_id!r} not recorded: {exc.__class__.__name__}: {exc}"
                    + (f"; retried in {delay:g} s (kept until written)" if transient else "")
                )
                self._log_failure()
                if transient and not self._stop.is_set():
                    if store is not None:  # a fresh connection at the retry (the file may be back)
                        store.close()
                        store = None
                    self.retrying += 1
                    if not self._stop.wait(delay):
                        delay = min(2 * delay, RETRY_MAX_S)
                        continue
                    return store  # closing: still waiting, so the last snapshot holds it
                self._done(job, False)
                return store
            self.written += ok
            self.repeated += not ok
            if self.retrying:
                self._say("info", f"rider store: trip {job.trip_id!r} written after {self.retrying} retry(ies)")
            self._done(job, ok)
            self.last_update_s = time.perf_counter() - started
            return store

    def _done(self, job: EndedTrip, ok: bool) -> None:
        self.retrying = 0
        if self.cache is not None and job.seq is not None:
            self.cache.written(job.rider_id, job.seq, ok)
        with self._lock:
            self._waiting.pop(job.ticket, None)

    def _log_failure(self) -> None:
        """The last failure's line, at most once per :data:`LOG_EVERY_S`."""
        now = time.monotonic()
        if self._log is None or now - self._logged_at < LOG_EVERY_S:
            return
        held = self.failed - self._failures_logged - 1
        more = f" ({held} more failed attempt(s) since the last such line)" if held > 0 else ""
        self._logged_at, self._failures_logged = now, self.failed
        self._say("warning", f"rider store: {self.last_error}{more}")

    def _say(self, level: str, line: str) -> None:
        """Log one line; whatever the logger raises never ends the writer thread."""
        if self._log is None:
            return
        try:
            self._log(level, line)
        except Exception:  # noqa: BLE001, S110 -- a logger fault must not lose trips
            pass

    def drain(self, timeout_s: float) -> bool:
        """Wait up to ``timeout_s`` for the queued trips to be written (True: all done)."""
        deadline = time.monotonic() + timeout_s
        while self._queue.unfinished_tasks and time.monotonic() < deadline:
            time.sleep(0.005)
        return not self._queue.unfinished_tasks

    def close(self, timeout_s: float = 2.0) -> None:
        """Write what is queued (at most ``timeout_s``), then stop the thread."""
        self.drain(timeout_s)
        self._stop.set()  # a trip being retried stays unwritten: the journal and snapshot hold it
        try:
            self._queue.put(None, timeout=max(timeout_s, 0.01))
        except queue.Full:
            return  # still writing: the daemon thread ends with the process
        self._thread.join(timeout_s)


def trip_end_record(ended: EndedTrip, with_counts: bool = False) -> dict[str, Any]:
    """A trip end queued for the store, as a journal record (``with_counts``: as a snapshot holds it)."""
    record: dict[str, Any] = {"op": "trip_end", "rider_id": ended.rider_id, "trip_id": ended.trip_id}
    if with_counts:
        record["counts"] = base64.b64encode(ended.counts.to_vector().astype("<f8").tobytes()).decode("ascii")
        record["trips"] = ended.counts.trips
    return record


def store_trip_id(trip_id: str, rider_id: str, counts: Any) -> str:
    """The id a trip is written under: its own, or for a trip without one ``#`` and 24 hex
    digits of its rider and counts (a trip end made again at a restart is then the same trip:
    the store adds it once)."""
    if trip_id:
        return trip_id
    digest = hashlib.sha256(rider_id.encode("utf-8") + b"\0" + counts.astype("<f8").tobytes()).hexdigest()
    return "#" + digest[:24]
