"""A trip's evidence as personalisation sees it: one step per event, likelihoods per slice.

The belief the engine tracks is ``P(w, t)`` over 36 joint states (index ``w * 6 + t``).  A
trip is the initial slice, then one :class:`TripStep` per event (robot or scooter), each with
the evidence seen *after* that event as a likelihood over the 36 states (a self-report, or a
measurement as hard evidence).  Stated intentions belong to the scooter step they precede.
The other road user's ``wO`` is not the rider's and is never measured: it is not part of a trip.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..engine.kernels import N_JOINT
from ..engine.report_likelihood import ReportLikelihood
from ..model.definition import N_BINS, previous_intention_state

ROBOT, SCOOTER = "robot", "scooter"
#: Longest trip accepted (events): bounds the smoothing's memory (2 x 36 floats per event).
MAX_TRIP_EVENTS = 100_000


@dataclass(frozen=True)
class TripStep:
    """One event: who acted (``ROBOT`` / ``SCOOTER``), the action (0 unyield, 1 yield), for a
    scooter event the stated intention (None = not stated) and the previous-intention context
    ``ip`` (0 none, 1 unyield, 2 yield; only models with ``i[k] | w[k-1], ip[k]`` read it),
    and ``after``: a likelihood over the 36 joint states of the slice after the event (None =
    nothing seen)."""

    contributor: str
    action: int
    intention: int | None = None
    context: int = 0
    after: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.contributor not in (ROBOT, SCOOTER):
            raise ValueError(f"contributor must be {ROBOT!r} or {SCOOTER!r}, got {self.contributor!r}")
        if self.action not in (0, 1):
            raise ValueError(f"action must be 0 or 1, got {self.action!r}")
        if self.intention is not None and (self.contributor != SCOOTER or self.intention not in (0, 1)):
            raise ValueError("an intention (0 or 1) belongs to a scooter event only")
        if self.context not in (0, 1, 2):
            raise ValueError(f"previous-intention context must be 0, 1 or 2, got {self.context!r}")
        if self.after is not None:
            _check_likelihood(self.after)


@dataclass(frozen=True)
class Trip:
    """The initial slice's likelihood (``before``, None = nothing seen) and the steps."""

    steps: tuple[TripStep, ...]
    before: np.ndarray | None = None

    def __post_init__(self) -> None:
        if len(self.steps) > MAX_TRIP_EVENTS:
            raise ValueError(f"a trip holds at most {MAX_TRIP_EVENTS} events, got {len(self.steps)}")
        if self.before is not None:
            _check_likelihood(self.before)


def _check_likelihood(vec: np.ndarray) -> None:
    if np.shape(vec) != (N_JOINT,) or not np.all(np.isfinite(vec)) or np.any(np.asarray(vec) < 0):
        raise ValueError(f"a likelihood is {N_JOINT} finite non-negative numbers over (w, t)")


def bins_likelihood(w_bin: int | None, t_bin: int | None) -> np.ndarray | None:
    """Hard evidence on the bins of ``w`` and/or ``t`` (None = not measured)."""
    if w_bin is None and t_bin is None:
        return None
    lw = np.ones(N_BINS) if w_bin is None else np.eye(N_BINS)[w_bin]
    lt = np.ones(N_BINS) if t_bin is None else np.eye(N_BINS)[t_bin]
    return np.outer(lw, lt).reshape(N_JOINT)


def report_likelihood(
    wellbeing: float | None, trust: float | None, report: ReportLikelihood | None = None
) -> np.ndarray | None:
    """A self-report on 1..7 (None = not reported) as the node's report likelihood over (w, t)."""
    report = report or ReportLikelihood()
    if wellbeing is None and trust is None:
        return None
    lw = np.ones(N_BINS) if wellbeing is None else report.likelihood(wellbeing)
    lt = np.ones(N_BINS) if trust is None else report.likelihood(trust)
    return np.outer(lw, lt).reshape(N_JOINT)


def with_previous_intentions(steps: Sequence[TripStep]) -> tuple[TripStep, ...]:
    """The steps with each scooter step's ``context`` set from the intentions stated before it
    in the trip, as the tracker keeps it (``none`` until the first stated intention)."""
    out = []
    last: int | None = None
    for step in steps:
        if step.contributor == SCOOTER:
            step = TripStep(step.contributor, step.action, step.intention, previous_intention_state(last), step.after)
            if step.intention is not None:
                last = step.intention
        out.append(step)
    return tuple(out)
