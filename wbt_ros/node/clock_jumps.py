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

from typing import TYPE_CHECKING, Any

from rclpy.clock import ClockChange, JumpHandle, JumpThreshold, TimeJump
from rclpy.duration import Duration

from msg_adapters.ros_types import TRIGGER_TYPE, interface_class

if TYPE_CHECKING:
    from .tracking import Tracking

#: Smallest jump back the callback is called for (ns): 1 ms.
MIN_JUMP_NS = 1_000_000


class ClockJumps:
    """The jump callback on ``tracking``'s host clock (see the module docstring)."""

    def __init__(self, tracking: Tracking):
        self.tracking = tracking
        self.jumps_back = 0  # jumps back that reset the timeline, since start-up/configure
        #: The last reset's line until the next /diagnostics message ("" = none since).
        self.since_report = ""
        self.handle: JumpHandle | None = tracking.host.get_clock().create_jump_callback(
            JumpThreshold(min_forward=None, min_backward=Duration(nanoseconds=-MIN_JUMP_NS), on_clock_change=True),
            post_callback=self._on_jump,
        )

    def _on_jump(self, jump: TimeJump) -> None:
        try:  # an exception here would stop rclpy calling the callbacks registered after this one
            self.handle_jump(jump.delta.nanoseconds, jump.clock_change)
        except Exception as exc:
            self.tracking.logger.error(f"clock jump: internal error {exc.__class__.__name__}: {exc}")

    def handle_jump(self, delta_ns: int, change: Any = ClockChange.ROS_TIME_NO_CHANGE) -> None:
        """Apply the rule to a jump of ``delta_ns`` (negative: back)."""
        if delta_ns >= 0:
            return
        tracking = self.tracking
        timeline = tracking.state.timeline
        window_ns = timeline.rules.window_ns
        what = f"clock jumped back {-delta_ns / 1e9:.3f} s"
        if change in (ClockChange.ROS_TIME_ACTIVATED, ClockChange.ROS_TIME_DEACTIVATED):
            what += " (sim time switched " + ("on)" if change == ClockChange.ROS_TIME_ACTIVATED else "off)")
        if -delta_ns <= window_ns:
            if tracking.inputs.report.throttle.admit("clock jump") is not None:
                tracking.logger.warning(
                    f"{what}, within reorder_window_s ({window_ns / 1e9:g} s): inputs still fit; nothing reset"
                )
            return
        self.jumps_back += 1
        self.since_report = f"{what}: trip ended, belief reset to the prior"
        tracking.logger.warning(
            f"{what}, more than reorder_window_s ({window_ns / 1e9:g} s): a new run of the clock; "
            "the trip ends and the belief is reset to the prior, as ~/reset does"
        )
        trigger: Any = interface_class(TRIGGER_TYPE)
        tracking.reset(trigger.Response())
        tracking.state.timeline.horizon_ns = None  # the horizon is the old clock's: inputs on the new one fit

    def release(self) -> None:
        if self.handle is not None:
            self.handle.unregister()
            self.handle = None
