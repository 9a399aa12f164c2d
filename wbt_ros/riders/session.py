"""What a node holds when personalisation is on: the trip's model at its start, the trip's
evidence as it is applied, and the trip-end write.  ROS-free.  The node uses the pieces
(``TripRecorder`` through ``recording.TripRecording``, the posterior through
``trip_models.RiderTripModels``, the write through ``trip_writer.TripWriter``: docs/riders.md#in-the-node);
:class:`RiderSession` is the same in one object, for offline use and tests.

* :meth:`RiderSession.trip_model` at a trip's start: the rider's compiled model (the
  population's own ``CompiledModel`` object for no rider, no store row or no history).
* :class:`TripRecorder` beside the tracker: fed every event the tracker *accepted*, in the
  order applied; :meth:`TripRecorder.trip` is the trip's evidence for the smoothing.
* :meth:`RiderSession.end_trip` at a trip's end (off the executor thread: it writes).
"""

from __future__ import annotations

import os

import numpy as np

from ..engine.events import Contributor, DecisionTimeout, Event, RiderIntention, RiderReport, RobotAction, ScooterAction
from ..engine.kernels import CompiledModel
from ..engine.report_likelihood import ReportLikelihood
from ..model.definition import previous_intention_state
from ..model.model_file import WBTModel
from .posterior import check_strength, rider_model
from .smoothing import smooth_trip
from .store import RiderStore
from .trip import MAX_TRIP_EVENTS, ROBOT, SCOOTER, Trip, TripStep, report_likelihood


class TripRecorder:
    """The evidence of one trip, from the events the tracker applied (same semantics: an
    intention belongs to the next scooter action, a report to the current slice).

    A decision closed by a timeout (scooter action unknown) ends what can be smoothed
    exactly: the steps before it are the trip (``truncated`` says so), later events are ignored.
    """

    def __init__(self, report: ReportLikelihood | None = None) -> None:
        self.report = report or ReportLikelihood()
        self.steps: list[TripStep] = []
        self.before: np.ndarray | None = None
        self._after: np.ndarray | None = None
        self._intention: int | None = None
        self._last_stated: int | None = None
        self.truncated = False

    def apply(self, event: Event) -> None:
        if self.truncated or len(self.steps) >= MAX_TRIP_EVENTS:
            self.truncated = True
            return
        if isinstance(event, RobotAction):
            self._step(TripStep(ROBOT, int(event.action)))
        elif isinstance(event, RiderIntention):
            self._intention = int(event.intention)
        elif isinstance(event, ScooterAction):
            context = previous_intention_state(self._last_stated)
            self._step(TripStep(SCOOTER, int(event.action), self._intention, context))
            if self._intention is not None:
                self._last_stated = self._intention
            self._intention = None
        elif isinstance(event, RiderReport):
            lik = report_likelihood(event.wellbeing, event.trust, self.report)
            if lik is not None:
                if self.steps:
                    self._after = lik if self._after is None else self._after * lik
                else:
                    self.before = lik if self.before is None else self.before * lik
        elif isinstance(event, DecisionTimeout):
            self._flush()
            self.truncated = True
        elif not isinstance(event, Contributor):
            raise ValueError(f"a trip records robot, scooter, intention and report events, not {event!r}")

    def _step(self, step: TripStep) -> None:
        self._flush()
        self.steps.append(step)

    def _flush(self) -> None:
        """Attach the reports since the last step to it."""
        if self._after is not None and self.steps:
            last = self.steps[-1]
            self.steps[-1] = TripStep(last.contributor, last.action, last.intention, last.context, self._after)
        self._after = None

    def trip(self) -> Trip:
        self._flush()
        return Trip(tuple(self.steps), self.before)


class RiderSession:
    """The population model, the store and the strength ``s`` of one node."""

    def __init__(self, store_path: str | os.PathLike, population: WBTModel, strength: float) -> None:
        check_strength(strength)
        self.store = RiderStore(store_path)
        self.population = population
        self.population_compiled = CompiledModel.from_model(population)
        self.strength = strength

    def trip_model(self, rider_id: str | None) -> CompiledModel:
        """The model a trip of ``rider_id`` runs on (None or "": the population's)."""
        if not rider_id:
            return self.population_compiled
        counts = self.store.counts(rider_id, self.population)
        model = rider_model(self.population, counts, self.strength)
        return self.population_compiled if model is self.population else CompiledModel.from_model(model)

    def end_trip(self, rider_id: str | None, trip_id: str, compiled: CompiledModel, trip: Trip) -> bool:
        """Smooth the ended trip under the model it ran on and add it to the rider's row
        (False: no rider, an empty trip, or this trip id already recorded)."""
        if not rider_id or not trip.steps:
            return False
        counts = smooth_trip(compiled, trip).counts
        return self.store.record_trip(rider_id, trip_id, counts, self.population)

    def close(self) -> None:
        self.store.close()
