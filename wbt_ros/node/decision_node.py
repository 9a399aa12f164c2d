"""``wbt_decision_support``: the thin ROS 2 wrapper around the engine's BeliefTracker.

Like robot_localization's ``ros_filter``: topics, parameters, checkpoints and diagnostics in
here; every number comes from the engine (``BeliefTracker``), every message from
``msg_adapters``.  The per-input path is: adapter -> ``tracker.apply`` -> checkpoint ->
publish.  Publishers, subscriptions and the compiled model are created once; nothing is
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
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from msg_adapters import outputs as out
from msg_adapters.diagnostics import diagnostic_array_msg
from msg_adapters.inputs import INPUT_TOPICS, InvalidMessage, event_from_message, shown_value
from msg_adapters.ros_types import DIAGNOSTIC_ARRAY_TYPE, TRIGGER_TYPE, interface_class

from ..engine.decision import check_objective
from ..engine.events import Reset
from ..engine.kernels import CompiledModel
from ..engine.report_likelihood import ReportLikelihood
from ..engine.tracker import BeliefTracker, EventRejected
from ..model.model_file import ModelFileError, load_model
from . import parameter_overrides
from .belief_store import BeliefStore
from .diagnostics import InputCounters, health
from .parameters import ROS_BUILTIN_PARAMETERS, SPEC_BY_NAME, SPECS, ParameterSpec, check_value

NODE_NAME = "wbt_decision_support"
RECOMMENDED_ACTION = "wellbeing_trust/recommended_action"
EXPECTED_UTILITY = "wellbeing_trust/expected_utility"
BELIEF = "wellbeing_trust/belief"
SUMMARY = "wellbeing_trust/summary"
DIAGNOSTICS = "/diagnostics"
RESET_SERVICE = "~/reset"
#: Logged once everything is published and subscribed (the readiness line for launchers).
READY_PREFIX = "ready:"


class StartupError(RuntimeError):
    """The node cannot start (bad model file, bad parameter); ``str()`` is one line."""


def input_qos(depth: int) -> QoSProfile:
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def latched_qos() -> QoSProfile:
    """recommended_action: a late joiner gets the current recommendation at once."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def stream_qos(depth: int) -> QoSProfile:
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def descriptor(spec: ParameterSpec) -> ParameterDescriptor:
    d = ParameterDescriptor(description=spec.description, additional_constraints=spec.constraints,
                            read_only=spec.read_only)
    if spec.float_range is not None:
        d.floating_point_range = [FloatingPointRange(from_value=spec.float_range[0],
                                                     to_value=spec.float_range[1], step=0.0)]
    if spec.int_range is not None:
        d.integer_range = [IntegerRange(from_value=spec.int_range[0], to_value=spec.int_range[1], step=1)]
    return d


def load_compiled(path: str) -> CompiledModel:
    """Read, validate and compile a model file (ModelFileError: one line)."""
    return CompiledModel.from_model(load_model(Path(path).expanduser()))


