"""A run of events applied to the tracker in one call: what the timeline's fold hands the engine.

The timeline (``wbt_ros/timeline/fold_path.py``) re-applies its history after a late event and
applies each new one at the end.  Doing that one event at a time crossed from the timeline into
the engine some ten times per event (snapshot, focus, apply, the last-seen table, eviction);
here the whole run is one call, and the timeline keeps only what is its own (trips, riders,
decision timeouts, the fold state's counters), which it does between runs.

Per event, in order: the tracker's state before it is recorded (:meth:`BeliefTracker.snapshot`
and the mark of the last-seen table), then an event that names an other road user (contributor,
robot action, scooter action) focuses that road user, is applied, stamps ``last_seen`` and
evicts the least recently seen beyond ``max_agents``; any other event is applied as it is.  An
event that does not fit (:class:`~.tracker.EventRejected`) leaves the tracker and the table as
they were before it, and the run goes on with the next event.

:func:`apply_run_and_read` also reads, in the same call, what the caller publishes of the state
after the run (what ``tracker_outputs.outputs_after`` reads): the timeline's last input of a
batch, applied at the end of the history, needs no second call into the engine for its outputs.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple, Protocol

from .agent_table import AgentTable
from .events import Contributor, DecisionTimeout, Event, RobotAction, ScooterAction
from .tracker import CHANGED_AND_DUE, OUTCOMES, BeliefTracker, EventRejected, Outcome, TrackerSnapshot
from .tracker_outputs import OutputRequest, TrackerOutputs, outputs_of
from .tracker_state import DECISION_OPEN

#: Events that name an other road user (its wO is focused before they are applied).
NAMED = (Contributor, RobotAction, ScooterAction)


class Stamped(Protocol):
    """An event as the run needs it (``wbt_ros.timeline``'s ``StampedEvent`` is one)."""

    @property
    def event(self) -> Event | DecisionTimeout: ...

    @property
    def agent_id(self) -> str: ...

    @property
    def stamp_ns(self) -> int: ...


class RunResult(NamedTuple):
    """Per event of the run: the tracker's snapshot and the last-seen table's mark before it, why
    it was rejected (None = applied) and the road users it evicted (by index, only those that
    evicted any); ``outcome``: what the applied events did, or-ed."""

    snapshots: list[TrackerSnapshot]
    seen_marks: list[int]
    rejections: list[str | None]
    evicted: dict[int, list[str]]
    outcome: Outcome


def apply_run(
    tr: BeliefTracker,
    seen: AgentTable,
    events: Sequence[Stamped],
    max_agents: int,
    restore: tuple[TrackerSnapshot, int] | None = None,
) -> RunResult:
    """Apply ``events`` in order (see the module docstring), after going back to ``restore``
    (a snapshot and a mark of ``seen``, for a rewind) when given.

    A rewind re-applies several events per input, so this loop is kept lean: the snapshot
    taken before a refused event is the one before the next too (a refusal leaves the tracker
    and ``seen`` as they were: the same record, not a new one), outcomes are the tracker's
    shared ones (``OUTCOMES``), and an event naming the focused road user skips the focus."""
    if restore is not None:
        tr.restore(restore[0])
        seen.undo_to(restore[1])
    snapshots: list[TrackerSnapshot] = []
    marks: list[int] = []
    rejections: list[str | None] = []
    evicted: dict[int, list[str]] = {}
    changed = due = False
    snapshot, try_apply, put = tr.snapshot, tr.try_apply, seen.put
    add_snapshot, add_mark, add_rejection = snapshots.append, marks.append, rejections.append
    snap: TrackerSnapshot | None = None  # None: the state moved since the last snapshot
    seen_mark = 0
    for i, se in enumerate(events):
        if snap is None:
            snap, seen_mark = snapshot(), seen.point
        add_snapshot(snap)
        add_mark(seen_mark)
        e = se.event
        try:
            if named := isinstance(e, NAMED):
                agent = se.agent_id
                done = try_apply(e) if agent == tr.agent else _refocus_and_apply(tr, agent, e)
            elif isinstance(e, DecisionTimeout):  # the timeline's rule (it needs its fold state)
                done = "a decision timeout is not applied in a run"
            else:
                done = try_apply(e)
        except EventRejected as exc:  # the tracker says most refusals without raising (try_apply)
            done = str(exc)
        if isinstance(done, str):
            # A tracker method that refuses an event changes nothing (BeliefTracker's contract)
            # and ``seen`` is stamped only once the event applied: only a focus that moved
            # needs undoing (the restore undoes ``others`` too).  Nearly half the events a
            # rewind re-applies are refused (held: not fitting yet), so this is worth a test.
            if tr.agent != snap.agent or tr.belief is not snap.belief:
                tr.restore(snap)
            add_rejection(done)
            continue
        if named:  # stamped once applied, then the least recently seen beyond max_agents evicted
            put(agent, se.stamp_ns)
            if len(tr.others) >= max_agents:
                evicted[i] = _evict(tr, seen, max_agents)
        snap = None
        add_rejection(None)
        if not (changed and due):  # both True after the first step that changed the belief
            changed = changed or done.belief_changed
            due = due or done.recommendation_due
    return _new_tuple(RunResult, (snapshots, marks, rejections, evicted, OUTCOMES[changed, due]))


def apply_run_and_read(
    tr: BeliefTracker,
    seen: AgentTable,
    events: Sequence[Stamped],
    max_agents: int,
    prior: Outcome,
    request: OutputRequest,
) -> tuple[RunResult, TrackerOutputs | None]:
    """:func:`apply_run`, then the outputs of the state after it that the caller's step makes
    due, ``prior`` being what the step did before the run: ``outputs_after`` of the two outcomes
    or-ed (its rule, inlined: a call fewer per input; None = nothing due).  They stay valid as
    long as the tracker is not changed again."""
    done = apply_run(tr, seen, events, max_agents)
    ran = done.outcome
    changed = ran.belief_changed or prior.belief_changed
    due = ran.recommendation_due or prior.recommendation_due
    if not due and not (changed and (request.summary or request.marginals or request.others)):
        return done, None
    return done, outputs_of(
        tr, due, changed and request.summary, changed and request.marginals, changed and request.others
    )


#: Builds a record without the NamedTuple's Python-level ``__new__`` (once per run).
_new_tuple = tuple.__new__


def _refocus_and_apply(tr: BeliefTracker, agent: str, e: Event) -> Outcome | str:
    """An event naming a road user other than the focused one: focus it, then apply (or why not)."""
    if tr.phase == DECISION_OPEN and tr.agent is not None:
        return (
            f"names other road user {road_user_label(agent)} while the open decision "
            f"concerns {road_user_label(tr.agent)}"
        )
    refocused = tr.agent is not None
    tr.focus(agent)  # in place (journaled): a rejection is undone by the restore
    done = tr.try_apply(e)
    if refocused and not isinstance(done, str):
        return CHANGED_AND_DUE  # refocused: the published wO is another's
    return done


def _evict(tr: BeliefTracker, seen: AgentTable, max_agents: int) -> list[str]:
    """Forget the least recently seen road users (by stamp; ties by id) beyond ``max_agents``."""
    victims = []
    while len(tr.others) + 1 > max_agents:
        victim = min(tr.others, key=lambda a: (seen.get(a, -1), a))
        tr.forget(victim)
        seen.pop(victim, None)
        victims.append(victim)
    return victims


def road_user_label(agent_id: str | None) -> str:
    """An other road user as a person reads it: its id quoted; the default one (id ``''``, as
    the Recommendation and BeliefState messages carry it) as ``'' (the default)``, the way
    ``/diagnostics`` and ``wbt node status`` show it too."""
    return repr(agent_id) if agent_id else "'' (the default)"
