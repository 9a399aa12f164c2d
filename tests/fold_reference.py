"""Fold-by-fold references the tests pin the batched cross-validation code to (not used by wbt_ros).

The evaluation compiles, predicts and fits every fold of a repeat at once
(:mod:`wbt_ros.fitting.crossval.fold_kernels`, :mod:`wbt_ros.fitting.baselines.logistic`); these
are the same computations one fold (or one repeat) at a time, through the engine's
``CompiledModel`` and the plain settings (:mod:`wbt_ros.fitting.crossval.one_step`,
:mod:`wbt_ros.fitting.crossval.open_loop`), kept here because only the tests need them.
"""

from __future__ import annotations

import numpy as np

from wbt_ros.engine.kernel_layout import context_kernel_stack
from wbt_ros.fitting.baselines.logistic import LR_FLOOR, LogisticBaseline
from wbt_ros.fitting.crossval.one_step import one_step
from wbt_ros.fitting.crossval.open_loop import open_loop
from wbt_ros.fitting.crossval.predictions import ScoredRows
from wbt_ros.fitting.data.event_arrays import EventArrays
from wbt_ros.fitting.estimators.logistic_solver import class_probs, fit_logistic_folds, with_intercept
from wbt_ros.fitting.estimators.structures import O_DBN, R_DBN, ROOTS, CountLayout, Prior, cpd_from_counts
from wbt_ros.model.definition import N_BINS
from wbt_ros.model.model_file import WBTModel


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


def predict_fold(
    cm, ev: EventArrays, scored: ScoredRows, seq, kid, test_group: np.ndarray, row_groups, positions, preds: dict
) -> None:
    """Write ``cm``'s one-step and open-loop predictions for one fold's held-out riders into ``preds``.

    ``test_group``: boolean per rider (in the test fold); ``row_groups``: the rider of each scored
    w, t, i row; ``positions``: event row -> position among the scored w, t, i rows (-1 = not scored).
    """
    kernels = context_kernel_stack(cm)
    mw, mt, mi = (np.flatnonzero(test_group[g]) for g in row_groups)
    pw, pt, pi = one_step(cm, ev, scored.w[mw], scored.t[mt], scored.i[mi], kernels, kid)
    preds["one_step"].w[mw], preds["one_step"].t[mt], preds["one_step"].i[mi] = pw, pt, pi
    rows, ow, ot, oi = open_loop(cm, ev, np.flatnonzero(test_group), seq, kernels, kid)
    for target, pos, values in zip("wti", positions, (ow, ot, oi)):
        sel = pos[rows] >= 0
        getattr(preds["open_loop"], target)[pos[rows[sel]]] = values[sel]


def logistic_folds(
    x_distinct: np.ndarray,
    inverse: np.ndarray,
    y: np.ndarray,
    fold: np.ndarray,
    n_folds: int,
    card: int,
    warm: dict,
    key,
) -> np.ndarray:
    """One repeat's logistic regressions, each fold fitted on the other folds, predicting its own rows.

    ``x_distinct``: the distinct inputs of all rows; ``inverse``: each row's input; ``y``: each
    row's class; ``fold``: each row's fold.  Returns (rows, card) probabilities floored at
    ``LR_FLOOR``.  ``warm[key]`` keeps the common start of every fold's fit.
    """
    test = np.zeros((n_folds, len(x_distinct), card))
    np.add.at(test, (fold, inverse, y), 1.0)
    total = test.sum(axis=0, keepdims=True)
    train = total - test
    if key not in warm:
        # every fold of every repeat starts from the fit on 4/5 of all counts
        warm[key] = fit_logistic_folds(x_distinct, total * (n_folds - 1) / n_folds)
    theta = fit_logistic_folds(x_distinct, train, theta=np.repeat(warm[key], n_folds, axis=0))
    xd = with_intercept(x_distinct)
    out = np.empty((len(y), card))
    for f in range(n_folds):
        rows = fold == f
        out[rows] = class_probs(xd, theta[f], card)[inverse[rows]]
    return (out + LR_FLOOR) / (1.0 + card * LR_FLOOR)


def logistic_repeat(baseline: LogisticBaseline, fold_of_group: np.ndarray, n_folds: int) -> dict:
    """:meth:`LogisticBaseline.fit_all`'s result for one repeat, fitted repeat by repeat."""
    out = {}
    for key, setting, card, x, inverse, y, group in baseline.parts:
        out[(key, setting)] = logistic_folds(
            x, inverse, y, fold_of_group[group], n_folds, card, baseline.warm, (key, setting)
        )
    return out
