"""Held-out predictions of the scored events: which events are scored, and where their predictions go.

Scored events are those with a previous event and a measured previous state (the first event
of a rider has no measured previous state, see :mod:`wbt_ros.fitting.estimators.transitions`), with the target measured.
Each fold's model predicts its test riders' events in both settings (:mod:`.one_step`,
:mod:`.open_loop`; for all folds of a repeat at once, :mod:`.fold_kernels`); a repeat's
predictions cover every scored event exactly once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...model.definition import N_BINS
from ..data.event_arrays import EventArrays

TARGETS = ("wellbeing", "trust", "intention")
SETTINGS = ("one_step", "open_loop")


@dataclass
class Predictions:
    """Predictive distributions for the scored rows of one setting (filled fold by fold)."""

    w: np.ndarray  # (n_rows_w, 6)
    t: np.ndarray  # (n_rows_t, 6)
    i: np.ndarray  # (n_rows_i,) P(intention = yield)

    @classmethod
    def empty(cls, scored: ScoredRows) -> Predictions:
        return cls(np.zeros((len(scored.w), N_BINS)), np.zeros((len(scored.t), N_BINS)), np.zeros(len(scored.i)))


@dataclass(frozen=True)
class ScoredRows:
    """Row indices of the events scored for each target (a previous measured state exists)."""

    w: np.ndarray
    t: np.ndarray
    i: np.ndarray

    @classmethod
    def of(cls, ev: EventArrays) -> ScoredRows:
        base = (ev.prev >= 0) & (ev.w_prev >= 0) & (ev.t_prev >= 0)
        return cls(
            np.flatnonzero(base & (ev.w >= 0)),
            np.flatnonzero(base & (ev.t >= 0)),
            np.flatnonzero(base & ev.scooter & (ev.intention >= 0)),
        )


def scored_positions(n_rows: int, rows: np.ndarray) -> np.ndarray:
    """Index of each event row inside ``rows`` (-1 where absent): maps rows to scored arrays."""
    out = np.full(n_rows, -1)
    out[rows] = np.arange(len(rows))
    return out
