"""Forget in a running node (``wbt riders forget``, docs/riders.md "Forget in a running node"):
the checks of the rider store's forget ledger that the riders component (:mod:`.rider_path`)
makes at each trip start, each trip end and each diagnostics period, and what they drop.

Why a module of its own: what a forget drops reaches across the riders component (the cached
and pinned models, the trip ends held at a restart or queued for the writer, the trip in
progress), but the decisions -- which riders were forgotten since the last check, whether a
trip started before its rider's forget, which dropped trips are counted -- are one idea, and
the ledger's bookkeeping is :class:`~..riders.forget_watch.ForgetWatch` (ROS-free).  A rider
forgotten since is dropped from the cache and pinned models, its trip in progress and queued
ends are never written (the write checks again in its transaction), and its next trip runs on
the population model.  Executor thread only.
"""

from __future__ import annotations

from collections.abc import Callable

from ..riders.forget_watch import ForgetLedger, ForgetWatch
from ..riders.recording import TripRecording
from ..riders.trip_models import RiderTripModels
from ..riders.trip_writer import EndedTrip, TripWriter

#: ``log(level, line)`` (``"warning"``/``"info"``), as :data:`.rider_path.Log`.
Log = Callable[[str, str], None]


class RiderForgets:
    """The store's forgets as this node has seen them, and the trips it dropped for them."""

    def __init__(self, log: Log | None = None) -> None:
        self.watch = ForgetWatch()
        self.log = log  # one INFO line per forget seen (without the rider's id)
        self.dropped = 0  # trips in progress dropped because their rider was forgotten
        self._skipped: tuple[str, str] | None = None  # the (trip, rider) last dropped (counted once)

    @property
    def live(self) -> bool:
        """The restart is over (before it, trips start at generation 0: unknown)."""
        return self.watch.live

    def go_live(self) -> None:
        self.watch.go_live()

    def is_forgotten(self, rider_id: str, trip_id: str) -> bool:
        """The trip started before a forget of its rider that this node has seen."""
        return self.watch.is_forgotten(rider_id, trip_id)

    def started_at(self, rider_id: str, trip_id: str) -> int:
        """The forget generation the trip started at (0: unknown), as its trip end carries it."""
        return self.watch.started_at(rider_id, trip_id)

    def trip_started(self, rider_id: str, trip_id: str) -> None:
        self.watch.trip_started(rider_id, trip_id)

    def skip_recording(self, rider_id: str, trip_id: str) -> bool:
        """An event of ``trip_id`` became final: True when the trip must not be recorded (it
        started before its rider's forget; counted once per trip)."""
        if not self.is_forgotten(rider_id, trip_id):
            return False
        if self._skipped != (trip_id, rider_id):
            self._skipped = (trip_id, rider_id)
            self.dropped += 1
        return True

    def end_dropped(self, rider_id: str, trip_id: str) -> bool:
        """The trip ended (checked just before): True when it must not be written (counted)."""
        if not self.is_forgotten(rider_id, trip_id):
            return False
        self.dropped += 1
        return True

    def check(
        self,
        ledger: ForgetLedger,
        models: RiderTripModels,
        writer: TripWriter | None,
        held_ends: list[EndedTrip],
        recording: TripRecording | None,
    ) -> tuple[list[EndedTrip], TripRecording | None]:
        """Drop what the riders component holds of riders forgotten in the store since the last
        check (one SQLite read when nothing changed): their models (``models``), their queued
        ends (``writer``, ``held_ends``: those held at a restart) and the trip in progress
        (``recording``) if it started before the forget.  Returns the held ends and the
        recording that are kept."""
        held = models.riders() | {e.rider_id for e in held_ends}
        if writer is not None:
            held |= {e.rider_id for e in writer.waiting()}
        if recording is not None:
            held.add(recording.rider_id)
        for rider, at in self.watch.check(ledger, held - {""}):
            models.forget(rider)
            held_ends = [e for e in held_ends if e.rider_id != rider]
            dropped = 0 if writer is None else writer.discard(rider, at)
            rec = recording
            if rec is not None and rec.rider_id == rider and self.is_forgotten(rider, rec.trip_id):
                recording, self._skipped = None, (rec.trip_id, rider)
                self.dropped += 1
                dropped += 1
            if self.log is not None:  # the rider's id is not logged: it was forgotten
                self.log(
                    "info",
                    f"rider store: a rider was forgotten (generation {at}); {dropped} of its trip(s) not "
                    "written are dropped and its next trip runs on the population model",
                )
        return held_ends, recording
