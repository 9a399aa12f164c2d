"""Waiting for a node without sleeping on a guess: a predicate with a deadline.

ROS-free (no rclpy import), so the package tests that start an installed ``wbt-node``
(tests/test_colcon_package.py, tests/test_installed_wheel.py) wait the same way as the
real-rclpy fixtures (tests/ros_fixtures.py re-exports :func:`wait_until`) and the node
launcher (tests/node_launch.py).  A deadline is an upper bound for a loaded machine, never
the expected time: every wait returns as soon as its event is seen.
"""

from __future__ import annotations

import subprocess
import time
from collections.abc import Callable

#: How long an output or a diagnostics status may take to arrive (s).
WAIT_S = 10.0
#: How long a node process may take to print its ready line on a loaded CI machine (s): the
#: imports (rclpy, numpy) and the model load.
START_S = 60.0
#: What ``wbt-node`` logs once its model is loaded and its topics exist (wbt_ros/node/__init__.py).
READY_LINE = "ready:"


def wait_until(predicate, timeout: float = WAIT_S, interval: float = 0.005):
    """Poll ``predicate`` until true or ``timeout`` seconds pass; return its last value."""
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value or time.monotonic() > deadline:
            return value
        time.sleep(interval)


def wait_ready(read_log: Callable[[], str], proc: subprocess.Popen, timeout: float = START_S) -> str:
    """Wait until the node's log has its ready line; the log then.  A process that exits first
    fails the test at once, with its exit status and log (not after the whole deadline)."""
    wait_until(lambda: READY_LINE in read_log() or proc.poll() is not None, timeout)
    text = read_log()
    if READY_LINE not in text:
        state = f"exited with {proc.returncode}" if proc.poll() is not None else f"not ready after {timeout:.0f} s"
        raise AssertionError(f"node {state}:\n{text[-4000:]}")
    return text
