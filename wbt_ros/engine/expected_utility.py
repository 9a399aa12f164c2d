"""Expected utility of the next scooter decision for beliefs stacked on a leading axis: the one core.

``EU(a) = sum_o P(o | evidence, do(aR[k] = a)) U(o, a)`` (the paper's eqs. 9-10; objectives and
the sign of ``C`` in :mod:`wbt_ros.engine.decision`).  Every caller computes it here:

* the tracker's single recommendation (:func:`wbt_ros.engine.decision.expected_utilities`,
  one row),
* the look-ahead's first event (:func:`wbt_ros.engine.lookahead.lookahead_utilities`; ``H = 1``
  is this function itself),
* the batched engine, the simulation and the off-policy evaluation
  (:mod:`wbt_ros.engine.batch`, whole arrays of trips).

Why one matrix product: ``EU`` is linear in the belief, so the per-state utility of each kernel
(``K @ u``, the columns of :func:`utility_vectors`, computed once per model and objective and
cached) turns every case -- intention stated or not, each previous-intention context -- into a
column of ``wt @ columns``; a row then picks its two columns.  Utilities are ordered
``[unyield, yield]`` (the action index); wO and the cost only enter the ``tradeoff`` objective.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..model.definition import BIN_VALUES, UNYIELD, YIELD
from ..objectives import OBJECTIVES
from .kernels import N_JOINT, T_OF_STATE, W_OF_STATE, CompiledModel

_ACTIONS = np.array([UNYIELD, YIELD], dtype=np.int64)
_CACHE: dict[tuple[int, str], tuple[CompiledModel, dict[str, np.ndarray]]] = {}
_CACHE_SIZE = 32


def check_objective(objective: str, yield_cost: float) -> None:
    """ValueError (one line) unless ``objective`` is known and ``yield_cost`` a finite C >= 0."""
    if objective not in OBJECTIVES:
        raise ValueError(f"objective must be one of {OBJECTIVES}, got {objective!r}")
    if not (isinstance(yield_cost, (int, float)) and math.isfinite(yield_cost) and yield_cost >= 0):
        raise ValueError(f"yield_cost must be a finite number >= 0, got {yield_cost!r}")


def rider_utility(objective: str) -> np.ndarray:
    """(36,) the rider's utility per joint state (w, t) on [0, 1]: t for ``trust``, else w."""
    return T_OF_STATE if objective == "trust" else W_OF_STATE


def utility_vectors(cm: CompiledModel, objective: str) -> dict[str, np.ndarray]:
    """Per-state expected utilities of the next scooter event, the terms of EU(a) = b . v.

    ``columns`` (36, 6) holds [not stated a = 0, 1 | stated a * 2 + al]; for a model whose
    intention depends on ``ip`` four more columns follow, not stated a = 0, 1 for ``ip`` 1 and 2
    (``ip`` 0 is the first pair).  Cached per (model, objective): the tables are read-only.
    """
    key = (id(cm), objective)
    hit = _CACHE.get(key)
    if hit is not None and hit[0] is cm:
        return hit[1]
    u = rider_utility(objective)
    marg_ctx = np.stack([[cm.r_joint_marg_by_context[c, a] @ u for a in (UNYIELD, YIELD)] for c in range(3)])
    marg = marg_ctx[0]  # (2, 36)
    known = np.stack([[cm.r_joint[a, al] @ u for al in (0, 1)] for a in (UNYIELD, YIELD)])  # (2 a, 2 al, 36)
    blocks = [marg, known.reshape(4, N_JOINT)] + ([marg_ctx[1], marg_ctx[2]] if cm.uses_previous_intention else [])
    vectors = {
        "marg": marg,
        "marg_by_context": marg_ctx,  # (3 ip, 2 a, 36)
        "known": known,
        "columns": np.ascontiguousarray(np.concatenate(blocks).T),  # (36, 6) or (36, 10)
        "other": np.stack([cm.r_other[a] @ BIN_VALUES for a in (UNYIELD, YIELD)]),  # (2, 6)
    }
    vectors["other_t"] = vectors["other"].T  # the view ``.T`` makes (the same product), made once
    for v in vectors.values():
        v.setflags(write=False)
    if len(_CACHE) >= _CACHE_SIZE:
        _CACHE.pop(next(iter(_CACHE)))
    _CACHE[key] = (cm, vectors)
    return vectors


def _one_pair(cm: CompiledModel, intention: int | None, context: int | None) -> tuple[int, int]:
    """The columns of ``columns`` holding EU of [unyield, yield] for one (intention, ``ip``),
    the first the smaller.

    Stated intention i (0/1): column ``2 + 2 a + (i == a)``; not stated with ``ip`` context
    c = 1, 2 (a model that uses it): ``4 + 2 c + a``; otherwise ``a``.
    """
    if intention is not None and intention >= 0:
        return 2 + (intention == UNYIELD), 4 + (intention == YIELD)
    if context and cm.uses_previous_intention:
        return 4 + 2 * context, 5 + 2 * context
    return UNYIELD, YIELD


