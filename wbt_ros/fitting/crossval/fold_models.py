"""Per-fold models from counts: the tables every fold refits, and the rider model built from them.

Why counts: a fold's training counts are the total minus its test riders' counts
(:func:`wbt_ros.fitting.estimators.structures.count_matrix`), and a CPD is a function of its counts only, so refitting a
fold is one subtraction and a normalisation (the formula of pgmpy's ``BayesianEstimator``,
pinned in ``tests/test_evaluate.py``).
"""

from __future__ import annotations

import numpy as np

from ...model.definition import N_BINS
from ...model.model_file import WBTModel
from ..estimators.structures import ALL_STRUCTURES, O_DBN, R_DBN, ROOTS, CountLayout, Prior, cpd_from_counts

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


def model_from_counts(counts: np.ndarray, layout: CountLayout, prior: Prior) -> WBTModel:
    """The rider part of a fitted model from one count vector; wO tables are uniform.

    wO is not evaluated (never measured), so the fold models do not need the role-swapped
    wO tables of the shipped model.
    """

    def cpd(key, spec):
        return cpd_from_counts(counts[slice(*_entry_bounds(layout, key, spec))], spec, prior)

    uniform = np.full
    cpds = {
        "initial": {
            "t[k-1]": cpd("initial", ROOTS[0]),
            "w[k-1]": cpd("initial", ROOTS[1]),
            "wO[k-1]": uniform(N_BINS, 1.0 / N_BINS),
        },
        "r_dbn": {s.variable: cpd("r", s) for s in R_DBN.cpds[2:]},
        "o_dbn": {s.variable: cpd("o", s) for s in O_DBN.cpds[2:]},
    }
    cpds["r_dbn"]["wO[k]"] = uniform((N_BINS, N_BINS, 2), 1.0 / N_BINS)
    cpds["o_dbn"]["wO[k]"] = uniform((N_BINS, N_BINS), 1.0 / N_BINS)
    return WBTModel(cpds=cpds, metadata={"origin": "evaluation fold (counts)", "prior": prior.as_dict()})


def _entry_bounds(layout: CountLayout, key: str, spec) -> tuple[int, int]:
    n = layout.index_of(key, spec)
    offs = layout.offsets
    return int(offs[n]), int(offs[n + 1])
