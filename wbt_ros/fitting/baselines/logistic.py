"""The multinomial logistic-regression baseline, every fold of every repeat at once.

``logistic``: multinomial logistic regression on one-hot inputs: scikit-learn's
``LogisticRegression(C=1)`` objective (L2 on the coefficients, intercepts free), solved by
Newton's method in numpy (:mod:`..estimators.logistic_solver`) because 3000 scikit-learn fits per run cost
~25 s of overhead; a test pins the probabilities to scikit-learn's.
One-step: previous w and t bins plus the event's condition; open loop: the event's
condition, its position and the counts so far of robot yields, aligned and misaligned
scooter events (what the open-loop model sees).  Probabilities are floored at 1e-3 per bin
so an unseen class in a training fold does not cost ``-log(1e-10)``.

Fits are done on aggregated rows (unique input combinations with counts): the distinct inputs
of each target's scored rows are found once per evaluation; per repeat only the fold counts
change.
"""

from __future__ import annotations

import numpy as np

from ...model.definition import N_BINS
from ..crossval.predictions import ScoredRows
from ..data.event_arrays import EventArrays
from ..estimators.logistic_solver import class_probs, fit_logistic_folds, with_intercept
from .features import Features

#: Probability floor per class of every logistic prediction (see the module docstring).
LR_FLOOR = 1e-3


class LogisticBaseline:
    """The logistic-regression baseline of every (target, setting), all folds of a repeat at once.

    The distinct inputs of each target's scored rows and their design matrices are built once
    per evaluation; per repeat only the fold counts change.
    """

    def __init__(self, feats: Features, ev: EventArrays, scored: ScoredRows):
        self.parts = []
        for key, truth, card, codes in (
            ("w", ev.w, N_BINS, {"one_step": feats.one_step_code, "open_loop": feats.open_code}),
            ("t", ev.t, N_BINS, {"one_step": feats.one_step_code, "open_loop": feats.open_code}),
            ("i", ev.intention, 2, {"one_step": feats.one_step_i_code, "open_loop": feats.open_i_code}),
        ):
            rows = getattr(scored, key)
            if not len(rows):
                continue
            for setting in ("one_step", "open_loop"):
                _, first, inverse = np.unique(codes[setting][rows], return_index=True, return_inverse=True)
                x = feats.one_hot_inputs(ev, rows[first], setting, key)
                self.parts.append((key, setting, card, x, inverse.reshape(-1), truth[rows], ev.group[rows]))
        self.warm: dict = {}
        #: chord steps before Newton, and the stopping tolerance (see :func:`fit_logistic_folds`)
        self.chord_steps = 15
        self.tol = 1e-14

    def fit_all(self, folds: list[np.ndarray], n_folds: int, chunk: int = 100) -> list[dict]:
        """Every fold of every repeat fitted in a few batched Newton runs (``chunk`` folds each).

        Returns per repeat ``{(key, setting): (rows, card) probabilities}``.  The same numbers as
        fitting repeat by repeat (every fold starts from the same common fit and stops by its own
        criterion, and a fold's arithmetic does not depend on the batch; ``tests/fold_reference.py``
        keeps the repeat-by-repeat fit the tests compare it with), with 100x fewer Python-level
        Newton iterations.
        """
        n_rep = len(folds)
        out: list[dict] = [{} for _ in range(n_rep)]
        for key, setting, card, x, inverse, y, group in self.parts:
            fold = np.stack([f[group] for f in folds])  # (R, rows)
            test = np.zeros((n_rep * n_folds, len(x), card))
            slot = np.arange(n_rep)[:, None] * n_folds + fold
            np.add.at(test, (slot.reshape(-1), np.tile(inverse, n_rep), np.tile(y, n_rep)), 1.0)
            total = test[:n_folds].sum(axis=0, keepdims=True)  # every repeat's folds sum to it
            train = total - test
            wkey = (key, setting)
            if wkey not in self.warm:
                self.warm[wkey] = fit_logistic_folds(x, total * (n_folds - 1) / n_folds)
            start = total * (n_folds - 1) / n_folds
            theta = np.concatenate(
                [
                    fit_logistic_folds(
                        x,
                        train[s : s + chunk],
                        theta=np.repeat(self.warm[wkey], len(train[s : s + chunk]), axis=0),
                        tol=self.tol,
                        chord_counts=start,
                        chord_steps=self.chord_steps,
                    )
                    for s in range(0, len(train), chunk)
                ]
            )
            xd = with_intercept(x)
            for r in range(n_rep):
                p = np.empty((len(y), card))
                for f in range(n_folds):
                    rows = fold[r] == f
                    p[rows] = class_probs(xd, theta[r * n_folds + f], card)[inverse[rows]]
                out[r][wkey] = (p + LR_FLOOR) / (1.0 + card * LR_FLOOR)
        return out

    @staticmethod
    def fill(fitted: dict, store: dict) -> None:
        """Write one repeat's :meth:`fit_all` probabilities into the prediction store."""
        for (key, setting), p in fitted.items():
            target = store[("logistic", setting)]
            if key == "i":
                target.i[:] = p[:, 1]
            else:
                getattr(target, key)[:] = p
