"""Scooter policies for simulation: the CIM, look-ahead, simple rules and an oracle.

A policy maps a :class:`DecisionContext` (many trips' open decisions at once) to actions
(0 unyield, 1 yield).  The CIM and look-ahead policies see only what the node sees (its
belief, the stated intention); ``oracle`` also sees the true state.  numpy only.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..engine import batch
from ..engine.decision import OBJECTIVES
from ..engine.kernels import N_JOINT, CompiledModel
from ..engine.lookahead import Planning, lookahead_utilities
from ..model.definition import N_BINS


@dataclass(frozen=True)
class DecisionContext:
    """Open decisions of ``n`` trips (rows)."""

    wt: np.ndarray  # (n, 36) belief, conditioned on the stated intention
    wo: np.ndarray  # (n, 6)
    stated: np.ndarray  # (n,) stated intention 0/1, -1 = not stated
    true_w: np.ndarray  # (n,) true bins (oracle only)
    true_t: np.ndarray
    true_wo: np.ndarray
    true_intention: np.ndarray  # (n,) the rider's intention, stated or not
    u: np.ndarray  # (n,) uniforms for randomised policies
    #: (n,) the rider's previous stated intention as ``ip`` states (0 none, 1 unyield, 2 yield);
    #: None = none stated yet.  What the node knows too; used by models whose intention depends on it.
    context: np.ndarray | None = None


Policy = Callable[[DecisionContext], np.ndarray]

RULES = ("always-yield", "always-unyield", "follow-intention", "random")


def cim(cm: CompiledModel, objective: str, yield_cost: float) -> Policy:
    """The paper's myopic rule, exactly what the node recommends (ties yield)."""
    vectors = batch.utility_vectors(cm, objective)

    def act(ctx: DecisionContext) -> np.ndarray:
        return batch.best_actions(
            batch.expected_utilities(cm, ctx.wt, ctx.wo, objective, yield_cost, ctx.stated, vectors, ctx.context)
        )

    return act


def lookahead(cm: CompiledModel, objective: str, yield_cost: float, plan: Planning) -> Policy:
    def act(ctx: DecisionContext) -> np.ndarray:
        q = lookahead_utilities(cm, ctx.wt, ctx.wo, objective, yield_cost, ctx.stated, plan, ctx.context)
        return batch.best_actions(q)

    return act


def oracle(cm: CompiledModel, objective: str, yield_cost: float) -> Policy:
    """Knows the true w, t, wO (and the intention when stated): the CIM on a point-mass belief.

    Myopic like the CIM: it maximises the expected utility of the next state given the true
    one, so a look-ahead policy can occasionally beat it over a trip.
    """
    vectors = batch.utility_vectors(cm, objective)

    def act(ctx: DecisionContext) -> np.ndarray:
        n = len(ctx.true_w)
        wt = np.zeros((n, N_JOINT))
        wt[np.arange(n), ctx.true_w * N_BINS + ctx.true_t] = 1.0
        wo = np.zeros((n, N_BINS))
        wo[np.arange(n), ctx.true_wo] = 1.0
        eu = batch.expected_utilities(cm, wt, wo, objective, yield_cost, ctx.stated, vectors, ctx.context)
        return batch.best_actions(eu)

    return act


def rule(name: str) -> Policy:
    if name == "always-yield":
        return lambda ctx: np.ones(len(ctx.u), dtype=np.int64)
    if name == "always-unyield":
        return lambda ctx: np.zeros(len(ctx.u), dtype=np.int64)
    if name == "follow-intention":  # no stated intention: yield (the prosocial default)
        return lambda ctx: np.where(ctx.stated >= 0, ctx.stated, 1).astype(np.int64)
    if name == "random":
        return lambda ctx: (ctx.u < 0.5).astype(np.int64)
    raise KeyError(name)


def policy_names(horizon: int) -> list[str]:
    """Default policy list of ``wbt simulate``."""
    return [f"cim-{o}" for o in OBJECTIVES] + list(RULES) + ([f"lookahead-h{horizon}"] if horizon > 1 else [])


def make_policy(name: str, cm: CompiledModel, objective: str, yield_cost: float, plan: Planning) -> Policy:
    """``cim-<objective>``, ``lookahead-h<H>`` (under ``objective``), a rule, or ``oracle``."""
    if name.startswith("cim-") and name[4:] in OBJECTIVES:
        return cim(cm, name[4:], yield_cost)
    if name.startswith("lookahead-h") and name[11:].isdigit():
        return lookahead(
            cm,
            objective,
            yield_cost,
            Planning(int(name[11:]), plan.p_scooter, plan.p_robot_yield, plan.schedule, plan.intentions),
        )
    if name == "oracle":
        return oracle(cm, objective, yield_cost)
    if name in RULES:
        return rule(name)
    raise ValueError(
        f"unknown policy {name!r} (cim-wellbeing, cim-trust, cim-tradeoff, lookahead-hH, oracle, {', '.join(RULES)})"
    )
