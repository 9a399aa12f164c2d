"""``wbt_decision_support`` as a managed (lifecycle) node, the way Nav2's servers are.

Same belief, topics, parameters, service and checkpoints as :class:`.decision_node.DecisionNode`
(its start-up pieces and callbacks are reused, not copied); what differs is *when* they exist:

==============  ===========================================================================
unconfigured    parameters declared (settable, each value checked); ``/diagnostics`` says
                the state and, after a failed configure, why it failed. Nothing else.
configure       reads the parameters, loads and validates the model, restores the
                checkpoint, creates publishers, subscriptions and ``~/reset``. A bad model
                or parameter -> FAILURE: the node stays unconfigured, the reason is logged
                (ERROR) and shown in ``/diagnostics`` until the next attempt.
inactive        inputs are **dropped, not queued**: the belief stays what it was, nothing
                is checkpointed, each dropped input is counted (``inputs_dropped_inactive``)
                and one INFO line per inactive period says so. (Replaying them later would
                apply stale events outside their decision; a planner must not get a
                recommendation for a situation that is over.) The timeline's clock is
                paused too: inputs held in the reorder window before ``deactivate`` and
                decision timeouts are handled after ``activate``. ``~/reset`` is refused.
                Parameters can be changed (a new model_file is loaded as when active).
activate        outputs enabled; the current recommendation, belief and summary are
                published at once (the latched recommendation is fresh); ``ready: ...``
                is logged, as by the plain node at start-up.
deactivate      outputs disabled (lifecycle publishers), inputs dropped as above.
cleanup         publishers, subscriptions, service and the belief are released (the
                checkpoint file stays on disk): back to unconfigured.
shutdown        everything released, including ``/diagnostics``; ``wbt-lifecycle-node``
                then exits with status 0.
==============  ===========================================================================

A transition callback never raises: errors become FAILURE (configure) or ERROR -> on_error,
which releases everything and returns to unconfigured.
"""

from __future__ import annotations

import time
from typing import Any

from rcl_interfaces.msg import SetParametersResult
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn

from msg_adapters.ros_types import DIAGNOSTIC_ARRAY_TYPE, interface_class

from ..contract import DIAGNOSTICS, DIAGNOSTICS_DEPTH, EVENTS, NODE_NAME
from . import rider_path
from .decision_node import READY_PREFIX, DecisionNode, StartupError, steady_clock
from .parameter_changes import fail_on_error, refuse_on_error
from .parameters import SPEC_BY_NAME, SPECS, check_value

#: Logged at start-up: the node waits for a lifecycle manager (or ``wbt node lifecycle``).
WAITING_PREFIX = "unconfigured:"
#: Diagnostics levels (as msg_adapters.diagnostics takes them).
_OK, _ERROR = "OK", "ERROR"


