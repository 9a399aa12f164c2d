"""The multinomial logistic-regression baseline and its numpy solver (single, count and batched fold fits).

``logistic``: multinomial logistic regression on one-hot inputs: scikit-learn's
``LogisticRegression(C=1)`` objective (L2 on the coefficients, intercepts free), solved by
Newton's method in numpy because 3000 scikit-learn fits per run cost ~25 s of overhead;
a test pins the probabilities to scikit-learn's.
One-step: previous w and t bins plus the event's condition; open loop: the event's
condition, its position and the counts so far of robot yields, aligned and misaligned
scooter events (what the open-loop model sees).  Probabilities are floored at 1e-3 per bin
so an unseen class in a training fold does not cost ``-log(1e-10)``.

Fits are done on aggregated rows (unique input combinations with counts), which makes a
scikit-learn fit a few milliseconds.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import csr_matrix

from ...model.definition import N_BINS
from .features import Features
from .store import ensure_store

#: Probability floor per class of every logistic prediction (see the module docstring).
LR_FLOOR = 1e-3


def _design(x: np.ndarray) -> np.ndarray:
    return np.hstack([x, np.ones((len(x), 1))])


def fit_logistic(
    x: np.ndarray,
    y: np.ndarray,
    weight: np.ndarray,
    card: int,
    c: float = 1.0,
    theta: np.ndarray | None = None,
    tol: float = 1e-10,
    max_iter: int = 50,
) -> np.ndarray:
    """scikit-learn's ``LogisticRegression(C=c)`` objective, solved by damped Newton in numpy.

    Minimises ``c * sum_i weight_i * (-log p_i[y_i]) + 0.5 * ||coef||^2`` (intercepts not
    penalised): a softmax over ``card`` classes, or for ``card == 2`` the binary model with one
    coefficient vector -- the two parameterisations scikit-learn uses.  Why not call
    scikit-learn: its per-fit overhead (~8 ms) times 3000 fits per run broke the time budget;
    ``tests/test_evaluate.py`` pins these probabilities to scikit-learn's.  Returns
    ``theta`` of shape ``(n_features + 1, card)`` (binary: ``(n_features + 1, 1)``).
    """
    counts = np.zeros((len(y), card))
    counts[np.arange(len(y)), y] = weight
    return fit_logistic_counts(x, counts, c, theta, tol, max_iter)


def fit_logistic_counts(
    x: np.ndarray,
    counts: np.ndarray,
    c: float = 1.0,
    theta: np.ndarray | None = None,
    tol: float = 1e-10,
    max_iter: int = 50,
) -> np.ndarray:
    """:func:`fit_logistic` on rows of distinct inputs ``x`` with class counts ``counts`` (n, card).

    The same objective as one row per (input, class) with its count as weight, with fewer rows:
    the Newton step's cost is in the ``(n, D*K)`` products.
    """
    card = counts.shape[1]
    xd = _design(x)
    n_feat = xd.shape[1]
    k = 1 if card == 2 else card
    penal = np.ones(n_feat)
    penal[-1] = 0.0
    theta = np.zeros((n_feat, k)) if theta is None else theta.copy()
    total = counts.sum(axis=1)
    target = counts[:, 1:2] if card == 2 else counts
    seen = counts > 0

    def objective(th):
        p = _probs(xd, th, card)
        logp = np.log(np.clip(p, 1e-300, None), where=seen, out=np.zeros_like(p))
        return -c * np.sum(counts * logp) + 0.5 * np.sum(penal[:, None] * th**2)

    value = objective(theta)
    for _ in range(max_iter):
        p = _probs(xd, theta, card)
        pk = p[:, 1:2] if card == 2 else p
        grad = c * xd.T @ (total[:, None] * pk - target) + penal[:, None] * theta
        if card == 2:
            w = total * pk[:, 0] * (1.0 - pk[:, 0])
            hess = c * (xd.T * w) @ xd + np.diag(penal)
        else:
            # sum_n N_n (diag(p_n) - p_n p_n^T) (x) x_n x_n^T without an (n, D*K*K) intermediate
            z = (xd[:, :, None] * pk[:, None, :]).reshape(len(xd), n_feat * k)  # (n, D*K)
            zw = z.T * total
            hess = -zw @ z
            blocks = (zw @ xd).reshape(n_feat, k, n_feat)  # [d, k, e]
            h4 = hess.reshape(n_feat, k, n_feat, k)
            for j in range(k):
                h4[:, j, :, j] += blocks[:, j, :]
            hess = c * hess + np.diag(np.repeat(penal, k))
        hess += 1e-9 * np.eye(n_feat * k)  # softmax intercepts: shift-invariant direction
        step = np.linalg.solve(hess, grad.reshape(-1)).reshape(n_feat, k)
        decrement = float(grad.reshape(-1) @ step.reshape(-1))  # Newton decrement^2
        if 0.5 * decrement <= 1e-3 * tol * max(1.0, abs(value)):
            # the quadratic model promises less than the stopping tolerance: one full step
            # lands within rounding of the optimum, no line search needed
            return theta - step
        t = 1.0
        while True:
            candidate = theta - t * step
            new_value = objective(candidate)
            if new_value <= value or t < 1e-6:
                break
            t *= 0.5
        theta, improvement, value = candidate, value - new_value, new_value
        if improvement <= tol * max(1.0, abs(value)):
            break
    return theta


def fit_logistic_folds(
    x: np.ndarray,
    counts: np.ndarray,
    c: float = 1.0,
    theta: np.ndarray | None = None,
    tol: float = 1e-10,
    max_iter: int = 50,
    chord_counts: np.ndarray | None = None,
    chord_steps: int = 3,
) -> np.ndarray:
    """:func:`fit_logistic_counts` for several folds at once: ``counts`` is (folds, n, card).

    Every fold's rows are the same distinct inputs ``x`` (a fold's absent inputs have zero
    counts, which add nothing to its objective), so one batched Newton iteration serves all
    folds; each fold stops by its own criterion, exactly as a separate fit would.  Why: the
    3000 small fits of a 5 x 100 evaluation were dominated by per-call overhead.

    ``chord_counts`` (1, n, card): the counts the common start ``theta`` was fitted on.  Then the
    folds first take ``chord_steps`` steps with that fit's Hessian (inverted once for all folds;
    a fold's counts differ from it by one 20 % removal, so the steps contract fast), which leaves
    the Newton iterations (one ``(D K)^2`` solve per fold each) about half of their work.
    Returns ``theta`` (folds, n_features + 1, K).
    """
    n_folds, n, card = counts.shape
    xd = _design(x)
    n_feat = xd.shape[1]
    k = 1 if card == 2 else card
    penal = np.ones(n_feat)
    penal[-1] = 0.0
    theta = np.zeros((n_folds, n_feat, k)) if theta is None else theta.copy()
    total = counts.sum(axis=2)  # (F, n)
    target = counts[:, :, 1:2] if card == 2 else counts
    seen = counts > 0
    ridge = np.diag(np.repeat(penal, k)) + 1e-9 * np.eye(n_feat * k)
    pairs = _feature_pairs(xd) if card > 2 else None

    def probs(th):
        # one (n, D) x (D, F K) product for all folds (not F small ones)
        z = (xd @ th.transpose(1, 0, 2).reshape(n_feat, -1)).reshape(n, len(th), k).transpose(1, 0, 2)  # (F, n, k)
        if card == 2:
            p1 = 1.0 / (1.0 + np.exp(-z[:, :, 0]))
            return np.stack([1.0 - p1, p1], axis=2)
        z = z - z.max(axis=2, keepdims=True)
        e = np.exp(z)
        return e / e.sum(axis=2, keepdims=True)

    def objective(th, cnt, sn):
        logp = np.log(np.clip(probs(th), 1e-300, None), where=sn, out=np.zeros(cnt.shape))
        return -c * np.sum(cnt * logp, axis=(1, 2)) + 0.5 * np.sum(penal[None, :, None] * th**2, axis=(1, 2))

    def gradient(th, pk, tot, tgt):
        r = (tot[:, :, None] * pk - tgt).transpose(1, 0, 2).reshape(n, -1)  # (n, F K)
        return c * (xd.T @ r).reshape(n_feat, len(th), k).transpose(1, 0, 2) + penal[None, :, None] * th

    def hessian(pk, tot):
        n_act = len(pk)
        if card == 2:
            w = tot * pk[:, :, 0] * (1.0 - pk[:, :, 0])
            return c * ((xd.T[None] * w[:, None, :]) @ xd[None]) + ridge[None]
        # sum_n N_n (x_n x_n^T) (x) (diag(p_n) - p_n p_n^T): the products x_nd x_ne are mostly
        # zero (one-hot inputs), so the sum runs over the nonzero pairs only (sparse matmul)
        m = pk[:, :, :, None] * -pk[:, :, None, :]  # (A, n, K, K)
        m[:, :, np.arange(k), np.arange(k)] += pk
        m *= tot[:, :, None, None]
        hs = pairs @ m.transpose(1, 0, 2, 3).reshape(n, n_act * k * k)  # (D*D, A*K*K)
        hess = hs.reshape(n_feat, n_feat, n_act, k, k).transpose(2, 0, 3, 1, 4).reshape(n_act, n_feat * k, n_feat * k)
        return c * hess + ridge[None]

    def split(p):
        return p[:, :, 1:2] if card == 2 else p

    value = objective(theta, counts, seen)
    if chord_counts is not None and chord_steps:
        inv = np.linalg.inv(hessian(split(probs(theta[:1])), chord_counts.sum(axis=2))[0])
        chord = theta
        for _ in range(chord_steps):
            grad = gradient(chord, split(probs(chord)), total, target)
            chord = chord - (grad.reshape(n_folds, -1) @ inv.T).reshape(theta.shape)
        with np.errstate(all="ignore"):
            chord_value = objective(chord, counts, seen)
        better = chord_value <= value  # a fold the shared Hessian does not suit keeps its start
        theta[better], value[better] = chord[better], chord_value[better]
    active = np.arange(n_folds)
    for _ in range(max_iter):
        # only the folds still moving are computed: each fold's arithmetic is the same as in a
        # batch of all folds (or in a fit of its own), so the result does not depend on the batch
        th, cnt, tot, tgt, sn = theta[active], counts[active], total[active], target[active], seen[active]
        n_act = len(active)
        pk = split(probs(th))
        grad = gradient(th, pk, tot, tgt)
        step = np.linalg.solve(hessian(pk, tot), grad.reshape(n_act, -1, 1)).reshape(n_act, n_feat, k)
        old = value[active]
        # Newton decrement^2 / 2 = the quadratic model's promised decrease: once it is below the
        # tolerance the full step lands within rounding of the optimum (and the objective could
        # not tell a better point from a worse one there, so no line search)
        done = 0.5 * np.sum(grad.reshape(n_act, -1) * step.reshape(n_act, -1), axis=1) <= tol * np.maximum(
            1.0, np.abs(old)
        )
        t = np.ones(n_act)
        pending = np.flatnonzero(~done)
        candidate = th - step
        new_value = old.copy()
        while len(pending):
            trial = th[pending] - t[pending, None, None] * step[pending]
            trial_value = objective(trial, cnt[pending], sn[pending])
            accept = (trial_value <= old[pending]) | (t[pending] < 1e-6)
            candidate[pending[accept]], new_value[pending[accept]] = trial[accept], trial_value[accept]
            t[pending[~accept]] *= 0.5
            pending = pending[~accept]
        improvement = old - new_value
        theta[active], value[active] = candidate, new_value
        active = active[~done & ~(improvement <= tol * np.maximum(1.0, np.abs(new_value)))]
        if not len(active):
            break
    return theta


def _feature_pairs(xd: np.ndarray):
    """Sparse ``(D * D, n)`` matrix of the products ``x_nd * x_ne`` of a design's rows (nonzero only)."""
    n, d = xd.shape
    rows, cols = np.nonzero(xd)
    pair_rows, pair_idx, values = [], [], []
    for r in range(n):
        nz = cols[rows == r]
        de = (nz[:, None] * d + nz[None, :]).reshape(-1)
        pair_rows.append(np.full(len(de), r))
        pair_idx.append(de)
        values.append((xd[r, nz][:, None] * xd[r, nz][None, :]).reshape(-1))
    return csr_matrix((np.concatenate(values), (np.concatenate(pair_idx), np.concatenate(pair_rows))), shape=(d * d, n))


