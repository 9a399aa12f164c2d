"""The parametric CPD families, fitted by penalised maximum likelihood, batched over folds.

Penalised ML: ``-sum N log P + 0.5 * lam * |beta|^2`` (plus ``1e-4`` on the other parameters so
that a bin never seen in a fold keeps finite thresholds), solved by Fisher scoring with a
line search, batched over folds (``counts`` has a leading fold axis): Fisher scoring, then Newton
steps on the exact Hessian (:mod:`.parametric_fit`).  The
families themselves (ordinal, sticky and their variants) are described in :mod:`.families`.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy.special import expit

from ...model.definition import CPDSpec, base_name, card
from .families import CATEGORICAL, CATEGORICAL_STAY, STICKY, VARYING_STAY, Candidate, stay_parent
from .parametric_fit import fit_folds

SMALL_PENALTY = 1e-4


def feature_columns(parent: str, categorical: bool = False) -> np.ndarray:
    """Location features of one parent's states: (card, n_features)."""
    c = card(parent)
    if base_name(parent) == "ip":  # none / unyield / yield -> two indicators
        return np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    if c == 2:
        return np.array([[0.0], [1.0]])
    if categorical:
        return np.eye(c)[:, 1:]
    return (np.arange(c, dtype=float) / (c - 1))[:, None]  # bin value on [0, 1]


def configurations(parents: tuple[str, ...]) -> np.ndarray:
    """States of every parent configuration, last parent fastest: (n_configs, n_parents)."""
    cards = [card(p) for p in parents]
    if not cards:
        return np.zeros((1, 0), dtype=np.int64)
    return np.array(list(itertools.product(*[range(c) for c in cards])), dtype=np.int64)


def design(parents: tuple[str, ...], categorical: bool = False) -> np.ndarray:
    """(n_configs, n_features) location design of the configurations of ``parents``."""
    conf = configurations(parents)
    blocks = [feature_columns(p, categorical)[conf[:, n]] for n, p in enumerate(parents)]
    return np.hstack(blocks) if blocks else np.zeros((len(conf), 0))


