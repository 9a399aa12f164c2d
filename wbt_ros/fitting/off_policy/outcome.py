"""What the node believes at each logged decision, and the outcome model ``Q(h, a)`` of a fold model.

``Q`` is the doubly robust estimators' model part: the fold model's one-step prediction of the
answer after the decision from the rider's measured previous w and t (else the node's belief),
the stated intention and the action.
"""

from __future__ import annotations

import numpy as np

from ...engine import batch
from ...engine.kernels import T_OF_STATE, W_OF_STATE, CompiledModel
from ...model.definition import N_BINS
from .decisions import Decisions, model_contexts

OUTCOMES = ("wellbeing", "trust")


def node_beliefs(cm: CompiledModel, kind, action, intention, dec: Decisions) -> tuple[np.ndarray, np.ndarray]:
    """The node's belief at every decision (conditioned on the stated intention), on the logged past
    (with the rider's previous stated intention for a model whose intention depends on it)."""
    wt, wo = node_beliefs_before(cm, kind, action, intention, dec)
    return batch.condition_on_intention(cm, wt, dec.intention, model_contexts(cm, dec)), wo


def node_beliefs_before(cm: CompiledModel, kind, action, intention, dec: Decisions) -> tuple[np.ndarray, np.ndarray]:
    """The node's belief at every decision *before* the stated intention is conditioned on (what it
    would hold had the rider not said it), on the logged past; rows as ``dec``."""
    n, k_max = kind.shape
    wt, wo = batch.prior(cm, n)
    ctx = np.zeros(n, dtype=np.int64)
    out_wt = np.zeros((len(dec.trip), wt.shape[1]))
    out_wo = np.zeros((len(dec.trip), N_BINS))
    pos = {(r, k): j for j, (r, k) in enumerate(zip(dec.trip, dec.k))}
    for k in range(k_max):
        rob = np.flatnonzero(kind[:, k] == batch.ROBOT)
        if len(rob):
            wt[rob], wo[rob] = batch.robot_step(cm, wt[rob], wo[rob], action[rob, k])
        sc = np.flatnonzero(kind[:, k] == batch.SCOOTER)
        if len(sc):
            idx = [pos[(r, k)] for r in sc]
            out_wt[idx], out_wo[idx] = wt[sc], wo[sc]
            b = batch.condition_on_intention(cm, wt[sc], intention[sc, k], ctx[sc])
            wt[sc], wo[sc] = batch.scooter_step(cm, b, wo[sc], action[sc, k], intention[sc, k], None, ctx[sc])
            ctx[sc] = batch.next_context(cm, ctx[sc], intention[sc, k])
    return out_wt, out_wo


def outcome_model(cm: CompiledModel, dec: Decisions, rows: np.ndarray, wt: np.ndarray) -> dict[str, np.ndarray]:
    """``Q[outcome]`` (len(rows), 2): E[Y | measured previous state (else the belief), intention, a]."""
    out = {o: np.zeros((len(rows), 2)) for o in OUTCOMES}
    measured = (dec.w_prev[rows] >= 0) & (dec.t_prev[rows] >= 0)
    start = np.where(measured[:, None], 0.0, wt)
    s_prev = dec.w_prev[rows] * N_BINS + dec.t_prev[rows]
    start[np.flatnonzero(measured), s_prev[measured]] = 1.0
    i = dec.intention[rows]
    ctx = model_contexts(cm, dec)[rows]
    for o, u in (("wellbeing", W_OF_STATE), ("trust", T_OF_STATE)):
        for a in (0, 1):
            known = np.stack([cm.r_joint[a, al] @ u for al in (0, 1)])  # (al, 36)
            marg = np.stack([cm.r_joint_marg_by_context[c, a] @ u for c in range(3)])  # (ip, 36)
            al = (i == a).astype(np.int64)
            lik = np.where((i >= 0)[:, None], cm.intention_by_context[ctx, np.maximum(i, 0)], 1.0)
            b = start * lik
            b = b / b.sum(axis=1, keepdims=True)
            out[o][:, a] = np.where(i >= 0, np.einsum("nj,nj->n", b, known[al]), np.einsum("nj,nj->n", b, marg[ctx]))
    return out