def logistic_folds(
    x_distinct: np.ndarray,
    inverse: np.ndarray,
    y: np.ndarray,
    fold: np.ndarray,
    n_folds: int,
    card: int,
    warm: dict | None = None,
    key=None,
) -> np.ndarray:
    """Every fold's logistic regression fitted on the other folds, predicting its own rows.

    ``x_distinct``: the distinct inputs of all rows; ``inverse``: each row's input; ``y``:
    each row's class; ``fold``: each row's fold.  Returns (rows, card) probabilities floored at
    :data:`LR_FLOOR`.  ``warm[key]`` keeps the common start of every fold's fit.
    """
    test = np.zeros((n_folds, len(x_distinct), card))
    np.add.at(test, (fold, inverse, y), 1.0)
    total = test.sum(axis=0, keepdims=True)
    train = total - test
    if warm is not None and key not in warm:
        # every fold of every repeat starts from the fit on 4/5 of all counts: one 20 % removal away
        # from each fold's optimum (a previous fold's fit is two removals away)
        warm[key] = fit_logistic_folds(x_distinct, total * (n_folds - 1) / n_folds)
    theta0 = None if warm is None else np.repeat(warm[key], n_folds, axis=0)
    theta = fit_logistic_folds(x_distinct, train, theta=theta0)
    xd = _design(x_distinct)
    out = np.empty((len(y), card))
    for f in range(n_folds):
        rows = fold == f
        out[rows] = _probs(xd, theta[f], card)[inverse[rows]]
    return (out + LR_FLOOR) / (1.0 + card * LR_FLOOR)


