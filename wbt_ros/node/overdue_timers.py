"""Timers run from the input path when a flood holds them back (issue 28 item 6).

Why: rclpy's EventsExecutor has one FIFO for everything (subscription events, the timers
manager's "timer ready", tasks): under a flood faster than the node's callbacks, every timer
event waits behind all subscription events queued before it, and that backlog only grows.
Measured (docs/performance.md, "Overload"): 20,000 msg/s for 10 s, and the node's
``/diagnostics`` and advance timers did not run again for tens of seconds, so the counts that
account for every message were never published.  So the input path, once per input callback,
runs each of its node's timers (``Node.timers``: the diagnostics and advance timers) that is
overdue by more than :data:`LATE_FRACTION` of its period (at least :data:`MIN_LATE_S`)
itself, and marks it called (rcl's ``call_timer``, as the executor does), so its next period
starts then; the event already queued for it still runs it once more when the executor
reaches it, which both callbacks tolerate (one more diagnostics message; an advance with
nothing new to commit).  It looks at most once per :data:`CHECK_PERIOD_NS` of the steady
clock (a look is three calls into rcl per timer; a timer that late can wait 50 ms more).
A timer that fires on time is never run here (nothing changes
without a flood); the SingleThreadedExecutor, whose wait set takes ready timers with the
subscriptions, seldom lets one be that late.
"""

from __future__ import annotations

import time

from rclpy.node import Node

#: A timer is run from the input path once it is this fraction of its period late.
LATE_FRACTION = 0.5
#: ...and at least this late (s), so that a short timer is not run twice for scheduling noise.
MIN_LATE_S = 0.2
#: The timers are looked at, at most, once per this long (ns of the steady clock).
CHECK_PERIOD_NS = 50_000_000


class OverdueTimers:
    """The node's timers, run by the input path when the executor holds them back (module docstring)."""

    def __init__(self, host: Node) -> None:
        self.host = host
        #: How many times a timer was run here (a flood held it back).
        self.runs = 0
        self._next_look_ns = 0  # time.monotonic_ns() before which run() does not look

    def run(self) -> None:
        """Run every timer of the node overdue by more than its bound (ns from rcl), unless
        the timers were looked at less than CHECK_PERIOD_NS ago."""
        now = time.monotonic_ns()
        if now < self._next_look_ns:
            return
        self._next_look_ns = now + CHECK_PERIOD_NS
        for timer in list(self.host.timers):
            if timer.is_canceled():
                continue
            until = timer.time_until_next_call()
            if until is None or -until <= max(LATE_FRACTION * timer.timer_period_ns, MIN_LATE_S * 1e9):
                continue
            with timer.handle:
                timer.handle.call_timer()
            self.runs += 1
            timer.callback()
