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

from ..model.definition import N_BINS
from . import metrics as M

N_CONDITIONS = 8  # the kernel ids of evaluate.kernel_ids
LR_FLOOR = 1e-3
CUTS = np.array([0.0, 0.1, 0.3, 0.5, 0.7, 0.9, 1.0])
NAMES = ("persistence", "majority", "logistic", "beta_reputation")


@dataclass(frozen=True)
class Features:
    """Per-event inputs of every baseline (arrays over all events of the log)."""

    condition: np.ndarray        # 0..7 (evaluate.kernel_ids)
    prev_condition: np.ndarray   # condition of the previous event, -1 for the first
    prev_intention: np.ndarray   # rider's last stated intention before this event, -1 none
    position: np.ndarray         # event index within the rider, capped at 9
    robot_yields: np.ndarray     # counts before this event (inclusive for this event's own step)
    aligned_so_far: np.ndarray   # aligned scooter events up to and including this one
    misaligned_so_far: np.ndarray
    one_step_code: np.ndarray    # categorical code of the one-step inputs (w/t)
    one_step_i_code: np.ndarray  # ... of the intention inputs
    open_code: np.ndarray        # ... of the open-loop inputs (w/t)
    open_i_code: np.ndarray

    @classmethod
    def of(cls, ev) -> Features:
        from .evaluate import kernel_ids

        cond = kernel_ids(ev)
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
            blocks += [hot(self.position[rows], 10), self.robot_yields[rows, None].astype(float),
                       ali[:, None].astype(float), mis[:, None].astype(float)]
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


def score_partial(pred: PartialPredictions, ev, scored) -> dict:
    out = {}
    if pred.w is not None:
        out["wellbeing"] = M.bin_metrics(pred.w, ev.w[scored.w])
    if pred.t is not None:
        out["trust"] = M.bin_metrics(pred.t, ev.t[scored.t])
    if pred.i is not None and len(scored.i):
        out["intention"] = M.intention_metrics(pred.i, ev.intention[scored.i])
    return out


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


def fit_logistic(x: np.ndarray, y: np.ndarray, weight: np.ndarray, card: int, c: float = 1.0,
                 theta: np.ndarray | None = None, tol: float = 1e-10, max_iter: int = 50) -> np.ndarray:
    """scikit-learn's ``LogisticRegression(C=c)`` objective, solved by damped Newton in numpy.

    Minimises ``c * sum_i weight_i * (-log p_i[y_i]) + 0.5 * ||coef||^2`` (intercepts not
    penalised): a softmax over ``card`` classes, or for ``card == 2`` the binary model with one
    coefficient vector -- the two parameterisations scikit-learn uses.  Why not call
    scikit-learn: its per-fit overhead (~8 ms) times 3000 fits per run broke the 30 s budget;
    ``tests/test_evaluate.py`` pins these probabilities to scikit-learn's.  Returns
    ``theta`` of shape ``(n_features + 1, card)`` (binary: ``(n_features + 1, 1)``).
    """
    xd = _design(x)
    n_feat = xd.shape[1]
    k = 1 if card == 2 else card
    penal = np.ones(n_feat)
    penal[-1] = 0.0
    theta = np.zeros((n_feat, k)) if theta is None else theta.copy()
    onehot = np.zeros((len(y), card))
    onehot[np.arange(len(y)), y] = 1.0
    target = onehot[:, 1:2] if card == 2 else onehot

    def objective(th):
        p = _probs(xd, th, card)
        return -c * np.sum(weight * np.log(np.clip(p[np.arange(len(y)), y], 1e-300, None))) \
            + 0.5 * np.sum(penal[:, None] * th ** 2)

    value = objective(theta)
    for _ in range(max_iter):
        p = _probs(xd, theta, card)
        pk = p[:, 1:2] if card == 2 else p
        grad = c * xd.T @ (weight[:, None] * (pk - target)) + penal[:, None] * theta
        if card == 2:
            w = weight * pk[:, 0] * (1.0 - pk[:, 0])
            hess = c * (xd.T * w) @ xd + np.diag(penal)
        else:
            wkl = weight[:, None, None] * (pk[:, :, None] * (np.eye(k)[None] - pk[:, None, :]))
            xw = (xd[:, :, None, None] * wkl[:, None, :, :]).reshape(len(y), -1)     # (n, D*K*K)
            hess = c * (xw.T @ xd).reshape(n_feat, k, k, n_feat).transpose(0, 1, 3, 2).reshape(n_feat * k, -1)
            hess += np.diag(np.repeat(penal, k))
        hess += 1e-9 * np.eye(n_feat * k)  # softmax intercepts: shift-invariant direction
        step = np.linalg.solve(hess, grad.reshape(-1)).reshape(n_feat, k)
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


