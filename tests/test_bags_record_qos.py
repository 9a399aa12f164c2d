"""`wbt record` writes the QoS each topic's publishers offer (as rosbag2 does), not a profile of
its own: recorded from a real node's outputs and a real rclpy publisher's inputs, each channel's
``offered_qos_profiles`` has one profile per publisher, with that publisher's durability and
reliability; ``rosbags`` reads the same profiles from metadata.yaml."""

from __future__ import annotations

import signal
import subprocess
import sys

import pytest
import yaml

pytest.importorskip("rclpy", reason="ROS 2 rclpy (optional group 'ros') is not installed")
pytest.importorskip("mcap_ros2", reason="the MCAP libraries (optional group 'bags') are not installed")
pytest.importorskip("rosbags", reason="rosbags (optional group 'bags') is not installed")

from bag_readers import assert_rosbags_reads_like_us
from wbt_ros import contract
from wbt_ros.bags.live import InputPublisher, publish_timed
from wbt_ros.bags.mcap_io import read_bag
from wbt_ros.bags.node_process import NodeProcess
from wbt_ros.bags.replay import input_messages
from wbt_ros.paths import BAG_DIR, DEFAULT_MODEL, REPO_ROOT
from wbt_ros.ros_session import RosSession

NS = "qos_rec"


def _profiles(bag, topic: str) -> list[dict]:
    return yaml.safe_load(bag.topics[topic].metadata["offered_qos_profiles"]) or []


def test_record_writes_the_qos_the_nodes_and_the_input_publishers_offer(tmp_path):
    out = tmp_path / "offered"
    node = NodeProcess(DEFAULT_MODEL, namespace=NS)
    try:
        node.wait_ready(60)
        recorder = subprocess.Popen(
            [sys.executable, "-m", "wbt_ros.cli", "record", "--out", str(out), "--namespace", NS, "--outputs"],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            cwd=REPO_ROOT,
        )
        try:
            assert "recording" in recorder.stdout.readline()
            inputs, _ = input_messages(read_bag(BAG_DIR / "demo"))
            session = RosSession("wbt_test_qos_publisher")
            try:
                publisher = InputPublisher(session, inputs, namespace=NS)
                publisher.wait_for_subscribers(30, min_subscribers=2)  # the node and the recorder
                publish_timed(
                    session, publisher, inputs, rate=20, on_published=lambda n, i: publisher.wait_all_acked(10)
                )
            finally:
                session.close()
            recorder.send_signal(signal.SIGINT)
            assert recorder.wait(60) == 0, recorder.stdout.read()
        finally:
            if recorder.poll() is None:
                recorder.kill()
                recorder.wait()
    finally:
        node.cleanup()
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
