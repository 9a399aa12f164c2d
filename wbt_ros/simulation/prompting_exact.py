"""The exact value of a prompting policy on short trips: every history enumerated, no sampling.

What the Monte-Carlo simulation (:mod:`.run` with a :class:`~.prompting.Prompting`) estimates,
computed exactly for alternating contributors (robot first), the CIM deciding (``cim-<objective>``)
and no self-reports but the prompted ones: E[the objective's utility after a scooter decision,
mean over the trip's decisions] and E[questions asked in a trip].

How: the rider's true state is carried as an unnormalised mass over (w, t) -- the probability of
the history so far times the state's distribution given it -- and the node's belief beside it.
Every chance node branches: the robot's action, the rider's intention (P(i | w[k-1], ip) folded
into the mass), whether the rider answers, an intention answer flipped or not, a self-report's
bins (the rider's report likelihood folded into the mass; the node conditions through its own).
The node's questions and actions are functions of its belief, so they are computed, not
branched on.  wO is observed by nobody and moves with the actions only, so one distribution per
history is exact for it.  Cost: a few (2 x 2 x (1 + answers))^decisions leaves -- a handful of
decisions at most (:data:`MAX_DECISIONS`).
"""

from __future__ import annotations

import numpy as np

from ..engine import batch
from ..engine.belief import Belief, condition_on_intention, scooter_step
from ..engine.decision import best_action, expected_utilities
from ..engine.kernels import T_OF_STATE, W_OF_STATE, CompiledModel
from ..engine.lookahead import Planning
from ..engine.query_value import report_likelihoods
from ..engine.report_likelihood import ReportLikelihood
from ..model.definition import BIN_VALUES, YIELD, alignment
from ..model.model_file import WBTModel
from .prompting import Prompter, Prompting

#: Most scooter decisions enumerated (the leaves grow ~ (4 x 37)^decisions with self-reports).
MAX_DECISIONS = 3


def exact_feasible(events: int, contributors_mode: str, first: str, report_probability: float) -> str | None:
    """Why the exact value cannot be computed for these settings (None: it can)."""
    if contributors_mode != "alternating" or first != "robot":
        return "exact values need alternating contributors, robot first"
    if report_probability > 0:
        return "exact values need --report-probability 0 (only prompted reports)"
    if events // 2 > MAX_DECISIONS:
        return f"exact values need at most {MAX_DECISIONS} scooter decisions (--events <= {2 * MAX_DECISIONS + 1})"
    return None


class _Walk:
    def __init__(self, cm, prompting, objective, yield_cost, node_sd, events, p_robot_yield, stated_by_rider, values):
        self.cm, self.prompting, self.objective, self.cost = cm, prompting, objective, yield_cost
        self.events, self.p_robot_yield, self.stated_by_rider = events, p_robot_yield, stated_by_rider
        self.prompter = Prompter(
            cm, prompting, objective, yield_cost, Planning(), node_sd, values
        )  # the CIM plans myopically
        self.u_rider = T_OF_STATE if objective == "trust" else W_OF_STATE
        self.node_sd = node_sd
        self.utility = 0.0  # E[sum over decisions of the utility after each]
        self.prompts = 0.0  # E[questions asked]

    def run(self) -> None:
        cm = self.cm
        self.step(0, cm.prior_wt.copy(), cm.prior_wt.copy(), cm.prior_wo.copy(), 0)

    def step(self, k: int, mass: np.ndarray, node: np.ndarray, wo: np.ndarray, ctx: int) -> None:
        if k == self.events or mass.sum() <= 0:
            return
        cm = self.cm
        if k % 2 == 0:  # the robot's event
            for a, q in ((0, 1.0 - self.p_robot_yield), (1, self.p_robot_yield)):
                if q > 0:
                    self.step(k + 1, q * (mass @ cm.o_joint[a]), node @ cm.o_joint[a], wo @ cm.o_other, ctx)
            return
        for i in (0, 1):  # the rider's (true) intention
            m_i = mass * cm.intention_by_context[ctx, i]
            if m_i.sum() <= 0:
                continue
            stated = i if self.stated_by_rider else -1
            b = condition_on_intention(cm, Belief(node, wo), i, ctx).wt if stated >= 0 else node
            kind = self.prompter.question(b, wo, stated, ctx)
            if kind is None:
                self.decide(k, i, m_i, b, wo, stated, ctx)
                continue
            self.prompts += m_i.sum()
            p = self.prompting.answers.p_answer
            if p < 1:
                self.decide(k, i, (1 - p) * m_i, b, wo, stated, ctx)
            if p > 0:
                for m_ans, b_ans, s_ans in self.answers(kind, i, p * m_i, b, wo, ctx, stated):
                    self.decide(k, i, m_ans, b_ans, wo, s_ans, ctx)

    def answers(self, kind, i, mass, b, wo, ctx, stated):
        """(mass, node belief, stated intention) after each answer of the rider."""
        cm = self.cm
        if kind == "intention":
            e = self.prompting.answers.flip
            for said, q in ((i, 1 - e), (1 - i, e)):
                if q > 0:
                    yield q * mass, condition_on_intention(cm, Belief(b, wo), said, ctx).wt, said
            return
        rider = report_likelihoods(ReportLikelihood(self._rider_sd()), kind)
        node = report_likelihoods(ReportLikelihood(self.node_sd), kind)
        for j in range(rider.shape[0]):
            m_j = mass * rider[j]
            post = b * node[j]
            if m_j.sum() > 0 and post.sum() > 0:
                yield m_j, post / post.sum(), stated

    def _rider_sd(self) -> float:
        sd = self.prompting.answers.report_sd_bins
        return self.node_sd if sd is None else sd

    def decide(self, k, i, mass, b, wo, stated, ctx) -> None:
        """The CIM's action on the node's belief, the rider's true step, the utility after it."""
        cm = self.cm
        eu = expected_utilities(cm, Belief(b, wo), self.objective, self.cost, None if stated < 0 else stated, ctx)
        a = best_action(eu)
        nxt = mass @ cm.r_joint[a, alignment(i, a)]
        wo_next = wo @ cm.r_other[a]
        total = nxt.sum()
        self.utility += float(nxt @ self.u_rider)
        if self.objective == "tradeoff":
            self.utility += total * (float(wo_next @ BIN_VALUES) - self.cost * (a == YIELD))
        node = scooter_step(cm, Belief(b, wo), a, None if stated < 0 else stated, ctx).wt
        self.step(k + 1, nxt, node, wo_next, int(batch.next_context(cm, ctx, stated)))


def exact_prompting_value(
    model: WBTModel,
    prompting: Prompting,
    objective: str,
    yield_cost: float,
    events: int,
    p_robot_yield: float = 0.5,
    report_sd_bins: float = 0.5,
    intentions_stated: bool = False,
    values: dict | None = None,
) -> dict[str, float]:
    """E[utility per decision] and E[prompts per trip] of ``prompting`` with the CIM, exactly
    (``values``: a question-value cache, as :class:`.prompting.Prompter`'s)."""
    decisions = events // 2
    if not 1 <= decisions <= MAX_DECISIONS:
        raise ValueError(f"exact prompting value: 1..{MAX_DECISIONS} scooter decisions, got {decisions}")
    walk = _Walk(
        CompiledModel.from_model(model),
        prompting,
        objective,
        yield_cost,
        report_sd_bins,
        events,
        p_robot_yield,
        intentions_stated,
        values,
    )
    walk.run()
    return {"decision_utility": walk.utility / decisions, "prompts": walk.prompts}
