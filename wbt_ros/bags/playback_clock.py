"""The bag's time as ROS time: ``/clock`` for ``wbt replay --live --clock``, as ``ros2 bag play --clock``.

Why: a typed ``interaction/events`` message carries the stamp of when its event happened.  A node
on wall time receiving a bag recorded yesterday sees every stamp as a day old, far beyond its
``reorder_window_s`` (0.25 s by default), and rejects each one as too old.  ROS's answer is
simulated time: the player publishes ``rosgraph_msgs/msg/Clock`` on ``/clock`` with the bag's
time, and nodes started with ``use_sim_time:=true`` take their clock from it, so the recorded
stamps are as fresh as when they were recorded.

What is published (rosbag2's player in Jazzy does the same with ``--clock HZ`` and
``--clock-topics-all``):

* the *playback time* -- the log time of the bag's first input message plus the elapsed wall
  time times ``rate`` -- every ``1 / hz`` seconds, never past the next message's log time;
* the message's log time immediately before each message, so that the node's clock has reached
  it when the message arrives (a std_msgs input is stamped with that clock, as offline replay
  stamps it with its log time).

The publisher's QoS is rclcpp's ``ClockQoS`` (best effort, keep last 1), which rclpy's time
source subscribes with.  Units: nanoseconds of the bag's log-time clock (UNIX epoch).
"""

from __future__ import annotations

import time
from typing import Any

from rclpy.qos import QoSProfile, ReliabilityPolicy

from msg_adapters.ros_types import interface_class

#: The topic ROS time sources listen on (absolute: one clock per ROS domain, not per namespace).
CLOCK_TOPIC = "/clock"
CLOCK_TYPE = "rosgraph_msgs/msg/Clock"
#: ``ros2 bag play --clock`` without a value publishes at 40 Hz.
DEFAULT_CLOCK_HZ = 40.0
#: Bounds on ``--clock HZ``: below 1 Hz a node's timers (decision timeouts, diagnostics) stall
#: between messages; above 1000 Hz the publisher would only load the machine.
MIN_CLOCK_HZ, MAX_CLOCK_HZ = 1.0, 1000.0


def check_clock_hz(hz: float) -> None:
    """ValueError (one line) unless ``MIN_CLOCK_HZ <= hz <= MAX_CLOCK_HZ``."""
    if not MIN_CLOCK_HZ <= hz <= MAX_CLOCK_HZ:  # also refuses NaN
        raise ValueError(f"--clock must be between {MIN_CLOCK_HZ:g} and {MAX_CLOCK_HZ:g} Hz, got {hz:g}")


class PlaybackClock:
    """Maps wall time to the bag's time and publishes it on ``/clock``."""

    def __init__(self, node: Any, start_ns: int, rate: float = 1.0, hz: float = DEFAULT_CLOCK_HZ):
        check_clock_hz(hz)
        self._class = interface_class(CLOCK_TYPE)
        qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)  # rclcpp::ClockQoS
        self.publisher = node.create_publisher(self._class, CLOCK_TOPIC, qos)
        self.start_ns, self.rate, self.period_s = start_ns, rate, 1.0 / hz
        self._wall_start = time.monotonic()
        self._next_tick = self._wall_start
        self.last_ns: int | None = None
        self.published = 0

    def restart(self) -> None:
        """Playback time = ``start_ns`` now (called when the first message is due)."""
        self._wall_start = self._next_tick = time.monotonic()

    def playback_ns(self) -> int:
        return self.start_ns + int((time.monotonic() - self._wall_start) * self.rate * 1e9)

    def publish(self, stamp_ns: int) -> None:
        """Publish ``stamp_ns``, or the last time published if that is later (it never runs back)."""
        if self.last_ns is not None:
            stamp_ns = max(stamp_ns, self.last_ns)
        msg = self._class()
        msg.clock.sec, msg.clock.nanosec = divmod(stamp_ns, 1_000_000_000)
        self.publisher.publish(msg)
        self.last_ns = stamp_ns
        self.published += 1

    def wait_for_subscriber(self, session: Any, timeout_s: float) -> bool:
        """Until some node's time source listens (only nodes with ``use_sim_time`` do)."""
        return bool(session.spin_until(lambda: self.publisher.get_subscription_count() > 0, timeout_s))

    def seconds_to_tick(self) -> float:
        return max(0.0, self._next_tick - time.monotonic())

    def tick(self, limit_ns: int) -> None:
        """If a period has passed: publish the playback time, at most ``limit_ns`` (the next message)."""
        now = time.monotonic()
        if now < self._next_tick:
            return
        self._next_tick = max(self._next_tick + self.period_s, now)
        self.publish(min(self.playback_ns(), limit_ns))
