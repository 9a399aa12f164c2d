"""Every output message of one output step, built in one call from the timeline's ``Outputs``.

The node used to call a builder per topic (``outputs.expected_utility_msg``, ...,
``typed.belief_state_msg``), each reading the engine's values on its own (the belief's
marginals were computed in the engine once per message).  :func:`output_messages` takes the
values the timeline read in one call (``wbt_ros.timeline.Outputs``: the recommendation, the
summary, the marginals, the other road users, the stamp, trip and decision) and builds the
messages asked for; they are the same messages the single builders make from the same state
(the ``Recommendation`` as its serialized bytes: :mod:`.recommendation_cdr`).
"""

from __future__ import annotations

from typing import Any

from . import typed
from .outputs import belief_msg, expected_utility_msg, recommended_action_msg, summary_msg
from .recommendation_cdr import recommendation_cdr


def output_messages(
    o: Any, eu: bool, action: bool, recommendation: bool, belief: bool, summary: bool, belief_state: bool
) -> list[Any]:
    """The messages asked for, in publishing order (expected_utility, recommended_action,
    Recommendation (serialized: ``Publisher.publish`` takes bytes), belief, summary, BeliefState),
    None for each one not asked for.  ``o``: a
    ``wbt_ros.timeline.Outputs`` holding what they need (a recommendation for the first three,
    the marginals for belief and BeliefState, the summary and the other road users for BeliefState)."""
    tr = o.tracker
    rec = tr.recommendation
    return [
        expected_utility_msg(rec) if eu else None,
        recommended_action_msg(rec) if action else None,
        recommendation_cdr(rec, o.stamp_ns, o.trip_id, o.decision_id, tr.decision_open, tr.agent or "")
        if recommendation
        else None,
        belief_msg(tr) if belief else None,  # tr reads as a Belief: w, t, wo
        summary_msg(tr.summary) if summary else None,
        typed.belief_state_msg(o.stamp_ns, o.trip_id, tr, tr.summary, tr.events_processed, tr.agent or "", o.others)
        if belief_state
        else None,
    ]
