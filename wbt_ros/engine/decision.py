"""The paper's causal-influence decision rule (eqs. 9-10): argmax of expected utility.

``EU(a) = sum_o P(o | evidence, do(aR[k] = a)) U(o, a)``.  The scooter's action is a root of
the R-DBN, so intervening on it equals conditioning.  Objectives:

* ``wellbeing``: U = w[k]
* ``trust``:     U = t[k]
* ``tradeoff``:  U = w[k] + wO[k] - C if the scooter yields, w[k] + wO[k] otherwise.
  The paper's equation prints ``+ C``; its text and sensitivity study treat C as the cost of
  yielding, which is what we implement.

Arrays of utilities are always ordered ``[unyield, yield]`` (the action index).  An exact tie
recommends ``yield`` (the prosocial default; ties do not occur with fitted models).  The
arithmetic is :mod:`wbt_ros.engine.expected_utility`'s, the one core every caller shares; this
module is its single-belief face (recommendation, value of information, policy tables).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.definition import ACTION_STATES, N_BINS, UNYIELD, YIELD
from ..objectives import OBJECTIVES as OBJECTIVES  # re-exported: the engine's objectives
from .belief import Belief, condition_on_bin, condition_on_intention
from .expected_utility import check_objective as check_objective  # re-exported: callers check here
from .expected_utility import expected_utilities as _core_utilities
from .kernels import CompiledModel

VOI_VARIABLES = ("w[k-1]", "t[k-1]", "i[k]")


@dataclass(frozen=True)
class Recommendation:
    objective: str
    yield_cost: float
    expected_utility: np.ndarray  # (2,) [unyield, yield]
    action: int
    intention_known: bool

    @property
    def action_name(self) -> str:
        return ACTION_STATES[self.action]


def expected_utilities(
    cm: CompiledModel,
    b: Belief,
    objective: str = "wellbeing",
    yield_cost: float = 0.0,
    intention: int | None = None,
    context: int = 0,
) -> np.ndarray:
    """(2,) EU of [unyield, yield] for the next scooter event: one row of the batched core.

    ``b`` is the belief over the state before the event (w[k-1], t[k-1], wO[k-1]); when
    ``intention`` is given, ``b`` must already be conditioned on it (the tracker does this).
    ``context``: the rider's previous stated intention as an ``ip`` state (0 = none).
    """
    # the core's one-belief form
    return _core_utilities(cm, b.wt, b.wo, objective, yield_cost, intention, None, context)


def best_action(eu: np.ndarray) -> int:
    return YIELD if eu[YIELD] >= eu[UNYIELD] else UNYIELD


def recommend(
    cm: CompiledModel,
    b: Belief,
    objective: str = "wellbeing",
    yield_cost: float = 0.0,
    intention: int | None = None,
    context: int = 0,
) -> Recommendation:
    """The recommendation for ``b`` (see :func:`expected_utilities`), once per output step.

    Built without the frozen dataclass's ``__init__``, which stores each field through
    ``object.__setattr__`` (~1.3 µs for five): its fields are written into the new instance's
    ``__dict__`` in the same order, which is all that ``__init__`` does, so ``==``, ``repr`` and
    pickles are the same (``tests/test_batch.py``)."""
    eu = _core_utilities(cm, b.wt, b.wo, objective, yield_cost, intention, None, context)
    rec: Recommendation = _bare(Recommendation)
    fields = rec.__dict__
    fields["objective"] = objective
    fields["yield_cost"] = float(yield_cost)
    fields["expected_utility"] = eu
    fields["action"] = best_action(eu)
    fields["intention_known"] = intention is not None
    return rec


_bare = object.__new__


# --- value of information and policy tables ---------------------------------------------


def _outcomes(cm: CompiledModel, b: Belief, variable: str, intention: int | None, context: int = 0):
    """(probability, conditioned belief, intention) for each value of an observable."""
    if variable == "i[k]":
        if intention is not None:
            return [(1.0, b, intention)]
        p_yield = float(b.wt @ cm.intention_by_context[context, YIELD])
        out = []
        for i, p in ((UNYIELD, 1.0 - p_yield), (YIELD, p_yield)):
            if p > 0:
                out.append((p, condition_on_intention(cm, b, i, context), i))
        return out
    name = variable.split("[", 1)[0]
    marginal = b.w if name == "w" else b.t
    return [(float(marginal[x]), condition_on_bin(b, name, x), intention) for x in range(N_BINS) if marginal[x] > 0]


def value_of_information(
    cm: CompiledModel,
    b: Belief,
    objective: str = "wellbeing",
    yield_cost: float = 0.0,
    intention: int | None = None,
    context: int = 0,
) -> dict[str, float]:
    """Expected gain in utility from observing each of w[k-1], t[k-1], i[k] before deciding."""
    base = expected_utilities(cm, b, objective, yield_cost, intention, context).max()
    voi = {}
    for var in VOI_VARIABLES:
        informed = sum(
            p * expected_utilities(cm, bx, objective, yield_cost, ix, context).max()
            for p, bx, ix in _outcomes(cm, b, var, intention, context)
        )
        voi[var] = float(informed - base)
    return voi


def policy_by_bin(
    cm: CompiledModel, b: Belief, variable: str = "w", objective: str = "wellbeing", yield_cost: float = 0.0
) -> list[int]:
    """Optimal action for each known bin of w[k-1] (or t[k-1]); NaN-free: -1 if impossible."""
    out = []
    for x in range(N_BINS):
        marginal = b.w if variable == "w" else b.t
        if marginal[x] <= 0:
            out.append(-1)
            continue
        out.append(best_action(expected_utilities(cm, condition_on_bin(b, variable, x), objective, yield_cost)))
    return out


def policy_by_intention(
    cm: CompiledModel, b: Belief, objective: str = "wellbeing", yield_cost: float = 0.0
) -> dict[int, int]:
    """Optimal action for each known intention (the paper: align with it)."""
    return {
        i: best_action(expected_utilities(cm, condition_on_intention(cm, b, i), objective, yield_cost, i))
        for i in (UNYIELD, YIELD)
    }


def policy_cost_sweep(cm: CompiledModel, b: Belief, costs) -> dict[str, np.ndarray]:
    """Trade-off policy over yielding costs C (paper Fig. 6).

    Returns ``none``: action per cost with no evidence (shape (len(costs),)) and ``by_w_bin``:
    action per (cost, w[k-1] bin) (shape (len(costs), 6)).
    """
    costs = np.asarray(costs, dtype=float)
    none = np.array([best_action(expected_utilities(cm, b, "tradeoff", c)) for c in costs])
    by_bin = np.array([policy_by_bin(cm, b, "w", "tradeoff", c) for c in costs])
    return {"costs": costs, "none": none, "by_w_bin": by_bin}
