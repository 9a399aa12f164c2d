"""The model each trip runs on when personalisation is on: the engine's ``TripModels``.

:class:`RiderTripModels` answers ``model_for(rider_id, trip_id)`` when a trip's first event
is applied: the rider's posterior (``posterior.rider_model``: population pseudo-counts at
strength ``s`` plus the rider's summed counts) compiled, or ``(None, None)`` -- the
population's own model, bit for bit -- for a rider with no history.  Answers are pinned per
(rider, trip) so a rewind that re-applies a trip's first event gets the same model, whatever
the rider store did meanwhile; the document returned goes into the checkpoint's fold
(``fold.trip_model``) and :meth:`RiderTripModels.rebuild` makes the same model from it after
a restart, without reading the store.

**Restart exactness with the journal.**  The counts an answer is built from depend on the
store when it was asked, which a restart cannot see again: by then the store may hold trips
written after that trip's start (counted twice when the ending trip's evidence is added too).
So every answer computed afresh is also a journal record (:meth:`RiderTripModels.take_journal`,
``{"op": "trip_model", "rider_id", "trip_id", "signature", "model"}``, journalled before the
call that asked), the snapshot holds the answers for the trips its history starts
(:meth:`RiderTripModels.answers_for`), and a restart gives them back (:meth:`RiderTripModels.recover`)
before re-applying anything: a replayed trip start gets the model the first run built, from
the document, never from the store.

The rider's counts come from :class:`CountsCache` (riders seen recently, at most
:data:`CACHED_RIDERS`): read from the store once (on the caller's thread, with a short busy
timeout: a store locked by a write gives the population model for that trip, never a wait),
plus the trips ended in this process that the writer has not reported yet; and, for a trip
that directly follows the same rider's, that trip's own evidence (``previous``).
"""

from __future__ import annotations

import base64
import hashlib
import math
import queue
import sqlite3
from collections import OrderedDict, deque
from collections.abc import Callable
from typing import Any

import numpy as np

from ..engine.kernels import CompiledModel
from .counts import RiderCounts
from .posterior import check_strength, rider_model
from .rider_id import rider_id_problem
from .smoothing import smooth_trip
from .store import RiderStoreError
from .trip import Trip

#: Riders whose counts are kept in memory (about 9 kB each for the paper's model).
CACHED_RIDERS = 256
#: (rider, trip) answers pinned for rewinds: more than the trips that can start inside one
#: reorder window in practice (a trip evicted and re-applied is answered afresh).
PINNED_TRIPS = 64
#: Most numbers a ``trip_model`` document may hold (the paper's model has 1098; about twenty times that).
MAX_DOC_COUNTS = 20_000


class CountsCache:
    """Riders' summed counts under one population model, as the store holds them plus the trips
    ended in this process and not written yet; used on the executor thread only.

    ``load(rider)`` reads the store (None: no history).  A trip end is :meth:`add_pending`
    (after :meth:`get` made sure the rider's stored counts are cached, so a rider with pending
    trips is never read from the store again, where a trip written meanwhile would count twice);
    the writer thread reports each write through :meth:`written` (a thread-safe queue), taken
    into account at the next :meth:`get`.  So the counts a trip starts from depend on which
    trips had ended, never on how far the writer had got."""

    def __init__(self, load: Callable[[str], RiderCounts | None]) -> None:
        self._load = load
        self._counts: OrderedDict[str, RiderCounts | None] = OrderedDict()
        self._pending: dict[str, dict[int, RiderCounts]] = {}
        self._done: queue.SimpleQueue[tuple[str, int, bool]] = queue.SimpleQueue()
        self._seq = 0
        self.last_error = ""

    def _drain(self) -> None:
        while True:
            try:
                rider_id, seq, ok = self._done.get_nowait()
            except queue.Empty:
                return
            trip = self._pending.get(rider_id, {}).pop(seq, None)
            if not self._pending.get(rider_id):
                self._pending.pop(rider_id, None)
            if ok and trip is not None and rider_id in self._counts:
                stored = self._counts[rider_id]
                self._counts[rider_id] = trip if stored is None else stored.add(trip)  # as the store added it

    def _stored(self, rider_id: str) -> tuple[bool, RiderCounts | None]:
        """(known, the rider's stored counts)."""
        self._drain()
        if rider_id in self._counts:
            self._counts.move_to_end(rider_id)
            return True, self._counts[rider_id]
        try:
            counts = self._load(rider_id)
        except (RiderStoreError, ValueError, sqlite3.Error) as exc:  # e.g. locked beyond the busy timeout
            self.last_error = f"rider {rider_id}: counts not read ({exc}); this trip runs on the population model"
            return False, None  # not cached: asked again at the rider's next trip
        self._counts[rider_id] = counts
        for old in [r for r in self._counts if r not in self._pending][: max(len(self._counts) - CACHED_RIDERS, 0)]:
            del self._counts[old]  # least recently used first; never a rider with trips pending
        return True, counts

    def get(self, rider_id: str) -> RiderCounts | None:
        known, counts = self._stored(rider_id)
        if not known:
            return None
        for trip in self._pending.get(rider_id, {}).values():
            counts = trip if counts is None else counts.add(trip)
        return counts

    def add_pending(self, rider_id: str, counts: RiderCounts) -> int | None:
        """A trip ended: its counts count from now on (None: the store could not be read, so
        the trip is written but only later trips after a restart see it)."""
        known, _ = self._stored(rider_id)
        if not known:
            return None
        self._seq += 1
        self._pending.setdefault(rider_id, {})[self._seq] = counts
        return self._seq

    def written(self, rider_id: str, seq: int, ok: bool) -> None:
        """From the writer thread: trip ``seq`` of ``rider_id`` was written (or failed)."""
        self._done.put((rider_id, seq, ok))

    def riders(self) -> set[str]:
        """The riders it holds counts of (read, or of trips pending)."""
        return set(self._counts) | set(self._pending)

    def forget(self, rider_id: str) -> None:
        """The rider was forgotten in the store: its counts and pending trips go (read afresh,
        i.e. none, at its next trip; a late ``written`` report of a pending trip finds nothing)."""
        self._counts.pop(rider_id, None)
        self._pending.pop(rider_id, None)


