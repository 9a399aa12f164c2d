"""The numpy solver of the logistic-regression baseline: scikit-learn's objective, many folds at once.

The objective is scikit-learn's ``LogisticRegression(C=c)``: ``c * sum_n N_n * (-log p_n[y_n]) +
0.5 * ||coef||^2`` over rows of distinct inputs with class counts ``N`` (intercepts not
penalised), a softmax over ``card`` classes or, for ``card == 2``, the binary model with one
coefficient vector -- the two parameterisations scikit-learn uses; ``tests/test_evaluate.py``
pins the probabilities to scikit-learn's.  Why not call scikit-learn: its per-fit overhead
(~8 ms) times the 3000 fits of a 5 x 100 evaluation broke the time budget, and every fold's
rows are the same distinct inputs (a fold's absent inputs have zero counts), so one batched
Newton run serves all folds, each stopping by its own criterion as a separate fit would.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import csr_matrix


def with_intercept(x: np.ndarray) -> np.ndarray:
    """The design: the inputs and a constant column (the intercept, last)."""
    return np.hstack([x, np.ones((len(x), 1))])


def class_probs(xd: np.ndarray, theta: np.ndarray, card: int) -> np.ndarray:
    """Class probabilities (n, card) of the design rows ``xd`` under one fit ``theta``."""
    z = xd @ theta
    if card == 2:
        p1 = 1.0 / (1.0 + np.exp(-z[:, 0]))
        return np.column_stack([1.0 - p1, p1])
    z -= z.max(axis=1, keepdims=True)
    e = np.exp(z)
    return e / e.sum(axis=1, keepdims=True)


@dataclass
class _FoldProblem:
    """The parts of the objective that all folds share: the design, penalties, sparse feature pairs.

    Every fold's rows are the same distinct inputs (a fold's absent inputs have zero counts), so
    the probabilities, gradients and Hessians of all folds are batched products with this design.
    """

    xd: np.ndarray  # (n, D) design with the intercept column
    card: int
    c: float

    def __post_init__(self):
        self.n, self.n_feat = self.xd.shape
        self.k = 1 if self.card == 2 else self.card
        self.penal = np.ones(self.n_feat)
        self.penal[-1] = 0.0
        self.ridge = np.diag(np.repeat(self.penal, self.k)) + 1e-9 * np.eye(self.n_feat * self.k)
        self.pairs = _feature_pairs(self.xd) if self.card > 2 else None

    def probs(self, th: np.ndarray) -> np.ndarray:
        n, n_feat, k = self.n, self.n_feat, self.k
        # one (n, D) x (D, F K) product for all folds (not F small ones)
        z = (self.xd @ th.transpose(1, 0, 2).reshape(n_feat, -1)).reshape(n, len(th), k).transpose(1, 0, 2)  # (F, n, k)
        if self.card == 2:
            p1 = 1.0 / (1.0 + np.exp(-z[:, :, 0]))
            return np.stack([1.0 - p1, p1], axis=2)
        z = z - z.max(axis=2, keepdims=True)
        e = np.exp(z)
        return e / e.sum(axis=2, keepdims=True)

    def split(self, p: np.ndarray) -> np.ndarray:
        return p[:, :, 1:2] if self.card == 2 else p

    def objective(self, th: np.ndarray, cnt: np.ndarray, sn: np.ndarray, p: np.ndarray | None = None) -> np.ndarray:
        """The objective per fold; ``p``: :meth:`probs` at ``th`` if already computed."""
        p = self.probs(th) if p is None else p
        logp = np.log(np.clip(p, 1e-300, None), where=sn, out=np.zeros(cnt.shape))
        return -self.c * np.sum(cnt * logp, axis=(1, 2)) + 0.5 * np.sum(self.penal[None, :, None] * th**2, axis=(1, 2))

    def gradient(self, th: np.ndarray, pk: np.ndarray, tot: np.ndarray, tgt: np.ndarray) -> np.ndarray:
        r = (tot[:, :, None] * pk - tgt).transpose(1, 0, 2).reshape(self.n, -1)  # (n, F K)
        grad = (self.xd.T @ r).reshape(self.n_feat, len(th), self.k).transpose(1, 0, 2)
        return self.c * grad + self.penal[None, :, None] * th

    def hessian(self, pk: np.ndarray, tot: np.ndarray) -> np.ndarray:
        n, n_feat, k, xd = self.n, self.n_feat, self.k, self.xd
        n_act = len(pk)
        if self.card == 2:
            w = tot * pk[:, :, 0] * (1.0 - pk[:, :, 0])
            return self.c * ((xd.T[None] * w[:, None, :]) @ xd[None]) + self.ridge[None]
        # sum_n N_n (x_n x_n^T) (x) (diag(p_n) - p_n p_n^T): the products x_nd x_ne are mostly
        # zero (one-hot inputs), so the sum runs over the nonzero pairs only (sparse matmul)
        m = pk[:, :, :, None] * -pk[:, :, None, :]  # (A, n, K, K)
        m[:, :, np.arange(k), np.arange(k)] += pk
        m *= tot[:, :, None, None]
        hs = self.pairs @ m.transpose(1, 0, 2, 3).reshape(n, n_act * k * k)  # (D*D, A*K*K)
        hess = hs.reshape(n_feat, n_feat, n_act, k, k).transpose(2, 0, 3, 1, 4).reshape(n_act, n_feat * k, n_feat * k)
        return self.c * hess + self.ridge[None]


def fit_logistic_folds(
    x: np.ndarray,
    counts: np.ndarray,
    c: float = 1.0,
    theta: np.ndarray | None = None,
    tol: float = 1e-10,
    max_iter: int = 50,
    chord_counts: np.ndarray | None = None,
    chord_steps: int = 3,
    chord_converge: bool = False,
) -> np.ndarray:
    """scikit-learn's objective (module docstring) for several folds at once: ``counts`` is (folds, n, card).

    Every fold's rows are the same distinct inputs ``x`` (a fold's absent inputs have zero
    counts, which add nothing to its objective), so one batched Newton iteration serves all
    folds; each fold stops by its own criterion, exactly as a separate fit would.

    ``chord_counts`` (1, n, card): the counts the common start ``theta`` was fitted on.  Then the
    folds first take ``chord_steps`` steps with that fit's Hessian (inverted once for all folds;
    a fold's counts differ from it by one 20 % removal, so the steps contract fast), which leaves
    the Newton iterations (one ``(D K)^2`` solve per fold each) about half of their work.
    ``chord_converge``: the chord steps instead run (up to ``chord_steps``) until each fold's
    chord decrement is below a tenth of ``tol`` (:func:`_chord_converge`); the folds that get there
    are finished without a Newton iteration.
    Returns ``theta`` (folds, n_features + 1, K).
    """
    n_folds, _, card = counts.shape
    prob = _FoldProblem(with_intercept(x), card, c)
    theta = np.zeros((n_folds, prob.n_feat, prob.k)) if theta is None else theta.copy()
    total = counts.sum(axis=2)  # (F, n)
    target = counts[:, :, 1:2] if card == 2 else counts
    seen = counts > 0
    value = prob.objective(theta, counts, seen)
    if chord_counts is not None and chord_converge:
        rest = _chord_converge(prob, theta, value, counts, total, target, seen, chord_counts, chord_steps, tol)
        if len(rest):
            parts = (theta[rest], value[rest], counts[rest], total[rest], target[rest], seen[rest])
            theta[rest] = _newton(prob, *parts, tol, max_iter)
        return theta
    if chord_counts is not None and chord_steps:
        _chord_start(prob, theta, value, counts, total, target, seen, chord_counts, chord_steps)
    return _newton(prob, theta, value, counts, total, target, seen, tol, max_iter)


#: A chord fold is finished when its chord decrement is below this fraction of the tolerance.
#: Why a margin: the chord decrement uses the common start's Hessian, not the fold's own; a fold
#: whose chord steps contract differs from it by well under this factor, so its Newton decrement
#: (what :func:`_newton` stops on) is then below the tolerance too.
CHORD_MARGIN = 1e-6


def _chord_converge(prob, theta, value, counts, total, target, seen, chord_counts, max_steps, tol) -> np.ndarray:
    """Chord steps (the common start's Hessian, inverted once) per fold until its chord decrement
    is below ``CHORD_MARGIN * tol`` relative to its objective; a fold whose step does not lower its
    objective stops there.  ``theta``, ``value`` updated in place; returns the folds left for Newton.
    Why: one chord step is a gradient and a matrix product, a Newton iteration a (D K)^2 Hessian and
    solve per fold; from the pooled fit a fold's chord steps contract by about its 20 % removal."""
    inv = np.linalg.inv(prob.hessian(prob.split(prob.probs(theta[:1])), chord_counts.sum(axis=2))[0])
    active = np.arange(len(theta))
    finished = np.zeros(len(theta), dtype=bool)
    p = prob.probs(theta)  # at each active fold's current theta (the trial's, once kept)
    for _ in range(max_steps):
        th = theta[active]
        grad = prob.gradient(th, prob.split(p), total[active], target[active]).reshape(len(active), -1)
        step = grad @ inv.T
        small = 0.5 * np.sum(grad * step, axis=1) <= CHORD_MARGIN * tol * np.maximum(1.0, np.abs(value[active]))
        trial = th - step.reshape(th.shape)
        p_trial = prob.probs(trial)
        with np.errstate(all="ignore"):
            trial_value = prob.objective(trial, counts[active], seen[active], p_trial)
        keep = small | (trial_value <= value[active])  # a tiny step is kept whatever rounding says
        theta[active[keep]], value[active[keep]] = trial[keep], trial_value[keep]
        finished[active[small]] = True
        going = keep & ~small
        active, p = active[going], p_trial[going]
        if not len(active):
            break
    return np.flatnonzero(~finished)


def _chord_start(prob, theta, value, counts, total, target, seen, chord_counts, chord_steps) -> None:
    """Chord steps with the common start's Hessian; a fold keeps them where they lowered its
    objective (``theta`` and ``value`` updated in place)."""
    inv = np.linalg.inv(prob.hessian(prob.split(prob.probs(theta[:1])), chord_counts.sum(axis=2))[0])
    chord = theta
    for _ in range(chord_steps):
        grad = prob.gradient(chord, prob.split(prob.probs(chord)), total, target)
        chord = chord - (grad.reshape(len(theta), -1) @ inv.T).reshape(theta.shape)
    with np.errstate(all="ignore"):
        chord_value = prob.objective(chord, counts, seen)
    better = chord_value <= value  # a fold the shared Hessian does not suit keeps its start
    theta[better], value[better] = chord[better], chord_value[better]


def _newton(prob, theta, value, counts, total, target, seen, tol, max_iter) -> np.ndarray:
    """Damped Newton iterations of every fold still moving, each stopping by its own criterion."""
    n_feat, k = prob.n_feat, prob.k
    active = np.arange(len(theta))
    for _ in range(max_iter):
        # only the folds still moving are computed: each fold's arithmetic is the same as in a
        # batch of all folds (or in a fit of its own), so the result does not depend on the batch
        th, cnt, tot, tgt, sn = theta[active], counts[active], total[active], target[active], seen[active]
        n_act = len(active)
        pk = prob.split(prob.probs(th))
        grad = prob.gradient(th, pk, tot, tgt)
        step = np.linalg.solve(prob.hessian(pk, tot), grad.reshape(n_act, -1, 1)).reshape(n_act, n_feat, k)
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
            trial_value = prob.objective(trial, cnt[pending], sn[pending])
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
