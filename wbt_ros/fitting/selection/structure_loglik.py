"""Held-out log-likelihood of the paper's two structures and of the alternatives to them.

Per repeat, the sum over its test folds of the log-probability of the test riders' rider
variables (the t[k-1], w[k-1] roots, i[k], t[k], w[k]) under each fold's refit; every CPD's
per-fold value is computed once for all repeats and shared by every structure that has it
(:func:`wbt_ros.fitting.estimators.structures.entry_logliks`).  The winner of each network is
the structure with the best mean over repeats.
"""

from __future__ import annotations

import numpy as np

from ..crossval.fold_models import ROW_KEY
from ..crossval.scoring import collect, summarise
from ..estimators.structures import ALL_STRUCTURES, ALTERNATIVES, CountLayout, Prior, entry_logliks, loglik_from_counts
from ..paper.reported import PAPER_LOGLIK

NETWORKS = ("r_dbn", "o_dbn")
DESCRIPTION = (
    "held-out log-likelihood (nats) of the rider variables (t[k-1], w[k-1] roots, i[k], "
    "t[k], w[k]) summed over the test folds of one repeat; mean and 95% interval over "
    "repeats"
)


def structure_loglik(
    tests_seen: list[np.ndarray],
    total: np.ndarray,
    layout: CountLayout,
    prior: Prior,
    folds: int,
    rows_per_network: dict[str, int],
) -> dict:
    """The ``loglik`` part of the evaluation result.

    ``tests_seen``: each repeat's ``(folds, cells)`` test counts; ``total``: all riders' counts;
    ``rows_per_network``: the transitions each network scores (recorded beside the values).
    """
    structure_keys = {s.name: [(ROW_KEY[s.network], spec) for spec in s.cpds] for s in ALL_STRUCTURES}
    store: dict = {}
    test_all = np.concatenate(tests_seen)
    per_entry = entry_logliks(total[None, :] - test_all, test_all, layout, prior)
    for r in range(len(tests_seen)):
        fold_ll = {e: v[r * folds : (r + 1) * folds] for e, v in per_entry.items()}
        for name, keys in structure_keys.items():
            # the train counts are not read when the per-entry values are given
            value = loglik_from_counts(test_all[:folds], test_all[:folds], layout, keys, prior, fold_ll).sum()
            collect(store, (name,), float(value))
    ll = summarise(store)
    loglik: dict = {
        network: {**ll[network], "paper": PAPER_LOGLIK[network], "transitions": rows_per_network[network]}
        for network in NETWORKS
    }
    loglik["alternatives"] = {}
    for s in ALTERNATIVES:
        loglik["alternatives"][s.name] = {
            **ll[s.name],
            "network": s.network,
            "description": s.description,
            "delta_vs_paper_structure": ll[s.name]["mean"] - ll[s.network]["mean"],
        }
    winners: dict[str, str] = {}
    for network in NETWORKS:
        candidates = {network: ll[network]["mean"]}
        candidates.update({s.name: ll[s.name]["mean"] for s in ALTERNATIVES if s.network == network})
        winners[network] = max(candidates, key=candidates.__getitem__)
    loglik["winner"] = winners
    loglik["description"] = DESCRIPTION
    return loglik
