"""The batched filter's pure steps on arrays of beliefs, ``(trips, 36)`` and ``(trips, 6)``.

One function per kind of evidence or decision, each the per-row equivalent of the tracker's step
(:mod:`wbt_ros.engine.belief`, :mod:`wbt_ros.engine.decision`): the simulation, the look-ahead
and the off-policy evaluation compose them; :mod:`wbt_ros.engine.batch` runs whole encoded trips
with them and re-exports every public name here.  Rows that need the rider's previous stated
intention take it as a ``context`` array of ``ip`` states (0 none, 1 unyield, 2 yield; None =
none stated yet); :func:`next_context` moves it on after a scooter event.  Expected utility is
the shared core of :mod:`wbt_ros.engine.expected_utility` (re-exported here).
"""

from __future__ import annotations

import numpy as np

from ..model.definition import BIN_VALUES, LIKERT_EDGES, N_BINS
from .expected_utility import best_actions as best_actions  # the shared core, re-exported
from .expected_utility import expected_utilities as expected_utilities
from .expected_utility import utility_vectors as utility_vectors
from .kernels import N_JOINT, T_OF_STATE, W_OF_STATE, CompiledModel


class BatchEvidenceError(ValueError):
    """Evidence with probability 0 in some trips (their indices are in the message)."""


def prior(cm: CompiledModel, n: int) -> tuple[np.ndarray, np.ndarray]:
    return np.tile(cm.prior_wt, (n, 1)), np.tile(cm.prior_wo, (n, 1))


def _grouped_product(b: np.ndarray, ids: np.ndarray, kernels: np.ndarray) -> np.ndarray:
    """``out[r] = b[r] @ kernels[ids[r]]``: rows sorted by kernel once, one product per kernel."""
    n = b.shape[0]
    first = ids[0] if n else 0
    if n == 0 or (ids == first).all():
        return b @ kernels[first]
    order = np.argsort(ids, kind="stable")
    counts = np.bincount(ids, minlength=len(kernels))
    sorted_b = b[order]
    out_sorted = np.empty((n, kernels.shape[2]))
    lo = 0
    for k in np.flatnonzero(counts):
        hi = lo + counts[k]
        np.matmul(sorted_b[lo:hi], kernels[k], out=out_sorted[lo:hi])
        lo = hi
    out = np.empty_like(out_sorted)
    out[order] = out_sorted
    return out


def robot_step(cm: CompiledModel, wt: np.ndarray, wo: np.ndarray, action) -> tuple[np.ndarray, np.ndarray]:
    """O-DBN event for every row; ``action`` (trips,) 0/1."""
    action = np.broadcast_to(np.asarray(action, dtype=np.int64), (wt.shape[0],))
    return _grouped_product(wt, action, cm.o_joint), wo @ cm.o_other


def _contexts(context, n: int) -> np.ndarray:
    """``context`` (an ``ip`` state per row, or None = none stated yet) as an (n,) int array."""
    if context is None:
        return np.zeros(n, dtype=np.int64)
    return np.broadcast_to(np.asarray(context, dtype=np.int64), (n,))


def next_context(cm: CompiledModel, context, intention) -> np.ndarray:
    """The ``ip`` state after a scooter event: its stated intention (0/1) if any, else unchanged.

    Always 0 for a model whose intention ignores ``ip``: its three contexts are the same tables,
    and keeping one context keeps its products exactly those of the paper's model.
    """
    intention = np.asarray(intention, dtype=np.int64)
    if not cm.uses_previous_intention:
        return np.zeros(intention.shape, dtype=np.int64)
    return np.where(
        intention >= 0, intention + 1, np.broadcast_to(np.asarray(context, dtype=np.int64), intention.shape)
    )


