"""The input path's wake-up timer: one-shot, ``batch_period_s`` after the first input of a wake-up.

rclpy timers are periodic; this one is cancelled when it fires and reset when the next wake-up
is armed, on the steady clock (it runs with ``use_sim_time`` and no ``/clock``).  Both executors
run a due timer after the callbacks already due, so a period of 0 inserts right after the
messages ready now.  A flood of message events queued before the timer's own holds it back
(the EventsExecutor runs events in order): :meth:`WakeTimer.late` says when an input callback
should run the wake-up itself.  Times in ns of ``time.monotonic_ns``.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from rclpy.node import Node

from .startup import steady_clock

#: How long past its arming the timer counts as held back, at least (ns): with a period of 0 the
#: timer is due at once, and only a flood holds it back for this long.
MIN_LATE_WAKE_NS = 1_000_000


class WakeTimer:
    """A one-shot timer of ``period_s`` calling ``wake`` (see the module docstring)."""

    def __init__(self, host: Node, period_s: float, wake: Callable[[], None]):
        self.host = host
        self._wake = wake
        self._late_ns = max(round(period_s * 1e9), MIN_LATE_WAKE_NS)
        self._timer = host.create_timer(period_s, self._fired, clock=steady_clock())
        self._timer.cancel()
        #: When the timer was armed (None = not armed, or fired).
        self.armed_ns: int | None = None

    def arm(self) -> None:
        """Fire ``period_s`` from now."""
        self.armed_ns = time.monotonic_ns()
        self._timer.reset()

    def disarm(self) -> None:
        """The wake-up ran (by the timer or an input callback): nothing armed now."""
        self.armed_ns = None

    def late(self) -> bool:
        """Armed, and held back past its period (or MIN_LATE_WAKE_NS)."""
        armed = self.armed_ns
        return armed is not None and time.monotonic_ns() - armed >= self._late_ns

    def _fired(self) -> None:
        self._timer.cancel()
        self._wake()

    def destroy(self) -> None:
        self.host.destroy_timer(self._timer)
