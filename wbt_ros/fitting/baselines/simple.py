"""Persistence and majority per condition: the baselines that are frequencies of the training fold.

* ``persistence`` (one-step only): the bin is unchanged since the previous event (intention:
  the rider's previous stated intention).  Its distribution mixes that bin with a uniform
  one; the mixing weight is the maximum-likelihood value on the training fold.
* ``majority``: per condition, the training-fold frequencies (Laplace-smoothed) -- the
  majority bin is their argmax.  Condition of w/t: contributor, action and alignment (or
  "intention not asked"); of intention: the previous event's condition.  It uses no rider
  state, so its one-step and open-loop predictions are the same.
"""

from __future__ import annotations

import numpy as np

from ...model.definition import N_BINS


def persistence_bins(prev_bins: np.ndarray, train_prev: np.ndarray, train_truth: np.ndarray) -> np.ndarray:
    same = float(np.mean(train_prev == train_truth)) if len(train_truth) else 1.0
    lam = min(1.0, (1.0 - same) * N_BINS / (N_BINS - 1))
    out = np.full((len(prev_bins), N_BINS), lam / N_BINS)
    out[np.arange(len(prev_bins)), prev_bins] += 1.0 - lam
    return out


def persistence_intention(prev_i, train_prev_i, train_truth) -> np.ndarray:
    known = train_prev_i >= 0
    same = float(np.mean(train_prev_i[known] == train_truth[known])) if known.any() else 1.0
    lam = min(1.0, (1.0 - same) * 2.0)
    base = (np.sum(train_truth == 1) + 1.0) / (len(train_truth) + 2.0)
    return np.where(prev_i >= 0, (1.0 - lam) * prev_i + lam * 0.5, base)


def frequency_by_condition(cond_test, cond_train, truth_train, n_cond: int, card: int) -> np.ndarray:
    counts = np.ones((n_cond, card))
    np.add.at(counts, (cond_train, truth_train), 1.0)
    return (counts / counts.sum(axis=1, keepdims=True))[cond_test]