def condition_on_intention(cm: CompiledModel, wt: np.ndarray, intention, context=None) -> np.ndarray:
    """Rows with ``intention`` 0/1 multiplied by P(i | w[k-1], ip) and renormalised; -1 unchanged.

    ``context``: the ``ip`` state of each row (None = no previous stated intention).
    """
    n = wt.shape[0]
    intention = np.broadcast_to(np.asarray(intention, dtype=np.int64), (n,))
    ctx = _contexts(context, n)
    known = intention >= 0
    if known.all():
        return _normalise(wt * cm.intention_by_context[ctx, intention], np.arange(n), "this intention")
    rows = np.flatnonzero(known)
    if len(rows) == 0:
        return wt
    out = wt.copy()
    out[rows] = _normalise(wt[rows] * cm.intention_by_context[ctx[rows], intention[rows]], rows, "this intention")
    return out


def _normalise(post: np.ndarray, rows: np.ndarray, what: str) -> np.ndarray:
    total = post.sum(axis=1, keepdims=True)
    bad = ~(total[:, 0] > 0.0)
    if bad.any():
        raise BatchEvidenceError(f"{what} has probability 0 in trip(s) {rows[bad][:10].tolist()}")
    return post / total


def _scooter_ids(action: np.ndarray, intention: np.ndarray, context: np.ndarray) -> np.ndarray:
    """Kernel index into :func:`scooter_kernels`: 0..3 = a * 2 + alignment, 4 + ip * 2 + a = not stated."""
    return np.where(intention >= 0, action * 2 + (intention == action), 4 + 2 * context + action)


def scooter_kernels(cm: CompiledModel) -> np.ndarray:
    """(10, 36, 36): stated (a * 2 + alignment), then not stated per ``ip`` context (4 + ip * 2 + a)."""
    return np.concatenate(
        [cm.r_joint.reshape(4, N_JOINT, N_JOINT), cm.r_joint_marg_by_context.reshape(6, N_JOINT, N_JOINT)]
    )


def scooter_step(
    cm: CompiledModel,
    wt: np.ndarray,
    wo: np.ndarray,
    action,
    intention,
    kernels: np.ndarray | None = None,
    context=None,
) -> tuple[np.ndarray, np.ndarray]:
    """R-DBN event.  Rows with a stated intention must already be conditioned on it; rows without
    one sum the intention out with P(i | w[k-1], ip) of their ``context`` (None = none stated yet)."""
    n = wt.shape[0]
    action = np.broadcast_to(np.asarray(action, dtype=np.int64), (n,))
    intention = np.broadcast_to(np.asarray(intention, dtype=np.int64), (n,))
    kernels = scooter_kernels(cm) if kernels is None else kernels
    ids = _scooter_ids(action, intention, _contexts(context, n))
    return (_grouped_product(wt, ids, kernels), _grouped_product(wo, action, cm.r_other))


def report_likelihoods(report_w: np.ndarray, report_t: np.ndarray, matrix: np.ndarray) -> np.ndarray:
    """(trips, 36) likelihood of self-reports (NaN = not reported) under ``matrix[j, b]``."""
    n = len(report_w)
    lik = np.ones((n, N_BINS, N_BINS))
    for scores, axis in ((report_w, 0), (report_t, 1)):
        scores = np.asarray(scores, dtype=float)
        have = ~np.isnan(scores)
        if not have.any():
            continue
        bins = np.digitize(scores[have], LIKERT_EDGES[1:-1], right=True)
        rows = matrix[bins]  # (m, 6) over the true bin
        lik[have] *= rows[:, :, None] if axis == 0 else rows[:, None, :]
    return lik.reshape(n, N_JOINT)


def condition_on_reports(wt: np.ndarray, report_w, report_t, matrix: np.ndarray) -> np.ndarray:
    lik = report_likelihoods(np.asarray(report_w, dtype=float), np.asarray(report_t, dtype=float), matrix)
    return _normalise(wt * lik, np.arange(wt.shape[0]), "this report")


def means(wt: np.ndarray, wo: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """E[w], E[t], E[wO] on [0, 1] per row."""
    return wt @ W_OF_STATE, wt @ T_OF_STATE, wo @ BIN_VALUES
