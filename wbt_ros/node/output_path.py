"""What the decision node publishes: the outputs after an input, and ``/diagnostics``.

A mixin of :class:`~.decision_node.DecisionNode` (the lifecycle node borrows its methods).
Header stamps of the typed outputs are ``timeline.latest_stamp_ns``: the latest event
applied, never one stamped ahead of the clock (those wait, see ``engine/timeline.py``).
Every /diagnostics value is bounded by ``msg_adapters.diagnostics`` (one shared helper).
"""

from __future__ import annotations

from functools import partial
from typing import Any

from msg_adapters import outputs as out
from msg_adapters import typed
from msg_adapters.diagnostics import diagnostic_array_msg

from ..durable.timeline_log import advance_record
from . import rider_path
from .diagnostics import health
from .input_path import clock_problem

#: Other road users named in the /diagnostics value ``other_road_users`` (then "... (N in all)").
SHOWN_OTHER_ROAD_USERS = 8


class OutputPath:
    """Publishing and diagnostics of the decision node."""

    timeline: Any
    counters: Any
    store: Any
    typed: bool
    tracker: Any
    _model_path: str
    _timeouts_since_report: int
    _pub_action: Any
    _pub_eu: Any
    _pub_belief: Any
    _pub_summary: Any
    _pub_rec: Any
    _pub_state: Any
    _pub_diag: Any
    _idle_advance_ns: int | None
    _pending: list

    def _publish(self, belief_changed: bool, recommendation_due: bool) -> None:
        """Publish the current outputs (start-up, activate, a parameter change): behind the
        journal's queue when it is on, so they never overtake the outputs of earlier inputs."""
        self._publish_after([], belief_changed, recommendation_due)

    def _publish_after(self, records: list, belief_changed: bool, recommendation_due: bool) -> None:
        """Journal ``records`` (one wake-up's timeline calls), then publish what they changed,
        once.  The messages are built here, on the executor; with the journal on they are
        published by the committer's thread once ``records`` are durable (or their commit
        failed: published anyway, diagnostics ERROR).  A full commit queue publishes at once."""
        outputs = self._outputs(belief_changed, recommendation_due)
        store = self.store
        if not store.enabled:
            _send(outputs)
            return
        if self._idle_advance_ns is not None and records:
            records.insert(0, advance_record(self._idle_advance_ns))
            self._idle_advance_ns = None
        if records or outputs:
            then = partial(_send, outputs) if outputs else None
            if not store.submit(records, then) and then is not None:
                then()
        store.snapshot_if_due(self.timeline)

    def _outputs(self, belief_changed: bool, recommendation_due: bool) -> list[tuple[Any, Any]]:
        """(publisher, message) pairs of what changed.  Latched topics are always published (a
        late joiner must get the current value); the volatile streams only when someone
        listens (nobody could receive them otherwise), so their messages are not even built."""
        tl, tr = self.timeline, self.timeline.tracker
        outputs: list[tuple[Any, Any]] = []
        if recommendation_due:
            rec = tr.recommend()
            if self._pub_eu.get_subscription_count():
                outputs.append((self._pub_eu, out.expected_utility_msg(rec)))
            outputs.append((self._pub_action, out.recommended_action_msg(rec)))
            if self._pub_rec is not None:
                outputs.append(
                    (
                        self._pub_rec,
                        typed.recommendation_msg(
                            rec, tl.latest_stamp_ns, tl.trip_id, tl.decision_id, tr.decision_open, tr.agent or ""
                        ),
                    )
                )
        if belief_changed:
            belief_subs = self._pub_belief.get_subscription_count()
            summary_subs = self._pub_summary.get_subscription_count()
            state_subs = self._pub_state is not None and self._pub_state.get_subscription_count()
            summary = tr.summary() if summary_subs or state_subs else None
            if belief_subs:
                outputs.append((self._pub_belief, out.belief_msg(tr.belief)))
            if summary_subs:
                outputs.append((self._pub_summary, out.summary_msg(summary)))
            if state_subs:
                seen = tl.fold.last_seen
                others = [(a or "", wo, m, s, seen.get(a, 0)) for a, wo, m, s in tr.other_summaries()]
                outputs.append(
                    (
                        self._pub_state,
                        typed.belief_state_msg(
                            tl.latest_stamp_ns,
                            tl.trip_id,
                            tr.belief,
                            summary,
                            tr.events_processed,
                            tr.agent or "",
                            others,
                        ),
                    )
                )
        return outputs

    # -- diagnostics ------------------------------------------------------------------------
    def status_values(self) -> dict[str, Any]:
        c, tr, tl = self.counters, self.tracker, self.timeline
        ids = tr.agent_ids
        shown_ids = ",".join(repr(a) for a in ids[:SHOWN_OTHER_ROAD_USERS])
        if len(ids) > SHOWN_OTHER_ROAD_USERS:
            shown_ids += f",... ({len(ids)} in all)"
        return {
            "inputs_accepted": c.accepted,
            "interaction_events": tr.events_processed,
            "inputs_rejected": c.rejected,
            "inputs_rejected_since_last_report": c.rejected_since_report,
            "last_rejection": c.last_rejection or "none",
            "duplicates_dropped": c.duplicates,
            "inputs_reordered": tl.reorders,
            "inputs_too_old": tl.too_old,
            "inputs_too_new": tl.too_new,
            "inputs_held": tl.pending,
            "inputs_scheduled": len(tl.scheduled),
            "decision_timeouts": tl.fold.timeouts,
            "last_decision_timeout": tl.fold.last_timeout or "none",
            "trip_id": tl.trip_id,
            "decision_id": tl.decision_id,
            "other_road_users": shown_ids or "none",
            "clock": self._clock_label(),
            "typed_interface": "wbt_msgs" if self.typed else "not built (std_msgs only)",
            "decision_open": tr.decision_open,
            "recommended_action": tr.recommend().action_name,
            "model_file": self._model_path,
            "model_fingerprint": tr.compiled.fingerprint,
            "objective": tr.objective,
            "yield_cost": tr.yield_cost,
            "report_sd_bins": tr.report_likelihood.sd_bins,
            # the journal's counts are in this one value: the key set of /diagnostics is part
            # of the golden bag outputs (tests/test_bags_node_outputs.py)
            "checkpoint": self.store.describe(),
            **rider_path.status(self),  # nothing when rider_store is empty
        }

    def _clock_label(self) -> str:
        clock = self.get_clock()  # type: ignore[attr-defined]
        if not getattr(clock, "ros_time_is_active", False):
            return "system time"
        if clock_problem(self, clock.now().nanoseconds):
            return "sim time: no /clock received"
        return "sim time (/clock)"

    def publish_diagnostics(self) -> None:
        level, message = self._health()
        values = self.status_values()
        self.counters.rejected_since_report = 0
        self._timeouts_since_report = 0
        self._send_diagnostics(level, message, values)

    def _health(self) -> tuple[str, str]:
        """The diagnostic level and message from the counters since the last report."""
        return health(
            self.counters,
            self.store.last_error,
            self.store.quarantined_to is not None,
            self._timeouts_since_report,
            self.timeline.fold.last_timeout,
            clock_problem(self, self.get_clock().now().nanoseconds),  # type: ignore[attr-defined]
            self.store.warning,
            rider_path.problem(self),
        )

    def _send_diagnostics(self, level: str, message: str, values: dict) -> None:
        """One DiagnosticArray on /diagnostics (shared with the lifecycle node)."""
        name = self.get_fully_qualified_name()  # type: ignore[attr-defined]
        self._pub_diag.publish(
            diagnostic_array_msg(
                self.get_clock().now().to_msg(),  # type: ignore[attr-defined]
                diagnostic_status_name(name),
                name,
                level,
                message,
                values,
            )
        )


def _send(outputs: list[tuple[Any, Any]]) -> None:
    """Publish pre-built messages (on the executor, or on the journal committer's thread)."""
    for publisher, msg in outputs:
        publisher.publish(msg)


def diagnostic_status_name(fully_qualified_name: str) -> str:
    """``scooter1/wbt_decision_support: belief and decision``: with the namespace, so that
    aggregators keying on the name (diagnostic_aggregator, rqt_robot_monitor) keep two
    scooters apart; in the root namespace it is ``wbt_decision_support: belief and decision``."""
    return f"{fully_qualified_name.lstrip('/')}: belief and decision"
