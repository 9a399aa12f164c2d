"""Sequential doubly robust estimate of the answer at the trip end (Jiang and Li, 2016).

With a rider's scooter decisions ``1..T`` and the outcome ``Y`` after the last one::

    V_{T+1} = Y,     V_j = Vhat_j + rho_j (V_{j+1} - Qhat_j(h_j, a_j)),     estimate = mean over riders of V_1

``Qhat_j(h, a)`` is the held-out model's expected ``Y`` when the scooter takes ``a`` now and the
evaluated policy takes every later decision: from the rider's *measured* state before decision
``j``, through this scooter step, the logged robot events in between, the next intention
(drawn from ``P(i | w)``, or ``P(i | w, ip)`` with the rider's previous stated intention for a
model whose intention depends on it; each value a branch) and the policy's next action on the
belief the node would then hold -- exact enumeration, no sampling.  ``Vhat_j = sum_a pi(a | h_j) Qhat_j``.
It is unbiased if either the propensities (known here, by design) or the model is right, and
has lower variance than the product-weighted IS when the model is roughly right.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ...engine import batch
from ...engine.kernels import T_OF_STATE, W_OF_STATE, CompiledModel
from ...model.definition import BIN_VALUES, N_BINS

#: P(yield) of a policy given the node's belief (conditioned on the stated intention), its wO
#: belief, the stated intention (-1 = none) and the ip state (previous stated intention); one row.
PolicyProb = Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray], np.ndarray]

U_BOTH = np.stack([W_OF_STATE, T_OF_STATE], axis=1)  # (36, 2): E[w], E[t] of a state distribution


def _cond(cm: CompiledModel, s: np.ndarray, i: int, ctx: int = 0) -> tuple[np.ndarray, float]:
    post = s * cm.intention_by_context[ctx, i]
    z = float(post.sum())
    return (post / z if z > 0 else post), z


def _scooter(cm, s, i, a, ctx: int = 0):
    return s @ (cm.r_joint_marg_by_context[ctx, a] if i < 0 else cm.r_joint[a, int(i == a)])


class _Trip:
    """One rider's logged trip, and the recursion over its decisions."""

    def __init__(self, cm: CompiledModel, pi: PolicyProb, kind, action, intention, ks):
        self.cm, self.pi, self.kind, self.action, self.intention, self.ks = cm, pi, kind, action, intention, ks
        #: ip state before each decision from the logged intentions (0 throughout for a model without ip)
        ctx = [0]
        for k in ks[:-1]:
            ctx.append(int(batch.next_context(cm, ctx[-1], intention[k])))
        self.context = ctx

    def _after(self, ctx: int, i: int) -> int:
        return int(batch.next_context(self.cm, ctx, i))

    def node_belief_before(self, j: int, actions_override: dict | None = None):
        """The node's belief before decision j (unconditioned), on the logged events (or overridden actions)."""
        cm = self.cm
        wt, wo = cm.prior_wt[None, :].copy(), cm.prior_wo[None, :].copy()
        ctx = np.zeros(1, dtype=np.int64)
        for k in range(self.ks[j]):
            if self.kind[k] == batch.ROBOT:
                wt, wo = batch.robot_step(cm, wt, wo, self.action[k : k + 1])
            elif self.kind[k] == batch.SCOOTER:
                a = (actions_override or {}).get(k, self.action[k])
                i = self.intention[k : k + 1]
                b = batch.condition_on_intention(cm, wt, i, ctx)
                wt, wo = batch.scooter_step(cm, b, wo, np.array([a]), i, None, ctx)
                ctx = batch.next_context(cm, ctx, i)
        return wt, wo

    def p_yield(self, wt, wo, i: int, ctx: int = 0) -> float:
        c = np.array([ctx])
        b = batch.condition_on_intention(self.cm, wt, np.array([i]), c)
        return float(np.asarray(self.pi(b, wo, np.array([i]), c))[0])

    def q(self, j: int, s: np.ndarray, wt, wo, i: int, a: int, ctx: int | None = None) -> np.ndarray:
        """E[(w, t) after the last decision | true-state distribution s before decision j, i, a, pi later].

        ``ctx``: the ip state before decision j (default: the logged one)."""
        cm = self.cm
        ctx = self.context[j] if ctx is None else ctx
        si = _cond(cm, s, i, ctx)[0] if i >= 0 else s
        s2 = _scooter(cm, si, i, a, ctx)
        if j == len(self.ks) - 1:
            return s2 @ U_BOTH
        ii, c = np.array([i]), np.array([ctx])
        b = batch.condition_on_intention(cm, wt, ii, c)
        wt2, wo2 = batch.scooter_step(cm, b, wo, np.array([a]), ii, None, c)
        ctx2 = self._after(ctx, i)
        for k in range(self.ks[j] + 1, self.ks[j + 1]):  # robot events in between, as logged
            if self.kind[k] == batch.ROBOT:
                s2 = s2 @ cm.o_joint[self.action[k]]
                wt2, wo2 = batch.robot_step(cm, wt2, wo2, self.action[k : k + 1])
        i_next = int(self.intention[self.ks[j + 1]])
        branches = [(1.0, -1)] if i_next < 0 else [(float(s2 @ cm.intention_by_context[ctx2, x]), x) for x in (0, 1)]
        out = np.zeros(2)
        for p_i, x in branches:
            if p_i <= 0:
                continue
            py = self.p_yield(wt2, wo2, x, ctx2)
            for a2, pa in ((1, py), (0, 1.0 - py)):
                if pa > 0:
                    out += p_i * pa * self.q(j + 1, s2, wt2, wo2, x, a2, ctx2)
        return out


def trip_end_dr(
    cm: CompiledModel,
    pi: PolicyProb,
    kind: np.ndarray,
    action: np.ndarray,
    intention: np.ndarray,
    w: np.ndarray,
    t: np.ndarray,
    trips,
    propensity: float,
) -> np.ndarray:
    """(len(trips), 2) sequential DR values of (w, t) after each trip's last scooter decision (NaN: not measured)."""
    out = np.full((len(trips), 2), np.nan)
    for n, r in enumerate(trips):
        ks = np.flatnonzero(kind[r] == batch.SCOOTER)
        if len(ks) == 0:
            continue
        last = ks[-1]
        if w[r, last] < 0 or t[r, last] < 0:
            continue
        trip = _Trip(cm, pi, kind[r], action[r], intention[r], ks)
        v = np.array([BIN_VALUES[w[r, last]], BIN_VALUES[t[r, last]]])
        for j in range(len(ks) - 1, -1, -1):
            k = ks[j]
            wt, wo = trip.node_belief_before(j)
            if k > 0 and w[r, k - 1] >= 0 and t[r, k - 1] >= 0:
                s = np.zeros(N_BINS * N_BINS)
                s[w[r, k - 1] * N_BINS + t[r, k - 1]] = 1.0
            else:
                s = wt[0]
            i = int(intention[r, k])
            q = [trip.q(j, s, wt, wo, i, a) for a in (0, 1)]
            py = trip.p_yield(wt, wo, i, trip.context[j])
            a_log = int(action[r, k])
            rho = (py if a_log == 1 else 1.0 - py) / (propensity if a_log == 1 else 1.0 - propensity)
            v = py * q[1] + (1.0 - py) * q[0] + rho * (v - q[a_log])
        out[n] = v
    return out
