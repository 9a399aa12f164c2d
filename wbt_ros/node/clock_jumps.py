"""What the node does when its ROS clock jumps back (a looping bag's ``/clock``, a restarted
simulator, ``use_sim_time`` switched on at run time): the rule of docs/node.md "Time jumps".

The timeline orders stamps against the clock: its horizon (``max(now - reorder_window_s)``
over time) never moves back, so after a jump back every input stamped on the new clock is
older than the horizon, and would be rejected with a reason about the history rather than
the clock.  The rule, by the jump's size ``d`` (registered with rclpy's
``Clock.create_jump_callback``; the callback runs in the /clock subscription's callback, in the
node's mutually exclusive group, so it never races an input):

* ``d`` > ``reorder_window_s``: one WARN line naming the jump (``clock jumped back 5.000 s
  ...``), then what ``~/reset`` does -- the trip ends, the belief goes back to the prior, the
  journal gets a reset record -- and the horizon is cleared, so that inputs stamped on the new
  clock are taken.  The next /diagnostics message is WARN and names the jump.
* ``d`` <= ``reorder_window_s``: one WARN line (throttled by ``warn_throttle_s``), nothing
  reset: inputs stamped on the new clock still fit the window.

Jumps back of less than :data:`MIN_JUMP_NS` are not reported by rclpy (two /clock publishers a
few microseconds apart).  A jump forward needs nothing: held inputs are committed.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from rclpy.clock import ClockChange, JumpHandle, JumpThreshold, TimeJump
from rclpy.duration import Duration

#: Smallest jump back the callback is called for (ns): 1 ms.
MIN_JUMP_NS = 1_000_000


class ClockJumps:
    """The jump callback on ``clock`` (see the module docstring).  What it needs of its owner is
    given as narrow callables (the owner, ``tracking.Tracking``, is never imported here):
    ``window_ns()`` the reorder window now, ``admit(key)`` the owner's log throttle,
    ``start_over()`` what a jump back beyond the window does (``~/reset`` and a cleared horizon)."""

    def __init__(
        self,
        clock: Any,
        logger: Any,
        window_ns: Callable[[], int],
        admit: Callable[[str], int | None],
        start_over: Callable[[], None],
    ):
        self.logger, self.window_ns, self.admit, self.start_over = logger, window_ns, admit, start_over
        self.jumps_back = 0  # jumps back that reset the timeline, since start-up/configure
        #: The last reset's line until the next /diagnostics message ("" = none since).
        self.since_report = ""
        self.handle: JumpHandle | None = clock.create_jump_callback(
            JumpThreshold(min_forward=None, min_backward=Duration(nanoseconds=-MIN_JUMP_NS), on_clock_change=True),
            post_callback=self._on_jump,
        )

    def _on_jump(self, jump: TimeJump) -> None:
        try:  # an exception here would stop rclpy calling the callbacks registered after this one
            self.handle_jump(jump.delta.nanoseconds, jump.clock_change)
        except Exception as exc:
            self.logger.error(f"clock jump: internal error {exc.__class__.__name__}: {exc}")

    def handle_jump(self, delta_ns: int, change: Any = ClockChange.ROS_TIME_NO_CHANGE) -> None:
        """Apply the rule to a jump of ``delta_ns`` (negative: back)."""
        if delta_ns >= 0:
            return
        window_ns = self.window_ns()
        what = f"clock jumped back {-delta_ns / 1e9:.3f} s"
        if change in (ClockChange.ROS_TIME_ACTIVATED, ClockChange.ROS_TIME_DEACTIVATED):
            what += " (sim time switched " + ("on)" if change == ClockChange.ROS_TIME_ACTIVATED else "off)")
        if -delta_ns <= window_ns:
            if self.admit("clock jump") is not None:
                self.logger.warning(
                    f"{what}, within reorder_window_s ({window_ns / 1e9:g} s): inputs still fit; nothing reset"
                )
            return
        self.jumps_back += 1
        self.since_report = f"{what}: trip ended, belief reset to the prior"
        self.logger.warning(
            f"{what}, more than reorder_window_s ({window_ns / 1e9:g} s): a new run of the clock; "
            "the trip ends and the belief is reset to the prior, as ~/reset does"
        )
        self.start_over()

    def release(self) -> None:
        if self.handle is not None:
            self.handle.unregister()
            self.handle = None