def _probs(xd: np.ndarray, theta: np.ndarray, card: int) -> np.ndarray:
    z = xd @ theta
    if card == 2:
        p1 = 1.0 / (1.0 + np.exp(-z[:, 0]))
        return np.column_stack([1.0 - p1, p1])
    z -= z.max(axis=1, keepdims=True)
    e = np.exp(z)
    return e / e.sum(axis=1, keepdims=True)


def logistic(
    x_train, y_train, x_test, card: int, codes_train, codes_test, warm: dict | None = None, key=None
) -> np.ndarray:
    """Multinomial LR fitted on the distinct inputs with their class counts.

    ``warm[key]`` keeps the previous fold's coefficients to start the next fit (same optimum,
    fewer Newton steps).  Probabilities are floored at :data:`LR_FLOOR` per class.
    """
    _, first, inverse = np.unique(codes_train, return_index=True, return_inverse=True)
    counts = np.zeros((len(first), card))
    np.add.at(counts, (inverse.reshape(-1), y_train), 1.0)
    theta0 = None if warm is None else warm.get((key, x_train.shape[1]))
    theta = fit_logistic_counts(x_train[first], counts, theta=theta0)
    if warm is not None:
        warm[(key, x_train.shape[1])] = theta
    _, tfirst, tinv = np.unique(codes_test, return_index=True, return_inverse=True)
    out = _probs(_design(x_test[tfirst]), theta, card)[tinv]
    return (out + LR_FLOOR) / (1.0 + card * LR_FLOOR)


