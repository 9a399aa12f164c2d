"""The parts of a configured node that a run-time change may replace, held in one place.

A new ``model_file`` replaces the timeline (and the riders, whose counts are the model's); a
new ``state_file`` replaces the store.  The node's components (:mod:`.input_path`,
:mod:`.output_path`, :mod:`.diagnostics`, :mod:`.parameter_changes`) read them here at each
call and never keep a copy, so a swap is one assignment.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..engine.tracker import BeliefTracker
from ..timeline import Timeline
from .belief_store import BeliefStore
from .diagnostics import InputCounters
from .rider_path import RiderLink


@dataclass
class NodeState:
    """``riders`` is None when ``rider_store`` is empty: then nothing rider-related runs at all."""

    timeline: Timeline
    store: BeliefStore
    riders: RiderLink | None
    counters: InputCounters
    #: The model file in use (expanded), as the ready line and /diagnostics name it.
    model_path: str

    @property
    def tracker(self) -> BeliefTracker:
        return self.timeline.tracker

    def save(self) -> None:
        """Snapshot the timeline as soon as the committer can (``~/reset``, a new model)."""
        if self.store.enabled:
            self.store.needs_snapshot = True
            self.store.snapshot_if_due(self.timeline)
