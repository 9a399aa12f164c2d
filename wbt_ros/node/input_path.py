"""The node's per-input path: message -> adapter -> ``timeline.insert`` -> checkpoint -> publish.

A mixin of :class:`~.decision_node.DecisionNode` (the lifecycle node borrows its methods).
Everything here is bounded: every line logged from input goes through
``engine.text_bounds.bounded``; rejections, evictions and trip changes are throttled to one
line per ``warn_throttle_s`` per kind (the next line says how many were not logged).

Clock: ``now`` is the node's ROS clock (system time, or ``/clock`` with ``use_sim_time``).
With ``use_sim_time`` and no ``/clock`` received yet the node has no time to order or bound
stamps against: every input is rejected with that reason (a std_msgs input would otherwise be
stamped 0, which the typed topic rejects as "header.stamp is zero"), and no time passes.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from msg_adapters import typed
from msg_adapters.inputs import InvalidMessage, event_from_message, shown_value

from .. import contract
from ..engine.text_bounds import bounded
from ..engine.timeline import InsertResult, StampedEvent
from ..engine.tracker import BeliefTracker, EventRejected
from . import rider_path

#: Reason given for every input while ``use_sim_time`` is true and no /clock has arrived.
NO_CLOCK = "no /clock received (use_sim_time is true): the node has no time to order stamps against"


class LogThrottle:
    """At most one line per ``period_s()`` seconds per key; counts what it held back.

    ``period_s`` is read at each call (``warn_throttle_s`` can change at run time); the keys
    are the node's own (a topic, "evictions", "trip"), never input, so the table is bounded."""

    def __init__(self, period_s: Callable[[], float]):
        self.period_s = period_s
        self._last: dict[str, float] = {}
        self._held: dict[str, int] = {}

    def admit(self, key: str, count: int = 1) -> int | None:
        """None: hold this line back (``count`` things counted); else how many were held back
        since the last line."""
        now = time.monotonic()
        last = self._last.get(key)
        if last is not None and now - last < self.period_s():
            self._held[key] = self._held.get(key, 0) + count
            return None
        self._last[key] = now
        return self._held.pop(key, 0)


def clock_problem(node: Any, now_ns: int) -> str | None:
    """NO_CLOCK while the node runs on sim time and no /clock has been received, else None."""
    if now_ns == 0 and getattr(node.get_clock(), "ros_time_is_active", False):
        return NO_CLOCK
    return None


class InputPath:
    """Input callbacks of the decision node (see the module docstring)."""

    timeline: Any
    counters: Any
    store: Any
    _resolved: dict[str, str]
    _throttle: LogThrottle
    _logged_trip: str
    _timeouts_since_report: int
    _save_failures_logged: float
    _warn_throttle_s: float

    @property
    def tracker(self) -> BeliefTracker:
        return self.timeline.tracker

    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds  # type: ignore[attr-defined]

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
        shown = f"value {_shown(msg)}"
        problem = clock_problem(self, now)
        if problem:
            self._reject(topic, f"{shown}: {problem}")
            return
        self._insert(StampedEvent(now, event, producer=topic, source=f"{topic}\0{shown}"), now, topic, shown)

    def _on_event(self, msg: Any) -> None:
        """Typed input: stamped by its producer."""
        now = self._now_ns()
        topic = contract.EVENTS
        shown = typed.describe(msg)
        try:
            se = typed.stamped_event_from_message(msg)
        except InvalidMessage as exc:
            self._reject(topic, f"{shown}: {exc}")
            return
        except Exception as exc:  # noqa: BLE001
            self._reject(topic, f"{shown}: internal error {exc.__class__.__name__}: {exc}")
            return
        problem = clock_problem(self, now)
        if problem:
            self._reject(topic, f"{shown}: {problem}")
            return
        self._insert(
            StampedEvent(se.stamp_ns, se.event, se.trip_id, se.agent_id, se.producer, f"{topic}\0{shown}", se.rider_id),
            now,
            topic,
            shown,
        )

    def _insert(self, se: StampedEvent, now: int, topic: str, shown: str) -> None:
        se = rider_path.with_rider(self, se)  # the rider_id parameter when it names none
        try:
            result = self.timeline.insert(se, now)
        except EventRejected as exc:  # too old, too new (max_future_s), too many scheduled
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
        now = self._now_ns()
        if clock_problem(self, now):
            return  # no time passes before the first /clock
        result = self.timeline.advance(now)
        if (
            result.rejected
            or result.timeouts
            or result.evicted
            or result.outcome.belief_changed
            or result.outcome.recommendation_due
            or self.timeline.trip_id != self._logged_trip
        ):
            self._handle(result)

    def _handle(self, result: InsertResult) -> None:
        """Report what the timeline committed, save, publish."""
        for se, reason in result.rejected:
            topic, _, shown = se.source.partition("\0")
            topic = topic if topic in self._resolved else contract.EVENTS
            self._reject(topic, f"{shown or se.event}: {reason}")
        # counted when they arrived (in this process); events restored from a checkpoint were not
        self.counters.accepted -= len(result.rejected) - result.rejected_restored
        if result.evictions:
            self._log_evictions(result)
        if self.timeline.trip_id != self._logged_trip:
            held = self._throttle.admit("trip")
            if held is not None:
                more = f" ({held} more trip changes since the last such line)" if held else ""
                self.get_logger().info(  # type: ignore[attr-defined]
                    bounded(f"trip {self.timeline.trip_id!r} started (trip {self._logged_trip!r} ended){more}")
                )
            self._logged_trip = self.timeline.trip_id
        if result.timeouts:
            self._timeouts_since_report += result.timeouts
            self.get_logger().warning(bounded(f"decision timeout: {self.timeline.fold.last_timeout}"))  # type: ignore[attr-defined]
        self._save()
        self._publish(result.outcome.belief_changed, result.outcome.recommendation_due)  # type: ignore[attr-defined]

    def _log_evictions(self, result: InsertResult) -> None:
        held = self._throttle.admit("evictions", result.evictions)
        if held is None:
            return
        agent, stamp = result.evicted[-1]
        others = held + result.evictions - 1
        more = f"; {others} more forgotten since the last such line" if others else ""
        self.get_logger().info(  # type: ignore[attr-defined]
            bounded(
                f"other road user {agent!r} forgotten (max_other_agents = {self.timeline.max_agents}; "
                f"least recently seen) at stamp {stamp / 1e9:.3f} s{more}"
            )
        )

    def _reject(self, topic: str, reason: str) -> None:
        name = self._resolved.get(topic, topic)
        reason = bounded(reason)
        self.counters.reject(name, reason)
        held = self._throttle.admit(f"reject:{topic}")
        if held is None:
            return
        more = f" ({held} more rejected on this topic since the last warning)" if held else ""
        self.get_logger().warning(f"{name}: rejected {reason}; belief unchanged{more}")  # type: ignore[attr-defined]

    def _save(self) -> None:
        if self.store.enabled and not self.store.save(self.timeline):
            now = time.monotonic()
            if now - self._save_failures_logged >= max(self._warn_throttle_s, 1e-9):
                self._save_failures_logged = now
                self.get_logger().error(bounded(f"checkpoint: {self.store.last_error}"))  # type: ignore[attr-defined]


def _shown(msg: Any) -> str:
    """The message's value for a rejection reason, bounded (a 1 MB string is not logged in full)."""
    return shown_value(getattr(msg, "data", msg))
