"""The baselines fitted on each fold's training riders: a repeat's held-out predictions.

The baselines, each in its own module of this subpackage (definitions and why they are built
as they are): ``persistence`` and ``majority`` (per condition) in :mod:`.simple`; ``logistic``
(multinomial logistic regression, solved in numpy) in :mod:`.logistic`; ``beta_reputation``
(trust only, after Guo and Yang 2020) in :mod:`.beta_reputation`; their shared inputs in
:mod:`.features` and the prediction store they fill in :mod:`.store`.  This module fits them
on each fold's training riders and yields a repeat's held-out predictions
(:func:`repeat_predictions`, what the evaluation calls).
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from ...model.definition import N_BINS
from ..crossval.predictions import ScoredRows
from ..data.event_arrays import EventArrays
from .beta_reputation import BetaFolds
from .features import N_CONDITIONS, Features
from .logistic import LogisticBaseline
from .simple import frequency_by_condition, persistence_bins, persistence_intention
from .store import ensure_store


def predict_fold(
    feats: Features, ev: EventArrays, scored: ScoredRows, fold_of_group: np.ndarray, f: int, store: dict
) -> None:
    """Fit the frequency baselines (persistence, majority; the logistic regression and the Beta
    reputation fit all folds at once) on the riders outside fold ``f`` and predict its scored events.

    ``store[(name, setting)]`` is a :class:`.store.PartialPredictions` over the scored rows, filled
    in place fold by fold.
    """
    in_test = {k: fold_of_group[ev.group[getattr(scored, k)]] == f for k in ("w", "t", "i")}
    ensure_store(store, scored)
    for key, truth, prev in (("w", ev.w, ev.w_prev), ("t", ev.t, ev.t_prev)):
        rows = getattr(scored, key)
        test, train = rows[in_test[key]], rows[~in_test[key]]
        mask = in_test[key]
        getattr(store[("persistence", "one_step")], key)[mask] = persistence_bins(prev[test], prev[train], truth[train])
        freq = frequency_by_condition(feats.condition[test], feats.condition[train], truth[train], N_CONDITIONS, N_BINS)
        getattr(store[("majority", "one_step")], key)[mask] = freq
        getattr(store[("majority", "open_loop")], key)[mask] = freq
    rows = scored.i
    mask = in_test["i"]
    test, train = rows[mask], rows[~mask]
    y = ev.intention
    if len(rows):
        store[("persistence", "one_step")].i[mask] = persistence_intention(
            feats.prev_intention[test], feats.prev_intention[train], y[train]
        )
        cond_te, cond_tr = feats.prev_condition[test] + 1, feats.prev_condition[train] + 1
        freq = frequency_by_condition(cond_te, cond_tr, y[train], N_CONDITIONS + 1, 2)[:, 1]
        store[("majority", "one_step")].i[mask] = freq
        store[("majority", "open_loop")].i[mask] = freq


def repeat_predictions(
    feats: Features, ev: EventArrays, scored: ScoredRows, folds: list[np.ndarray], n_folds: int
) -> Iterator[dict]:
    """Every baseline's held-out predictions, repeat by repeat, for the fold assignments ``folds``.

    Yields one store ``{(name, setting): PartialPredictions}`` per repeat (the store is reused:
    score it before asking for the next).  The logistic regressions of all repeats are fitted
    first, in batches (:meth:`LogisticBaseline.fit_all`); the Beta fits run repeat by repeat,
    each starting from the previous repeat's optimum.
    """
    logistic = LogisticBaseline(feats, ev, scored)
    fitted = logistic.fit_all(folds, n_folds)
    beta = BetaFolds(feats, ev, scored)
    store: dict = {}
    for r, fold_of_group in enumerate(folds):
        for f in range(n_folds):
            predict_fold(feats, ev, scored, fold_of_group, f, store)
        logistic.fill(fitted[r], store)
        beta.predict_repeat(fold_of_group, n_folds, store, scored)
        yield store