def _probs(xd: np.ndarray, theta: np.ndarray, card: int) -> np.ndarray:
    z = xd @ theta
    if card == 2:
        p1 = 1.0 / (1.0 + np.exp(-z[:, 0]))
        return np.column_stack([1.0 - p1, p1])
    z -= z.max(axis=1, keepdims=True)
    e = np.exp(z)
    return e / e.sum(axis=1, keepdims=True)


def logistic(x_train, y_train, x_test, card: int, codes_train, codes_test, warm: dict | None = None,
             key=None) -> np.ndarray:
    """Multinomial LR fitted on unique (inputs, class) rows weighted by their counts.

    ``warm[key]`` keeps the previous fold's coefficients to start the next fit (same optimum,
    fewer Newton steps).  Probabilities are floored at :data:`LR_FLOOR` per class.
    """
    code = codes_train * card + y_train
    _, first, weight = np.unique(code, return_index=True, return_counts=True)
    theta0 = None if warm is None else warm.get((key, x_train.shape[1]))
    theta = fit_logistic(x_train[first], y_train[first], weight.astype(float), card, theta=theta0)
    if warm is not None:
        warm[(key, x_train.shape[1])] = theta
    _, tfirst, tinv = np.unique(codes_test, return_index=True, return_inverse=True)
    out = _probs(_design(x_test[tfirst]), theta, card)[tinv]
    return (out + LR_FLOOR) / (1.0 + card * LR_FLOOR)


