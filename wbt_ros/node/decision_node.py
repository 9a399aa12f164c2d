"""``wbt_decision_support``: the thin ROS 2 wrapper around the engine's BeliefTracker.

Like robot_localization's ``ros_filter``: topics, parameters, checkpoints and diagnostics in
here; every number comes from the engine (``BeliefTracker``), every message from
``msg_adapters``.  The per-input path is: adapter -> ``timeline.insert`` (time order,
engine) -> checkpoint -> publish.  Inputs: the typed, stamped ``interaction/events``
(``wbt_msgs/InteractionEvent``, when wbt_msgs is built) and the five std_msgs topics as a
compatibility layer (each message stamped with its arrival time: order across those topics
is not guaranteed).  Publishers, subscriptions and the compiled model are created once; nothing is
reloaded or re-declared per message.

All callbacks (inputs, parameters, ~/reset, diagnostics timer) are in the node's default
mutually exclusive callback group, so they never run concurrently with each other.
"""

from __future__ import annotations

import time
from functools import partial
from pathlib import Path
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.node import Node

from msg_adapters import outputs as out
from msg_adapters import typed
from msg_adapters.diagnostics import diagnostic_array_msg
from msg_adapters.inputs import INPUT_TOPICS, InvalidMessage, event_from_message, shown_value
from msg_adapters.ros_types import DIAGNOSTIC_ARRAY_TYPE, TRIGGER_TYPE, interface_class

from .. import contract
from ..contract import BELIEF, DIAGNOSTICS, EXPECTED_UTILITY, NODE_NAME, RECOMMENDED_ACTION, RESET_SERVICE, SUMMARY
from ..engine.checkpoint import one_line
from ..engine.decision import check_objective
from ..engine.kernels import CompiledModel
from ..engine.report_likelihood import ReportLikelihood
from ..engine.timeline import EventTooOld, InsertResult, StampedEvent, Timeline
from ..engine.tracker import BeliefTracker, EventRejected
from ..model.model_file import ModelFileError
from . import parameter_overrides
from .belief_store import BeliefStore
from .diagnostics import InputCounters, health
from .parameter_changes import apply_parameter_changes, fail_on_error, load_compiled, refuse_on_error
from .parameters import (
    ROS_BUILTIN_PARAMETERS,
    SPEC_BY_NAME,
    SPECS,
    ParameterSpec,
    check_value,
    planning_from,
)

READY_PREFIX = contract.READY_MARK


#: How often held inputs are committed and decision timeouts checked with no input arriving (s).
ADVANCE_PERIOD_S = 0.05


class StartupError(RuntimeError):
    """The node cannot start (bad model file, bad parameter); ``str()`` is one line."""


def input_qos(depth: int):
    return contract.qos_profile(contract.input_qos(depth))


def latched_qos():
    return contract.qos_profile(contract.latched_qos())


def stream_qos(depth: int):
    return contract.qos_profile(contract.stream_qos(depth))


def descriptor(spec: ParameterSpec) -> ParameterDescriptor:
    d = ParameterDescriptor(
        description=spec.description, additional_constraints=spec.constraints, read_only=spec.read_only
    )
    if spec.float_range is not None:
        d.floating_point_range = [
            FloatingPointRange(from_value=spec.float_range[0], to_value=spec.float_range[1], step=0.0)
        ]
    if spec.int_range is not None:
        d.integer_range = [IntegerRange(from_value=spec.int_range[0], to_value=spec.int_range[1], step=1)]
    return d


