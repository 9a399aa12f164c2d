"""Look-ahead decisions: the scooter action maximising expected utility summed over H events.

The paper's CIM is myopic: it scores an action by the utility of the state right after it
(``H = 1``, :func:`~wbt_ros.engine.decision.expected_utilities`).  With a planning horizon
``H`` the value of action ``a`` is the expected sum of the utilities after this event and the
next ``H - 1`` events, when every later scooter decision is itself taken optimally with what
will be known then -- exact expectimax over the belief:

* **who acts next**: each later event is the scooter's with probability ``p_scooter`` (else the
  robot's), or follows a known ``schedule`` (repeated cyclically);
* **the robot's action**: yield with probability ``p_robot_yield`` (observed when it happens);
* **the rider's later intentions**: ``marginalised`` (not stated; later steps sum over
  ``P(i | w[k-1])`` as the tracker does without an intention) or ``stated`` (the rider will
  state one before each later decision: a chance node, and the decision sees it);
* utilities per event as the objective: ``w``, ``t``, or ``w + wO`` minus ``C`` for every
  scooter yield (robot events have no cost).  Self-reports are not anticipated;
* **the previous stated intention** (``ip``, for a model whose intention depends on it, e.g.
  ``params/selected_model.yaml``): every node of the tree knows it exactly -- it is the last
  intention stated on the path to it (the open decision's, if stated, else the tracker's), so
  each node carries its ``ip`` state and its intention likelihoods and not-stated kernels are
  those of that state.  A model whose intention ignores ``ip`` keeps one context throughout.

Exactness without renormalising: beliefs are carried unnormalised (``P(i) * P(. | i)`` is the
intention-conditioned belief times its probability) and a value is homogeneous of degree one
in that mass, so chance nodes are sums and decision nodes maxima of linear terms.  Levels are
expanded breadth-first with one matrix product per level, so ``H = 3`` costs a handful of
numpy calls.  ``tests/test_lookahead.py`` checks it against brute-force enumeration of every
policy tree for ``H = 2, 3`` (random models with and without ``ip``); ``H = 1`` is routed to the
myopic rule itself, bit for bit.  The first event's utilities are the shared core's
(:mod:`wbt_ros.engine.expected_utility`), the later events' the level tables below.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..model.definition import BIN_VALUES, N_BINS, UNYIELD, YIELD
from . import batch
from .belief import Belief
from .decision import Recommendation, best_action, recommend
from .expected_utility import check_objective, expected_utilities, rider_utility, utility_vectors
from .kernels import N_JOINT, CompiledModel

INTENTION_MODELS = ("marginalised", "stated")
CONTRIBUTORS = ("robot", "scooter")
#: Largest horizon accepted: the tree grows up to 6x per event; H = 6 took 5-50 ms per recommendation
#: on the shared machine (stated intentions the slower), H = 7 up to 0.2 s: too slow beside a planner.
MAX_HORIZON = 6


@dataclass(frozen=True)
class Planning:
    """How far and under which assumptions about the future the recommendation plans."""

    horizon: int = 1
    p_scooter: float = 0.5
    p_robot_yield: float = 0.5
    schedule: tuple[str, ...] = ()
    intentions: str = "marginalised"

    def __post_init__(self):
        problem = planning_problem(self.horizon, self.p_scooter, self.p_robot_yield, self.schedule, self.intentions)
        if problem:
            raise ValueError(problem)

    def p_scooter_at(self, j: int) -> float:
        """P(the j-th event after the current decision is a scooter event), j = 1, 2, ..."""
        if self.schedule:
            return 1.0 if self.schedule[(j - 1) % len(self.schedule)] == "scooter" else 0.0
        return self.p_scooter

    def describe(self) -> str:
        if self.horizon == 1:
            return "H = 1 (myopic, the paper's CIM)"
        who = (
            f"schedule {','.join(self.schedule)} (cyclic)" if self.schedule else f"P(scooter next) = {self.p_scooter:g}"
        )
        return (
            f"H = {self.horizon}, {who}, P(robot yields) = {self.p_robot_yield:g}, later intentions {self.intentions}"
        )


def planning_problem(horizon, p_scooter, p_robot_yield, schedule, intentions) -> str | None:
    """Why these planning settings are invalid (one line), or None."""
    if isinstance(horizon, bool) or not isinstance(horizon, (int, np.integer)) or not 1 <= horizon <= MAX_HORIZON:
        return f"planning horizon must be an integer in [1, {MAX_HORIZON}], got {horizon!r}"
    for name, p in (("p_scooter", p_scooter), ("p_robot_yield", p_robot_yield)):
        if isinstance(p, bool) or not isinstance(p, (int, float)) or not math.isfinite(p) or not 0.0 <= p <= 1.0:
            return f"planning {name} must be a probability in [0, 1], got {p!r}"
    if not isinstance(schedule, tuple) or any(c not in CONTRIBUTORS for c in schedule):
        return f"planning schedule must be a sequence of 'robot'/'scooter', got {schedule!r}"
    if intentions not in INTENTION_MODELS:
        return f"planning intentions must be one of {', '.join(INTENTION_MODELS)}, got {intentions!r}"
    return None


def parse_schedule(text: str) -> tuple[str, ...]:
    """``"robot,scooter"`` -> ``("robot", "scooter")``; empty -> ``()`` (use p_scooter)."""
    parts = tuple(p.strip() for p in text.split(",")) if text.strip() else ()
    bad = [p for p in parts if p not in CONTRIBUTORS]
    if bad:
        raise ValueError(f"schedule entries must be robot or scooter, got {bad[0]!r}")
    return parts


@dataclass(frozen=True)
class _Level:
    """The branches of one future event, every matrix stacked over branches ``c``; the rider's
    matrices have a leading axis over the node's ``ip`` context (length 1 for a model whose
    intention ignores it)."""

    k_cat: np.ndarray  # (X, 36, C*36) rider kernels (intention likelihood folded in)
    mass: np.ndarray  # (X, 36, C) row sums: P(intention) factor (1 when none)
    u_rider: np.ndarray  # (X, 36, C) expected rider utility after the branch
    child_ctx: np.ndarray  # (X, C) the ip context of each branch's child
    wo_cat: np.ndarray  # (6, C*6)
    wo_u: np.ndarray  # (6, C) expected wO after the branch
    cost: np.ndarray  # (C,) yield cost paid (tradeoff)
    singles: np.ndarray  # chance children (robot actions), indices
    single_w: np.ndarray
    pairs: np.ndarray  # (G, 2) decision groups [unyield child, yield child]
    pair_w: np.ndarray

    @property
    def width(self) -> int:
        return self.cost.shape[0]


_CACHE: dict = {}
_CACHE_SIZE = 32


def _tables(cm: CompiledModel, objective: str, yield_cost: float, plan: Planning):
    """(levels, utility vectors, scooter kernels), cached per (model, objective, C, plan)."""
    key = (id(cm), objective, float(yield_cost), plan)
    hit = _CACHE.get(key)
    if hit is not None and hit[0] is cm:
        return hit[1]
    tables = (
        _build_levels(cm, objective, yield_cost, plan),
        utility_vectors(cm, objective),
        batch.scooter_kernels(cm),
    )
    if len(_CACHE) >= _CACHE_SIZE:
        _CACHE.pop(next(iter(_CACHE)))
    _CACHE[key] = (cm, tables)
    return tables


def _build_levels(cm: CompiledModel, objective: str, yield_cost: float, plan: Planning) -> list[_Level]:
    u = rider_utility(objective)
    n_ctx = 3 if cm.uses_previous_intention else 1
    out = []
    for j in range(1, plan.horizon):
        ps = plan.p_scooter_at(j)
        kern: list[list[np.ndarray]] = [[] for _ in range(n_ctx)]  # per context: one rider kernel per branch
        child: list[list[int]] = [[] for _ in range(n_ctx)]  # per context: the ip context after the branch
        wok: list[np.ndarray] = []  # the branch's wO kernel
        cost: list[float] = []
        singles: list[int] = []  # chance branches (robot actions) and their weights
        single_w: list[float] = []
        pairs: list[list[int]] = []  # decision groups [unyield branch, yield branch] and their weights
        pair_w: list[float] = []
        if ps < 1.0:
            for a, q in ((UNYIELD, 1.0 - plan.p_robot_yield), (YIELD, plan.p_robot_yield)):
                if q > 0.0:
                    singles.append(len(wok))
                    single_w.append((1.0 - ps) * q)
                    for c in range(n_ctx):
                        kern[c].append(cm.o_joint[a])
                        child[c].append(c)
                    wok.append(cm.o_other)
                    cost.append(0.0)
        if ps > 0.0:
            groups = [None] if plan.intentions == "marginalised" else [UNYIELD, YIELD]
            for i in groups:
                pairs.append([len(wok), len(wok) + 1])
                pair_w.append(ps)
                for a in (UNYIELD, YIELD):
                    for c in range(n_ctx):
                        if i is None:
                            kern[c].append(cm.r_joint_marg_by_context[c, a])
                            child[c].append(c)
                        else:
                            kern[c].append(cm.intention_by_context[c, i][:, None] * cm.r_joint[a, int(i == a)])
                            child[c].append(i + 1 if n_ctx > 1 else 0)
                    wok.append(cm.r_other[a])
                    cost.append(yield_cost if a == YIELD else 0.0)
        kernels = np.stack([np.stack(k) for k in kern])  # (X, C, 36, 36)
        wo_kernels = np.stack(wok)
        out.append(
            _Level(
                k_cat=np.stack([np.concatenate(k, axis=1) for k in kern]),
                mass=np.swapaxes(kernels.sum(axis=3), 1, 2),
                u_rider=np.swapaxes(kernels @ u, 1, 2),
                child_ctx=np.array(child, dtype=np.int64),
                wo_cat=np.concatenate(wok, axis=1),
                wo_u=(wo_kernels @ BIN_VALUES).T,
                cost=np.array(cost),
                singles=np.array(singles, dtype=np.int64),
                single_w=np.array(single_w),
                pairs=np.array(pairs, dtype=np.int64).reshape(-1, 2),
                pair_w=np.array(pair_w),
            )
        )
    return out


def _by_context(x: np.ndarray, ctx: np.ndarray, mats: np.ndarray) -> np.ndarray:
    """``out[r] = x[r] @ mats[ctx[r]]``; one product when every row has the same context."""
    if len(mats) == 1:
        return x @ mats[0]
    first = ctx[0] if len(ctx) else 0
    if (ctx == first).all():
        return x @ mats[first]
    out = np.empty((x.shape[0], mats.shape[2]))
    for c in np.unique(ctx):
        r = np.flatnonzero(ctx == c)
        out[r] = x[r] @ mats[c]
    return out


def _value(levels: list[_Level], j: int, wt: np.ndarray, wo: np.ndarray, ctx: np.ndarray, tradeoff: bool) -> np.ndarray:
    """Optimal expected utility of the events j+1 .. H-1 from (unnormalised) ``wt`` and ``wo``
    of nodes whose previous stated intention is ``ctx`` (ip states)."""
    lv = levels[j]
    n, c = wt.shape[0], lv.width
    v = _by_context(wt, ctx, lv.u_rider)
    if tradeoff:
        mass = _by_context(wt, ctx, lv.mass)
        v += mass * (wo @ lv.wo_u - lv.cost)
    if j + 1 < len(levels):
        child_wt = _by_context(wt, ctx, lv.k_cat).reshape(n * c, N_JOINT)
        child_wo = (wo @ lv.wo_cat).reshape(n * c, N_BINS)
        child_ctx = lv.child_ctx[ctx].reshape(n * c)
        v += _value(levels, j + 1, child_wt, child_wo, child_ctx, tradeoff).reshape(n, c)
    out = v[:, lv.singles] @ lv.single_w if len(lv.singles) else np.zeros(n)
    if len(lv.pairs):
        out = out + np.maximum(v[:, lv.pairs[:, 0]], v[:, lv.pairs[:, 1]]) @ lv.pair_w
    return out


def _rows_per_chunk(levels: list[_Level]) -> int:
    nodes = 2
    for lv in levels[:-1]:
        nodes *= lv.width
    return max(1, (1 << 21) // (nodes * N_JOINT))


def lookahead_utilities(
    cm: CompiledModel,
    wt: np.ndarray,
    wo: np.ndarray,
    objective: str = "wellbeing",
    yield_cost: float = 0.0,
    intention=None,
    plan: Planning = Planning(),
    context=None,
) -> np.ndarray:
    """(n, 2) expected utility summed over this and the next ``H - 1`` events, [unyield, yield].

    ``wt`` (n, 36), ``wo`` (n, 6) the beliefs before the open decision; rows with a stated
    ``intention`` (0/1, -1 = none) must already be conditioned on it (as the tracker does).
    ``context``: each row's previous stated intention as an ``ip`` state (None = none yet).
    ``H = 1`` returns the myopic expected utilities themselves.
    """
    check_objective(objective, yield_cost)
    wt, wo = np.atleast_2d(np.asarray(wt, dtype=float)), np.atleast_2d(np.asarray(wo, dtype=float))
    n = wt.shape[0]
    intention = (
        np.full(n, -1, dtype=np.int64)
        if intention is None
        else np.broadcast_to(np.asarray(intention, dtype=np.int64), (n,))
    )
    ctx = np.zeros(n, dtype=np.int64) if context is None else np.broadcast_to(np.asarray(context, np.int64), (n,))
    levels, vectors, kernels = _tables(cm, objective, yield_cost, plan)
    q = expected_utilities(cm, wt, wo, objective, yield_cost, intention, vectors, ctx)
    if plan.horizon == 1:
        return q
    tradeoff = objective == "tradeoff"
    step = _rows_per_chunk(levels)
    after = batch.next_context(cm, ctx, intention)  # the ip state after the open decision
    for lo in range(0, n, step):
        sl = slice(lo, lo + step)
        for a in (UNYIELD, YIELD):
            child_wt, child_wo = batch.scooter_step(cm, wt[sl], wo[sl], a, intention[sl], kernels, ctx[sl])
            q[sl, a] += _value(levels, 0, child_wt, child_wo, after[sl], tradeoff)
    return q


def recommend_ahead(
    cm: CompiledModel,
    b: Belief,
    objective: str = "wellbeing",
    yield_cost: float = 0.0,
    intention: int | None = None,
    plan: Planning = Planning(),
    context: int = 0,
) -> Recommendation:
    """The tracker's recommendation under ``plan``; ``expected_utility`` holds the H-event sums.

    ``context``: the rider's previous stated intention as an ``ip`` state (0 = none)."""
    if plan.horizon == 1:
        return recommend(cm, b, objective, yield_cost, intention, context)
    q = lookahead_utilities(
        cm, b.wt[None, :], b.wo[None, :], objective, yield_cost, -1 if intention is None else intention, plan, context
    )[0]
    return Recommendation(objective, float(yield_cost), q, best_action(q), intention is not None)
