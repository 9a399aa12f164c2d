"""Metrics of a repeat's predictions, and their summary over repeats.

A repeat's metrics are pooled over its test folds (every scored event predicted once); the
report gives the mean and the 2.5-97.5 percentile interval over repeats (the spread due to the
fold assignment, not the sampling uncertainty of the riders).
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np

from ..data.event_arrays import EventArrays
from . import metrics as M
from .predictions import ScoredRows


def score(pred, ev: EventArrays, scored: ScoredRows, fold_i: np.ndarray | None = None) -> dict[str, dict[str, float]]:
    """Metrics pooled over a repeat's test folds; ``fold_i`` (fold of each scored intention row)
    adds ``auc_per_fold``, the mean of the folds' own AUCs (pooling scores of different fold
    models biases a ranking metric).

    ``pred``: a :class:`~.predictions.Predictions`, or a baseline's
    :class:`~wbt_ros.fitting.baselines.store.PartialPredictions` whose missing targets (None) are left out.
    """
    out = {}
    if pred.w is not None:
        out["wellbeing"] = M.bin_metrics(pred.w, ev.w[scored.w])
    if pred.t is not None:
        out["trust"] = M.bin_metrics(pred.t, ev.t[scored.t])
    if pred.i is not None and len(scored.i):
        out["intention"] = M.intention_metrics(pred.i, ev.intention[scored.i])
        if fold_i is not None:
            out["intention"]["auc_per_fold"] = M.per_fold_auc(pred.i, ev.intention[scored.i], fold_i)
    return out


def collect(store: dict, path: tuple, value: float) -> None:
    node = store
    for p in path[:-1]:
        node = node.setdefault(p, {})
    node.setdefault(path[-1], []).append(value)


def flatten(d: dict, prefix: tuple = ()) -> Iterator[tuple[tuple, Any]]:
    for k, v in d.items():
        if isinstance(v, dict):
            yield from flatten(v, prefix + (k,))
        else:
            yield prefix + (k,), v


def summarise(store: dict) -> dict:
    """Lists of per-repeat values -> {mean, ci_low, ci_high} (same nesting)."""
    out: dict = {}
    for key, values in store.items():
        out[key] = summarise(values) if isinstance(values, dict) else M.interval(values)
    return out