@dataclass(frozen=True)
class Parametric:
    """The fixed parts of one parametric CPD: classes, design, stay bins, penalties."""

    k: int  # number of classes
    x: np.ndarray  # (U, m) design
    stay: np.ndarray | None  # (U,) stay bin per configuration (sticky) or None
    lam: float
    varying_stay: bool = False
    #: (U, m_stay) features of the stay logit when it varies (default: the location's ``x``)
    x_stay: np.ndarray | None = None

    @property
    def xs(self) -> np.ndarray:
        return self.x if self.x_stay is None else self.x_stay

    @property
    def n_stay(self) -> int:
        if self.stay is None:
            return 0
        return 1 + (self.xs.shape[1] if self.varying_stay else 0)

    @property
    def n_params(self) -> int:
        return (self.k - 1) + self.x.shape[1] + self.n_stay

    def penalty(self) -> np.ndarray:
        return self._penalty.copy()

    # Constants of the fit's hot loop, computed once per model (the dataclass is frozen, its
    # arrays never written; cached_property stores beside the fields)
    @cached_property
    def _penalty(self) -> np.ndarray:
        pen = np.full(self.n_params, SMALL_PENALTY)
        pen[self.k - 1 : self.k - 1 + self.x.shape[1]] = self.lam
        if self.varying_stay:
            pen[self.k + self.x.shape[1] :] = self.lam
        return pen

    @cached_property
    def _stay_indicator(self) -> np.ndarray:
        """(K, U): 1 at each configuration's stay bin (sticky families)."""
        s = np.zeros((self.k, self.x.shape[0]))
        s[self.stay, np.arange(self.x.shape[0])] = 1.0
        return s

    @cached_property
    def _stay_features(self) -> np.ndarray:
        """(U, n_stay): d(stay logit)/drho per configuration, (1, xs_u) or (1,)."""
        ones = np.ones((self.x.shape[0], 1))
        return np.hstack([ones, self.xs]) if self.varying_stay else ones

    @cached_property
    def _threshold_mask(self) -> np.ndarray:
        """(K-1, K-1): theta_j depends on a (column 0) and on d_l for l <= j."""
        return np.tril(np.ones((self.k - 1, self.k - 1)))

    def unpack(self, phi: np.ndarray) -> dict:
        """Named parameters of one fit (for the model file)."""
        k, m = self.k, self.x.shape[1]
        theta = phi[0] + np.concatenate([[0.0], np.cumsum(np.exp(phi[1 : k - 1]))])
        out = {"thresholds": theta.tolist(), "location": phi[k - 1 : k - 1 + m].tolist()}
        if self.stay is not None:
            rho = phi[k - 1 + m :]
            out["stay_logit"] = rho.tolist()
            out["stay_probability"] = (
                (1.0 / (1.0 + np.exp(-(rho[0] + (self.xs @ rho[1:] if len(rho) > 1 else 0.0))))).tolist()
                if len(rho) > 1
                else float(1.0 / (1.0 + np.exp(-rho[0])))
            )
        return out

    def probs_and_jacobian(self, phi: np.ndarray, jacobian: bool = True):
        """P (F, K, U) and dP/dphi (F, K, U, n_params) at parameters ``phi`` (F, n_params)."""
        p, jac = self._probs_and_jacobian(phi, jacobian)
        return p, (None if jac is None else np.moveaxis(jac, 1, 3))

    def _probs_and_jacobian(self, phi: np.ndarray, jacobian: bool = True):
        """:meth:`probs_and_jacobian` with the Jacobian parameter-major, (F, n_params, K, U): every
        parameter's block is written contiguously (the fit's hot loop)."""
        k, m = self.k, self.x.shape[1]
        n_f, u = phi.shape[0], self.x.shape[0]
        steps = np.exp(phi[:, 1 : k - 1])  # (F, K-2)
        theta = phi[:, :1] + np.concatenate([np.zeros((n_f, 1)), np.cumsum(steps, axis=1)], axis=1)
        eta = phi[:, k - 1 : k - 1 + m] @ self.x.T  # (F, U)
        cum = expit(theta[:, :, None] - eta[:, None, :])  # (F, K-1, U)
        pad = np.concatenate([np.zeros((n_f, 1, u)), cum, np.ones((n_f, 1, u))], axis=1)
        q = np.diff(pad, axis=1)  # (F, K, U)
        rho = phi[:, k - 1 + m :]
        sticky = self.stay is not None
        if sticky:
            logit = rho[:, :1] + (rho[:, 1:] @ self.xs.T if self.varying_stay else 0.0)  # (F, U)
            pi = expit(logit)[:, None, :]  # (F, 1, U)
            s = np.zeros((k, u))
            s[self.stay, np.arange(u)] = 1.0
            p = pi * s[None] + (1.0 - pi) * q
        else:
            p = q
        if not jacobian:
            return p, None
        # one array for the whole Jacobian, filled block by block (the same products as building
        # the blocks and concatenating them: bit for bit, two full-size copies fewer)
        jac = np.empty((n_f, self.n_params, k, u))
        omp = (1.0 - pi)[:, None] if sticky else None  # (F, 1, 1, U)

        def put(rows, block):
            if omp is not None:
                np.multiply(block, omp, out=jac[:, rows])  # written in place: no full-size temporary
            else:
                jac[:, rows] = block

        dens = cum * (1.0 - cum)  # (F, K-1, U)
        dpad = np.concatenate([np.zeros((n_f, 1, u)), dens, np.zeros((n_f, 1, u))], axis=1)
        # Q_j = F(theta_j - eta) - F(theta_{j-1} - eta) with theta_t = a + sum_{l <= t} exp(d_l):
        # dQ_j/da = dens_j - dens_{j-1}; dQ_j/dd_l = exp(d_l) (dens_j [j >= l] - dens_{j-1} [j > l])
        # (dens_t = 0 beyond the ends; class j has upper threshold j, lower threshold j - 1)
        upper, lower = dpad[:, 1:], dpad[:, :-1]  # (F, K, U)
        j_thr = np.empty((n_f, k - 1, k, u))
        j_thr[:, 0] = upper - lower
        cls = np.arange(k)[None, :, None]
        for l_ in range(1, k - 1):
            j_thr[:, l_] = steps[:, l_ - 1, None, None] * (upper * (cls >= l_) - lower * (cls > l_))
        put(slice(0, k - 1), j_thr)
        dq_deta = -(upper - lower)  # (F, K, U)
        put(slice(k - 1, k - 1 + m), dq_deta[:, None] * self.x.T[None, :, None, :])
        if sticky:
            d_rho = (pi * (1.0 - pi) * (s[None] - q))[:, None]  # (F, 1, K, U)
            jac[:, k - 1 + m : k + m] = d_rho
            if self.varying_stay:
                jac[:, k + m :] = d_rho * self.xs.T[None, :, None, :]
        return p, jac

    def forward(self, phi: np.ndarray):
        """(cum (F, K-1, U), Q (F, K, U), P (F, K, U)) at ``phi``: the same operations as
        :meth:`probs_and_jacobian` without the Jacobian, kept by the fit for the next step."""
        k, m = self.k, self.x.shape[1]
        n_f, u = phi.shape[0], self.x.shape[0]
        steps = np.exp(phi[:, 1 : k - 1])
        theta = phi[:, :1] + np.concatenate([np.zeros((n_f, 1)), np.cumsum(steps, axis=1)], axis=1)
        eta = phi[:, k - 1 : k - 1 + m] @ self.x.T  # (F, U)
        cum = expit(theta[:, :, None] - eta[:, None, :])  # (F, K-1, U)
        q = np.diff(np.concatenate([np.zeros((n_f, 1, u)), cum, np.ones((n_f, 1, u))], axis=1), axis=1)
        if self.stay is None:
            return cum, q, q
        pi = self._stay_probability(phi)
        return cum, q, pi * self._stay_indicator[None] + (1.0 - pi) * q

    def _stay_probability(self, phi: np.ndarray) -> np.ndarray:
        """(F, 1, U) probability of keeping the previous bin (sticky families)."""
        rho = phi[:, self.k - 1 + self.x.shape[1] :]
        return expit(rho[:, :1] + (rho[:, 1:] @ self.xs.T if self.varying_stay else 0.0))[:, None, :]

    def scoring_terms(self, phi: np.ndarray, counts: np.ndarray, n_u: np.ndarray, state=None, exact=False):
        """Gradient (F, P) and Fisher information (F, P, P) of the penalised objective (nats);
        ``state``: :meth:`forward` at ``phi`` if already computed; ``exact`` (a bool, or one per
        fold): the observed information (the objective's exact Hessian, :meth:`_curvature`)
        instead of Fisher's.

        The same quantities as ``J^T (counts / p)`` and ``J^T diag(n_u / p) J`` with the full
        Jacobian ``J`` of :meth:`probs_and_jacobian` (equal to rounding, tests/test_families.py),
        but through the chain rule: P depends on ``phi`` only through each configuration's K - 1
        threshold arguments ``z_j = theta_j - eta_u`` and (sticky) its stay logit, and
        ``dP_c/dz_j = a_j ([c == j] - [c == j + 1])``, so the local information in the z's is
        tridiagonal.  Why: the full Jacobian is (F, P, K, U) and building and contracting it was
        most of a selection's CPU; here every array is at most (F, K, U).
        """
        cum, q, p = state if state is not None else self.forward(phi)
        a = cum * (1.0 - cum)  # (F, K-1, U): dQ/dz scale
        b = None
        if self.stay is not None:
            pi = self._stay_probability(phi)
            a = a * (1.0 - pi)
            b = pi * (1.0 - pi) * (self._stay_indicator[None] - q)  # (F, K, U): dP/d(stay logit)
        p = np.clip(p, 1e-300, None)
        c = counts / p
        mask = np.broadcast_to(np.asarray(exact, dtype=bool), (len(phi),))
        exact = bool(mask.any())
        w = n_u[:, None, :] / p  # (F, K, U): expected (Fisher) or, where exact, observed weights
        if exact:
            w = np.where(mask[:, None, None], c / p, w)
        local = {
            "s_z": a * (c[:, :-1] - c[:, 1:]),  # (F, K-1, U) score in z
            "diag": a * a * (w[:, :-1] + w[:, 1:]),  # (F, K-1, U)
            "off": -a[:, :-1] * a[:, 1:] * w[:, 1:-1],  # (F, K-2, U): entry (j, j + 1)
        }
        if b is not None:
            wb = w * b
            local["m_zl"] = a * (wb[:, :-1] - wb[:, 1:])  # (F, K-1, U)
            local["m_ll"] = (wb * b).sum(axis=1)  # (F, U)
            local["s_l"] = (c * b).sum(axis=1)  # (F, U)
        if exact:
            self._curvature(local, cum, b, phi, mask.astype(float))
        grad, info = self._to_global(phi, local)
        if exact:
            # z_j = a + sum_{l <= j} exp(d_l) - eta: d2 z_j / dd_l^2 = exp(d_l) [l <= j], so the
            # log-likelihood's Hessian gains dL/dd_l on the diagonal of each step parameter d_l
            nt = self.k - 1
            idx = np.arange(1, nt)
            info[:, idx, idx] -= grad[:, idx] * mask[:, None]
        pen = self._penalty
        return -grad + pen * phi, info + np.diag(pen)

    def _curvature(self, local: dict, cum: np.ndarray, b: np.ndarray | None, phi: np.ndarray, on) -> None:
        """Turn the local Gauss terms (weights ``counts / p^2``) into the observed information: minus
        ``sum_c (counts_c / p_c) d2 P_c`` per configuration, in the local coordinates (z, stay logit l).

        ``d2 P_c / dz_j^2 = (1 - pi) F''(z_j) ([c == j] - [c == j + 1])`` with ``F'' = F (1 - F) (1 - 2F)``,
        ``d2 P_c / dz_j dl = -pi dP_c / dz_j`` and ``d2 P_c / dl^2 = (1 - 2 pi) dP_c / dl``, so each is
        the matching score term times a factor; the information in z stays tridiagonal (updated in place).
        ``on`` (F,): 1 for the folds that take it, 0 for those that keep Fisher's.
        """
        on3 = on[:, None, None]
        local["diag"] = local["diag"] - on3 * (1.0 - 2.0 * cum) * local["s_z"]
        if b is not None:
            pi = self._stay_probability(phi)
            local["m_zl"] = local["m_zl"] + on3 * pi * local["s_z"]
            local["m_ll"] = local["m_ll"] - on[:, None] * (1.0 - 2.0 * pi[:, 0]) * local["s_l"]

    def _to_global(self, phi: np.ndarray, local: dict):
        """Local scores and information per configuration -> log-likelihood gradient (F, P) and
        information (F, P, P).  dz_j/d(a, d_l) = T[j] (the same for every configuration),
        dz_j/dbeta = -x_u, d(stay logit)/drho = S_u = (1, xs_u)."""
        m, x, nt = self.x.shape[1], self.x, self.k - 1
        n_f = phi.shape[0]
        scale = np.exp(phi[:, :nt])
        scale[:, 0] = 1.0
        tmat = self._threshold_mask[None] * scale[:, None, :]  # (F, j, threshold parameter)
        tt = tmat.transpose(0, 2, 1)
        diag, off, s_z = local["diag"], local["off"], local["s_z"]
        mzz = np.zeros((n_f, nt, nt))
        j = np.arange(nt)
        mzz[:, j, j] = diag.sum(axis=2)
        mzz[:, j[:-1], j[1:]] = mzz[:, j[1:], j[:-1]] = off.sum(axis=2)
        row = diag.copy()  # (F, K-1, U): row sums of each configuration's z-information
        row[:, :-1] += off
        row[:, 1:] += off
        grad = np.empty((n_f, self.n_params))
        info = np.empty((n_f, self.n_params, self.n_params))
        grad[:, :nt] = (tt @ s_z.sum(axis=2)[..., None])[..., 0]
        grad[:, nt : nt + m] = -s_z.sum(axis=1) @ x
        info[:, :nt, :nt] = tt @ mzz @ tmat
        info[:, :nt, nt : nt + m] = -(tt @ (row @ x))
        info[:, nt : nt + m, nt : nt + m] = (x.T[None] * row.sum(axis=1)[:, None, :]) @ x
        if self.stay is not None:
            st = self._stay_features
            m_zl = local["m_zl"]
            grad[:, nt + m :] = local["s_l"] @ st
            info[:, :nt, nt + m :] = tt @ (m_zl @ st)
            info[:, nt : nt + m, nt + m :] = -(x.T[None] * m_zl.sum(axis=1)[:, None, :]) @ st
            info[:, nt + m :, nt + m :] = (st.T[None] * local["m_ll"][:, None, :]) @ st
            info[:, nt + m :, :nt] = info[:, :nt, nt + m :].transpose(0, 2, 1)
            info[:, nt + m :, nt : nt + m] = info[:, nt : nt + m, nt + m :].transpose(0, 2, 1)
        info[:, nt : nt + m, :nt] = info[:, :nt, nt : nt + m].transpose(0, 2, 1)
        return grad, info

    def initial(self, counts: np.ndarray) -> np.ndarray:
        """Start: thresholds of the pooled marginal, zero location, pi = 0.3."""
        n_f = counts.shape[0]
        marg = counts.sum(axis=(0, 2)) + 0.5
        cum = np.cumsum(marg)[:-1] / marg.sum()
        theta = np.log(cum / (1.0 - cum))
        phi = np.zeros(self.n_params)
        phi[0] = theta[0]
        if self.k > 2:
            phi[1 : self.k - 1] = np.log(np.maximum(np.diff(theta), 1e-3))
        if self.stay is not None:
            phi[self.k - 1 + self.x.shape[1]] = np.log(0.3 / 0.7)
        return np.tile(phi, (n_f, 1))

    def objective(self, phi: np.ndarray, counts: np.ndarray) -> np.ndarray:
        return self._objective(phi, counts)[0]

    def _objective(self, phi: np.ndarray, counts: np.ndarray):
        """The penalised objective (F,) and the :meth:`forward` state it was computed from."""
        state = self.forward(phi)
        with np.errstate(divide="ignore"):
            logp = np.log(np.clip(state[2], 1e-300, None))
        return -np.sum(counts * logp, axis=(1, 2)) + 0.5 * np.sum(self._penalty * phi**2, axis=1), state

    def fit(
        self, counts: np.ndarray, phi: np.ndarray | None = None, tol: float = 1e-10, max_iter: int = 100
    ) -> np.ndarray:
        """Penalised ML for every fold: ``counts`` (F, K, U) -> ``phi`` (F, n_params); the solver
        (Fisher scoring, then Newton on the exact Hessian) is :func:`.parametric_fit.fit_folds`."""
        return fit_folds(self, counts, phi, tol, max_iter)


def parametric_for(spec: CPDSpec, cand: Candidate) -> Parametric:
    x = design(cand.parents, cand.family in CATEGORICAL)
    stay = None
    if cand.family in STICKY:
        prev = stay_parent(spec)
        if prev is None or prev not in cand.parents:
            raise ValueError(f"sticky CPD {spec.variable} needs its previous state {prev} among the parents")
        stay = configurations(cand.parents)[:, cand.parents.index(prev)]
    x_stay = design(cand.parents, True) if cand.family in CATEGORICAL_STAY else None
    return Parametric(spec.card, x, stay, float(cand.strength), cand.family in VARYING_STAY, x_stay)
