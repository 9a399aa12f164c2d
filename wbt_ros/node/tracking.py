"""What a configured decision node runs: the belief and its parts, built in one place.

Both node classes own one :class:`Tracking`: :class:`~.decision_node.DecisionNode` from its
construction, :class:`~.lifecycle_node.DecisionLifecycleNode` from ``configure`` to
``cleanup``.  It builds, in this order (as the node always has):

1. the timeline's tracker from the parameters (a look-ahead the model does not support is a
   :class:`~.startup.StartupError`), the riders component when ``rider_store`` is set
   (:func:`.rider_path.start`), the store, and the timeline restored from the checkpoint
   (``BeliefStore.restore`` builds a new timeline with :func:`new_timeline` and keeps it only if
   the files load whole);
2. :class:`~.output_path.OutputPath` (the publishers) with, when ``query_costs`` is set,
   :class:`~.query_path.QueryPath` among its extras, :class:`~.input_path.InputPath` (the
   subscriptions), the advance timer and ``~/reset``.

The swappable parts (timeline, store, riders) are in :class:`~.node_state.NodeState`, which every
component reads; run-time parameter changes are :mod:`.parameter_changes`'.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from rclpy.node import Node
from rclpy.service import Service
from rclpy.timer import Timer

from msg_adapters import typed
from msg_adapters.ros_types import TRIGGER_TYPE, interface_class

from .. import contract
from ..contract import RESET_SERVICE
from ..durable.timeline_log import RESET_RECORD
from ..engine.kernels import CompiledModel
from ..engine.report_likelihood import ReportLikelihood
from ..engine.tracker import BeliefTracker
from ..timeline import Timeline, road_user_label
from . import rider_path
from .belief_store import BeliefStore, StateFileLocked
from .clock_jumps import ClockJumps
from .diagnostics import InputCounters, health
from .fault_log import node_log
from .input_path import InputPath
from .node_clock import clock_label, clock_problem
from .node_state import NodeState
from .output_path import OutputPath, PublisherFactory
from .parameters import planning_from
from .query_path import QueryPath, query_path_from
from .rider_path import RiderLink
from .startup import READY_PREFIX, StartupError, steady_clock

#: How often held inputs are committed and decision timeouts checked with no input arriving (s).
ADVANCE_PERIOD_S = 0.05
#: Other road users named in the /diagnostics value ``other_road_users`` (then "... (N in all)").
SHOWN_OTHER_ROAD_USERS = 8


def new_tracker(values: dict[str, Any], compiled: CompiledModel) -> BeliefTracker:
    """The belief tracker ``values`` (the node's parameters) describe, at ``compiled``'s prior."""
    return BeliefTracker(
        compiled,
        values["objective"],
        values["yield_cost"],
        ReportLikelihood(values["report_sd_bins"]),
        planning_from(values),
    )


def new_timeline(values: dict[str, Any], tracker: BeliefTracker, riders: RiderLink | None) -> Timeline:
    """A timeline around ``tracker`` with the parameters' rules, riders attached when on."""
    timeline = Timeline(
        tracker,
        values["reorder_window_s"],
        values["decision_timeout_s"],
        values["max_other_agents"],
        values["max_future_s"],
    )
    if riders is not None:
        riders.attach(timeline)
    return timeline


class Tracking:
    """The configured node's components (see the module docstring); ``host`` is the rclpy
    node they are made on, ``on_reset`` its (guarded) ``~/reset`` callback."""

    def __init__(
        self,
        host: Node,
        values: dict[str, Any],
        model_path: str,
        compiled: CompiledModel,
        create_publisher: PublisherFactory,
        on_reset: Callable[[Any, Any], Any],
        state_label: Callable[[], str] = lambda: "active",
    ):
        self.host = host
        self.logger = host.get_logger()
        #: ``log(level, line)``: where the store's faults and the riders' store problems are logged.
        self.log = node_log(host)
        self.state = self._restore(values, model_path, compiled)
        self.typed = typed.available()
        self.queries: QueryPath | None = None  # wellbeing_trust/query, when query_costs is set (and wbt_msgs built)
        try:
            self.outputs = OutputPath(self.state, create_publisher, values["output_queue_depth"], self.typed)
            self.queries = query_path_from(values, self.state, create_publisher) if self.typed else None
            if self.queries is not None:
                self.outputs.extras.append(self.queries)
            self.inputs = InputPath(host, self.state, self.outputs, values, state_label)
        except Exception:  # the lifecycle's configure reports it: nothing stays open behind it
            self.close()
            raise
        if not self.typed:
            self.logger.warning(
                f"wbt_msgs is not built here: {contract.EVENTS}, {contract.RECOMMENDATION} "
                f"and {contract.BELIEF_STATE} are not served (std_msgs topics only)"
                + (f"; query_costs is set but {contract.QUERY} needs it too" if values["query_costs"] else "")
            )
        # Commits held inputs, applies scheduled ones and fires decision timeouts while no input
        # arrives; on the steady clock (it reads the ROS clock itself, see input_path).
        self.advance_timer: Timer | None = host.create_timer(
            ADVANCE_PERIOD_S, self.inputs.on_advance, clock=steady_clock()
        )
        self.reset_service: Service | None = host.create_service(interface_class(TRIGGER_TYPE), RESET_SERVICE, on_reset)
        # a jump back of the ROS clock: docs/node.md "Time jumps"
        self.clock_jumps = ClockJumps(
            host.get_clock(),
            self.logger,
            lambda: self.state.timeline.rules.window_ns,
            self.inputs.report.throttle.admit,
            self._start_over,
        )

    def _restore(self, values: dict[str, Any], model_path: str, compiled: CompiledModel) -> NodeState:
        """The belief (restored from the checkpoint if there is one), the riders, the counters."""
        try:
            first = new_tracker(values, compiled)
        except ValueError as exc:  # e.g. a look-ahead this model does not support
            raise StartupError(f"parameter {exc}") from None
        try:  # riders' trip models, before the restore needs them
            riders = rider_path.start(values, first.population, first.report_likelihood, self.log)
        except rider_path.RiderStartupError as exc:
            raise StartupError(str(exc)) from None
        now = self.host.get_clock().now().nanoseconds
        made = [first]  # the first timeline is around the tracker just checked; a fresh one after a bad file

        def fresh() -> Timeline:
            timeline = new_timeline(values, made.pop() if made else new_tracker(values, compiled), riders)
            timeline.restore_now_ns = now  # a checkpoint's stamps are bounded by this clock
            return timeline

        store = BeliefStore(values["state_file"] or None, log=self.log)
        try:
            timeline, line = store.restore(fresh)
        except StateFileLocked as exc:  # another node owns it: refused, one line naming its pid
            if riders is not None:
                riders.close()  # a refused start leaves nothing open
            raise StartupError(f"parameter state_file: {exc}") from None
        (self.logger.warning if store.needs_attention else self.logger.info)(line)
        if riders is not None:
            rider_line = riders.restore(timeline, store.restored_from is not None)
            if rider_line:
                self.logger.warning(rider_line)
        # Counts of this process; entries restored from the checkpoint and rejected later were
        # counted by the process that wrote it (the timeline flags them: see input_report).
        return NodeState(timeline, store, riders, InputCounters(), model_path)

    # -- what the node classes call -------------------------------------------------------
    def publish(self, belief_changed: bool, recommendation_due: bool) -> None:
        self.outputs.publish(belief_changed, recommendation_due)

    def ready_line(self, started: float) -> str:
        tr = self.state.tracker
        return (
            f"{READY_PREFIX} model {self.state.model_path} (fingerprint {tr.compiled.fingerprint[:12]}), "
            f"objective {tr.objective}, yield_cost {tr.yield_cost:g}; recommending "
            f"{tr.recommend().action_name!r} on {self.outputs.action.topic_name} "
            f"({(time.monotonic() - started) * 1e3:.0f} ms)"
        )

    def _start_over(self) -> None:
        """A jump back of the clock beyond the reorder window (``clock_jumps.py``): what ``~/reset``
        does, then the horizon cleared (it is the old clock's: inputs on the new one fit)."""
        trigger: Any = interface_class(TRIGGER_TYPE)
        self.reset(trigger.Response())
        self.state.timeline.horizon_ns = None

    def reset(self, response: Any) -> Any:
        """``~/reset``: the trip ends (its events are final), the belief goes back to the prior."""
        state = self.state
        if state.riders is not None:
            state.riders.end_trip_now(state.timeline)
        state.timeline.reset()
        state.store.quarantined_to = state.store.restore_warning = None
        state.store.needs_snapshot = True
        if state.store.enabled:
            riders = [] if state.riders is None else state.riders.take_journal()
            records = [*riders, RESET_RECORD]
        else:
            records = []
        self.outputs.publish_after(records, belief_changed=True, recommendation_due=True)
        response.success = True
        response.message = (
            f"belief reset to the prior of {state.model_path} (fingerprint {state.tracker.compiled.fingerprint[:12]})"
        )
        self.logger.info(response.message)
        return response

    # -- diagnostics ----------------------------------------------------------------------
    def status_values(self) -> dict[str, Any]:
        c, tl, store = self.state.counters, self.state.timeline, self.state.store
        tr = tl.tracker
        ids = tr.agent_ids
        shown_ids = ",".join(road_user_label(a) for a in ids[:SHOWN_OTHER_ROAD_USERS])
        if len(ids) > SHOWN_OTHER_ROAD_USERS:
            shown_ids += f",... ({len(ids)} in all)"
        values = {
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
            "clock": clock_label(self.inputs.clock),
            "typed_interface": "wbt_msgs" if self.typed else "not built (std_msgs only)",
            "decision_open": tr.decision_open,
            "recommended_action": tr.recommend().action_name,
            "model_file": self.state.model_path,
            "model_fingerprint": tr.compiled.fingerprint,
            "objective": tr.objective,
            "yield_cost": tr.yield_cost,
            "report_sd_bins": tr.report_likelihood.sd_bins,
            # the journal's counts are in this one value: the key set of /diagnostics is part
            # of the golden bag outputs (tests/test_bags_node_outputs.py)
            "checkpoint": store.describe(),
        }
        drops = self.inputs.drops
        if drops.total or not drops.supported:  # the key once the middleware lost an input (goldens: none)
            values["inputs_dropped_by_middleware"] = drops.status()
        if self.outputs.decision_ids.skipped:  # the key once a decision got no recommendation (goldens: none)
            values["decision_ids_skipped"] = self.outputs.decision_ids.status()
        if self.state.riders is not None:  # no keys when rider_store is empty
            values.update(self.state.riders.status())
        if self.queries is not None:  # no keys when query_costs is empty
            values.update(self.queries.status())
        return values

    def health(self) -> tuple[str, str]:
        """The diagnostic level and message from the counters since the last report."""
        store, clock = self.state.store, self.inputs.clock
        return health(
            self.state.counters,
            store.last_error,
            store.quarantined_to is not None,
            self.state.counters.timeouts_since_report,
            self.state.timeline.fold.last_timeout,
            clock_problem(clock, clock.now().nanoseconds),
            clock_jump=self.clock_jumps.since_report,
            checkpoint_warning=store.warning,
            rider_problem=None if self.state.riders is None else self.state.riders.problem(),
        )

    def reported(self) -> None:
        """A /diagnostics message went out: the since-the-last-report counts start again."""
        self.state.counters.rejected_since_report = 0
        self.state.counters.timeouts_since_report = 0
        self.clock_jumps.since_report = ""

    # -- shutting down --------------------------------------------------------------------
    def close(self) -> None:
        """Commit what the journal has queued (its outputs are published), then write the
        queued trip ends (at most 2 s): before the publishers go."""
        self.state.store.close()
        if self.state.riders is not None:
            self.state.riders.close()

    def release(self, destroy_publisher: Callable[[Any], object]) -> None:
        """Destroy everything this made on the host, once (the lifecycle's cleanup:
        ``destroy_publisher`` is ``destroy_lifecycle_publisher``)."""
        self.state.store.close()  # what the journal has queued is committed (and published) first
        self.clock_jumps.release()
        self.inputs.release()
        for publisher in self.outputs.publishers():
            destroy_publisher(publisher)
        if self.reset_service is not None:
            self.host.destroy_service(self.reset_service)
            self.reset_service = None
        if self.advance_timer is not None:
            self.host.destroy_timer(self.advance_timer)
            self.advance_timer = None
        if self.state.riders is not None:
            self.state.riders.close()
