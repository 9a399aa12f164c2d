"""The node's ROS clock as its parts read it: whether there is a time to order stamps against.

With ``use_sim_time`` and no ``/clock`` received yet, ``now`` is 0: every input is rejected
with :data:`NO_CLOCK` (``input_path``), no time passes, and ``/diagnostics`` says why.
"""

from __future__ import annotations

from rclpy.clock import Clock

#: Reason given for every input while ``use_sim_time`` is true and no /clock has arrived.
NO_CLOCK = "no /clock received (use_sim_time is true): the node has no time to order stamps against"


def clock_problem(clock: Clock, now_ns: int) -> str | None:
    """NO_CLOCK while the node runs on sim time and no /clock has been received, else None."""
    if now_ns == 0 and getattr(clock, "ros_time_is_active", False):
        return NO_CLOCK
    return None


def clock_label(clock: Clock) -> str:
    """The /diagnostics value ``clock``."""
    if not getattr(clock, "ros_time_is_active", False):
        return "system time"
    if clock_problem(clock, clock.now().nanoseconds):
        return "sim time: no /clock received"
    return "sim time (/clock)"