class DecisionLifecycleNode(LifecycleNode):
    """The decision node under lifecycle management (see the module docstring for the states)."""

    # The plain node's callbacks and start-up pieces, shared as they are.
    _declare_parameters = DecisionNode._declare_parameters
    _load_model = DecisionNode._load_model
    _start_tracking = DecisionNode._start_tracking
    _open_interfaces = DecisionNode._open_interfaces
    _ready_line = DecisionNode._ready_line
    _reject = DecisionNode._reject
    _save = DecisionNode._save
    _publish = DecisionNode._publish
    tracker = DecisionNode.tracker
    _now_ns = DecisionNode._now_ns
    _handle = DecisionNode._handle
    _take_event = DecisionNode._take_event
    _drain = DecisionNode._drain
    _take_burst = DecisionNode._take_burst
    _take_input = DecisionNode._take_input
    _enqueue = DecisionNode._enqueue
    _arm_wake = DecisionNode._arm_wake
    _process_wake = DecisionNode._on_wake
    _insert_items = DecisionNode._insert_items
    _publish_after = DecisionNode._publish_after
    _outputs = DecisionNode._outputs
    _process_event = DecisionNode._on_event
    _process_advance = DecisionNode._on_advance
    _apply_parameters = DecisionNode._on_set_parameters
    _status_when_configured = DecisionNode.status_values
    _process_input = DecisionNode._on_input
    _reset = DecisionNode._on_reset
    _health = DecisionNode._health
    _send_diagnostics = DecisionNode._send_diagnostics
    _log_evictions = DecisionNode._log_evictions
    _clock_label = DecisionNode._clock_label

    def __init__(self, **node_kwargs: Any):
        super().__init__(NODE_NAME, **node_kwargs)
        try:
            values = self._declare_parameters()  # type errors and bad values: start-up errors
        except StartupError:
            self.destroy_node()
            raise
        self.timeline = None
        self.store = None
        self._active = False
        self._configure_error: str | None = None
        self._dropped_inactive = 0
        self._dropped_logged = False
        self._model_path = str(values["model_file"])
        self._pub_diag = self.create_publisher(interface_class(DIAGNOSTIC_ARRAY_TYPE), DIAGNOSTICS, DIAGNOSTICS_DEPTH)
        self._diag_timer = self.create_timer(
            values["diagnostics_period_s"], self.publish_diagnostics, clock=steady_clock()
        )
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.get_logger().info(
            f"{WAITING_PREFIX} waiting for 'configure' on {self.get_fully_qualified_name()}/change_state"
        )

    @property
    def state_label(self) -> str:
        return self._state_machine.current_state[1]

    # -- transitions ------------------------------------------------------------------------
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        started = time.monotonic()
        try:
            values = self._current_values()
            compiled = self._load_model(values["model_file"])
            self._start_tracking(values, compiled)
            self._open_interfaces(values, self.create_lifecycle_publisher)
        except StartupError as exc:
            return self._configure_failed(str(exc))
        except Exception as exc:  # noqa: BLE001 -- a transition reports failure, never raises
            return self._configure_failed(f"internal error {exc.__class__.__name__}: {exc}")
        self._configure_error = None
        self._dropped_inactive = 0
        self.get_logger().info(
            f"configured: model {self._model_path} (fingerprint "
            f"{compiled.fingerprint[:12]}) in {(time.monotonic() - started) * 1e3:.0f} ms; "
            "inactive until 'activate'"
        )
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        started = time.monotonic()
        result = super().on_activate(state)  # enables the lifecycle publishers
        if result != TransitionCallbackReturn.SUCCESS:
            return result
        self._active = True
        self._dropped_logged = False
        self._publish(belief_changed=True, recommendation_due=True)
        self.get_logger().info(self._ready_line(started))
        return TransitionCallbackReturn.SUCCESS

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._active = False
        self._dropped_logged = False
        self.get_logger().info(
            "deactivated: inputs are dropped (counted in /diagnostics) and nothing is published until 'activate'"
        )
        return super().on_deactivate(state)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._release()
        self.get_logger().info("cleaned up: belief and interfaces released; unconfigured")
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._release()
        if self._diag_timer is not None:
            self.destroy_timer(self._diag_timer)
            self._diag_timer = None
        if self._pub_diag is not None:
            self.destroy_publisher(self._pub_diag)
            self._pub_diag = None
        self.get_logger().info("shut down: everything released")
        return TransitionCallbackReturn.SUCCESS

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.get_logger().error(f"error in state {state.label}: releasing everything; unconfigured")
        self._release()
        return TransitionCallbackReturn.SUCCESS

    def _configure_failed(self, reason: str) -> TransitionCallbackReturn:
        self._release()
        self._configure_error = reason
        self.get_logger().error(f"configure failed: {reason}; still unconfigured")
        return TransitionCallbackReturn.FAILURE

    def _current_values(self) -> dict[str, Any]:
        values = {spec.name: self.get_parameter(spec.name).value for spec in SPECS}
        for name, value in values.items():
            problem = check_value(name, value)
            if problem:
                raise StartupError(f"parameter {problem}")
        return values

    def _release(self) -> None:
        """Destroy what configure created (idempotent); the diagnostics stay until shutdown."""
        self._active = False
        if self.store is not None:
            self.store.close()  # what the journal has queued is committed (and published) first
        self._pending = []
        for sub in getattr(self, "_subscriptions_by_topic", {}).values():
            self.destroy_subscription(sub)
        self._subscriptions_by_topic = {}
        for name in ("_pub_action", "_pub_eu", "_pub_belief", "_pub_summary", "_pub_rec", "_pub_state"):
            pub = getattr(self, name, None)
            if pub is not None:
                self.destroy_lifecycle_publisher(pub)
                setattr(self, name, None)
        if getattr(self, "_reset_srv", None) is not None:
            self.destroy_service(self._reset_srv)
            self._reset_srv = None
        if getattr(self, "_advance_timer", None) is not None:
            self.destroy_timer(self._advance_timer)
            self._advance_timer = None
        rider_path.close(self)
        self.timeline = None
        self.store = None

    # -- callbacks --------------------------------------------------------------------------
    def _on_input(self, topic: str, msg: Any) -> None:
        if self._active:
            self._process_input(topic, msg)
            return
        self._drop(topic)

    def _on_event(self, msg: Any) -> None:
        if self._active:
            self._process_event(msg)
            return
        self._drop(EVENTS)

    def _on_advance(self) -> None:
        if self._active:  # paused while inactive (see the module docstring)
            self._process_advance()

    def _on_wake(self) -> None:
        if self._active:
            self._process_wake()
            return
        for _, _, topic in self._pending:  # queued before 'deactivate': dropped like the rest
            self._drop(topic)
        self._pending.clear()
        self._wake_armed = False

    def destroy_node(self) -> None:
        if getattr(self, "store", None) is not None:
            self.store.close()
        super().destroy_node()

    def _drop(self, topic: str) -> None:
        self._dropped_inactive += 1
        if not self._dropped_logged:
            self._dropped_logged = True
            self.get_logger().info(
                f"{self._resolved.get(topic, topic)}: input dropped (node is "
                f"{self.state_label}; inputs are not queued while inactive)"
            )

    @fail_on_error
    def _on_reset(self, request: Any, response: Any) -> Any:
        if not self._active:
            response.success = False
            response.message = f"not reset: the node is {self.state_label} (activate it first)"
            return response
        return self._reset(request, response)

    @refuse_on_error
    def _on_set_parameters(self, params: list) -> SetParametersResult:
        if self.timeline is not None:
            return self._apply_parameters(params)
        for p in params:  # unconfigured: check each value now, load the model at configure
            if p.name in SPEC_BY_NAME:
                problem = check_value(p.name, p.value)
                if problem:
                    return SetParametersResult(successful=False, reason=problem)
        for p in params:
            if p.name == "diagnostics_period_s" and self._diag_timer is not None:
                self._diag_timer.timer_period_ns = int(p.value * 1e9)
                self._diag_timer.reset()
        return SetParametersResult(successful=True)

    # -- diagnostics ------------------------------------------------------------------------
    def status_values(self) -> dict[str, Any]:
        values: dict[str, Any] = {"lifecycle_state": self.state_label}
        if self.timeline is not None:
            values.update(self._status_when_configured())
            values["inputs_dropped_inactive"] = self._dropped_inactive
        else:
            values["model_file"] = str(self.get_parameter("model_file").value)
            values["last_configure_error"] = self._configure_error or "none"
        return values

    def publish_diagnostics(self) -> None:
        if self._pub_diag is None:
            return
        state = self.state_label
        if self.timeline is not None:
            level, message = self._health()
            if not self._active:
                message = f"{state}: inputs dropped, nothing published; {message}"
        elif self._configure_error:
            level, message = _ERROR, f"{state}: configure failed: {self._configure_error}"
        else:
            level, message = _OK, f"{state}: waiting for configure"
        values = self.status_values()
        if self.timeline is not None:
            self.counters.rejected_since_report = 0
            self._timeouts_since_report = 0
        self._send_diagnostics(level, message, values)


__all__ = ["DecisionLifecycleNode", "READY_PREFIX", "WAITING_PREFIX"]
