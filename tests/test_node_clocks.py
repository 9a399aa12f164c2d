"""Clocks that disagree with the node's, over real rclpy with sim time (issue 28 items 7-8).

The node's ROS clock jumping back: the test
publishes ``/clock`` (as a looping bag or a restarted simulator would), a ``wbt-node`` process
takes std_msgs inputs stamped with that clock.  A jump back of 5 s (more than
``reorder_window_s``) is logged once with its size, named by the next /diagnostics message,
and resets the timeline as ``~/reset`` does: the inputs stamped on the new clock are accepted,
never rejected as "before events committed early".  A jump back within the window is logged
and resets nothing (docs/node.md "Time jumps").

A producer whose clock runs 0.6 s ahead (beyond ``max_future_s`` 0.5 s): every event is
rejected, and /diagnostics is WARN with a message that says so -- never "tracking"."""

from __future__ import annotations

import re
import time

import pytest

pytest.importorskip("rclpy", reason="ROS 2 rclpy (optional group 'ros') is not installed")

from rosgraph_msgs.msg import Clock  # noqa: E402

from msg_adapters import typed  # noqa: E402
from ros_fixtures import (  # noqa: E402,F401
    WAIT_S,
    model_files,
    node_test_params,
    probe_factory,
    process_factory,
    ros,
    unique_namespace,
    wait_until,
)
from wbt_ros import contract  # noqa: E402
from wbt_ros.engine import RobotAction  # noqa: E402
from wbt_ros.timeline import StampedEvent  # noqa: E402

S = 1_000_000_000
T0_NS = 1_800_000_000 * S  # a plausible wall time on the sim clock
TOPIC = "interaction/robot_action"


class SimClock:
    """``/clock`` from the probe's node; ``run_to`` steps it on 50 ms at a time, an input each
    ``input_every`` steps."""

    def __init__(self, probe):
        self.probe = probe
        self.pub = probe.node.create_publisher(Clock, "/clock", 10)
        self.now_ns, self.sent = T0_NS, 0

    def publish(self, now_ns: int) -> None:
        self.now_ns = now_ns
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(now_ns, S)
        self.pub.publish(msg)

    def run_to(self, end_ns: int, input_every: int = 5) -> None:
        step = 0
        while self.now_ns < end_ns:
            self.publish(min(self.now_ns + S // 20, end_ns))
            time.sleep(0.01)  # the node takes /clock before the input stamped with it
            if step % input_every == 0:
                self.probe.send(TOPIC, ("yield", "unyield")[self.sent % 2])
                self.sent += 1
            step += 1
            time.sleep(0.01)


def _values(probe, predicate):
    status = probe.wait_diagnostics(predicate)
    assert status, probe.diagnostics[-1:]
    return status


def test_a_jump_back_resets_the_timeline_once_and_names_the_jump(model_files, process_factory, probe_factory):
    ns = unique_namespace("jump")
    probe = probe_factory(ns)
    clock = SimClock(probe)
    node = process_factory(ns, **node_test_params(model_files, use_sim_time=True, reorder_window_s=0.25))
    node.wait_ready()
    assert probe.connected()

    def on_sim_time() -> bool:
        clock.publish(T0_NS)
        time.sleep(0.05)
        return any(d["values"].get("clock") == "sim time (/clock)" for d in probe.diagnostics)

    assert wait_until(on_sim_time), probe.diagnostics[-1:]
    clock.run_to(T0_NS + 10 * S)
    before = _values(probe, lambda d: int(d["values"]["inputs_accepted"]) >= clock.sent)
    assert int(before["values"]["inputs_rejected"]) == 0, before

    clock.publish(T0_NS + 5 * S)  # the bag loops: 5 s back
    jumped = _values(probe, lambda d: "clock jumped back" in d["message"])
    assert jumped["level"] == "WARN" and "5.000 s" in jumped["message"], jumped
    sent_before = clock.sent
    clock.run_to(T0_NS + 8 * S)
    after = _values(probe, lambda d: int(d["values"]["inputs_accepted"]) >= clock.sent)
    assert clock.sent > sent_before
    assert int(after["values"]["inputs_rejected"]) == 0, after  # the inputs on the new clock fit

    clock.publish(T0_NS + 8 * S - S // 10)  # 0.1 s back: within the 0.25 s window
    clock.run_to(T0_NS + 9 * S)
    final = _values(probe, lambda d: int(d["values"]["inputs_accepted"]) >= clock.sent)
    assert int(final["values"]["inputs_rejected"]) == 0, final
    assert node.stop() == 0
    log = node.log()
    resets = [line for line in log.splitlines() if "clock jumped back" in line and "more than" in line]
    assert len(resets) == 1 and "5.000 s" in resets[0], log[-3000:]
    # 0.050 or 0.100 s: the node's /clock subscription keeps the last sample only, so on a loaded
    # machine the 8.0 s one can be overwritten before the node takes it
    assert re.search(r"clock jumped back 0\.(050|100) s, within reorder_window_s", log), log[-3000:]
    assert "committed early" not in log, log[-3000:]


def test_a_producer_clock_ahead_makes_diagnostics_say_what_is_wrong(model_files, process_factory, probe_factory):
    pytest.importorskip("wbt_msgs.msg", reason="wbt_msgs is not built (python3 bootstrap.py setup)")
    ns = unique_namespace("ahead")
    probe = probe_factory(ns)
    clock = SimClock(probe)
    pub = probe.node.create_publisher(
        typed.interaction_event_msg(StampedEvent(T0_NS, RobotAction(1))).__class__,
        contract.EVENTS,
        contract.qos_profile(contract.stream_qos(1000)),
    )
    node = process_factory(ns, **node_test_params(model_files, use_sim_time=True, max_future_s=0.5))
    node.wait_ready()
    assert wait_until(lambda: pub.get_subscription_count() > 0)
    warned = []

    def ahead_and_warned() -> bool:
        clock.publish(T0_NS)  # a standing clock: every event leads it by 0.6 s however late it is taken
        time.sleep(0.01)
        pub.publish(typed.interaction_event_msg(StampedEvent(T0_NS + 6 * S // 10, RobotAction(1))))
        time.sleep(0.04)
        warned.extend(d for d in probe.diagnostics if int(d["values"].get("inputs_too_new", 0)) > 0)
        return len(warned) >= 3

    assert wait_until(ahead_and_warned), probe.diagnostics[-1:]
    for status in warned:  # every status while the events are rejected says why
        assert status["level"] == "WARN", status
        assert "rejected" in status["message"] and "max_future_s" in status["message"], status
        assert int(status["values"]["inputs_accepted"]) == 0, status
    assert node.stop() == 0
