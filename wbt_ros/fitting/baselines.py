"""Baselines scored on the same folds, events and metrics as the model.

* ``persistence`` (one-step only): the bin is unchanged since the previous event (intention:
  the rider's previous stated intention).  Its distribution mixes that bin with a uniform
  one; the mixing weight is the maximum-likelihood value on the training fold.
* ``majority``: per condition, the training-fold frequencies (Laplace-smoothed) -- the
  majority bin is their argmax.  Condition of w/t: contributor, action and alignment (or
  "intention not asked"); of intention: the previous event's condition.  It uses no rider
  state, so its one-step and open-loop predictions are the same.
* ``logistic``: multinomial logistic regression on one-hot inputs: scikit-learn's
  ``LogisticRegression(C=1)`` objective (L2 on the coefficients, intercepts free), solved by
  Newton's method in numpy because 3000 scikit-learn fits per run cost ~25 s of overhead;
  a test pins the probabilities to scikit-learn's.
  One-step: previous w and t bins plus the event's condition; open loop: the event's
  condition, its position and the counts so far of robot yields, aligned and misaligned
  scooter events (what the open-loop model sees).  Probabilities are floored at 1e-3 per bin
  so an unseen class in a training fold does not cost ``-log(1e-10)``.
* ``beta_reputation`` (trust only), in the style of Guo and Yang (2020, "Modeling and
  predicting trust dynamics in human-robot teaming: a Bayesian inference approach"): trust
  ~ Beta(alpha, beta); each scooter event is a *success* when the scooter's action is aligned
  with the rider's stated intention and a *failure* otherwise, adding ``w_s`` to alpha or
  ``w_f`` to beta; robot events and scooter events without a stated intention leave it
  unchanged.  Open loop starts from a fitted Beta(alpha0, beta0); one-step restarts each event
  from the measured previous trust ``m`` (bin centre ``(bin + 0.5) / 6``) as Beta(m s,
  (1 - m) s) with a fitted strength ``s``.  The bin distribution is the Beta mass between the
  midpoints of the bin values; all gains are maximum-likelihood on the training fold.

Fits are done on aggregated rows (unique input combinations with counts), which makes a
scikit-learn fit a few milliseconds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize
from scipy.sparse import csr_matrix
from scipy.special import betainc

from ..engine.kernel_layout import N_KERNELS
from ..model.definition import N_BINS

#: The "condition" input of majority and logistic regression: the event's transition kernel id
#: (contributor, action, alignment or "intention not stated"; ``EventArrays.kernel_ids``).
N_CONDITIONS = N_KERNELS
LR_FLOOR = 1e-3
CUTS = np.array([0.0, 0.1, 0.3, 0.5, 0.7, 0.9, 1.0])
NAMES = ("persistence", "majority", "logistic", "beta_reputation")


@dataclass(frozen=True)
class Features:
    """Per-event inputs of every baseline (arrays over all events of the log)."""

    condition: np.ndarray  # 0..N_CONDITIONS-1 (EventArrays.kernel_ids)
    prev_condition: np.ndarray  # condition of the previous event, -1 for the first
    prev_intention: np.ndarray  # rider's last stated intention before this event, -1 none
    position: np.ndarray  # event index within the rider, capped at 9
    robot_yields: np.ndarray  # counts before this event (inclusive for this event's own step)
    aligned_so_far: np.ndarray  # aligned scooter events up to and including this one
    misaligned_so_far: np.ndarray
    one_step_code: np.ndarray  # categorical code of the one-step inputs (w/t)
    one_step_i_code: np.ndarray  # ... of the intention inputs
    open_code: np.ndarray  # ... of the open-loop inputs (w/t)
    open_i_code: np.ndarray

    @classmethod
    def of(cls, ev) -> Features:
        cond = ev.kernel_ids()
        n = len(ev.group)
        prev_cond = np.where(ev.prev >= 0, cond[np.maximum(ev.prev, 0)], -1)
        seq = ev.sequence_matrix()
        prev_int = np.full(n, -1)
        yields = np.zeros(n, dtype=np.int64)
        ali = np.zeros(n, dtype=np.int64)
        mis = np.zeros(n, dtype=np.int64)
        last = np.full(ev.n_groups, -1)
        cy = np.zeros(ev.n_groups, dtype=np.int64)
        ca = np.zeros(ev.n_groups, dtype=np.int64)
        cm = np.zeros(ev.n_groups, dtype=np.int64)
        al = ev.alignment
        for k in range(seq.shape[1]):
            g = np.flatnonzero(seq[:, k] >= 0)
            r = seq[g, k]
            prev_int[r] = last[g]
            cy[g] += (~ev.scooter[r]) & (ev.action[r] == 1)
            ca[g] += ev.scooter[r] & (al[r] == 1)
            cm[g] += ev.scooter[r] & (al[r] == 0)
            yields[r], ali[r], mis[r] = cy[g], ca[g], cm[g]
            asked = ev.scooter[r] & (ev.intention[r] >= 0)
            last[g[asked]] = ev.intention[r[asked]]
        own_al = (ev.scooter & (al == 1)).astype(np.int64)
        own_mis = (ev.scooter & (al == 0)).astype(np.int64)
        pos = np.minimum(ev.event, 9)
        wp, tp = np.maximum(ev.w_prev, 0), np.maximum(ev.t_prev, 0)
        cap = lambda x: np.minimum(x, 9)  # noqa: E731
        one = (wp * N_BINS + tp) * N_CONDITIONS + cond
        one_i = (wp * N_BINS + tp) * (N_CONDITIONS + 1) + (prev_cond + 1)
        hist = (cap(yields) * 10 + cap(ali)) * 10 + cap(mis)
        # the intention is predicted before it is stated: this event's own alignment is excluded
        hist_i = (cap(yields) * 10 + cap(ali - own_al)) * 10 + cap(mis - own_mis)
        open_ = (hist * 10 + pos) * N_CONDITIONS + cond
        open_i = (hist_i * 10 + pos) * (N_CONDITIONS + 1) + (prev_cond + 1)
        return cls(cond, prev_cond, prev_int, pos, yields, ali, mis, one, one_i, open_, open_i)

    def one_hot_inputs(self, ev, rows: np.ndarray, setting: str, target: str) -> np.ndarray:
        """Design matrix (one-hot blocks, plus the history counts for open loop)."""
        blocks = []

        def hot(values, size):
            out = np.zeros((len(rows), size))
            out[np.arange(len(rows)), values] = 1.0
            return out

        if setting == "one_step":
            blocks += [hot(np.maximum(ev.w_prev[rows], 0), N_BINS), hot(np.maximum(ev.t_prev[rows], 0), N_BINS)]
        else:
            ali, mis = self.aligned_so_far[rows], self.misaligned_so_far[rows]
            if target == "i":  # predicted before it is stated: not this event's own alignment
                al = ev.alignment[rows]
                ali, mis = ali - (ev.scooter[rows] & (al == 1)), mis - (ev.scooter[rows] & (al == 0))
            blocks += [
                hot(self.position[rows], 10),
                self.robot_yields[rows, None].astype(float),
                ali[:, None].astype(float),
                mis[:, None].astype(float),
            ]
        if target == "i":
            blocks.append(hot(self.prev_condition[rows] + 1, N_CONDITIONS + 1))
        else:
            blocks.append(hot(self.condition[rows], N_CONDITIONS))
        return np.hstack(blocks)


@dataclass
class PartialPredictions:
    w: np.ndarray | None
    t: np.ndarray | None
    i: np.ndarray | None


# --- the individual baselines -------------------------------------------------------------


def persistence_bins(prev_bins: np.ndarray, train_prev: np.ndarray, train_truth: np.ndarray) -> np.ndarray:
    same = float(np.mean(train_prev == train_truth)) if len(train_truth) else 1.0
    lam = min(1.0, (1.0 - same) * N_BINS / (N_BINS - 1))
    out = np.full((len(prev_bins), N_BINS), lam / N_BINS)
    out[np.arange(len(prev_bins)), prev_bins] += 1.0 - lam
    return out


def persistence_intention(prev_i, train_prev_i, train_truth) -> np.ndarray:
    known = train_prev_i >= 0
    same = float(np.mean(train_prev_i[known] == train_truth[known])) if known.any() else 1.0
    lam = min(1.0, (1.0 - same) * 2.0)
    base = (np.sum(train_truth == 1) + 1.0) / (len(train_truth) + 2.0)
    return np.where(prev_i >= 0, (1.0 - lam) * prev_i + lam * 0.5, base)


def frequency_by_condition(cond_test, cond_train, truth_train, n_cond: int, card: int) -> np.ndarray:
    counts = np.ones((n_cond, card))
    np.add.at(counts, (cond_train, truth_train), 1.0)
    return (counts / counts.sum(axis=1, keepdims=True))[cond_test]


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


def _beta_bins(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Beta(a, b) mass of each of the 6 bins, along a new last axis (floored at 1e-12)."""
    # the CDF is exactly 0 at 0 and 1 at 1: only the 5 interior cuts need betainc
    inner = betainc(a[..., None], b[..., None], CUTS[1:-1])
    shape = inner.shape[:-1]
    cdf = np.concatenate([np.zeros(shape + (1,)), inner, np.ones(shape + (1,))], axis=-1)
    return np.clip(np.diff(cdf, axis=-1), 1e-12, None)


