"""Asking the simulated rider before a decision: answer models and prompting policies (issue 32).

At a scooter decision the node may put one question to the rider (a kind of
:data:`~wbt_ros.engine.query_value.QUERY_KINDS`: the intention, or a 1..7 self-report of w, t or
both).  A **prompting policy** chooses it from the node's belief alone:

* ``never``: no question (the plain simulation, draw for draw);
* ``always``: at every decision, the kind with the largest value of information;
* ``voi``: the node's rule (:meth:`~wbt_ros.engine.query_value.QueryValue.worth_asking`) with one
  ``cost`` (utility units of the objective, per question) for every kind: the kind with the
  largest value above it, else none.

The value is the engine's (:func:`wbt_ros.engine.query_value.query_value`: exact, under the
node's objective, yield cost, planning and report likelihood, assuming a truthful answer).  An
**answer model** says what the simulated rider does with a question: answers with probability
``p_answer`` (independent of the state); an intention answer is the other intention with
probability ``flip``; a self-report is drawn through a report likelihood of ``report_sd_bins``
(None: the node's own, so the node's report model is right).  The node takes every answer at face
value: it conditions on the answered intention as if stated (and the rider's ``ip`` becomes it),
and on a report through its own likelihood.  The intention kind is not asked when the
intention is already stated.  numpy only; the draws come from the caller (their own stream,
so prompting never shifts the plain simulation's random numbers).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..engine import batch
from ..engine.belief import Belief
from ..engine.kernels import CompiledModel
from ..engine.lookahead import Planning
from ..engine.query_value import MAX_QUERY_COST, QUERY_KINDS, QueryValue, query_value
from ..engine.report_likelihood import ReportLikelihood
from .rider import report_values

PROMPT_POLICIES = ("never", "always", "voi")
#: Most beliefs whose question values a prompter keeps (~0.5 kB each).
MAX_CACHED = 50_000
_W_KINDS = ("wellbeing", "wellbeing_trust")  # the questions whose answer rates w, and t
_T_KINDS = ("trust", "wellbeing_trust")


@dataclass(frozen=True)
class AnswerModel:
    """What the simulated rider does with a question (probabilities on [0, 1], sd in bins >= 0)."""

    p_answer: float = 1.0
    flip: float = 0.0
    report_sd_bins: float | None = None

    def __post_init__(self):
        for name in ("p_answer", "flip"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and 0.0 <= v <= 1.0):
                raise ValueError(f"answer model: {name} must be a probability in [0, 1], got {v!r}")
        if self.report_sd_bins is not None:
            ReportLikelihood(self.report_sd_bins)  # its own one-line check

    def matrix(self, node_sd_bins: float) -> np.ndarray:
        """``M[j, b]``: the rider's report bin j given the true bin b."""
        sd = node_sd_bins if self.report_sd_bins is None else self.report_sd_bins
        return ReportLikelihood(sd).matrix()


@dataclass(frozen=True)
class Prompting:
    """A prompting policy over question ``kinds`` with a per-question ``cost``, and the rider's answers."""

    policy: str = "never"
    kinds: tuple[str, ...] = ("intention",)
    cost: float = 0.0
    answers: AnswerModel = field(default_factory=AnswerModel)

    def __post_init__(self):
        if self.policy not in PROMPT_POLICIES:
            raise ValueError(f"prompting policy must be one of {', '.join(PROMPT_POLICIES)}, got {self.policy!r}")
        bad = [k for k in self.kinds if k not in QUERY_KINDS]
        if bad or not self.kinds or len(set(self.kinds)) != len(self.kinds):
            raise ValueError(f"prompt kinds must be distinct, among {', '.join(QUERY_KINDS)}, got {self.kinds!r}")
        if not (
            isinstance(self.cost, (int, float)) and math.isfinite(self.cost) and 0.0 <= self.cost <= MAX_QUERY_COST
        ):
            raise ValueError(f"prompt cost must be in [0, {MAX_QUERY_COST:g}] (utility units), got {self.cost!r}")

    def describe(self) -> str:
        what = f"{self.policy} ({', '.join(self.kinds)})" + (f", cost {self.cost:g}" if self.policy == "voi" else "")
        a = self.answers
        sd = "the node's" if a.report_sd_bins is None else f"{a.report_sd_bins:g} bins"
        return f"{what}; rider answers with P = {a.p_answer:g}, intention flipped with P = {a.flip:g}, reports sd {sd}"