def _row_pairs(cm: CompiledModel, n: int, intention: Any, context: Any) -> np.ndarray:
    """(n, 2) :func:`_one_pair` of each row, for per-row ``intention`` and ``context`` arrays."""
    ids = np.broadcast_to(_ACTIONS, (n, 2))
    if context is not None and cm.uses_previous_intention:
        ctx = np.broadcast_to(np.asarray(context, dtype=np.int64), (n,))[:, None]
        ids = np.where(ctx > 0, 4 + 2 * ctx + _ACTIONS, ids)
    if intention is not None:
        i = np.broadcast_to(np.asarray(intention, dtype=np.int64), (n,))[:, None]
        ids = np.where(i >= 0, 2 + 2 * _ACTIONS + (i == _ACTIONS), ids)
    return ids


def _is_scalar(x: Any) -> bool:
    return x is None or isinstance(x, (int, np.integer))


def expected_utilities(
    cm: CompiledModel,
    wt: np.ndarray,
    wo: np.ndarray,
    objective: str = "wellbeing",
    yield_cost: float = 0.0,
    intention: Any = None,
    vectors: dict | None = None,
    context: Any = None,
) -> np.ndarray:
    """(n, 2) EU of [unyield, yield] for beliefs ``wt`` (n, 36) over (w[k-1], t[k-1]) and ``wo``
    (n, 6) over wO[k-1] (probabilities, each row summing to 1); (2,) for one belief (``wt``
    (36,), ``wo`` (6,)), bit for bit that row of the batched form.

    Rows with a stated ``intention`` (0/1; -1 = none; None = none for every row) must already be
    conditioned on it (the tracker does this); rows without one use their ``context`` (the
    rider's previous stated intention as an ``ip`` state, 0 = none; None = 0 for every row).
    ``vectors``: :func:`utility_vectors` of (``cm``, ``objective``), looked up when None.

    One belief takes the same product (``dot`` of one row is the same BLAS call as of a row of
    many), then the pair's two sums on Python floats (``tolist``: the same IEEE double additions
    as numpy's, without the row's slicing and in-place updates, ~3 µs of ufunc set-up).
    """
    if not (objective in OBJECTIVES and type(yield_cost) is float and 0.0 <= yield_cost < math.inf):
        check_objective(objective, yield_cost)  # the common case answered without a call
    if vectors is None:
        hit = _CACHE.get((id(cm), objective))
        vectors = hit[1] if hit is not None and hit[0] is cm else utility_vectors(cm, objective)
    if wt.ndim == 1:  # one belief (the tracker's recommendation, once per output step)
        cols1 = wt.dot(vectors["columns"]).tolist()
        first, second = _one_pair(cm, intention, context or None)
        unyield, yield_ = cols1[first], cols1[second]
        if objective == "tradeoff":
            other1 = wo.dot(vectors["other_t"]).tolist()
            unyield, yield_ = _with_other(unyield, yield_, other1[UNYIELD], other1[YIELD], yield_cost)
        return np.array((unyield, yield_))
    n = wt.shape[0]
    # ndarray.dot: the same BLAS product as ``@`` (bit for bit, any number of rows), without
    # the gufunc machinery (~half the instructions of a one-row product)
    cols = wt.dot(vectors["columns"])  # EU terms: marg a=0, a=1, then a*2+al, then marg of ip 1, 2
    if _is_scalar(intention) and _is_scalar(context):  # one pair of columns for every row
        pair = _one_pair(cm, None if intention is None else int(intention), None if context is None else int(context))
        eu = cols[:, pair[0] : pair[1] + 1 : pair[1] - pair[0]].copy()  # a slice: no fancy index
    else:
        eu = cols[np.arange(n)[:, None], _row_pairs(cm, n, intention, context)]
    if objective == "tradeoff":
        other = wo.dot(vectors["other_t"])
        eu[:, UNYIELD], eu[:, YIELD] = _with_other(
            eu[:, UNYIELD], eu[:, YIELD], other[:, UNYIELD], other[:, YIELD], yield_cost
        )
    return eu


def _with_other(unyield: Any, yield_: Any, other_unyield: Any, other_yield: Any, yield_cost: float) -> tuple[Any, Any]:
    """The ``tradeoff`` objective's EU pair from the rider's: plus the other road user's expected
    wO under each action, the yield one minus the cost ``C`` (floats or columns alike: the same
    additions in the same order)."""
    return unyield + other_unyield, yield_ + other_yield - yield_cost


def best_actions(eu: np.ndarray) -> np.ndarray:
    """Argmax per row of (n, 2) utilities; an exact tie recommends yield (the prosocial default)."""
    return (eu[:, YIELD] >= eu[:, UNYIELD]).astype(np.int64)


__all__ = ["best_actions", "check_objective", "expected_utilities", "rider_utility", "utility_vectors"]