class DecisionNode(Node):
    """Subscribes to the interaction inputs; publishes belief, summary and recommendations."""

    def __init__(self, **node_kwargs: Any):
        super().__init__(NODE_NAME, **node_kwargs)
        started = time.monotonic()
        try:
            values = self._declare_parameters()
            compiled = self._load_model(values["model_file"])
            self._start_tracking(values, compiled)
        except StartupError:
            self.destroy_node()  # nothing half-built stays on the graph
            raise
        self._open_interfaces(values, self.create_publisher)
        self._pub_diag = self.create_publisher(
            interface_class(DIAGNOSTIC_ARRAY_TYPE), DIAGNOSTICS, contract.DIAGNOSTICS_DEPTH
        )
        self._diag_timer = self.create_timer(values["diagnostics_period_s"], self.publish_diagnostics)
        self.add_on_set_parameters_callback(self._on_set_parameters)

        self._publish(belief_changed=True, recommendation_due=True)
        self.get_logger().info(self._ready_line(started))

    # -- start-up (shared with lifecycle_node.DecisionLifecycleNode: configure/activate) ---
    def _load_model(self, path: str) -> CompiledModel:
        self._model_path = str(Path(path).expanduser())
        try:
            return load_compiled(self._model_path)
        except ModelFileError as exc:
            raise StartupError(str(exc)) from None
        except Exception as exc:  # noqa: BLE001 -- e.g. a model that validates but cannot compile
            raise StartupError(f"{self._model_path}: cannot use this model ({one_line(exc)})") from None

    def _start_tracking(self, values: dict[str, Any], compiled: CompiledModel) -> None:
        """The belief (restored from the checkpoint if there is one) and the input counters."""
        try:
            tracker = BeliefTracker(
                compiled,
                values["objective"],
                values["yield_cost"],
                ReportLikelihood(values["report_sd_bins"]),
                planning_from(values),
            )
        except ValueError as exc:  # e.g. a look-ahead this model does not support
            raise StartupError(f"parameter {exc}") from None
        self.timeline = Timeline(
            tracker, values["reorder_window_s"], values["decision_timeout_s"], values["max_other_agents"]
        )
        self.store = BeliefStore(values["state_file"] or None)
        restore_line = self.store.restore(self.timeline)
        (self.get_logger().warning if self.store.quarantined_to or self.store.last_error else self.get_logger().info)(
            restore_line
        )
        self.counters = InputCounters()
        # Inputs this process counts as accepted are its own: entries restored from the checkpoint
        # that turn out rejected at commit were counted by the process that wrote it (so
        # ``inputs_accepted`` never goes negative after a restart or a lifecycle cleanup).
        self._restored_keys = {entry.event.key() for entry in self.timeline.entries}
        self._warn_throttle_s = values["warn_throttle_s"]
        self._last_warning: dict[str, float] = {}
        self._suppressed: dict[str, int] = {}
        self._save_failures_logged = 0.0

    def _open_interfaces(self, values: dict[str, Any], create_publisher) -> None:
        """Output publishers (made by ``create_publisher``: the lifecycle node passes its
        lifecycle publisher factory), input subscriptions, the advance timer and ``~/reset``."""
        depth_out = values["output_queue_depth"]
        self._pub_action = create_publisher(
            interface_class(out.OUTPUT_TOPICS[RECOMMENDED_ACTION]), RECOMMENDED_ACTION, latched_qos()
        )
        self._pub_eu = create_publisher(
            interface_class(out.OUTPUT_TOPICS[EXPECTED_UTILITY]), EXPECTED_UTILITY, stream_qos(depth_out)
        )
        self._pub_belief = create_publisher(interface_class(out.OUTPUT_TOPICS[BELIEF]), BELIEF, stream_qos(depth_out))
        self._pub_summary = create_publisher(
            interface_class(out.OUTPUT_TOPICS[SUMMARY]), SUMMARY, stream_qos(depth_out)
        )
        self.typed = typed.available()
        self._pub_rec = self._pub_state = None
        if self.typed:
            self._pub_rec = create_publisher(
                interface_class(typed.RECOMMENDATION_TYPE), contract.RECOMMENDATION, latched_qos()
            )
            self._pub_state = create_publisher(
                interface_class(typed.BELIEF_STATE_TYPE), contract.BELIEF_STATE, stream_qos(depth_out)
            )
        self._subscriptions_by_topic = {}
        for topic, type_name in INPUT_TOPICS.items():
            sub = self.create_subscription(
                interface_class(type_name),
                topic,
                partial(self._on_input, topic),
                input_qos(values["input_queue_depth"]),
            )
            self._subscriptions_by_topic[topic] = sub
        if self.typed:
            self._subscriptions_by_topic[contract.EVENTS] = self.create_subscription(
                interface_class(typed.INTERACTION_EVENT_TYPE),
                contract.EVENTS,
                self._on_event,
                input_qos(values["input_queue_depth"]),
            )
        else:
            self.get_logger().warning(
                f"wbt_msgs is not built here: {contract.EVENTS}, {contract.RECOMMENDATION} "
                f"and {contract.BELIEF_STATE} are not served (std_msgs topics only)"
            )
        self._resolved = {topic: sub.topic_name for topic, sub in self._subscriptions_by_topic.items()}
        self._logged_timeouts = self.timeline.fold.timeouts
        self._timeouts_since_report = 0
        # Commits held inputs and fires decision timeouts while no input arrives.
        self._advance_timer = self.create_timer(ADVANCE_PERIOD_S, self._on_advance)
        self._reset_srv = self.create_service(interface_class(TRIGGER_TYPE), RESET_SERVICE, self._on_reset)

    def _ready_line(self, started: float) -> str:
        return (
            f"{READY_PREFIX} model {self._model_path} (fingerprint {self.tracker.compiled.fingerprint[:12]}), "
            f"objective {self.tracker.objective}, yield_cost {self.tracker.yield_cost:g}; recommending "
            f"{self.tracker.recommend().action_name!r} on {self._pub_action.topic_name} "
            f"({(time.monotonic() - started) * 1e3:.0f} ms)"
        )

    # -- parameters at start-up --------------------------------------------------------
    def _declare_parameters(self) -> dict[str, Any]:
        values = {}
        for spec in SPECS:
            try:
                param = self.declare_parameter(spec.name, spec.default, descriptor(spec))
            except (InvalidParameterTypeException, InvalidParameterValueException) as exc:
                given = parameter_overrides.given_parameters(self).get(spec.name)
                problem = check_value(spec.name, given.value) if given is not None else None
                raise StartupError(f"parameter {problem or f'{spec.name}: {exc}'}") from None
            problem = check_value(spec.name, param.value)
            if problem:
                raise StartupError(f"parameter {problem}")
            values[spec.name] = param.value
        try:
            check_objective(values["objective"], values["yield_cost"])
        except ValueError as exc:
            raise StartupError(f"parameter {exc}") from None
        unknown = sorted(
            set(parameter_overrides.given_parameters(self)) - set(SPEC_BY_NAME) - set(ROS_BUILTIN_PARAMETERS)
        )
        if unknown:
            self.get_logger().warning(
                f"unknown parameter(s) ignored: {', '.join(unknown)} (known: {', '.join(SPEC_BY_NAME)})"
            )
        return values

    # -- inputs -----------------------------------------------------------------------------
    @property
    def tracker(self) -> BeliefTracker:
        return self.timeline.tracker

    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def _on_input(self, topic: str, msg: Any) -> None:
        """std_msgs compatibility input: stamped with its arrival time, producer = the topic."""
        now = self._now_ns()
        try:
            event = event_from_message(topic, msg)
        except InvalidMessage as exc:
            self._reject(topic, str(exc))
            return
        except Exception as exc:  # noqa: BLE001 -- the node must outlive any single message
            self._reject(topic, f"value {_shown(msg)}: internal error {exc.__class__.__name__}: {exc}")
            return
        self._insert(
            StampedEvent(now, event, producer=topic, source=f"{topic}\0value {_shown(msg)}"),
            now,
            topic,
            f"value {_shown(msg)}",
        )

    def _on_event(self, msg: Any) -> None:
        """Typed input: stamped by its producer."""
        now = self._now_ns()
        topic = contract.EVENTS
        try:
            se = typed.stamped_event_from_message(msg)
        except InvalidMessage as exc:
            self._reject(topic, f"{typed.describe(msg)}: {exc}")
            return
        except Exception as exc:  # noqa: BLE001
            self._reject(topic, f"{typed.describe(msg)}: internal error {exc.__class__.__name__}: {exc}")
            return
        shown = typed.describe(msg)
        self._insert(
            StampedEvent(se.stamp_ns, se.event, se.trip_id, se.agent_id, se.producer, f"{topic}\0{shown}"),
            now,
            topic,
            shown,
        )

    def _insert(self, se: StampedEvent, now: int, topic: str, shown: str) -> None:
        try:
            result = self.timeline.insert(se, now)
        except EventTooOld as exc:
            self._reject(topic, f"{shown}: {exc}")
            return
        except EventRejected as exc:
            self._reject(topic, f"{shown}: {exc}")
            return
        except Exception as exc:  # noqa: BLE001 -- the node must outlive any single message
            self._reject(topic, f"{shown}: internal error {exc.__class__.__name__}: {exc}")
            return
        if result.duplicate:
            self.counters.duplicates += 1
            return
        self.counters.accepted += 1
        self._handle(result)

    def _on_advance(self) -> None:
        result = self.timeline.advance(self._now_ns())
        if (
            result.rejected
            or result.timeouts
            or result.evicted
            or result.outcome.belief_changed
            or result.outcome.recommendation_due
        ):
            self._handle(result)

    def _handle(self, result: InsertResult) -> None:
        """Report what the timeline committed, save, publish."""
        for se, reason in result.rejected:
            topic, _, shown = se.source.partition("\0")
            topic = topic if topic in self._resolved else contract.EVENTS
            if self._restored_keys and se.key() in self._restored_keys:
                self._restored_keys.discard(se.key())  # counted by the process that wrote the checkpoint
            else:
                self.counters.accepted -= 1  # counted when it arrived; it is a rejection after all
            self._reject(topic, f"{shown or se.event}: {reason}")
        for agent, stamp in result.evicted:
            self.get_logger().info(
                f"other road user {agent!r} forgotten (max_other_agents = "
                f"{self.timeline.max_agents}; least recently seen) at stamp {stamp / 1e9:.3f} s"
            )
        if result.timeouts:
            self._timeouts_since_report += result.timeouts
            self.get_logger().warning(f"decision timeout: {self.timeline.fold.last_timeout}")
        self._save()
        self._publish(result.outcome.belief_changed, result.outcome.recommendation_due)

    def _reject(self, topic: str, reason: str) -> None:
        name = self._resolved.get(topic, topic)
        self.counters.reject(name, reason)
        now = time.monotonic()
        last = self._last_warning.get(topic)
        if last is not None and now - last < self._warn_throttle_s:
            self._suppressed[topic] = self._suppressed.get(topic, 0) + 1
            return
        suppressed = self._suppressed.pop(topic, 0)
        more = f" ({suppressed} more rejected on this topic since the last warning)" if suppressed else ""
        self._last_warning[topic] = now
        self.get_logger().warning(f"{name}: rejected {reason}; belief unchanged{more}")

    def _save(self) -> None:
        if self.store.enabled and not self.store.save(self.timeline):
            now = time.monotonic()
            if now - self._save_failures_logged >= max(self._warn_throttle_s, 1e-9):
                self._save_failures_logged = now
                self.get_logger().error(f"checkpoint: {self.store.last_error}")

    def _publish(self, belief_changed: bool, recommendation_due: bool) -> None:
        # Latched topics are always published (a late joiner must get the current value); the
        # volatile streams only when someone listens (nobody could receive them otherwise).
        tl, tr = self.timeline, self.timeline.tracker
        if recommendation_due:
            rec = tr.recommend()
            if self._pub_eu.get_subscription_count():
                self._pub_eu.publish(out.expected_utility_msg(rec))
            self._pub_action.publish(out.recommended_action_msg(rec))
            if self._pub_rec is not None:
                self._pub_rec.publish(
                    typed.recommendation_msg(
                        rec, tl.latest_stamp_ns, tl.trip_id, tl.decision_id, tr.decision_open, tr.agent or ""
                    )
                )
        if belief_changed:
            summary = tr.summary()
            if self._pub_belief.get_subscription_count():
                self._pub_belief.publish(out.belief_msg(tr.belief))
            if self._pub_summary.get_subscription_count():
                self._pub_summary.publish(out.summary_msg(summary))
            if self._pub_state is not None and self._pub_state.get_subscription_count():
                seen = tl.fold.last_seen
                others = [(a or "", wo, m, s, seen.get(a, 0)) for a, wo, m, s in tr.other_summaries()]
                self._pub_state.publish(
                    typed.belief_state_msg(
                        tl.latest_stamp_ns, tl.trip_id, tr.belief, summary, tr.events_processed, tr.agent or "", others
                    )
                )

    # -- service ----------------------------------------------------------------------------
    @fail_on_error
    def _on_reset(self, request: Any, response: Any) -> Any:
        self.timeline.reset()
        self._restored_keys = set()
        self.store.quarantined_to = None
        self._save()
        self._publish(belief_changed=True, recommendation_due=True)
        response.success = True
        response.message = (
            f"belief reset to the prior of {self._model_path} (fingerprint {self.tracker.compiled.fingerprint[:12]})"
        )
        self.get_logger().info(response.message)
        return response

    # -- parameters -------------------------------------------------------------------------
    @refuse_on_error
    def _on_set_parameters(self, params: list) -> SetParametersResult:
        """Run-time parameter changes: :func:`.parameter_changes.apply_parameter_changes`."""
        return apply_parameter_changes(self, params)

    # -- diagnostics ------------------------------------------------------------------------
    def status_values(self) -> dict[str, Any]:
        c, tr = self.counters, self.tracker
        return {
            "inputs_accepted": c.accepted,
            "interaction_events": tr.events_processed,
            "inputs_rejected": c.rejected,
            "inputs_rejected_since_last_report": c.rejected_since_report,
            "last_rejection": c.last_rejection or "none",
            "duplicates_dropped": c.duplicates,
            "inputs_reordered": self.timeline.reorders,
            "inputs_too_old": self.timeline.too_old,
            "inputs_held": self.timeline.pending,
            "decision_timeouts": self.timeline.fold.timeouts,
            "last_decision_timeout": self.timeline.fold.last_timeout or "none",
            "trip_id": self.timeline.trip_id,
            "decision_id": self.timeline.decision_id,
            "other_road_users": ",".join(repr(a) for a in tr.agent_ids) or "none",
            "typed_interface": "wbt_msgs" if self.typed else "not built (std_msgs only)",
            "decision_open": tr.decision_open,
            "recommended_action": tr.recommend().action_name,
            "model_file": self._model_path,
            "model_fingerprint": tr.compiled.fingerprint,
            "objective": tr.objective,
            "yield_cost": tr.yield_cost,
            "report_sd_bins": tr.report_likelihood.sd_bins,
            "checkpoint": self.store.describe(),
        }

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
        )

    def _send_diagnostics(self, level: str, message: str, values: dict) -> None:
        """One DiagnosticArray on /diagnostics (shared with the lifecycle node)."""
        self._pub_diag.publish(
            diagnostic_array_msg(
                self.get_clock().now().to_msg(),
                diagnostic_status_name(self.get_fully_qualified_name()),
                self.get_fully_qualified_name(),
                level,
                message,
                values,
            )
        )


def diagnostic_status_name(fully_qualified_name: str) -> str:
    """``scooter1/wbt_decision_support: belief and decision``: with the namespace, so that
    aggregators keying on the name (diagnostic_aggregator, rqt_robot_monitor) keep two
    scooters apart; in the root namespace it is ``wbt_decision_support: belief and decision``."""
    return f"{fully_qualified_name.lstrip('/')}: belief and decision"


def _shown(msg: Any) -> str:
    """The message's value for a rejection reason, bounded (a 1 MB string is not logged in full)."""
    return shown_value(getattr(msg, "data", msg))