def _trial_beta_bins(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """:func:`_beta_bins` of finite-difference trials ``(m, ...)``, trial 0 the unperturbed point.

    A perturbed gain that does not apply to a group (``w_s`` where the group has no success)
    leaves its ``(a, b)`` bit for bit those of trial 0: those bins are copied, not recomputed
    (betainc is most of the Beta fit's time; the values are the same).
    """
    base = _beta_bins(a[0], b[0])
    out = np.empty(a.shape + (N_BINS,))
    out[:] = base
    changed = (a[1:] != a[0]) | (b[1:] != b[0])
    out[1:][changed] = _beta_bins(a[1:][changed], b[1:][changed])
    return out


#: scipy's L-BFGS-B finite-difference step (absolute, ``eps=1e-8``) and the bound on log-gains.
FD_STEP = 1e-8
LOG_BOUND = 6.0


def _beta_fit(batched_nll, x0) -> np.ndarray:
    """L-BFGS-B on a negative log-likelihood with the gradient scipy would approximate itself.

    ``batched_nll(thetas)`` takes ``(m, p)`` parameter vectors and returns ``(m,)`` values.
    The forward differences use scipy's own steps (``eps = 1e-8``, flipped inside the bounds),
    so the iterates are those of ``minimize(nll, x0, method="L-BFGS-B")`` with its default
    numerical gradient -- computed in one vectorised call instead of ``p + 1`` Python calls
    (the Beta fits were 16 of the evaluation's 39 s).
    """
    p = len(x0)

    def fun_and_grad(x):
        h = np.full(p, FD_STEP)
        h = np.where(x + h > LOG_BOUND, -h, h)
        steps = np.diag((x + h) - x)
        values = batched_nll(np.vstack([x[None, :], x[None, :] + np.diag(h)]))
        return values[0], (values[1:] - values[0]) / np.diag(steps)

    res = minimize(
        fun_and_grad,
        x0,
        jac=True,
        method="L-BFGS-B",
        bounds=[(-LOG_BOUND, LOG_BOUND)] * p,
        options={"ftol": 1e-8, "gtol": 1e-4},
    )
    return res.x


def _grouped_nll(a: np.ndarray, b: np.ndarray, group: np.ndarray, y: np.ndarray, weight: np.ndarray) -> np.ndarray:
    """``-sum(weight * log P(y))`` per parameter vector; ``a, b``: (m, groups), rows index groups."""
    probs = _beta_bins(a, b)[:, group, y]
    return -np.sum(weight * np.log(probs), axis=1)


class BetaReputation:
    """Guo-and-Yang-style Beta trust; ``theta`` are log-parameters (kept for warm starts)."""

    def __init__(self):
        self.theta_open = np.log([2.0, 1.0, 1.0, 1.0])  # alpha0, beta0, w_s, w_f
        self.theta_one = np.log([5.0, 1.0, 1.0])  # s, w_s, w_f

    @staticmethod
    def _open_ab(theta, succ, fail):
        a0, b0, ws, wf = np.exp(theta)
        return a0 + ws * succ, b0 + wf * fail

    @staticmethod
    def _one_ab(theta, t_prev, succ, fail):
        s, ws, wf = np.exp(theta)
        m = (t_prev + 0.5) / N_BINS
        return m * s + ws * succ, (1 - m) * s + wf * fail

    @staticmethod
    def _open_ab_many(thetas, succ, fail):
        g = np.exp(thetas)
        return g[:, :1] + g[:, 2:3] * succ[None, :], g[:, 1:2] + g[:, 3:4] * fail[None, :]

    @staticmethod
    def _one_ab_many(thetas, t_prev, succ, fail):
        g = np.exp(thetas)
        s, ws, wf = g[:, :1], g[:, 1:2], g[:, 2:3]
        m = (t_prev[None, :] + 0.5) / N_BINS
        return m * s + ws * succ[None, :], (1 - m) * s + wf * fail[None, :]

    def fit_predict(self, ev, feats: Features, train_rows, test_rows, setting: str) -> np.ndarray:
        """Fit on the aggregated training rows, predict the test rows' bin distributions.

        Rows with the same Beta inputs share one Beta (its 6 bin masses are computed once):
        the likelihood is the same sum as over the rows themselves.
        """
        al = ev.alignment
        succ = (ev.scooter & (al == 1)).astype(float)
        fail = (ev.scooter & (al == 0)).astype(float)
        y = ev.t
        if setting == "open_loop":
            S, F = feats.aligned_so_far.astype(float), feats.misaligned_so_far.astype(float)
            inputs = np.minimum(feats.aligned_so_far, 50) * 51 + np.minimum(feats.misaligned_so_far, 50)
            code = inputs * N_BINS + y
            u, first, w = np.unique(code[train_rows], return_index=True, return_counts=True)
            r = train_rows[first]
            _, rep, group = np.unique(inputs[r], return_index=True, return_inverse=True)
            g_rows = r[rep]

            def nll(thetas):
                a, b = self._open_ab_many(thetas, S[g_rows], F[g_rows])
                return _grouped_nll(a, b, group, y[r], w)

            self.theta_open = _beta_fit(nll, self.theta_open)
            a, b = self._open_ab(self.theta_open, S[test_rows], F[test_rows])
            return _beta_bins(a, b)
        tp = ev.t_prev
        inputs = tp * 3 + (succ + 2 * fail).astype(np.int64)
        code = inputs * N_BINS + y
        u, first, w = np.unique(code[train_rows], return_index=True, return_counts=True)
        r = train_rows[first]
        _, rep, group = np.unique(inputs[r], return_index=True, return_inverse=True)
        g_rows = r[rep]

        def nll(thetas):
            a, b = self._one_ab_many(thetas, tp[g_rows], succ[g_rows], fail[g_rows])
            return _grouped_nll(a, b, group, y[r], w)

        self.theta_one = _beta_fit(nll, self.theta_one)
        a, b = self._one_ab(self.theta_one, tp[test_rows], succ[test_rows], fail[test_rows])
        return _beta_bins(a, b)


def _beta_fit_folds(batched_nll, x0: np.ndarray) -> np.ndarray:
    """:func:`_beta_fit` for F independent folds at once: one L-BFGS-B run on the sum of the
    folds' objectives over all ``F * p`` parameters (separable, so each fold's block reaches its
    own optimum).  ``batched_nll(thetas (m, F, p)) -> (m, F)``.  A component's forward difference
    only moves its own fold's term, so the gradient of every fold's parameter ``i`` comes from
    one perturbed evaluation: ``p + 1`` evaluations per gradient, whatever F.
    """
    n_f, p = x0.shape

    def fun_and_grad(x):
        x = x.reshape(n_f, p)
        h = np.full((n_f, p), FD_STEP)
        h = np.where(x + h > LOG_BOUND, -h, h)
        trials = np.repeat(x[None], p + 1, axis=0)
        for i in range(p):
            trials[i + 1, :, i] += h[:, i]
        values = batched_nll(trials)  # (p + 1, F)
        dx = (x + h) - x
        grad = (values[1:] - values[0]).T / dx  # (F, p)
        return float(values[0].sum()), grad.reshape(-1)

    res = minimize(
        fun_and_grad,
        x0.reshape(-1),
        jac=True,
        method="L-BFGS-B",
        bounds=[(-LOG_BOUND, LOG_BOUND)] * (n_f * p),
        options={"ftol": 1e-8, "gtol": 1e-4},
    )
    return res.x.reshape(n_f, p)


class BetaFolds:
    """The Beta-reputation baseline of all folds of a repeat at once (see :class:`BetaReputation`).

    Distinct Beta inputs of the scored trust rows are found once; per repeat only the folds'
    training counts change, and one L-BFGS-B run fits all folds (:func:`_beta_fit_folds`).
    Why: 1000 separate small fits per evaluation were a quarter of its time.
    """

    def __init__(self, feats: Features, ev, scored):
        rows = scored.t
        al = ev.alignment
        succ = (ev.scooter & (al == 1)).astype(float)
        fail = (ev.scooter & (al == 0)).astype(float)
        self.rows, self.y, self.group = rows, ev.t[rows], ev.group[rows]
        tp = ev.t_prev
        self.parts = {}
        for setting in ("one_step", "open_loop"):
            if setting == "open_loop":
                inputs = np.minimum(feats.aligned_so_far, 50) * 51 + np.minimum(feats.misaligned_so_far, 50)
                x = (feats.aligned_so_far.astype(float), feats.misaligned_so_far.astype(float))
            else:
                inputs = tp * 3 + (succ + 2 * fail).astype(np.int64)
                x = (tp.astype(float), succ, fail)
            _, rep_, inverse = np.unique(inputs[rows], return_index=True, return_inverse=True)
            g_rows = rows[rep_]
            self.parts[setting] = (inverse.reshape(-1), tuple(v[g_rows] for v in x))
        self.theta = {"open_loop": np.log([2.0, 1.0, 1.0, 1.0]), "one_step": np.log([5.0, 1.0, 1.0])}

    def _ab(self, setting, thetas, x):
        g = np.exp(thetas)  # (..., p)
        if setting == "open_loop":
            S, F = x
            return g[..., :1] + g[..., 2:3] * S, g[..., 1:2] + g[..., 3:4] * F
        tp, succ, fail = x
        m = (tp + 0.5) / N_BINS
        return m * g[..., :1] + g[..., 1:2] * succ, (1 - m) * g[..., :1] + g[..., 2:3] * fail

    def predict_repeat(self, fold_of_group: np.ndarray, n_folds: int, store: dict, scored) -> None:
        _ensure_store(store, scored)
        fold = fold_of_group[self.group]
        for setting, (inverse, x) in self.parts.items():
            n_groups = len(x[0])
            test = np.zeros((n_folds, n_groups, N_BINS))
            np.add.at(test, (fold, inverse, self.y), 1.0)
            weight = test.sum(axis=0, keepdims=True) - test  # (F, G, 6) training counts
            seen = weight > 0

            def nll(thetas, weight=weight, seen=seen, x=x, setting=setting):
                a, b = self._ab(setting, thetas, x)  # (m, F, G)
                logp = np.log(_trial_beta_bins(a, b), where=seen[None], out=np.zeros(a.shape + (N_BINS,)))
                return -np.sum(weight[None] * logp, axis=(2, 3))

            start = (
                np.tile(self.theta[setting], (n_folds, 1)) if np.ndim(self.theta[setting]) == 1 else self.theta[setting]
            )
            theta = _beta_fit_folds(nll, start)
            self.theta[setting] = theta
            a, b = self._ab(setting, theta[fold], tuple(v[inverse][:, None] for v in x))  # (rows, 1)
            store[("beta_reputation", setting)].t[:] = _beta_bins(a, b)[:, 0]


def predict_fold(
    feats: Features, ev, scored, fold_of_group: np.ndarray, f: int, store: dict, beta: BetaReputation, warm: dict
) -> None:
    """Fit every baseline but the logistic regression (:class:`LogisticBaseline`, all folds at
    once) on the riders outside fold ``f`` and predict its scored events.

    ``store[(name, setting)]`` is a :class:`PartialPredictions` over the scored rows, filled
    in place fold by fold.
    """
    in_test = {k: fold_of_group[ev.group[getattr(scored, k)]] == f for k in ("w", "t", "i")}
    _ensure_store(store, scored)
    for key, truth, prev in (("w", ev.w, ev.w_prev), ("t", ev.t, ev.t_prev)):
        rows = getattr(scored, key)
        test, train = rows[in_test[key]], rows[~in_test[key]]
        mask = in_test[key]
        getattr(store[("persistence", "one_step")], key)[mask] = persistence_bins(prev[test], prev[train], truth[train])
        freq = frequency_by_condition(feats.condition[test], feats.condition[train], truth[train], N_CONDITIONS, N_BINS)
        getattr(store[("majority", "one_step")], key)[mask] = freq
        getattr(store[("majority", "open_loop")], key)[mask] = freq
        if key == "t" and beta is not None:
            for setting in ("one_step", "open_loop"):
                store[("beta_reputation", setting)].t[mask] = beta.fit_predict(ev, feats, train, test, setting)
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


def _ensure_store(store: dict, scored) -> None:
    if not store:
        for name, settings in (
            ("persistence", ("one_step",)),
            ("majority", ("one_step", "open_loop")),
            ("logistic", ("one_step", "open_loop")),
            ("beta_reputation", ("one_step", "open_loop")),
        ):
            for s in settings:
                trust_only = name == "beta_reputation"
                store[(name, s)] = PartialPredictions(
                    None if trust_only else np.zeros((len(scored.w), N_BINS)),
                    np.zeros((len(scored.t), N_BINS)),
                    None if trust_only else np.zeros(len(scored.i)),
                )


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
        _ensure_store(store, scored)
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


def repeat_predictions(feats: Features, ev, scored, folds: list[np.ndarray], n_folds: int):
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
            predict_fold(feats, ev, scored, fold_of_group, f, store, None, {})
        logistic.fill(fitted[r], store)
        beta.predict_repeat(fold_of_group, n_folds, store, scored)
        yield store