def choose(prompting: Prompting, value: QueryValue) -> str | None:
    """The question a policy asks given the kinds' values: ``voi`` is the node's rule
    (:meth:`QueryValue.worth_asking` with ``cost`` for every kind: the best VOI - cost above 0),
    ``always`` the same rule with every cost below any value (the largest VOI, ties in
    :data:`QUERY_KINDS` order)."""
    if prompting.policy == "never" or not value.by_kind:
        return None
    cost = prompting.cost if prompting.policy == "voi" else -1.0  # a VOI is never below -1e-12
    hits = value.worth_asking({k: cost for k in value.by_kind})
    return hits[0][0] if hits else None


class Prompter:
    """One node's prompting at a decision: which question (from its belief), and the belief after
    the rider's answer.  Holds the node's objective, yield cost, planning and report likelihood."""

    def __init__(
        self,
        cm: CompiledModel,
        prompting: Prompting,
        objective: str,
        yield_cost: float,
        plan: Planning,
        node_report_sd: float,
        values: dict | None = None,
    ):
        self.cm, self.prompting = cm, prompting
        #: VOI per kind by (belief bytes, stated, context): a pure function, and trips share their
        #: early histories, so most decisions are a look-up.  Independent of the cost: a sweep
        #: over costs may pass one dict to all its prompters.
        self.values = {} if values is None else values
        #: what else a value depends on (a shared cache may serve prompters of other settings)
        self.setting = (cm.fingerprint, objective, float(yield_cost), plan, float(node_report_sd))
        self.objective, self.yield_cost, self.plan = objective, yield_cost, plan
        self.node_report = ReportLikelihood(node_report_sd)
        self.node_matrix = self.node_report.matrix()
        self.rider_matrix = prompting.answers.matrix(node_report_sd)

    def question(self, wt: np.ndarray, wo: np.ndarray, stated: int, context: int) -> str | None:
        """The question for one decision: ``wt``/``wo`` the node's belief (conditioned on a stated
        intention), ``stated`` 0/1 or -1, ``context`` the ``ip`` state."""
        if self.prompting.policy == "never":
            return None
        kinds: Sequence[str] = [k for k in self.prompting.kinds if not (k == "intention" and stated >= 0)]
        if not kinds:
            return None
        key = (wt.tobytes(), wo.tobytes(), int(stated), int(context), tuple(kinds), self.setting)
        value = self.values.get(key)
        if value is None:
            value = query_value(
                self.cm,
                Belief(wt, wo),
                self.objective,
                self.yield_cost,
                None if stated < 0 else int(stated),
                self.plan,
                int(context),
                self.node_report,
                kinds,
            )
            if len(self.values) >= MAX_CACHED:
                self.values.clear()
            self.values[key] = value
        return choose(self.prompting, value)

    def ask(self, b, wo, stated, intention, w, t, context, u) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Rows of one batch of decisions: (belief after the answers, stated intention after them,
        1.0 where a question was asked).  ``u`` (4, n) uniforms: answered, flipped, w and t reports."""
        kinds = [self.question(b[j], wo[j], int(stated[j]), int(context[j])) for j in range(len(b))]
        asked = np.array([k is not None for k in kinds], dtype=float)
        answered = (asked > 0) & (u[0] < self.prompting.answers.p_answer)
        b, stated = b.copy(), stated.copy()
        rows = np.flatnonzero(answered & np.array([k == "intention" for k in kinds]))
        if len(rows):
            said = np.where(u[1, rows] < self.prompting.answers.flip, 1 - intention[rows], intention[rows])
            b[rows] = batch.condition_on_intention(self.cm, b[rows], said, context[rows])
            stated[rows] = said
        rw = np.full(len(b), np.nan)
        rt = np.full(len(b), np.nan)
        for which, true, out, row_u in ((_W_KINDS, w, rw, u[2]), (_T_KINDS, t, rt, u[3])):
            rows = np.flatnonzero(answered & np.array([k in which for k in kinds]))
            if len(rows):
                out[rows] = report_values(true[rows], self.rider_matrix, row_u[rows])
        reported = np.flatnonzero(~np.isnan(rw) | ~np.isnan(rt))
        if len(reported):
            b[reported] = batch.condition_on_reports(b[reported], rw[reported], rt[reported], self.node_matrix)
        return b, stated, asked
