"""``wbt_decision_support`` as a managed (lifecycle) node, the way Nav2's servers are.

Same belief, topics, parameters, service and checkpoints as :class:`.decision_node.DecisionNode`:
it owns the same parts (:class:`~.diagnostics.DiagnosticsOutput` from construction, a
:class:`~.tracking.Tracking` from ``configure`` to ``cleanup``, made with its lifecycle
publisher factory); what differs is *when* they exist:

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

from ..contract import NODE_NAME
from .diagnostics import DiagnosticsOutput
from .parameter_changes import apply_parameter_changes, fail_on_error, refuse_on_error
from .parameters import SPEC_BY_NAME, check_value
from .startup import READY_PREFIX, StartupError, current_values, declare_parameters, load_start_model
from .tracking import Tracking

#: Logged at start-up: the node waits for a lifecycle manager (or ``wbt node lifecycle``).
WAITING_PREFIX = "unconfigured:"
#: Diagnostics levels (as msg_adapters.diagnostics takes them).
_OK, _ERROR = "OK", "ERROR"


class DecisionLifecycleNode(LifecycleNode):
    """The decision node under lifecycle management (see the module docstring for the states)."""

    def __init__(self, **node_kwargs: Any):
        super().__init__(NODE_NAME, **node_kwargs)
        try:
            values = declare_parameters(self)  # type errors and bad values: start-up errors
        except StartupError:
            self.destroy_node()
            raise
        #: The configured parts; None while unconfigured.
        self.tracking: Tracking | None = None
        self._configure_error: str | None = None
        self.diagnostics = DiagnosticsOutput(self, values["diagnostics_period_s"], self.publish_diagnostics)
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
            values = current_values(self)
            model_path, compiled = load_start_model(values["model_file"])
            tracking = Tracking(
                self,
                values,
                model_path,
                compiled,
                self.create_lifecycle_publisher,
                self._on_reset,
                lambda: self.state_label,
            )
        except StartupError as exc:
            return self._configure_failed(str(exc))
        except Exception as exc:  # noqa: BLE001 -- a transition reports failure, never raises
            return self._configure_failed(f"internal error {exc.__class__.__name__}: {exc}")
        tracking.inputs.set_active(False)  # inactive until 'activate'
        self.tracking = tracking
        self._configure_error = None
        self.get_logger().info(
            f"configured: model {model_path} (fingerprint "
            f"{compiled.fingerprint[:12]}) in {(time.monotonic() - started) * 1e3:.0f} ms; "
            "inactive until 'activate'"
        )
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        started = time.monotonic()
        result = super().on_activate(state)  # enables the lifecycle publishers
        if result != TransitionCallbackReturn.SUCCESS or self.tracking is None:
            return result
        self.tracking.inputs.set_active(True)
        self.tracking.publish(belief_changed=True, recommendation_due=True)
        self.get_logger().info(self.tracking.ready_line(started))
        return TransitionCallbackReturn.SUCCESS

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        if self.tracking is not None:
            self.tracking.inputs.set_active(False)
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
        self.diagnostics.destroy()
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

    def _release(self) -> None:
        """Destroy what configure created (idempotent); the diagnostics stay until shutdown."""
        tracking, self.tracking = self.tracking, None
        if tracking is not None:
            tracking.release(self.destroy_lifecycle_publisher)

    def destroy_node(self) -> None:
        tracking: Tracking | None = getattr(self, "tracking", None)  # None: unconfigured (or never built)
        if tracking is not None:
            tracking.close()
        super().destroy_node()

    # -- callbacks --------------------------------------------------------------------------
    @fail_on_error
    def _on_reset(self, request: Any, response: Any) -> Any:
        if self.tracking is None or not self.tracking.inputs.active:
            response.success = False
            response.message = f"not reset: the node is {self.state_label} (activate it first)"
            return response
        return self.tracking.reset(response)

    @refuse_on_error
    def _on_set_parameters(self, params: list[Any]) -> SetParametersResult:
        if self.tracking is not None:
            return apply_parameter_changes(self.tracking, self.diagnostics, params)
        for p in params:  # unconfigured: check each value now, load the model at configure
            if p.name in SPEC_BY_NAME:
                problem = check_value(p.name, p.value)
                if problem:
                    return SetParametersResult(successful=False, reason=problem)
        for p in params:
            if p.name == "diagnostics_period_s":
                self.diagnostics.set_period(p.value)
        return SetParametersResult(successful=True)

    # -- diagnostics ------------------------------------------------------------------------
    def status_values(self) -> dict[str, Any]:
        values: dict[str, Any] = {"lifecycle_state": self.state_label}
        if self.tracking is not None:
            values.update(self.tracking.status_values())
            values["inputs_dropped_inactive"] = self.tracking.inputs.dropped_inactive
        else:
            values["model_file"] = str(self.get_parameter("model_file").value)
            values["last_configure_error"] = self._configure_error or "none"
        return values

    def publish_diagnostics(self) -> None:
        state = self.state_label
        if self.tracking is not None:
            level, message = self.tracking.health()
            if not self.tracking.inputs.active:
                message = f"{state}: inputs dropped, nothing published; {message}"
        elif self._configure_error:
            level, message = _ERROR, f"{state}: configure failed: {self._configure_error}"
        else:
            level, message = _OK, f"{state}: waiting for configure"
        values = self.status_values()
        if self.tracking is not None:
            self.tracking.reported()
        self.diagnostics.send(level, message, values)


__all__ = ["DecisionLifecycleNode", "READY_PREFIX", "WAITING_PREFIX"]
