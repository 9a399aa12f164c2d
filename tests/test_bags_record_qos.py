"""`wbt record` writes the QoS each topic's publishers offer (as rosbag2 does), not a profile of
its own: recorded from a real node's outputs and a real rclpy publisher's inputs, each channel's
``offered_qos_profiles`` has one profile per publisher, with that publisher's durability and
reliability; ``rosbags`` reads the same profiles from metadata.yaml."""

from __future__ import annotations

import select
import signal
import subprocess
import sys
import time

import pytest
import yaml

pytest.importorskip("rclpy", reason="ROS 2 rclpy (optional group 'ros') is not installed")
pytest.importorskip("mcap_ros2", reason="the MCAP libraries (optional group 'bags') are not installed")
pytest.importorskip("rosbags", reason="rosbags (optional group 'bags') is not installed")

from bag_readers import assert_rosbags_reads_like_us
from node_ready import wait_until
from wbt_ros import contract
from wbt_ros.bags.live import InputPublisher, publish_timed
from wbt_ros.bags.mcap_io import read_bag
from wbt_ros.bags.node_process import NodeProcess
from wbt_ros.bags.replay import input_messages
from wbt_ros.paths import BAG_DIR, DEFAULT_MODEL, REPO_ROOT
from wbt_ros.ros_session import RosSession

NS = "qos_rec"


def _line_with(proc: subprocess.Popen, text: str, timeout: float) -> str | None:
    """The first line of ``proc``'s stdout holding ``text`` within ``timeout`` seconds, else None."""
    deadline = time.monotonic() + timeout
    while (left := deadline - time.monotonic()) > 0:
        ready, _, _ = select.select([proc.stdout], [], [], left)
        if not ready:
            return None
        line = proc.stdout.readline()
        if not line:
            return None
        if text in line:
            return line
    return None


def _profiles(bag, topic: str) -> list[dict]:
    return yaml.safe_load(bag.topics[topic].metadata["offered_qos_profiles"]) or []


def test_record_writes_the_qos_the_nodes_and_the_input_publishers_offer(tmp_path):
    out = tmp_path / "offered"
    # The recorder first, then the node: a participant that starts announces itself to those
    # already running, so the node and the recorder discover each other as the node and this
    # test's publisher do.  (Started after the node, a loaded recorder could miss the node's
    # outputs for the whole run: its graph then shows no publisher and records an empty list.)
    recorder = subprocess.Popen(
        [sys.executable, "-m", "wbt_ros.cli", "record", "--out", str(out), "--namespace", NS, "--outputs"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        cwd=REPO_ROOT,
    )
    try:
        assert "recording" in recorder.stdout.readline()
        node = NodeProcess(DEFAULT_MODEL, namespace=NS)
        try:
            node.wait_ready(60)
            seen = _line_with(recorder, "the node's outputs are seen", 30)  # the recorder's graph has the node
            assert seen, "the recorder never saw the node's outputs"
            inputs, _ = input_messages(read_bag(BAG_DIR / "demo"))
            session = RosSession("wbt_test_qos_publisher")
            try:
                publisher = InputPublisher(session, inputs, namespace=NS)
                publisher.wait_for_subscribers(30, min_subscribers=2)  # the node and the recorder
                outputs = [f"/{NS}/{relative}" for relative in (contract.RECOMMENDED_ACTION, contract.SUMMARY)]

                def outputs_matched() -> bool:  # the graph shows the node's publisher and the recorder's subscription
                    return all(session.node.count_publishers(t) and session.node.count_subscribers(t) for t in outputs)

                assert wait_until(outputs_matched, 30), "the recorder never saw the node's outputs"
                publish_timed(
                    session, publisher, inputs, rate=20, on_published=lambda n, i: publisher.wait_all_acked(10)
                )
            finally:
                session.close()
            recorder.send_signal(signal.SIGINT)
            assert recorder.wait(60) == 0, recorder.stdout.read()
        finally:
            node.cleanup()
    finally:
        if recorder.poll() is None:
            recorder.kill()
            recorder.wait()
    bag = read_bag(out)
    for relative in (contract.RECOMMENDED_ACTION, contract.SUMMARY):
        (offered,) = _profiles(bag, f"/{NS}/{relative}")  # one publisher: the node
        assert offered["reliability"] == "reliable"
        assert offered["durability"] == ("transient_local" if contract.is_latched(relative) else "volatile")
        assert offered["depth"] != 100  # not the recorder's own subscription depth
    for relative in (contract.CONTRIBUTOR, contract.ROBOT_ACTION):
        (offered,) = _profiles(bag, f"/{NS}/{relative}")  # one publisher: the test's
        assert (offered["reliability"], offered["durability"]) == ("reliable", "volatile")
    assert _profiles(bag, "/diagnostics")  # the node's (and any other node's in this domain)
    assert_rosbags_reads_like_us(out)
