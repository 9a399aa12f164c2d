"""Per-fold models from counts: the layout of the tables every fold refits.

Why counts: a fold's training counts are the total minus its test riders' counts
(:func:`wbt_ros.fitting.estimators.structures.count_matrix`), and a CPD is a function of its counts only, so refitting a
fold is one subtraction and a normalisation (the formula of pgmpy's ``BayesianEstimator``,
pinned in ``tests/test_evaluate.py``).  :mod:`.fold_kernels` turns a fold's counts into the
engine's compiled matrices for all folds at once.
"""

from __future__ import annotations

from ..estimators.structures import ALL_STRUCTURES, ROOTS, CountLayout

ROW_KEY = {"r_dbn": "r", "o_dbn": "o"}


def count_layout() -> CountLayout:
    """Every table the evaluation counts: the model's CPDs and every candidate structure's."""
    entries = [("initial", s) for s in ROOTS]
    for structure in ALL_STRUCTURES:
        for spec in structure.cpds:
            entry = (ROW_KEY[structure.network], spec)
            if entry not in entries:
                entries.append(entry)
    return CountLayout(tuple(entries))