def _beta_bins(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    from scipy.special import betainc

    cdf = betainc(a[:, None], b[:, None], CUTS[None, :])
    return np.clip(np.diff(cdf, axis=1), 1e-12, None)


def _beta_fit(objective, x0) -> np.ndarray:
    from scipy.optimize import minimize

    res = minimize(objective, x0, method="L-BFGS-B", bounds=[(-6.0, 6.0)] * len(x0),
                   options={"ftol": 1e-8, "gtol": 1e-4})
    return res.x


class BetaReputation:
    """Guo-and-Yang-style Beta trust; ``theta`` are log-parameters (kept for warm starts)."""

    def __init__(self):
        self.theta_open = np.log([2.0, 1.0, 1.0, 1.0])   # alpha0, beta0, w_s, w_f
        self.theta_one = np.log([5.0, 1.0, 1.0])         # s, w_s, w_f

    @staticmethod
    def _open_ab(theta, succ, fail):
        a0, b0, ws, wf = np.exp(theta)
        return a0 + ws * succ, b0 + wf * fail

    @staticmethod
    def _one_ab(theta, t_prev, succ, fail):
        s, ws, wf = np.exp(theta)
        m = (t_prev + 0.5) / N_BINS
        return m * s + ws * succ, (1 - m) * s + wf * fail

    def fit_predict(self, ev, feats: Features, train_rows, test_rows, setting: str) -> np.ndarray:
        al = ev.alignment
        succ = (ev.scooter & (al == 1)).astype(float)
        fail = (ev.scooter & (al == 0)).astype(float)
        y = ev.t
        if setting == "open_loop":
            S, F = feats.aligned_so_far.astype(float), feats.misaligned_so_far.astype(float)
            code = (np.minimum(feats.aligned_so_far, 50) * 51 + np.minimum(feats.misaligned_so_far, 50)) * N_BINS + y
            u, first, w = np.unique(code[train_rows], return_index=True, return_counts=True)
            r = train_rows[first]

            def nll(theta):
                a, b = self._open_ab(theta, S[r], F[r])
                return -np.sum(w * np.log(_beta_bins(a, b)[np.arange(len(r)), y[r]]))
            self.theta_open = _beta_fit(nll, self.theta_open)
            a, b = self._open_ab(self.theta_open, S[test_rows], F[test_rows])
            return _beta_bins(a, b)
        tp = ev.t_prev
        code = (tp * 3 + (succ + 2 * fail).astype(np.int64)) * N_BINS + y
        u, first, w = np.unique(code[train_rows], return_index=True, return_counts=True)
        r = train_rows[first]

        def nll(theta):
            a, b = self._one_ab(theta, tp[r], succ[r], fail[r])
            return -np.sum(w * np.log(_beta_bins(a, b)[np.arange(len(r)), y[r]]))
        self.theta_one = _beta_fit(nll, self.theta_one)
        a, b = self._one_ab(self.theta_one, tp[test_rows], succ[test_rows], fail[test_rows])
        return _beta_bins(a, b)


def predict_fold(feats: Features, ev, scored, fold_of_group: np.ndarray, f: int, store: dict,
                 beta: BetaReputation, warm: dict) -> None:
    """Fit every baseline on the riders outside fold ``f`` and predict its scored events.

    ``store[(name, setting)]`` is a :class:`PartialPredictions` over the scored rows, filled
    in place fold by fold.
    """
    in_test = {k: fold_of_group[ev.group[getattr(scored, k)]] == f for k in ("w", "t", "i")}
    if not store:
        for name, settings in (("persistence", ("one_step",)), ("majority", ("one_step", "open_loop")),
                               ("logistic", ("one_step", "open_loop")), ("beta_reputation", ("one_step", "open_loop"))):
            for s in settings:
                trust_only = name == "beta_reputation"
                store[(name, s)] = PartialPredictions(
                    None if trust_only else np.zeros((len(scored.w), N_BINS)),
                    np.zeros((len(scored.t), N_BINS)),
                    None if trust_only else np.zeros(len(scored.i)))
    for key, truth, prev in (("w", ev.w, ev.w_prev), ("t", ev.t, ev.t_prev)):
        rows = getattr(scored, key)
        test, train = rows[in_test[key]], rows[~in_test[key]]
        mask = in_test[key]
        getattr(store[("persistence", "one_step")], key)[mask] = persistence_bins(prev[test], prev[train], truth[train])
        freq = frequency_by_condition(feats.condition[test], feats.condition[train], truth[train], N_CONDITIONS, N_BINS)
        getattr(store[("majority", "one_step")], key)[mask] = freq
        getattr(store[("majority", "open_loop")], key)[mask] = freq
        for setting, codes in (("one_step", feats.one_step_code), ("open_loop", feats.open_code)):
            x_tr = feats.one_hot_inputs(ev, train, setting, key)
            x_te = feats.one_hot_inputs(ev, test, setting, key)
            getattr(store[("logistic", setting)], key)[mask] = logistic(x_tr, truth[train], x_te, N_BINS,
                                                                        codes[train], codes[test], warm,
                                                                        (key, setting))
        if key == "t":
            for setting in ("one_step", "open_loop"):
                store[("beta_reputation", setting)].t[mask] = beta.fit_predict(ev, feats, train, test, setting)
    rows = scored.i
    mask = in_test["i"]
    test, train = rows[mask], rows[~mask]
    y = ev.intention
    if len(rows):
        store[("persistence", "one_step")].i[mask] = persistence_intention(
            feats.prev_intention[test], feats.prev_intention[train], y[train])
        cond_te, cond_tr = feats.prev_condition[test] + 1, feats.prev_condition[train] + 1
        freq = frequency_by_condition(cond_te, cond_tr, y[train], N_CONDITIONS + 1, 2)[:, 1]
        store[("majority", "one_step")].i[mask] = freq
        store[("majority", "open_loop")].i[mask] = freq
        for setting, codes in (("one_step", feats.one_step_i_code), ("open_loop", feats.open_i_code)):
            x_tr = feats.one_hot_inputs(ev, train, setting, "i")
            x_te = feats.one_hot_inputs(ev, test, setting, "i")
            store[("logistic", setting)].i[mask] = logistic(x_tr, y[train], x_te, 2, codes[train], codes[test],
                                                            warm, ("i", setting))[:, 1]
