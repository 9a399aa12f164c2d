"""What the node publishes after an input, read off the tracker in one call.

The node's output step used to ask the tracker for each value on its own (the recommendation,
the summary, the marginals, the other road users, the focus, the decision phase): a call into
the engine each, and the intention context computed twice.  :func:`outputs_of` answers all of
them at once, computing only what is asked for (a volatile topic nobody listens to is not
built); the values are the same objects the single calls return.  :func:`outputs_after` is the
rule a caller publishes by (what a step's outcome makes due), so the engine call that makes the
step can read them in the same call (``event_run.apply_run_and_read``).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .belief import Belief, Summary
from .decision import Recommendation
from .tracker import BeliefTracker, Outcome
from .tracker_state import DECISION_OPEN


class TrackerOutputs(NamedTuple):
    """The tracker's side of one output step (None: not asked for).  ``w``, ``t``, ``wo``: the
    belief's marginals (6,) over the bins (read like a Belief's); ``others``: (agent, P(wO),
    mean, sd) per tracked other road user, the focused one first (:meth:`BeliefTracker.other_summaries`)."""

    recommendation: Recommendation | None
    summary: Summary | None
    belief: Belief
    w: np.ndarray | None
    t: np.ndarray | None
    wo: np.ndarray
    others: list[tuple[str, np.ndarray, float, float]] | None
    events_processed: int
    agent: str | None
    decision_open: bool


class OutputRequest(NamedTuple):
    """Which of the belief's outputs a caller publishes when the belief changed (the summary,
    the marginals, the other road users); the recommendation is read whenever one is due."""

    summary: bool
    marginals: bool
    others: bool


#: Builds a record without the NamedTuple's Python-level ``__new__`` (once per output step).
_new_tuple = tuple.__new__


def outputs_after(tr: BeliefTracker, outcome: Outcome, request: OutputRequest) -> TrackerOutputs | None:
    """What a step whose (merged) ``outcome`` it is makes due, of the tracker's current state:
    the recommendation when one is due, the asked-for belief outputs when the belief changed;
    None when neither (nothing to publish)."""
    changed, due = outcome.belief_changed, outcome.recommendation_due
    if not due and not (changed and (request.summary or request.marginals or request.others)):
        return None
    return outputs_of(tr, due, changed and request.summary, changed and request.marginals, changed and request.others)


def outputs_of(tr: BeliefTracker, recommend: bool, summary: bool, marginals: bool, others: bool) -> TrackerOutputs:
    """The values asked for, of the tracker's current state (nothing is changed)."""
    context = tr.context if recommend or summary else 0
    b = tr.belief
    return _new_tuple(TrackerOutputs, (  # TrackerOutputs(...) without the NamedTuple's Python __new__
        tr.recommend(context) if recommend else None,
        tr.summary(context) if summary else None,
        b,
        b.w if marginals else None,
        b.t if marginals else None,
        b.wo,
        tr.other_summaries() if others else None,
        tr.events_processed,
        tr.agent,
        tr.phase == DECISION_OPEN,
    ))  # fmt: skip