class LogisticBaseline:
    """The logistic-regression baseline of every (target, setting), all folds of a repeat at once.

    The distinct inputs of each target's scored rows and their design matrices are built once
    per evaluation; per repeat only the fold counts change.
    """

    def __init__(self, feats: Features, ev, scored):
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

    def predict_repeat(self, fold_of_group: np.ndarray, n_folds: int, store: dict, scored) -> None:
        ensure_store(store, scored)
        for key, setting, card, x, inverse, y, group in self.parts:
            p = logistic_folds(x, inverse, y, fold_of_group[group], n_folds, card, self.warm, (key, setting))
            target = store[("logistic", setting)]
            if key == "i":
                target.i[:] = p[:, 1]
            else:
                getattr(target, key)[:] = p

    def fit_all(self, folds: list[np.ndarray], n_folds: int, chunk: int = 100) -> list[dict]:
        """Every fold of every repeat fitted in a few batched Newton runs (``chunk`` folds each).

        Returns per repeat ``{(key, setting): (rows, card) probabilities}``.  The same numbers as
        :meth:`predict_repeat` repeat by repeat (every fold starts from the same common fit and
        stops by its own criterion, and a fold's arithmetic does not depend on the batch), with
        100x fewer Python-level Newton iterations.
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
            xd = _design(x)
            for r in range(n_rep):
                p = np.empty((len(y), card))
                for f in range(n_folds):
                    rows = fold[r] == f
                    p[rows] = _probs(xd, theta[r * n_folds + f], card)[inverse[rows]]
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