class RiderTripModels:
    """``TripModels`` of the engine (``wbt_ros/timeline/fold_rules.py``) for one population model.

    ``model_for(rider, trip, previous)``: ``previous`` is the trip that ends as this one starts
    when it is the same rider's -- (a signature of its evidence, its model, its events so far) -- so its counts
    (smoothed here) are in this trip's model although the store cannot have them yet: a rider's
    consecutive trips do not lag.  The answer is pinned per (rider, trip) and signature: a rewind
    that re-applies the trip's first event with the previous trip unchanged gets the same model;
    a late event of the previous trip (a new signature) rebuilds it, as in-order arrival would."""

    def __init__(self, population: CompiledModel, strength: float, cache: CountsCache) -> None:
        check_strength(strength)
        self.population = population
        self.strength = strength
        self.cache = cache
        self._pinned: OrderedDict[tuple[str, str], tuple[Any, tuple[CompiledModel | None, Any]]] = OrderedDict()
        #: Answers read back at a restart (snapshot, journal): (rider, trip, signature) -> document.
        self._recovered: OrderedDict[tuple[str, str, str], tuple[CompiledModel | None, Any]] = OrderedDict()
        #: Answers computed afresh since the last :meth:`take_journal` (the latest PINNED_TRIPS).
        self._journal: deque[dict[str, Any]] = deque(maxlen=PINNED_TRIPS)
        #: Wall time of the last compile (s), for the node's diagnostics and the benchmark.
        self.last_compile_s = 0.0

    def model_for(
        self, rider_id: str, trip_id: str, previous: tuple[Any, CompiledModel, Trip] | None = None
    ) -> tuple[CompiledModel | None, Any]:
        key = (rider_id, trip_id)
        signature = None if previous is None else previous[0]
        pinned = self._pinned.get(key)
        if pinned is not None and pinned[0] == signature:
            self._pinned.move_to_end(key)
            return pinned[1]
        digest = signature_digest(signature)
        recovered = self._recovered.pop((rider_id, trip_id, digest), None)
        if recovered is not None:  # a restart re-applies a start the first run answered
            answer = recovered
        else:
            counts = self.cache.get(rider_id)
            if previous is not None and previous[2].steps:
                ended = smooth_trip(previous[1], previous[2]).counts
                counts = ended if counts is None else counts.add(ended)
            answer = self._build(counts, self.strength)
            self._journal.append(trip_model_record(rider_id, trip_id, digest, answer[1]))
        self._pinned[key] = (signature, answer)
        while len(self._pinned) > PINNED_TRIPS:
            self._pinned.popitem(last=False)
        return answer

    def recovered_alone(self, rider_id: str, trip_id: str) -> bool:
        """A restart holds the first run's answer for this trip start built without the ending
        trip's evidence (its rider was forgotten then): the replay must ask the same way."""
        return (rider_id, trip_id, signature_digest(None)) in self._recovered

    def riders(self) -> set[str]:
        """The riders it holds anything of: counts, pinned or recovered answers."""
        return self.cache.riders() | {r for r, _ in self._pinned} | {r for r, _, _ in self._recovered}

    def forget(self, rider_id: str) -> None:
        """The rider was forgotten: its counts and every model built from them go (a rewind
        that re-applies one of its trip starts gets a model built afresh: the population's)."""
        self.cache.forget(rider_id)
        for key in [k for k in self._pinned if k[0] == rider_id]:
            del self._pinned[key]
        for rkey in [k for k in self._recovered if k[0] == rider_id]:
            del self._recovered[rkey]

    def take_journal(self) -> list[dict[str, Any]]:
        """The answers computed since the last call, as journal records (the node journals them
        before the call that asked)."""
        records = list(self._journal)
        self._journal.clear()
        return records

    def answers_for(self, trips: set[tuple[str, str]]) -> list[dict[str, Any]]:
        """The pinned answers of ``trips`` ((rider, trip) pairs: those a snapshot's history
        starts), as :func:`trip_model_record` records."""
        return [
            trip_model_record(rider, trip, signature_digest(signature), answer[1])
            for (rider, trip), (signature, answer) in self._pinned.items()
            if (rider, trip) in trips
        ]

    def recover(self, record: Any) -> None:
        """Take back one :func:`trip_model_record` (a journal record or a snapshot's); the model
        is rebuilt when the start it answers is re-applied.  ValueError (one line) if malformed."""
        if not isinstance(record, dict) or set(record) != {"op", "rider_id", "trip_id", "signature", "model"}:
            raise ValueError("not a trip_model record (op, rider_id, trip_id, signature, model)")
        rider_id, trip_id, digest, doc = record["rider_id"], record["trip_id"], record["signature"], record["model"]
        if record["op"] != "trip_model" or not all(isinstance(v, str) for v in (rider_id, trip_id, digest)):
            raise ValueError("a trip_model record names its rider, trip and signature as text")
        if rider_id_problem(rider_id) or (trip_id and rider_id_problem(trip_id, "trip id")) or len(digest) != 32:
            raise ValueError("a trip_model record's rider, trip or signature is out of bounds")
        answer = (None, None) if doc is None else (self.rebuild(rider_id, doc), doc)  # a bad one: refused now
        self._recovered[(rider_id, trip_id, digest)] = answer
        while len(self._recovered) > PINNED_TRIPS:
            self._recovered.popitem(last=False)

    def _build(self, counts: RiderCounts | None, strength: float) -> tuple[CompiledModel | None, Any]:
        import time

        started = time.perf_counter()
        model = rider_model(self.population.model, counts, strength)
        if model is self.population.model or counts is None:
            return None, None
        compiled = CompiledModel.from_model(model)
        self.last_compile_s = time.perf_counter() - started
        doc = {
            "strength": float(strength),
            "trips": counts.trips,
            # little-endian float64 bytes in base64: exact, and a tenth of the cost of a JSON list per checkpoint
            "counts": base64.b64encode(counts.to_vector().tobytes()).decode("ascii"),
            "fingerprint": compiled.fingerprint,
        }
        return compiled, doc

    def counts_of(self, numbers: Any, trips: Any) -> RiderCounts:
        """The counts of ``trips`` trips in base64 text of float64 numbers (a document's, a
        snapshot's trip end); ValueError (one line) if malformed."""
        if isinstance(trips, bool) or not isinstance(trips, int) or trips < 1:
            raise ValueError("trips is not a positive integer")
        if not isinstance(numbers, str) or len(numbers) > MAX_DOC_COUNTS * 12:
            raise ValueError(f"counts is not base64 text of at most {MAX_DOC_COUNTS} float64 numbers")
        try:
            raw = base64.b64decode(numbers.encode("ascii"), validate=True)
        except (ValueError, UnicodeEncodeError):
            raise ValueError("counts is not base64 text") from None
        if len(raw) % 8:
            raise ValueError("counts is not a whole number of float64 values")
        counts = RiderCounts.from_vector(self.population.model, np.frombuffer(raw, dtype="<f8"), trips)
        counts.check(self.population.model)
        return counts

    def rebuild(self, rider_id: str, doc: Any) -> CompiledModel:
        """The model of ``doc`` (a ``model_for`` answer's document); ValueError (one line) if malformed."""
        if not isinstance(doc, dict) or set(doc) != {"strength", "trips", "counts", "fingerprint"}:
            raise ValueError("not a rider model document (strength, trips, counts, fingerprint)")
        strength, trips, numbers = doc["strength"], doc["trips"], doc["counts"]
        if isinstance(strength, bool) or not isinstance(strength, (int, float)) or not math.isfinite(strength):
            raise ValueError("strength is not a finite number")
        if isinstance(trips, bool) or not isinstance(trips, int) or trips < 1:
            raise ValueError("trips is not a positive integer")
        compiled, _ = self._build(self.counts_of(numbers, trips), float(strength))
        assert compiled is not None  # trips >= 1 and a finite strength: personalised
        return compiled


def signature_digest(signature: Any) -> str:
    """32 hex digits naming a ``model_for`` signature (None, or the ending trip's id, model
    fingerprint and compact evidence: ``repr`` is exact for them, floats included)."""
    return hashlib.sha256(repr(signature).encode("utf-8")).hexdigest()[:32]


def trip_model_record(rider_id: str, trip_id: str, digest: str, doc: Any) -> dict[str, Any]:
    """The journal record of one answer (``doc`` None = the population's model)."""
    return {"op": "trip_model", "rider_id": rider_id, "trip_id": trip_id, "signature": digest, "model": doc}
