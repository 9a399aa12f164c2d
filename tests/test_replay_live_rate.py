"""`wbt replay --live --rate R` (no `--clock`) through a real node process: typed events are
re-stamped onto the replay's clock, so none is lost at R > 1; when the node does reject a
replayed message, the replay says how many and why and exits 1 (issue 31).

Before issue 31 the stamps were shifted by a constant while the messages went out R times
faster: `typed_multi_agent` lost 6 of 10 events at rate 2 and 8 at rate 4 ("too new", beyond
max_future_s), and the replay exited 0.
"""

from __future__ import annotations

import subprocess
import sys

import pytest

pytest.importorskip("rclpy", reason="ROS 2 rclpy (optional group 'ros') is not installed")
pytest.importorskip("mcap_ros2", reason="the MCAP libraries (optional group 'bags') are not installed")

from wbt_ros.bags.live import ReplayClock, reset_node
from wbt_ros.bags.node_process import NodeProcess
from wbt_ros.node.remote import RemoteNode
from wbt_ros.paths import BAG_DIR, DEFAULT_MODEL, REPO_ROOT
from wbt_ros.ros_session import RosSession

WBT = [sys.executable, "-m", "wbt_ros.cli"]


@pytest.fixture(scope="module")
def node():
    proc = NodeProcess(DEFAULT_MODEL)
    try:
        proc.wait_ready(60)
        yield proc
    finally:
        proc.cleanup()


@pytest.fixture(scope="module")
def session(node):
    s = RosSession("wbt_test_replay_live_rate")
    try:
        yield s
    finally:
        s.close()


def _replay(session, bag: str, *args: str) -> subprocess.CompletedProcess:
    reset_node(session, None, 30)  # protocol rejections depend on what the node has seen
    return subprocess.run(
        [*WBT, "replay", str(BAG_DIR / bag), "--live", "--wait", "30", *args],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=REPO_ROOT,
    )


def test_replay_clock_scales_a_stamps_distance_from_its_publication_by_the_rate():
    clock = ReplayClock(log_start_ns=1_000_000_000_000, rate=4.0, wall_start_ns=5_000_000_000_000)
    assert clock.restamp(1_000_000_000_000) == 5_000_000_000_000
    assert clock.restamp(1_004_000_000_000) == 5_001_000_000_000  # 4 s recorded -> 1 s replayed
    assert clock.restamp(999_900_000_000) == 4_999_975_000_000  # 0.1 s early -> 25 ms early


def _counts(session) -> tuple[int, int]:
    """(inputs accepted, inputs rejected) from the node's own /diagnostics."""
    values = RemoteNode(session, "/wbt_decision_support", timeout_s=30).status()["values"]
    return int(values["inputs_accepted"]), int(values["inputs_rejected"])


@pytest.mark.parametrize("rate", ["2", "4"])
def test_typed_bag_at_rate_above_one_loses_no_event(session, rate):
    before = _counts(session)
    proc = _replay(session, "typed_multi_agent", "--rate", rate)
    assert proc.returncode == 0, proc.stderr
    assert "published 10 message(s)" in proc.stderr
    assert "rejected" not in proc.stderr
    accepted, rejected = _counts(session)
    assert rejected == before[1], proc.stderr  # the node itself says: none rejected
    assert accepted >= before[0] + 10


def test_rejected_replayed_messages_are_counted_with_reasons_and_exit_1(session):
    proc = _replay(session, "rejected_inputs", "--rate", "4")
    assert proc.returncode == 1, proc.stderr
    assert "wbt replay: error: the node rejected 8 of 14 replayed message(s):" in proc.stderr, proc.stderr
    reasons = [line for line in proc.stderr.splitlines() if line.startswith("  ")]
    assert reasons and all(": rejected " in line for line in reasons[:-1]), proc.stderr
    assert "Traceback" not in proc.stderr
