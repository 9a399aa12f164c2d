"""One-step prediction: the next (w, t) and the intention from the measured previous state.

Given the measured (w, t) after the previous event and this event's action (and stated
intention), the model's transition gives P(w[k]) and P(t[k]); the intention is predicted from
the measured w[k-1] (and the previous stated intention, for a model whose intention uses it).
Batched over events with the engine's compiled matrices (:mod:`~wbt_ros.engine.kernel_layout`;
``tests/test_evaluate.py`` checks them against :class:`~wbt_ros.engine.BeliefTracker`).
"""

from __future__ import annotations

import numpy as np

from ...engine.kernel_layout import context_kernel_stack
from ...engine.kernels import CompiledModel
from ...model.definition import N_BINS
from ..data.event_arrays import EventArrays


def one_step(
    cm: CompiledModel,
    ev: EventArrays,
    rows_w: np.ndarray,
    rows_t: np.ndarray,
    rows_i: np.ndarray,
    kernels: np.ndarray | None = None,
    kid: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """P(w[k]), P(t[k]) given the measured previous state and this event; P(i[k]=yield | w[k-1])."""
    kernels = context_kernel_stack(cm) if kernels is None else kernels
    kid = ev.context_kernel_ids() if kid is None else kid
    s_prev = ev.w_prev * N_BINS + ev.t_prev
    out = []
    for rows, axis in ((rows_w, 2), (rows_t, 1)):
        joint = kernels[kid[rows], s_prev[rows]].reshape(len(rows), N_BINS, N_BINS)
        out.append(joint.sum(axis=axis))
    p_i = cm.p_intention_by_context[ev.prev_intention[rows_i], 1, ev.w_prev[rows_i]]
    return out[0], out[1], p_i
