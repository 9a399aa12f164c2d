"""``wbt_decision_support``: the thin ROS 2 wrapper around the engine's BeliefTracker.

Like robot_localization's ``ros_filter``: topics, parameters, checkpoints and diagnostics in
here; every number comes from the engine (``BeliefTracker``), every message from
``msg_adapters``.  The node owns its parts as objects, the way rclpy nodes hold publishers and
timers: :class:`~.diagnostics.DiagnosticsOutput` (``/diagnostics``) and :class:`~.tracking.Tracking`
(the belief's timeline, store and riders in :class:`~.node_state.NodeState`; the input path
:class:`~.input_path.InputPath`; the outputs :class:`~.output_path.OutputPath`; ``~/reset``);
parameters are declared by :mod:`.startup` and changed by :mod:`.parameter_changes`.  The
managed variant (:mod:`.lifecycle_node`) owns the same parts, made at other times.

The input path is: adapter -> the wake-up's queue -> ``timeline.insert_batch`` (time order,
engine) -> journal (group commit) -> publish, once per wake-up (input_path.py).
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
from typing import Any

from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node

from ..contract import NODE_NAME
from .diagnostics import DiagnosticsOutput
from .parameter_changes import apply_parameter_changes, fail_on_error, refuse_on_error
from .startup import READY_PREFIX, StartupError, declare_parameters, load_start_model
from .tracking import Tracking

__all__ = ["READY_PREFIX", "DecisionNode", "StartupError"]


class DecisionNode(Node):
    """Subscribes to the interaction inputs; publishes belief, summary and recommendations."""

    def __init__(self, **node_kwargs: Any):
        super().__init__(NODE_NAME, **node_kwargs)
        started = time.monotonic()
        try:
            values = declare_parameters(self)
            model_path, compiled = load_start_model(values["model_file"])
            self.tracking = Tracking(self, values, model_path, compiled, self.create_publisher, self._on_reset)
        except StartupError:
            self.destroy_node()  # nothing half-built stays on the graph
            raise
        self.diagnostics = DiagnosticsOutput(self, values["diagnostics_period_s"], self.publish_diagnostics)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.tracking.publish(belief_changed=True, recommendation_due=True)
        self.get_logger().info(self.tracking.ready_line(started))

    def publish_diagnostics(self) -> None:
        level, message = self.tracking.health()
        values = self.tracking.status_values()
        self.tracking.reported()
        self.diagnostics.send(level, message, values)

    @fail_on_error
    def _on_reset(self, request: Any, response: Any) -> Any:
        return self.tracking.reset(response)

    @refuse_on_error
    def _on_set_parameters(self, params: list[Any]) -> SetParametersResult:
        """Run-time parameter changes: :func:`.parameter_changes.apply_parameter_changes`."""
        return apply_parameter_changes(self.tracking, self.diagnostics, params)

    def destroy_node(self) -> None:
        """Commit what the journal has queued (its outputs are published) before the publishers go."""
        tracking: Tracking | None = getattr(self, "tracking", None)  # None: start-up failed before it
        if tracking is not None:
            tracking.close()
        super().destroy_node()
