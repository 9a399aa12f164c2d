"""An input's arrival time on the node's clock, from rclpy's MessageInfo (ROS-free helpers of
``input_path``): the wait since the middleware received it, bounded, subtracted from ``now``
(:func:`arrival_ns`); and one std_msgs topic's inputs kept in arrival order (:func:`after_previous`).
Times in ns."""

from __future__ import annotations

import time
from typing import Any

__all__ = ["MAX_RECEIVE_WAIT_NS", "after_previous", "arrival_ns"]

#: How long an input's wait in the node (DDS receive -> its callback) may move its arrival
#: time back from ``now``, at most (ns); a longer wait counts as this long.
MAX_RECEIVE_WAIT_NS = 1_000_000_000


def arrival_ns(now_ns: int, info: Any, system_ns: int | None = None) -> int:
    """The input's arrival on the node's clock: ``now_ns`` minus its wait since the middleware
    received it (``info``: rclpy's MessageInfo dict, or None when unknown), that wait bounded
    to [0, min(MAX_RECEIVE_WAIT_NS, now_ns)] (the wait is measured on the system clock,
    ``system_ns`` read with ``now_ns`` -- None = read it now -- and counted the same on sim time)."""
    received = info.get("received_timestamp", 0) if info else 0
    if not received:
        return now_ns
    system = time.time_ns() if system_ns is None else system_ns
    return now_ns - min(max(system - received, 0), MAX_RECEIVE_WAIT_NS, now_ns)


def after_previous(stamp_ns: int, previous_ns: int, now_ns: int) -> int:
    """``stamp_ns`` of a topic's input, moved to 1 ns after ``previous_ns`` (the stamp of that
    topic's previous input) when it is not later, never past ``now_ns``: one subscription's
    messages are taken in arrival order, but the wait :func:`arrival_ns` subtracts has
    microseconds of clock-read jitter, and equal stamps would be put in order by content."""
    return stamp_ns if stamp_ns > previous_ns else min(previous_ns + 1, now_ns)
