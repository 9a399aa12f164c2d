"""Participant-grouped folds: every rider in exactly one test fold of a repeat.

Grouping by rider keeps a rider's correlated events out of the training folds that score
them; the split is balanced (fold sizes differ by at most one rider) and reshuffled every
repeat by the caller's generator.
"""

from __future__ import annotations

import numpy as np


def grouped_folds(n_groups: int, folds: int, rng: np.random.Generator) -> np.ndarray:
    """Fold index of every rider: a random balanced split (sizes differ by at most one)."""
    if not 2 <= folds <= n_groups:
        raise ValueError(f"folds must be between 2 and the number of participants ({n_groups}), got {folds}")
    fold = np.empty(n_groups, dtype=np.int64)
    fold[rng.permutation(n_groups)] = np.arange(n_groups) % folds
    return fold


def fold_test_counts(fold_of_group: np.ndarray, folds: int, per_group: np.ndarray) -> np.ndarray:
    """``(folds, cells)``: each fold's test counts, the sum of its riders' rows of ``per_group``.

    A fold's training counts are then ``total - test``
    (:func:`wbt_ros.fitting.estimators.structures.count_matrix` counts every rider once).
    """
    n_groups = len(fold_of_group)
    onehot = np.zeros((folds, n_groups))
    onehot[fold_of_group, np.arange(n_groups)] = 1.0
    return onehot @ per_group
