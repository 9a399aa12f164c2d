"""The one stateful object: the live belief plus the interaction protocol.

The protocol makes the event stream unambiguous: ``Contributor('scooter')`` opens a
decision; at most one ``RiderIntention`` may arrive for it; ``ScooterAction`` closes it.
A ``RobotAction`` is refused while a scooter decision is open.  Any refused input raises
:class:`EventRejected` (:meth:`~BeliefTracker.try_apply` returns its text) and leaves the tracker
exactly as it was (updates are computed on immutable beliefs and committed only when complete).

Several other road users: the rider's (w, t) is one belief; each other road user (agent id)
has its own P(wO).  ``belief.wo`` is always the wO of the *focused* agent (the one the last
contributor / action named); :meth:`focus` swaps another agent's wO in.  Modelling
assumption: an agent's wO changes only with the events that name it (interactions with one
road user say nothing about another's well-being), and the rider's (w, t) evolves with every
interaction whoever it is with.  With one agent id this is exactly the dyadic model.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from ..model.definition import ACTION_STATES, N_BINS, YIELD, previous_intention_state
from ..model.discretize import likert_to_bin
from ..model.model_file import WBTModel
from . import belief as B
from .agent_table import AgentTable
from .decision import Recommendation, check_objective, recommend
from .events import CONTRIBUTORS, Contributor, Event, Reset, RiderIntention, RiderReport, RobotAction, ScooterAction
from .kernels import N_JOINT, CompiledModel
from .lookahead import Planning, recommend_ahead
from .outcomes import CHANGED, CHANGED_AND_DUE, DUE, NOTHING, OUTCOMES, Outcome  # noqa: F401 -- re-exported
from .report_likelihood import ReportLikelihood
from .tracker_state import DECISION_OPEN, DEFAULT_AGENT, IDLE, ROBOT_TURN, parse_tracker_state  # noqa: F401 -- re-exported


class EventRejected(ValueError):
    """An input that does not fit the model or the protocol; the belief is unchanged."""


class TrackerSnapshot(NamedTuple):
    """Everything :meth:`BeliefTracker.restore` needs to go back to a point in time: cheap,
    because beliefs are immutable and ``others`` is journaled (``others_mark`` names the point
    of its journal, :mod:`.agent_table`).  Read by field name, never by position."""

    belief: B.Belief
    phase: str
    intention: int | None
    events_processed: int
    agent: str | None
    others: AgentTable
    others_mark: int
    previous_intention: int | None
    compiled: CompiledModel


_new_tuple = tuple.__new__

#: ``previous_intention_state`` of each value ``previous_intention`` takes (looked up: the
#: context is read once or twice per output step).
_CONTEXTS: dict[int | None, int] = {v: previous_intention_state(v) for v in (None, 0, 1)}


def _binary_refusal(what: str, value: Any) -> str | None:
    """Why ``value`` is not an action or intention index (None: it is one)."""
    if isinstance(value, bool) or value not in (0, 1):
        return f"{what} must be 0 (unyield) or 1 (yield), got {value!r}"
    return None


def _accepted(done: Outcome | str) -> Outcome:
    """``done`` if an outcome; the refusal it names raised (the tracker's methods' contract)."""
    if isinstance(done, str):
        raise EventRejected(done)
    return done


class BeliefTracker:
    """Live belief over (w, t) jointly and wO, for one rider and one other road user."""

    def __init__(
        self,
        model: WBTModel | CompiledModel,
        objective: str = "wellbeing",
        yield_cost: float = 0.0,
        report_likelihood: ReportLikelihood | None = None,
        planning: Planning | None = None,
    ):
        #: The node's model (checkpoints name its fingerprint); ``compiled`` is the current
        #: trip's, the same object unless a trip started on a rider's model (:meth:`reset`).
        self.population = model if isinstance(model, CompiledModel) else CompiledModel.from_model(model)
        self.compiled = self.population
        check_objective(objective, yield_cost)
        self.objective = objective
        self.yield_cost = float(yield_cost)
        self.report_likelihood = report_likelihood or ReportLikelihood()
        self._report_matrix = self.report_likelihood.matrix()
        self.planning = planning or Planning()
        self.reset()

    # -- state --------------------------------------------------------------------------
    def reset(self, compiled: CompiledModel | None = None) -> None:
        """Back to the prior of ``compiled`` (a trip's model: a rider's, with the population's
        structure), or of the population model when None."""
        self.compiled = self.population if compiled is None else compiled
        self.belief = B.prior(self.compiled)
        self.phase = IDLE
        self.intention: int | None = None
        #: the rider's last stated intention of an earlier decision (the ``ip`` history variable)
        self.previous_intention: int | None = None
        self.events_processed = 0
        #: The focused other road user; None until an event names one (its wO is then the
        #: prior, or what unnamed events made of it, and becomes the first named agent's).
        self.agent: str | None = None
        #: wO of every agent other than the focused one (its wO is ``belief.wo``).
        self.others: AgentTable = AgentTable()

    @property
    def agent_ids(self) -> list[str]:
        return sorted({*([] if self.agent is None else [self.agent]), *self.others})

    def focus(self, agent: str) -> None:
        """Make ``agent`` the focused other road user (a new one starts from the prior wO).

        ``others`` is changed in place (journaled, see :mod:`.agent_table`): O(1) whatever the
        number of road users tracked."""
        if agent == self.agent:
            return
        if self.agent is None:
            self.agent = agent
            return
        others = self.others
        others.put(self.agent, self.belief.wo)  # ``others[...] = ``, a call cheaper (agent_table)
        wo = others.pop(agent, None)
        self.belief = B.Belief(self.belief.wt, self.compiled.prior_wo.copy() if wo is None else wo)
        self.agent = agent

    def forget(self, agent: str) -> None:
        """Stop tracking ``agent`` (not the focused one)."""
        if agent == self.agent:
            raise ValueError("cannot forget the focused agent")
        self.others.pop(agent, None)

    @property
    def context(self) -> int:
        """``ip`` state of the previous stated intention (0 = none): selects intention columns."""
        known = _CONTEXTS.get(self.previous_intention)
        return previous_intention_state(self.previous_intention) if known is None else known

    @property
    def decision_open(self) -> bool:
        return self.phase == DECISION_OPEN

    def set_decision(self, objective: str, yield_cost: float) -> None:
        check_objective(objective, yield_cost)
        self.objective, self.yield_cost = objective, float(yield_cost)

    def set_planning(self, planning: Planning) -> None:
        """Look-ahead settings of later recommendations (horizon 1 = the paper's myopic rule)."""
        self.planning = planning

    def set_report_likelihood(self, likelihood: ReportLikelihood) -> None:
        self._report_matrix = likelihood.matrix()
        self.report_likelihood = likelihood

    # -- events -------------------------------------------------------------------------
    def apply(self, event: Event) -> Outcome:
        """Apply one event or raise EventRejected (state unchanged)."""
        return _accepted(self.try_apply(event))

    def try_apply(self, event: Event) -> Outcome | str:
        """:meth:`apply` that returns a refusal's text instead of raising it: a rewind refuses
        about a third of the events it re-applies, and a raise costs ~1 µs.  The most frequent
        kinds are tested first."""
        if isinstance(event, Contributor):
            return self._contributor(event.who)
        if isinstance(event, RobotAction):
            return self._robot_action(event.action)
        if isinstance(event, ScooterAction):
            return self._scooter_action(event.action)
        if isinstance(event, RiderIntention):
            return self._rider_intention(event.intention)
        if isinstance(event, RiderReport):
            try:
                return self.rider_report(event.wellbeing, event.trust)
            except EventRejected as exc:
                return str(exc)
        if isinstance(event, Reset):
            self.reset()
            return CHANGED
        return f"unknown event {event!r}"

    def contributor(self, who: str) -> Outcome:
        return _accepted(self._contributor(who))

    def robot_action(self, action: int) -> Outcome:
        return _accepted(self._robot_action(action))

    def rider_intention(self, intention: int) -> Outcome:
        return _accepted(self._rider_intention(intention))

    def scooter_action(self, action: int) -> Outcome:
        return _accepted(self._scooter_action(action))

    def _contributor(self, who: str) -> Outcome | str:
        if who not in CONTRIBUTORS:
            return f"contributor must be one of {CONTRIBUTORS}, got {who!r}"
        if self.phase == DECISION_OPEN:
            return f"contributor {who!r} while a scooter decision is open (its scooter_action must come first)"
        if who == "scooter":
            self.phase = DECISION_OPEN
            self.intention = None
            return DUE
        self.phase = ROBOT_TURN
        return NOTHING

    def _robot_action(self, action: int) -> Outcome | str:
        if type(action) is not int or not (action == 0 or action == 1):  # the fast test; the full one says why
            if (refusal := _binary_refusal("robot action", action)) is not None:
                return refusal
        if self.phase == DECISION_OPEN:
            return "robot action while the scooter is the announced contributor"
        self.belief = B.robot_step(self.compiled, self.belief, int(action))
        self.phase = IDLE
        self.events_processed += 1
        return CHANGED_AND_DUE

    def _rider_intention(self, intention: int) -> Outcome | str:
        if type(intention) is not int or not (intention == 0 or intention == 1):  # the fast test; the full one says why
            if (refusal := _binary_refusal("rider intention", intention)) is not None:
                return refusal
        if self.phase != DECISION_OPEN:
            return "rider intention with no open decision (contributor 'scooter' first)"
        if self.intention is not None:
            return f"second rider intention for this decision (already {ACTION_STATES[self.intention]!r})"
        intention = int(intention)
        try:
            new = B.condition_on_intention(self.compiled, self.belief, intention, self.context)
        except B.ImpossibleEvidence as exc:
            return str(exc)
        self.belief, self.intention = new, intention
        return CHANGED_AND_DUE

    def _scooter_action(self, action: int) -> Outcome | str:
        if type(action) is not int or not (action == 0 or action == 1):  # the fast test; the full one says why
            if (refusal := _binary_refusal("scooter action", action)) is not None:
                return refusal
        if self.phase != DECISION_OPEN:
            return "scooter action with no open decision (contributor 'scooter' first)"
        self.belief = B.scooter_step(self.compiled, self.belief, int(action), self.intention, self.context)
        if self.intention is not None:
            self.previous_intention = self.intention
        self.phase, self.intention = IDLE, None
        self.events_processed += 1
        return CHANGED_AND_DUE

    def rider_report(self, wellbeing: float | None = None, trust: float | None = None) -> Outcome:
        if wellbeing is None and trust is None:
            raise EventRejected("rider report carries neither well-being nor trust")
        lik = np.ones((N_BINS, N_BINS))
        for name, score, axis in (("well-being", wellbeing, 0), ("trust", trust, 1)):
            if score is None:
                continue
            if (
                isinstance(score, bool)
                or not isinstance(score, (int, float))
                or not math.isfinite(score)
                or not 1.0 <= score <= 7.0
            ):
                raise EventRejected(f"{name} report must be a number in [1, 7], got {score!r}")
            row = self._report_matrix[likert_to_bin(float(score))]
            lik *= row[:, None] if axis == 0 else row[None, :]
        try:
            self.belief = B.condition_on_joint_likelihood(self.belief, lik.reshape(N_JOINT), "this report")
        except B.ImpossibleEvidence as exc:
            raise EventRejected(str(exc)) from None
        return CHANGED_AND_DUE

    def close_unknown(self) -> Outcome:
        """Close the open decision without knowing what the scooter did (decision timeout).

        The scooter action is marginalised with equal weights (no information on what it
        did); the result is kept as a product of the (w, t) and wO marginals of the mixture,
        as every other step keeps it.  Raises EventRejected when no decision is open.
        """
        if self.phase != DECISION_OPEN:
            raise EventRejected("decision timeout with no open decision")
        steps = [B.scooter_step(self.compiled, self.belief, a, self.intention, self.context) for a in (0, 1)]
        self.belief = B.Belief(0.5 * (steps[0].wt + steps[1].wt), 0.5 * (steps[0].wo + steps[1].wo))
        if self.intention is not None:  # stated, whatever the scooter did: the next decision's ip
            self.previous_intention = self.intention
        self.phase, self.intention = IDLE, None
        self.events_processed += 1
        return CHANGED_AND_DUE

    def scooter_event(self, action: int, intention: int | None = None) -> Outcome:
        """Convenience for offline use: open a decision, add the intention, take the action."""
        saved = self.snapshot()
        try:
            self.contributor("scooter")
            if intention is not None:
                self.rider_intention(intention)
            return self.scooter_action(action)
        except EventRejected:
            self.restore(saved)
            raise

    # -- outputs ------------------------------------------------------------------------
    def recommend(self, context: int | None = None) -> Recommendation:
        """Recommendation for the open (or the next) scooter decision (see :attr:`planning`);
        ``context``: :attr:`context`, when the caller has it already."""
        ctx = self.context if context is None else context
        if self.planning.horizon > 1:
            return recommend_ahead(
                self.compiled, self.belief, self.objective, self.yield_cost, self.intention, self.planning, ctx
            )
        return recommend(self.compiled, self.belief, self.objective, self.yield_cost, self.intention, ctx)

    def other_summaries(self) -> list[tuple[str, np.ndarray, float, float]]:
        """(agent, P(wO), mean, sd) per tracked other road user, the focused one first."""
        rows = [(self.agent, self.belief.wo)] if self.agent is not None else []
        rows += sorted(self.others.items())
        return [(a, wo, *B.moments(wo)) for a, wo in rows]

    def summary(self, context: int | None = None) -> B.Summary:
        p_yield = None if self.intention is None else float(self.intention == YIELD)
        return B.summarise(self.compiled, self.belief, p_yield, self.context if context is None else context)

    # -- persistence --------------------------------------------------------------------
    def snapshot(self) -> TrackerSnapshot:
        """Cheap and complete: beliefs are immutable; ``others`` is kept as (table, mark) and
        rewound by :meth:`restore` (restore only ever goes back in time)."""
        others = self.others
        # tuple.__new__ rather than TrackerSnapshot(...): the generated __new__ is a Python-level
        # call, which doubles the cost of a snapshot on the rewind path (one per re-applied entry)
        return _new_tuple(TrackerSnapshot, (
            self.belief, self.phase, self.intention, self.events_processed, self.agent, others, others.point,
            self.previous_intention, self.compiled,
        ))  # fmt: skip

    def restore(self, snap: TrackerSnapshot) -> None:
        self.belief, self.phase, self.intention = snap.belief, snap.phase, snap.intention
        self.events_processed, self.agent = snap.events_processed, snap.agent
        self.previous_intention, self.compiled = snap.previous_intention, snap.compiled
        snap.others.undo_to(snap.others_mark)
        self.others = snap.others

    def state_dict(self, snap: TrackerSnapshot | None = None) -> dict[str, Any]:
        """JSON-ready state (of ``snap``, an earlier :meth:`snapshot`, if given; the tracker is
        unchanged): restoring it reproduces every later output exactly.

        ``previous_intention`` is written only for models whose intention depends on it, so
        checkpoints of the paper's model keep their old form.
        """
        snap = snap or self.snapshot()
        others = snap.others.as_of(snap.others_mark)
        out = {
            "model_fingerprint": self.population.fingerprint,
            "wt": snap.belief.wt.tolist(),  # repr round-trips float64 exactly
            "wo": snap.belief.wo.tolist(),
            "phase": snap.phase,
            "intention": snap.intention,
            "events_processed": snap.events_processed,
            "agent": snap.agent,
            "others": {k: v.tolist() for k, v in sorted(others.items())},
        }
        if self.compiled.uses_previous_intention:
            out["previous_intention"] = snap.previous_intention
        return out

    def load_state(self, state: dict[str, Any], where: str = "checkpoint", max_agents: int | None = None) -> None:
        """Validate fully, then commit; raise CheckpointError naming the fault."""
        belief, phase, intention, count, agent, others, previous = self.parse_state(state, where, max_agents)
        self.belief = belief
        self.phase, self.intention, self.events_processed = phase, intention, count
        self.agent, self.others = agent, AgentTable(others)
        self.previous_intention = previous

    def parse_state(self, state: Any, where: str = "checkpoint", max_agents: int | None = None) -> tuple:
        """The checked values of a :meth:`state_dict` (nothing is changed); CheckpointError if bad."""
        return parse_tracker_state(self.population.fingerprint, state, where, max_agents)
