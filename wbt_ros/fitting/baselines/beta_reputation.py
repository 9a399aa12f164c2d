"""The Beta-reputation trust baseline, all folds of a repeat at once.

``beta_reputation`` (trust only), in the style of Guo and Yang (2020, "Modeling and
predicting trust dynamics in human-robot teaming: a Bayesian inference approach"): trust
~ Beta(alpha, beta); each scooter event is a *success* when the scooter's action is aligned
with the rider's stated intention and a *failure* otherwise, adding ``w_s`` to alpha or
``w_f`` to beta; robot events and scooter events without a stated intention leave it
unchanged.  Open loop starts from a fitted Beta(alpha0, beta0); one-step restarts each event
from the measured previous trust ``m`` (bin centre ``(bin + 0.5) / 6``) as Beta(m s,
(1 - m) s) with a fitted strength ``s``.  The bin distribution is the Beta mass between the
midpoints of the bin values; all gains are maximum-likelihood on the training fold.

Fits are done on aggregated rows (unique Beta inputs with counts).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize
from scipy.special import betainc

from ...model.definition import N_BINS
from ..crossval.predictions import ScoredRows
from ..data.event_arrays import EventArrays
from .features import Features
from .store import ensure_store

#: Bin edges on [0, 1]: the midpoints between the 6 bin values 0, 0.2, ..., 1.
CUTS = np.array([0.0, 0.1, 0.3, 0.5, 0.7, 0.9, 1.0])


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


def _beta_fit_folds(batched_nll, x0: np.ndarray) -> np.ndarray:
    """L-BFGS-B for F independent folds at once: one run on the sum of the folds' objectives over
    all ``F * p`` parameters (separable, so each fold's block reaches its own optimum).

    The gradient is the one scipy would approximate itself (forward differences with its own
    steps, ``eps = 1e-8``, flipped inside the bounds), computed in one vectorised call instead of
    one Python call per parameter (the Beta fits were 16 of the evaluation's 39 s).
    ``batched_nll(thetas (m, F, p)) -> (m, F)``.  A component's forward difference only moves its
    own fold's term, so the gradient of every fold's parameter ``i`` comes from one perturbed
    evaluation: ``p + 1`` evaluations per gradient, whatever F.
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
    """The Beta-reputation baseline of all folds of a repeat at once (the model: the module docstring).

    Distinct Beta inputs of the scored trust rows are found once; per repeat only the folds'
    training counts change, and one L-BFGS-B run fits all folds (:func:`_beta_fit_folds`).
    Why: 1000 separate small fits per evaluation were a quarter of its time.
    """

    def __init__(self, feats: Features, ev: EventArrays, scored: ScoredRows):
        rows = scored.t
        al = ev.alignment
        succ = (ev.scooter & (al == 1)).astype(float)
        fail = (ev.scooter & (al == 0)).astype(float)
        self.rows, self.y, self.group = rows, ev.t[rows], ev.group[rows]
        tp = ev.t_prev
        self.parts = {}
        for setting in ("one_step", "open_loop"):
            x: tuple[np.ndarray, ...]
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

    def predict_repeat(self, fold_of_group: np.ndarray, n_folds: int, store: dict, scored: ScoredRows) -> None:
        ensure_store(store, scored)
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