class DecisionNode(Node):
    """Subscribes to the interaction inputs; publishes belief, summary and recommendations."""

    def __init__(self, **node_kwargs: Any):
        super().__init__(NODE_NAME, **node_kwargs)
        started = time.monotonic()
        try:
            values = self._declare_parameters()
            self._model_path = str(Path(values["model_file"]).expanduser())
            try:
                compiled = load_compiled(self._model_path)
            except ModelFileError as exc:
                raise StartupError(str(exc)) from None
        except StartupError:
            self.destroy_node()  # nothing half-built stays on the graph
            raise
        self.tracker = BeliefTracker(compiled, values["objective"], values["yield_cost"],
                                     ReportLikelihood(values["report_sd_bins"]))
        self.store = BeliefStore(values["state_file"] or None)
        restore_line = self.store.restore(self.tracker)
        (self.get_logger().warning if self.store.quarantined_to or self.store.last_error
         else self.get_logger().info)(restore_line)

        self.counters = InputCounters()
        self._warn_throttle_s = values["warn_throttle_s"]
        self._last_warning: dict[str, float] = {}
        self._suppressed: dict[str, int] = {}
        self._save_failures_logged = 0.0

        depth_out = values["output_queue_depth"]
        self._pub_action = self.create_publisher(interface_class(out.OUTPUT_TOPICS[RECOMMENDED_ACTION]),
                                                 RECOMMENDED_ACTION, latched_qos())
        self._pub_eu = self.create_publisher(interface_class(out.OUTPUT_TOPICS[EXPECTED_UTILITY]),
                                             EXPECTED_UTILITY, stream_qos(depth_out))
        self._pub_belief = self.create_publisher(interface_class(out.OUTPUT_TOPICS[BELIEF]), BELIEF,
                                                 stream_qos(depth_out))
        self._pub_summary = self.create_publisher(interface_class(out.OUTPUT_TOPICS[SUMMARY]), SUMMARY,
                                                  stream_qos(depth_out))
        self._pub_diag = self.create_publisher(interface_class(DIAGNOSTIC_ARRAY_TYPE), DIAGNOSTICS, 10)
        self._subscriptions_by_topic = {}
        for topic, type_name in INPUT_TOPICS.items():
            sub = self.create_subscription(interface_class(type_name), topic, partial(self._on_input, topic),
                                           input_qos(values["input_queue_depth"]))
            self._subscriptions_by_topic[topic] = sub
        self._resolved = {topic: sub.topic_name for topic, sub in self._subscriptions_by_topic.items()}
        self._reset_srv = self.create_service(interface_class(TRIGGER_TYPE), RESET_SERVICE, self._on_reset)
        self._diag_timer = self.create_timer(values["diagnostics_period_s"], self.publish_diagnostics)
        self.add_on_set_parameters_callback(self._on_set_parameters)

        self._publish(belief_changed=True, recommendation_due=True)
        self.get_logger().info(
            f"{READY_PREFIX} model {self._model_path} (fingerprint {compiled.fingerprint[:12]}), objective "
            f"{self.tracker.objective}, yield_cost {self.tracker.yield_cost:g}; recommending "
            f"{self.tracker.recommend().action_name!r} on {self._pub_action.topic_name} "
            f"({(time.monotonic() - started) * 1e3:.0f} ms)")

    # -- start-up ---------------------------------------------------------------------------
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
        unknown = sorted(set(parameter_overrides.given_parameters(self)) - set(SPEC_BY_NAME)
                         - set(ROS_BUILTIN_PARAMETERS))
        if unknown:
            self.get_logger().warning(f"unknown parameter(s) ignored: {', '.join(unknown)} "
                                      f"(known: {', '.join(SPEC_BY_NAME)})")
        return values

    # -- inputs -----------------------------------------------------------------------------
    def _on_input(self, topic: str, msg: Any) -> None:
        try:
            outcome = self.tracker.apply(event_from_message(topic, msg))
        except InvalidMessage as exc:
            self._reject(topic, str(exc))
            return
        except EventRejected as exc:
            self._reject(topic, f"value {_shown(msg)}: {exc}")
            return
        except Exception as exc:  # noqa: BLE001 -- the node must outlive any single message
            self._reject(topic, f"value {_shown(msg)}: internal error {exc.__class__.__name__}: {exc}")
            return
        self.counters.accepted += 1
        self._save()
        self._publish(outcome.belief_changed, outcome.recommendation_due)

    def _reject(self, topic: str, reason: str) -> None:
        name = self._resolved[topic]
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
        if self.store.enabled and not self.store.save(self.tracker):
            now = time.monotonic()
            if now - self._save_failures_logged >= max(self._warn_throttle_s, 1e-9):
                self._save_failures_logged = now
                self.get_logger().error(f"checkpoint: {self.store.last_error}")

    def _publish(self, belief_changed: bool, recommendation_due: bool) -> None:
        if recommendation_due:
            rec = self.tracker.recommend()
            self._pub_eu.publish(out.expected_utility_msg(rec))
            self._pub_action.publish(out.recommended_action_msg(rec))
        if belief_changed:
            self._pub_belief.publish(out.belief_msg(self.tracker.belief))
            self._pub_summary.publish(out.summary_msg(self.tracker.summary()))

    # -- service ----------------------------------------------------------------------------
    def _on_reset(self, request: Any, response: Any) -> Any:
        self.tracker.apply(Reset())
        self.store.quarantined_to = None
        self._save()
        self._publish(belief_changed=True, recommendation_due=True)
        response.success = True
        response.message = (f"belief reset to the prior of {self._model_path} "
                            f"(fingerprint {self.tracker.compiled.fingerprint[:12]})")
        self.get_logger().info(response.message)
        return response

    # -- parameters -------------------------------------------------------------------------
    def _on_set_parameters(self, params: list) -> SetParametersResult:
        """Validate the whole batch first; apply only if every change is acceptable."""
        changes = {p.name: p.value for p in params if p.name in SPEC_BY_NAME}
        for name, value in changes.items():
            if SPEC_BY_NAME[name].read_only:
                return SetParametersResult(successful=False, reason=f"{name} is read-only (set it at start-up)")
            problem = check_value(name, value)
            if problem:
                return SetParametersResult(successful=False, reason=problem)
        new_model, new_path = None, None
        if "model_file" in changes:  # (re)load even for the same path: the file may have been re-fitted
            try:
                loaded = load_compiled(changes["model_file"])
            except ModelFileError as exc:
                return SetParametersResult(successful=False, reason=f"model_file not changed: {exc}")
            new_path = str(Path(changes["model_file"]).expanduser())
            if loaded.fingerprint != self.tracker.compiled.fingerprint:
                new_model = loaded  # same numbers (fingerprint) keep the belief; new numbers reset it
        new_store = None
        if "state_file" in changes and (changes["state_file"] or None) != (str(self.store.path) if self.store.path
                                                                            else None):
            target = changes["state_file"]
            if target and Path(target).exists():
                return SetParametersResult(
                    successful=False, reason=f"state_file not changed: {target} exists (restart the node with "
                                             "it to restore from it, or choose a new path)")
            new_store = BeliefStore(target or None)
            if not new_store.save(self.tracker):
                return SetParametersResult(successful=False, reason=f"state_file not changed: {new_store.last_error}")

        objective = changes.get("objective", self.tracker.objective)
        yield_cost = changes.get("yield_cost", self.tracker.yield_cost)
        decision_changed = objective != self.tracker.objective or yield_cost != self.tracker.yield_cost
        if new_store is not None:
            self.store = new_store
        if new_path is not None:
            self._model_path = new_path
        if new_model is not None:
            self.tracker = BeliefTracker(new_model, objective, yield_cost, self.tracker.report_likelihood)
            self._save()
            self.get_logger().info(f"model_file: now {self._model_path} (fingerprint "
                                   f"{new_model.fingerprint[:12]}); belief reset to its prior")
        elif decision_changed:
            self.tracker.set_decision(objective, yield_cost)
        if "report_sd_bins" in changes:
            self.tracker.set_report_likelihood(ReportLikelihood(changes["report_sd_bins"]))
        if "warn_throttle_s" in changes:
            self._warn_throttle_s = changes["warn_throttle_s"]
        if "diagnostics_period_s" in changes:
            self._diag_timer.timer_period_ns = int(changes["diagnostics_period_s"] * 1e9)
            self._diag_timer.reset()
        if new_model is not None or decision_changed:
            self._publish(belief_changed=new_model is not None, recommendation_due=True)
        return SetParametersResult(successful=True)

    # -- diagnostics ------------------------------------------------------------------------
    def status_values(self) -> dict[str, Any]:
        c, tr = self.counters, self.tracker
        return {
            "inputs_accepted": c.accepted,
            "interaction_events": tr.events_processed,
            "inputs_rejected": c.rejected,
            "inputs_rejected_since_last_report": c.rejected_since_report,
            "last_rejection": c.last_rejection or "none",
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
        level, message = health(self.counters, self.store.last_error, self.store.quarantined_to is not None)
        values = self.status_values()
        self.counters.rejected_since_report = 0
        self._pub_diag.publish(diagnostic_array_msg(
            self.get_clock().now().to_msg(), diagnostic_status_name(self.get_fully_qualified_name()),
            self.get_fully_qualified_name(), level, message, values))


def diagnostic_status_name(fully_qualified_name: str) -> str:
    """``scooter1/wbt_decision_support: belief and decision``: with the namespace, so that
    aggregators keying on the name (diagnostic_aggregator, rqt_robot_monitor) keep two
    scooters apart; in the root namespace it is ``wbt_decision_support: belief and decision``."""
    return f"{fully_qualified_name.lstrip('/')}: belief and decision"


def _shown(msg: Any) -> str:
    """The message's value for a rejection reason, bounded (a 1 MB string is not logged in full)."""
    return shown_value(getattr(msg, "data", msg))
