"""The study's logged scooter decisions: what each policy is weighed against.

One entry per scooter decision of the tidy log (a trip = a rider): the logged action, the
stated intention, the measured state before it and the answers after it, as bins.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ...engine import batch
from ...model.discretize import likert_to_bins
from ..data.batch_log import log_matrices

if TYPE_CHECKING:
    import pandas as pd


@dataclass
class Decisions:
    """The study's scooter decisions, one entry per decision (trip = rider)."""

    trip: np.ndarray  # rider index 0..R-1
    k: np.ndarray  # event index
    action: np.ndarray  # logged scooter action
    intention: np.ndarray  # stated intention, -1 = not stated
    w_prev: np.ndarray  # measured bins before the decision (-1 = not measured)
    t_prev: np.ndarray
    y_w: np.ndarray  # measured outcome bins after it (-1 = not measured)
    y_t: np.ndarray
    last: np.ndarray  # True for each rider's last scooter decision
    n_trips: int
    context: np.ndarray  # the rider's previous stated intention before it, as an ip state (0 = none)


def log_arrays(df: pd.DataFrame) -> tuple[list[str], np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Trips of the tidy log as (trips, events) arrays, answers as bins (-1 = not measured)."""
    m = log_matrices(df)
    bins = {}
    for name in ("wellbeing", "trust"):
        v = m[name]
        out = np.full(v.shape, -1, dtype=np.int64)
        ok = ~np.isnan(v)
        out[ok] = likert_to_bins(v[ok])
        bins[name] = out
    return m["participants"], m["kind"], m["action"], m["intention"], bins["wellbeing"], bins["trust"]


def decisions_of(df: pd.DataFrame) -> tuple[Decisions, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    pids, kind, action, intention, w, t = log_arrays(df)
    rows, cols = np.nonzero(kind == batch.SCOOTER)
    prev = cols - 1
    has_prev = prev >= 0
    w_prev = np.where(has_prev, w[rows, np.maximum(prev, 0)], -1)
    t_prev = np.where(has_prev, t[rows, np.maximum(prev, 0)], -1)
    last = np.zeros(len(rows), dtype=bool)
    if len(rows):
        last[np.r_[np.flatnonzero(np.diff(rows)), len(rows) - 1]] = True
    context = np.zeros(len(rows), dtype=np.int64)
    for j in range(1, len(rows)):  # ip: the last intention stated at an earlier decision of the trip
        if rows[j] == rows[j - 1]:
            i_prev = intention[rows[j - 1], cols[j - 1]]
            context[j] = i_prev + 1 if i_prev >= 0 else context[j - 1]
    dec = Decisions(
        rows,
        cols,
        action[rows, cols],
        intention[rows, cols],
        w_prev,
        t_prev,
        w[rows, cols],
        t[rows, cols],
        last,
        len(pids),
        context,
    )
    return dec, (kind, action, intention)


def model_contexts(cm, dec: Decisions) -> np.ndarray:
    """The decisions' ip states as the compiled model ``cm`` uses them: 0 throughout for a model
    whose intention ignores ip."""
    return dec.context if cm.uses_previous_intention else np.zeros(len(dec.context), dtype=np.int64)


def every_decision_stated(df: pd.DataFrame) -> bool:
    """Did every logged scooter decision come with a stated intention (as in the study, which asked)?"""
    dec, _ = decisions_of(df)
    return bool(np.all(dec.intention >= 0))
