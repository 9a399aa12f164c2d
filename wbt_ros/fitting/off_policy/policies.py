"""The evaluated policies as functions of what the node knows at a decision.

:func:`policy_actions` is a model-based policy's action at every decision (the CIM under an
objective, the look-ahead); :func:`policy_probability` is any policy's P(yield) given the node's
belief and the stated intention (what the sequential doubly robust estimate needs).
"""

from __future__ import annotations

import numpy as np

from ...engine.kernels import CompiledModel
from ...engine.lookahead import Planning
from ...simulation.policies import DecisionContext, make_policy
from .config import OPEConfig


def policy_actions(name: str, cm: CompiledModel, wt, wo, intention, cfg: OPEConfig, context=None) -> np.ndarray:
    """Actions at every decision; ``context``: the decisions' ip states (None = none stated yet)."""
    n = len(intention)
    if name in ("shipped-cim-wellbeing",):
        name = "cim-wellbeing"
    plan = Planning(cfg.horizon, schedule=("robot", "scooter"), intentions="stated")
    policy_name = f"lookahead-h{cfg.horizon}" if name == "lookahead" else name
    pol = make_policy(policy_name, cm, "wellbeing" if name == "lookahead" else "tradeoff", cfg.yield_cost, plan)
    zeros = np.zeros(n, dtype=np.int64)
    return pol(DecisionContext(wt, wo, intention, zeros, zeros, zeros, np.maximum(intention, 0), np.zeros(n), context))


def policy_probability(name: str, cm: CompiledModel, cfg: OPEConfig):
    """P(yield | node belief conditioned on the intention, wO belief, stated intention, ip state) of a policy."""
    if name == "study-random":
        return lambda wt, wo, i, ctx=None: np.full(len(i), 0.5)
    if name == "follow-intention":
        return lambda wt, wo, i, ctx=None: np.where(i >= 0, i, 1).astype(float)
    if name == "always-yield":
        return lambda wt, wo, i, ctx=None: np.ones(len(i))
    if name == "always-unyield":
        return lambda wt, wo, i, ctx=None: np.zeros(len(i))
    base = name[len("shipped-") :] if name.startswith("shipped-") else name
    plan = Planning(cfg.horizon, schedule=("robot", "scooter"), intentions="stated")
    pol = make_policy(
        f"lookahead-h{cfg.horizon}" if base == "lookahead" else base, cm, "wellbeing", cfg.yield_cost, plan
    )

    def prob(wt, wo, i, ctx=None):
        z = np.zeros(len(i), dtype=np.int64)
        return pol(DecisionContext(wt, wo, i, z, z, z, np.maximum(i, 0), np.zeros(len(i)), ctx)).astype(float)

    return prob
