"""Open-loop prediction: beliefs filtered from the prior on actions and intentions only.

What the deployed node knows when no rider reports arrive: from the model's prior (the initial
slice, i.e. the state after event 0), only the actions and stated intentions so far are
evidence (the rider's answers are never fed back); the intention is predicted before it is
observed, then conditioned on.  All riders of a fold advance together, one event a step.
"""

from __future__ import annotations

import numpy as np

from ...engine.kernel_layout import context_kernel_stack
from ...engine.kernels import CompiledModel
from ...model.definition import N_BINS
from ..data.event_arrays import EventArrays


def open_loop(
    cm: CompiledModel,
    ev: EventArrays,
    groups: np.ndarray,
    seq: np.ndarray,
    kernels: np.ndarray | None = None,
    kid: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Beliefs of every event of ``groups`` riders filtered from the prior on actions/intentions only.

    Returns ``(rows, p_w, p_t, p_i_yield)``: for each event of those riders after their first
    (``rows``), the marginals of w and t after it and P(intention = yield) before it (NaN for
    robot events).  Event 0's state is the prior itself (the initial slice is fitted on it).
    """
    kernels = context_kernel_stack(cm) if kernels is None else kernels
    kid = ev.context_kernel_ids() if kid is None else kid
    by_context = cm.intention_by_context  # (ip, i, 36)
    belief = np.tile(cm.prior_wt, (len(groups), 1))
    sub = seq[groups]
    out_rows, out_w, out_t, out_i = [], [], [], []
    for k in range(1, sub.shape[1]):
        rows = sub[:, k]
        live = rows >= 0
        if not live.any():
            break
        r = rows[live]
        b = belief[live]
        p_yes = np.full(len(r), np.nan)
        sc = ev.scooter[r]
        if sc.any():
            # a model whose intention ignores ip: one matrix product (as before ip existed, so the
            # paper model's figures stay bit-identical); otherwise per-row context columns
            ctx = ev.prev_intention[r] if cm.uses_previous_intention else np.zeros(len(r), dtype=np.int64)
            if cm.uses_previous_intention:
                p_yes[sc] = np.einsum("ns,ns->n", b[sc], by_context[ctx[sc], 1])
            else:
                p_yes[sc] = b[sc] @ by_context[0, 1]
            known = sc & (ev.intention[r] >= 0)
            if known.any():
                lik = by_context[ctx[known], ev.intention[r[known]]]
                post = b[known] * lik
                b[known] = post / post.sum(axis=1, keepdims=True)
        b = np.einsum("ni,nij->nj", b, kernels[kid[r]])
        belief[live] = b
        joint = b.reshape(len(r), N_BINS, N_BINS)
        out_rows.append(r)
        out_w.append(joint.sum(axis=2))
        out_t.append(joint.sum(axis=1))
        out_i.append(p_yes)
    if not out_rows:
        z = np.zeros((0, N_BINS))
        return np.zeros(0, dtype=np.int64), z, z, np.zeros(0)
    return np.concatenate(out_rows), np.concatenate(out_w), np.concatenate(out_t), np.concatenate(out_i)
