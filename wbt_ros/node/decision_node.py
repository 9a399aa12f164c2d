"""``wbt_decision_support``: the thin ROS 2 wrapper around the engine's BeliefTracker.

Like robot_localization's ``ros_filter``: topics, parameters, checkpoints and diagnostics in
here; every number comes from the engine (``BeliefTracker``), every message from
``msg_adapters``.  The input path is: adapter -> the wake-up's queue -> ``timeline.insert_batch``
(time order, engine) -> journal (group commit) -> publish, once per wake-up (input_path.py).
Inputs: the typed, stamped ``interaction/events``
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
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.node import Node

from msg_adapters import outputs as out
from msg_adapters import typed
from msg_adapters.inputs import INPUT_TOPICS
from msg_adapters.ros_types import DIAGNOSTIC_ARRAY_TYPE, TRIGGER_TYPE, interface_class

from .. import contract
from ..contract import BELIEF, DIAGNOSTICS, EXPECTED_UTILITY, NODE_NAME, RECOMMENDED_ACTION, RESET_SERVICE, SUMMARY
from ..durable.timeline_log import RESET_RECORD
from ..engine.checkpoint import one_line
from ..engine.decision import check_objective
from ..engine.kernels import CompiledModel
from ..engine.report_likelihood import ReportLikelihood
from ..engine.timeline import Timeline
from ..engine.tracker import BeliefTracker
from ..model.model_file import ModelFileError
from . import parameter_overrides, rider_path
from .belief_store import BeliefStore, StateFileLocked, node_log
from .diagnostics import InputCounters
from .input_path import InputPath, LogThrottle
from .output_path import OutputPath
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


def steady_clock() -> Clock:
    """The clock of the node's own timers (diagnostics, advance): they keep running with
    ``use_sim_time`` and no ``/clock`` (a ROS-time timer would never fire)."""
    return Clock(clock_type=ClockType.STEADY_TIME)


class DecisionNode(InputPath, OutputPath, Node):
    """Subscribes to the interaction inputs; publishes belief, summary and recommendations.

    The input path is :class:`~.input_path.InputPath`, the outputs and diagnostics
    :class:`~.output_path.OutputPath`; start-up, ``~/reset`` and parameters are here."""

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
        self._diag_timer = self.create_timer(
            values["diagnostics_period_s"], self.publish_diagnostics, clock=steady_clock()
        )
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
            tracker,
            values["reorder_window_s"],
            values["decision_timeout_s"],
            values["max_other_agents"],
            values["max_future_s"],
        )
        self.timeline.restore_now_ns = self._now_ns()  # a checkpoint's stamps are bounded by this clock
        try:
            rider_path.start(self, values, self.timeline)  # riders' trip models, before the restore needs them
        except rider_path.RiderStartupError as exc:
            raise StartupError(str(exc)) from None
        self.store = BeliefStore(values["state_file"] or None, log=node_log(self))
        try:
            restore_line = self.store.restore(self.timeline)
        except StateFileLocked as exc:  # another node owns it: refused, one line naming its pid
            raise StartupError(f"parameter state_file: {exc}") from None
        (self.get_logger().warning if self.store.needs_attention else self.get_logger().info)(restore_line)
        rider_path.restored(self, self.timeline)
        # Counts of this process; entries restored from the checkpoint and rejected later were
        # counted by the process that wrote it (the timeline flags them: see input_path._handle).
        self.counters = InputCounters()
        self._pending = []  # (StampedEvent, now_ns, topic) waiting for the wake-up task
        self._wake_armed = False
        self._idle_advance_ns = None
        self._warn_throttle_s = values["warn_throttle_s"]
        self._throttle = LogThrottle(lambda: self._warn_throttle_s)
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
        self._drain_events = True  # input_path._drain: measured with both executors
        self._resolved = {topic: sub.topic_name for topic, sub in self._subscriptions_by_topic.items()}
        self._logged_timeouts = self.timeline.fold.timeouts
        self._logged_trip = self.timeline.trip_id
        self._timeouts_since_report = 0
        # Commits held inputs, applies scheduled ones and fires decision timeouts while no input
        # arrives; on the steady clock (it reads the ROS clock itself, see input_path).
        self._advance_timer = self.create_timer(ADVANCE_PERIOD_S, self._on_advance, clock=steady_clock())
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

    # -- service ----------------------------------------------------------------------------
    @fail_on_error
    def _on_reset(self, request: Any, response: Any) -> Any:
        rider_path.before_reset(self)  # the trip ends: its events are final
        self.timeline.reset()
        self.store.quarantined_to = self.store.restore_warning = None
        self.store.needs_snapshot = True
        records = [*rider_path.journal_records(self), RESET_RECORD] if self.store.enabled else []
        self._publish_after(records, belief_changed=True, recommendation_due=True)
        response.success = True
        response.message = (
            f"belief reset to the prior of {self._model_path} (fingerprint {self.tracker.compiled.fingerprint[:12]})"
        )
        self.get_logger().info(response.message)
        return response

    def destroy_node(self) -> None:
        """Commit what the journal has queued (its outputs are published) before the publishers go."""
        store = getattr(self, "store", None)
        if store is not None:
            store.close()
        rider_path.close(self)  # queued trip ends are written (at most 2 s)
        super().destroy_node()

    # -- parameters -------------------------------------------------------------------------
    @refuse_on_error
    def _on_set_parameters(self, params: list) -> SetParametersResult:
        """Run-time parameter changes: :func:`.parameter_changes.apply_parameter_changes`."""
        return apply_parameter_changes(self, params)
