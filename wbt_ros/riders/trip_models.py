"""The model each trip runs on when personalisation is on: the engine's ``TripModels``.

:class:`RiderTripModels` answers ``model_for(rider_id, trip_id)`` when a trip's first event
is applied: the rider's posterior (``posterior.rider_model``: population pseudo-counts at
strength ``s`` plus the rider's summed counts) compiled, or ``(None, None)`` -- the
population's own model, bit for bit -- for a rider with no history.  Answers are pinned per
(rider, trip) so a rewind that re-applies a trip's first event gets the same model, whatever
the rider store did meanwhile; the document returned goes into the checkpoint's fold
(``fold.trip_model``) and :meth:`RiderTripModels.rebuild` makes the same model from it after
a restart, without reading the store.

The rider's counts come from :class:`CountsCache` (riders seen recently, at most
:data:`CACHED_RIDERS`): read from the store once (on the caller's thread, with a short busy
timeout: a store locked by a write gives the population model for that trip, never a wait),
then kept current by the trip-end writer (:meth:`CountsCache.put`, any thread).
"""

from __future__ import annotations

import base64
import math
import sqlite3
import threading
from collections import OrderedDict
from collections.abc import Callable
from typing import Any

import numpy as np

from ..engine.kernels import CompiledModel
from .counts import RiderCounts
from .posterior import check_strength, rider_model
from .store import RiderStoreError

#: Riders whose counts are kept in memory (about 9 kB each for the paper's model).
CACHED_RIDERS = 256
#: (rider, trip) answers pinned for rewinds: more than the trips that can start inside one
#: reorder window in practice (a trip evicted and re-applied is answered afresh).
PINNED_TRIPS = 64
#: Most numbers a ``trip_model`` document may hold (the paper's model has 1098; about twenty times that).
MAX_DOC_COUNTS = 20_000


class CountsCache:
    """Riders' summed counts under one population model; ``load(rider)`` reads the store
    (None: no history, or the store could not answer -- ``last_error`` says why)."""

    def __init__(self, load: Callable[[str], RiderCounts | None]) -> None:
        self._load = load
        self._lock = threading.Lock()
        self._counts: OrderedDict[str, RiderCounts | None] = OrderedDict()
        self.last_error = ""

    def get(self, rider_id: str) -> RiderCounts | None:
        with self._lock:
            if rider_id in self._counts:
                self._counts.move_to_end(rider_id)
                return self._counts[rider_id]
        try:
            counts = self._load(rider_id)
        except (RiderStoreError, ValueError, sqlite3.Error) as exc:  # e.g. locked beyond the busy timeout
            self.last_error = f"rider {rider_id}: counts not read ({exc}); this trip runs on the population model"
            return None  # not cached: asked again at the rider's next trip
        self.put(rider_id, counts)
        return counts

    def put(self, rider_id: str, counts: RiderCounts | None) -> None:
        with self._lock:
            self._counts[rider_id] = counts
            self._counts.move_to_end(rider_id)
            while len(self._counts) > CACHED_RIDERS:
                self._counts.popitem(last=False)


class RiderTripModels:
    """``TripModels`` of the engine (``engine/fold_rules.py``) for one population model."""

    def __init__(self, population: CompiledModel, strength: float, cache: CountsCache) -> None:
        check_strength(strength)
        self.population = population
        self.strength = strength
        self.cache = cache
        self._pinned: OrderedDict[tuple[str, str], tuple[CompiledModel | None, Any]] = OrderedDict()
        #: Wall time of the last compile (s), for the node's diagnostics and the benchmark.
        self.last_compile_s = 0.0

    def model_for(self, rider_id: str, trip_id: str) -> tuple[CompiledModel | None, Any]:
        key = (rider_id, trip_id)
        if key in self._pinned:
            self._pinned.move_to_end(key)
            return self._pinned[key]
        answer = self._build(self.cache.get(rider_id), self.strength)
        self._pinned[key] = answer
        while len(self._pinned) > PINNED_TRIPS:
            self._pinned.popitem(last=False)
        return answer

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

    def rebuild(self, rider_id: str, doc: Any) -> CompiledModel:
        """The model of ``doc`` (a ``model_for`` answer's document); ValueError (one line) if malformed."""
        if not isinstance(doc, dict) or set(doc) != {"strength", "trips", "counts", "fingerprint"}:
            raise ValueError("not a rider model document (strength, trips, counts, fingerprint)")
        strength, trips, numbers = doc["strength"], doc["trips"], doc["counts"]
        if isinstance(strength, bool) or not isinstance(strength, (int, float)) or not math.isfinite(strength):
            raise ValueError("strength is not a finite number")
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
        compiled, _ = self._build(counts, float(strength))
        assert compiled is not None  # trips >= 1 and a finite strength: personalised
        return compiled
