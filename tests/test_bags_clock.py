"""The playback clock of ``wbt replay --live --clock`` (as ``ros2 bag play --clock``): its ticks
never run past the next message nor back, its rate bounds and usage errors, and a node on wall
time refused in one line.  Without /clock, a node on wall time rejects every recorded typed event
as older than its reorder window -- which is why ``--live`` without ``--clock`` re-stamps.  A
typed bag replayed with ``--clock`` to a ``use_sim_time`` node ending at offline replay's belief
is tests/test_bags_live.py (way ``replay_clock``).
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

pytest.importorskip("rclpy", reason="ROS 2 rclpy (optional group 'ros') is not installed")
pytest.importorskip("mcap_ros2", reason="the MCAP libraries (optional group 'bags') are not installed")
pytest.importorskip("wbt_msgs.msg", reason="wbt_msgs is not built here (python3 bootstrap.py setup builds it)")

from wbt_ros.bags.live import InputPublisher, NodeBarrier
from wbt_ros.bags.node_outputs import OutputWatcher
from wbt_ros.bags.node_process import NodeProcess
from wbt_ros.bags.playback_clock import check_clock_hz
from wbt_ros.bags.replay import input_messages, read_input_bag
from wbt_ros.bags.ros_session import RosSession
from wbt_ros.paths import BAG_DIR, DEFAULT_MODEL, REPO_ROOT

WBT = [sys.executable, "-m", "wbt_ros.cli"]


def test_without_clock_a_wall_time_node_rejects_every_recorded_typed_event_as_too_old(tmp_path):
    """What ``ros2 bag play`` (no --clock) does to a node without use_sim_time: the recorded
    stamps are from 2025, the node's clock says now, so every event is older than the window."""
    ns = "clock_none"
    bag = read_input_bag(BAG_DIR / "typed_late_intention")
    inputs, _ = input_messages(bag)
    proc = NodeProcess(DEFAULT_MODEL, namespace=ns, extra_params={"diagnostics_period_s": "0.2"})
    session = None
    try:
        proc.wait_ready(60)
        session = RosSession("wbt_test_clock_none", ns)
        watcher = OutputWatcher(session, ns)
        barrier = NodeBarrier(session, ns)
        publisher = InputPublisher(session, inputs, ns)
        assert watcher.wait_connected(30) and barrier.ready(30)
        publisher.wait_for_subscribers(30)
        for item in inputs:
            publisher.publish(item)  # the recorded bytes, stamps untouched
        assert publisher.wait_all_acked() and barrier.sync(30)
        assert watcher.outputs.belief == [] and watcher.outputs.expected_utility == []  # belief unchanged
        status = subprocess.run(
            [*WBT, "node", "status", "--namespace", ns, "--json", "--timeout", "30"],
            capture_output=True,
            text=True,
            cwd=tmp_path,
            timeout=60,
        )
        values = json.loads(status.stdout)["values"]
        assert int(values["inputs_too_old"]) == len(inputs) == 9, values
        assert int(values["inputs_accepted"]) == 0, values
        assert "older than the reorder window" in proc.log_text()
    finally:
        if session is not None:
            session.close()
        proc.cleanup()


def test_clock_refuses_a_node_without_use_sim_time_in_one_line():
    """No /clock subscriber means the node is on wall time: refused, naming the fix."""
    ns = "clock_wall"
    proc = NodeProcess(DEFAULT_MODEL, namespace=ns)
    try:
        proc.wait_ready(60)
        replay = subprocess.run(
            # --wait 10, not 3: the replay first waits for the node's subscriptions, which discovery
            # can take more than 3 s to show (a fresh-clone CI run failed there, not at /clock)
            [*WBT, "replay", str(BAG_DIR / "typed_trips"), "--live", "--clock", "--namespace", ns, "--wait", "10"],
            capture_output=True,
            text=True,
            cwd=REPO_ROOT,
            timeout=120,
        )
        assert replay.returncode == 2
        lines = replay.stderr.strip().splitlines()
        assert "no subscriber on /clock" in lines[-1] and "use_sim_time:=true" in lines[-1], replay.stderr
    finally:
        proc.cleanup()


@pytest.mark.parametrize("hz", [0.5, 1001.0, float("nan"), float("inf")])
def test_clock_rate_out_of_bounds_is_refused(hz):
    with pytest.raises(ValueError, match="--clock must be between 1 and 1000 Hz"):
        check_clock_hz(hz)


def test_the_cli_default_clock_rate_is_the_players():
    """``--clock`` alone means 40 Hz, as ``ros2 bag play --clock``; the CLI keeps its own copy
    (it must not import rclpy for ``wbt --help``)."""
    from wbt_ros.bags import playback_clock
    from wbt_ros.cli import replay_cmd

    assert replay_cmd.DEFAULT_CLOCK_HZ == playback_clock.DEFAULT_CLOCK_HZ == 40.0


def test_clock_without_live_and_plot_with_live_are_usage_errors():
    for args in (["--clock"], ["--live", "--plot", "x.png"], ["--live", "--clock", "0.1"]):
        proc = subprocess.run(
            [*WBT, "replay", str(BAG_DIR / "demo"), *args, "--wait", "1"],
            capture_output=True,
            text=True,
            cwd=REPO_ROOT,
            timeout=60,
        )
        assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1, (args, proc.stderr)


def test_the_playback_clock_never_runs_past_the_next_message_nor_back():
    """Real /clock messages: ticks at the playback time, capped at the next message's log
    time; an earlier time than the last published one is published as the last one."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from msg_adapters.ros_types import interface_class
    from wbt_ros.bags.playback_clock import CLOCK_TOPIC, CLOCK_TYPE, PlaybackClock

    start = 1_735_689_600_000_000_000
    limit = start + 200_000_000  # the next message: 0.2 s of bag time later
    publisher_side, listener = RosSession("wbt_test_clock_pub"), RosSession("wbt_test_clock_sub")
    try:
        seen = []
        listener.node.create_subscription(
            interface_class(CLOCK_TYPE),
            CLOCK_TOPIC,
            lambda m: seen.append(m.clock.sec * 1_000_000_000 + m.clock.nanosec),
            QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT),
        )
        clock = PlaybackClock(publisher_side.node, start, rate=10.0, hz=200.0)
        assert clock.wait_for_subscriber(publisher_side, 30)
        clock.restart()
        for _ in range(200):  # ~0.4 s of wall time = 4 s of bag time at rate 10, capped at 0.2 s
            clock.tick(limit)
            publisher_side.spin_once(clock.seconds_to_tick())
            listener.spin_once(0)
        clock.publish(start)  # earlier than the last: the clock does not run back
        assert listener.spin_until(lambda: seen and seen[-1] == limit and len(seen) >= 10, 10), seen[-5:]
        assert seen == sorted(seen) and max(seen) == limit and min(seen) >= start
        assert clock.last_ns == limit
    finally:
        publisher_side.close()
        listener.close()
