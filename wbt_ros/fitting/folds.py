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
