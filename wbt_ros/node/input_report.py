"""What the node says about its inputs: rejection lines and counts, forgotten road users, trip
changes and decision timeouts.

A component of the input path (:class:`~.input_path.InputPath` owns one).  Everything here is
bounded: every line logged from input goes through ``engine.text_bounds.bounded``; rejections,
evictions and trip changes are throttled to one line per ``warn_throttle_s`` per kind (the
next line says how many were not logged).
"""

from __future__ import annotations

import time
from collections.abc import Callable

from rclpy.impl.rcutils_logger import RcutilsLogger

from msg_adapters import typed

from .. import contract
from ..engine.text_bounds import bounded
from ..timeline import InsertResult, StampedEvent, Timeline
from .diagnostics import InputCounters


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


class InputReport:
    """The input path's log lines and rejection counts (see the module docstring)."""

    def __init__(self, logger: RcutilsLogger, counters: InputCounters, warn_throttle_s: float, trip_id: str):
        self.logger = logger
        self.counters = counters
        #: ``warn_throttle_s``: set again by a run-time parameter change.
        self.warn_throttle_s = warn_throttle_s
        self.throttle = LogThrottle(lambda: self.warn_throttle_s)
        #: Input topic -> its resolved name (namespace, remappings), as the lines name it.
        self.resolved: dict[str, str] = {}
        #: The trip the last "trip ... started" line named (the timeline's at start-up).
        self.logged_trip = trip_id

    def reject(self, topic: str, reason: str) -> None:
        name = self.resolved.get(topic, topic)
        reason = bounded(reason)
        self.counters.reject(name, reason)
        held = self.throttle.admit(f"reject:{topic}")
        if held is None:
            return
        more = f" ({held} more rejected on this topic since the last warning)" if held else ""
        self.logger.warning(f"{name}: rejected {reason}; belief unchanged{more}")

    def outcome(self, result: InsertResult, timeline: Timeline) -> None:
        """Report what one timeline call committed: rejections at commit, road users
        forgotten, a new trip, decision timeouts."""
        for se, reason in result.rejected:
            topic = se.source.partition("\0")[0]
            topic = topic if topic in self.resolved else contract.EVENTS
            self.reject(topic, f"{shown_of(se)}: {reason}")
        # counted when they arrived (in this process); events restored from a checkpoint were not
        self.counters.accepted -= len(result.rejected) - result.rejected_restored
        if result.evictions:
            self._log_evictions(result, timeline.max_agents)
        if result.trip_id != self.logged_trip:
            held = self.throttle.admit("trip")
            if held is not None:
                more = f" ({held} more trip changes since the last such line)" if held else ""
                self.logger.info(bounded(f"trip {result.trip_id!r} started (trip {self.logged_trip!r} ended){more}"))
            self.logged_trip = result.trip_id
        if result.timeouts:
            self.counters.timeouts_since_report += result.timeouts
            self.logger.warning(bounded(f"decision timeout: {timeline.fold.last_timeout}"))

    def _log_evictions(self, result: InsertResult, max_agents: int) -> None:
        held = self.throttle.admit("evictions", result.evictions)
        if held is None:
            return
        agent, stamp = result.evicted[-1]
        others = held + result.evictions - 1
        more = f"; {others} more forgotten since the last such line" if others else ""
        self.logger.info(
            bounded(
                f"other road user {agent!r} forgotten (max_other_agents = {max_agents}; "
                f"least recently seen) at stamp {stamp / 1e9:.3f} s{more}"
            )
        )


def shown_of(se: StampedEvent) -> str:
    """An input's readable form for a rejection line: what its ``source`` holds after the NUL
    (a std_msgs input: ``value ...``; typed inputs journalled before this form), else, for a
    typed input (``source`` = its topic), ``typed.describe`` of its message rebuilt from the
    engine value, else (an event restored without a source) the event itself."""
    topic, sep, shown = se.source.partition("\0")
    if sep and shown:
        return shown
    if topic == contract.EVENTS:
        return typed.describe_stamped(se)
    return str(se.event)
