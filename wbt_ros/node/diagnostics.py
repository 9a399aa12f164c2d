"""The node's health as one /diagnostics status: level rules, counters and the publisher.

:class:`DiagnosticsOutput` is the part both node classes own from construction (the
lifecycle node reports while unconfigured too): the ``/diagnostics`` publisher and its
timer.  The values come from ``tracking.Tracking.status_values``; every value is bounded by
``msg_adapters.diagnostics`` (one shared helper).

Levels:

* ERROR: the last journal commit or snapshot failed, or the commit queue was full (the
  belief would not survive a restart).
* WARN:  checkpoints are paused (the state file's directory could not be written at start-up),
  or the journal beside the snapshot was another store's or missing at start-up (until ``~/reset``).
* WARN:  the rider store cannot be opened (trips run on the population model) or a trip-end
  write is being retried.
* WARN:  ``use_sim_time`` is true and no ``/clock`` has been received (every input is rejected).
* WARN:  the ROS clock jumped back by more than ``reorder_window_s`` since the previous
  diagnostics message (the timeline was reset: ``clock_jumps.py``).
* WARN:  inputs were rejected, or a decision was closed by ``decision_timeout_s``, since the
  previous diagnostics message, or a bad checkpoint was quarantined at start-up (until the
  next ``~/reset``).
* OK:    otherwise.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.timer import Timer

from msg_adapters.diagnostics import diagnostic_array_msg
from msg_adapters.ros_types import DIAGNOSTIC_ARRAY_TYPE, interface_class

from ..contract import DIAGNOSTICS, DIAGNOSTICS_DEPTH
from .startup import steady_clock


@dataclass
class InputCounters:
    """Counts of this process since start-up (the lifecycle node: since ``configure``), not of
    the checkpoint's life; the ``*_since_report`` ones are cleared by each diagnostics message.

    ``accepted`` counts inputs this process accepted, less those of them rejected later (held,
    then not fitting): never negative, since events restored from a checkpoint that are
    rejected later count as rejections only."""

    accepted: int = 0
    rejected: int = 0
    rejected_since_report: int = 0
    duplicates: int = 0
    last_rejection: str = ""
    rejected_by_topic: dict[str, int] = field(default_factory=dict)
    batches: int = 0  # executor wake-ups that inserted inputs (one timeline.insert_batch each)
    largest_batch: int = 0
    timeouts_since_report: int = 0  # decisions closed by decision_timeout_s since the last report

    def reject(self, topic: str, reason: str) -> None:
        self.rejected += 1
        self.rejected_since_report += 1
        self.rejected_by_topic[topic] = self.rejected_by_topic.get(topic, 0) + 1
        self.last_rejection = f"{topic}: {reason}"


def health(
    counters: InputCounters,
    checkpoint_error: str | None,
    quarantined: bool,
    timeouts_since_report: int = 0,
    last_timeout: str = "",
    clock_problem: str | None = None,
    clock_jump: str = "",
    checkpoint_warning: str | None = None,
    rider_problem: str | None = None,
) -> tuple[str, str]:
    """(level, message) for the status: at WARN or worse the message says what is wrong."""
    if checkpoint_error:
        return "ERROR", f"checkpoint: {checkpoint_error}"
    if checkpoint_warning:
        return "WARN", f"checkpoint: {checkpoint_warning}"
    if rider_problem:
        return "WARN", rider_problem
    if clock_problem:
        return "WARN", f"{clock_problem}; every input is rejected until one arrives"
    if clock_jump:
        return "WARN", clock_jump
    if timeouts_since_report:
        return "WARN", f"stale decision: {last_timeout}"
    if counters.rejected_since_report:
        return "WARN", f"{counters.rejected_since_report} input(s) rejected; last: {counters.last_rejection}"
    if quarantined:
        return "WARN", "a bad checkpoint was quarantined at start-up; started from the prior"
    return "OK", "tracking"


class DiagnosticsOutput:
    """The ``/diagnostics`` publisher and the timer that calls ``report`` every
    ``diagnostics_period_s`` (steady clock: it runs with ``use_sim_time`` and no ``/clock``)."""

    def __init__(self, host: Node, period_s: float, report: Callable[[], None]):
        self.host = host
        self.publisher: Publisher | None = host.create_publisher(
            interface_class(DIAGNOSTIC_ARRAY_TYPE), DIAGNOSTICS, DIAGNOSTICS_DEPTH
        )
        self.timer: Timer | None = host.create_timer(period_s, report, clock=steady_clock())

    def set_period(self, period_s: float) -> None:
        if self.timer is not None:
            self.timer.timer_period_ns = int(period_s * 1e9)
            self.timer.reset()

    def send(self, level: str, message: str, values: dict[str, Any]) -> None:
        """One DiagnosticArray on /diagnostics (nothing once :meth:`destroy` ran)."""
        if self.publisher is None:
            return
        name = self.host.get_fully_qualified_name()
        self.publisher.publish(
            diagnostic_array_msg(
                self.host.get_clock().now().to_msg(), diagnostic_status_name(name), name, level, message, values
            )
        )

    def destroy(self) -> None:
        """The lifecycle's ``shutdown``: /diagnostics goes too."""
        if self.timer is not None:
            self.host.destroy_timer(self.timer)
            self.timer = None
        if self.publisher is not None:
            self.host.destroy_publisher(self.publisher)
            self.publisher = None


def diagnostic_status_name(fully_qualified_name: str) -> str:
    """``scooter1/wbt_decision_support: belief and decision``: with the namespace, so that
    aggregators keying on the name (diagnostic_aggregator, rqt_robot_monitor) keep two
    scooters apart; in the root namespace it is ``wbt_decision_support: belief and decision``."""
    return f"{fully_qualified_name.lstrip('/')}: belief and decision"
