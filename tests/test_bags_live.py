"""Bags on a live ROS graph: live replay through the real node (subprocess) equals offline
replay bit for bit; `wbt replay --live`; record-then-replay round trip with a real recorder
and a real rclpy publisher; `wbt demo` end to end.

Domains: tests/conftest.py gives the session a random ROS_DOMAIN_ID on localhost; `wbt demo`
runs without one so it picks its own (101..180), away from this module's node.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("rclpy", reason="ROS 2 rclpy (optional group 'ros') is not installed")
pytest.importorskip("mcap_ros2", reason="the MCAP libraries (optional group 'bags') are not installed")
pytest.importorskip("rosbags", reason="rosbags (optional group 'bags') is not installed: it writes and reads the bags")

from bag_readers import assert_rosbags_reads_like_us
from wbt_ros.bags.golden_compare import rows_differ
from wbt_ros.bags.live import InputPublisher, NodeBarrier, publish_lockstep, publish_timed, reset_node
from wbt_ros.bags.mcap_io import read_bag
from wbt_ros.bags.node_outputs import OutputWatcher
from wbt_ros.bags.node_process import NodeProcess
from wbt_ros.bags.recorder import recorded_topics
from wbt_ros.bags.replay import input_messages, message_text, replay_offline
from wbt_ros.bags.replay_table import read_golden
from wbt_ros.model import load_model
from wbt_ros.paths import BAG_DIR, DEFAULT_MODEL, REPO_ROOT
from wbt_ros.ros_session import RosSession

WBT = [sys.executable, "-m", "wbt_ros.cli"]
SUMMARY_KEYS = ("mean_w", "sd_w", "mean_t", "sd_t", "mean_wO", "sd_wO", "p_intention_yield")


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
    s = RosSession("wbt_test_bags_live")
    try:
        watcher = OutputWatcher(s)
        barrier = NodeBarrier(s)
        assert watcher.wait_connected(30) and barrier.ready(30), "could not reach the node"
        assert s.spin_until(lambda: watcher.outputs.recommended_action, 30)  # the latched one, first
        s.watcher, s.barrier = watcher, barrier
        yield s
    finally:
        s.close()


@pytest.fixture(scope="module")
def shipped_model():
    return load_model(DEFAULT_MODEL)


def fresh_outputs(session) -> None:
    """Reset the node to its prior, wait for its republished outputs, then forget them."""
    o = session.watcher.outputs
    counts = (len(o.expected_utility), len(o.summary), len(o.recommended_action))
    reset_node(session, None, 30, session.watcher)
    assert session.watcher.wait_counts(counts[0] + 1, counts[1] + 1, 30, counts[2] + 1)
    for sink in (o.expected_utility, o.summary, o.belief, o.recommended_action):
        sink.clear()


def expected_streams(rows):
    """What the node must publish, in order, from the offline rows (row 0 = prior, excluded)."""
    summaries = [tuple(getattr(r, k) for k in SUMMARY_KEYS) for r in rows[1:] if r.belief_changed]
    utilities = [(r.eu_unyield, r.eu_yield) for r in rows[1:] if r.recommendation_due]
    actions = [r.recommendation for r in rows[1:] if r.recommendation_due]
    beliefs = [(r.p_w, r.p_t, r.p_wO) for r in rows[1:] if r.belief_changed]
    return summaries, utilities, actions, beliefs


def received_streams(outputs):
    summaries = [tuple(s[k] for k in SUMMARY_KEYS) for s in outputs.summary]
    utilities = [(float(e[0]), float(e[1])) for e in outputs.expected_utility]
    actions = [("unyield", "yield")[a] for a in outputs.recommended_action]
    beliefs = [tuple(tuple(float(x) for x in b[v]) for v in ("w", "t", "wO")) for b in outputs.belief]
    return summaries, utilities, actions, beliefs


@pytest.mark.parametrize(
    "name", ["demo", "rejected_inputs", "trip_mixed", "study_rU_sYU_iUY", "fig5_unyield_not_aligned"]
)
def test_live_replay_through_the_node_equals_offline_replay_exactly(name, session, shipped_model):
    bag = read_bag(BAG_DIR / name)
    offline = replay_offline(bag, shipped_model)
    inputs, _ = input_messages(bag)
    publisher = InputPublisher(session, inputs)
    publisher.wait_for_subscribers(30)
    fresh_outputs(session)
    publish_lockstep(session, publisher, session.watcher, session.barrier, inputs, offline.rows, timeout_s=30)
    want = expected_streams(offline.rows)
    assert len(want[0]) > 0 and len(want[1]) > 0
    assert received_streams(session.watcher.outputs) == want  # summary, EU, action, belief: exact float64


def test_wbt_replay_live_drives_the_node_to_the_offline_result(session, shipped_model):
    bag_path = BAG_DIR / "study_rY_sUY_iYU"
    offline = replay_offline(bag_path, shipped_model)
    want = expected_streams(offline.rows)
    fresh_outputs(session)
    proc = subprocess.Popen(
        [*WBT, "replay", str(bag_path), "--live", "--rate", "10", "--wait", "30"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=REPO_ROOT,
    )
    try:
        got_all = session.watcher.wait_counts(len(want[1]), len(want[0]), 60, len(want[2]))
        session.barrier.sync(10)  # nothing further is on its way
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, err
    assert "published 10 message(s)" in err
    assert got_all and received_streams(session.watcher.outputs) == want


def _wait_for_text(path: Path, text: str, proc: subprocess.Popen, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if text in path.read_text(errors="replace"):
            return
        assert proc.poll() is None, f"recorder exited early: {path.read_text()}"
        time.sleep(0.05)
    raise AssertionError(f"no {text!r} in {path.read_text()!r} after {timeout_s} s")


def _start_recorder(tmp_path, *args):
    log = tmp_path / "record.log"
    fh = open(log, "w")
    proc = subprocess.Popen([*WBT, "record", *args], stdout=fh, stderr=subprocess.STDOUT, cwd=REPO_ROOT)
    return proc, log, fh


def _stop(proc, sig=signal.SIGINT, timeout=30):
    if proc.poll() is None:
        proc.send_signal(sig)
        try:
            proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    return proc.returncode


def test_record_then_replay_round_trips_the_same_events(tmp_path, shipped_model):
    """A real `wbt record` in namespace /rec1; a real rclpy publisher sends the demo bag there.
    The bag folder it writes is also read with the independent `rosbags` library."""
    out = tmp_path / "field_run"
    proc, log, fh = _start_recorder(tmp_path, "--out", str(out), "--namespace", "rec1")
    try:
        _wait_for_text(log, f"recording {len(recorded_topics(False))} topic(s)", proc, 60)
        source = read_bag(BAG_DIR / "demo")
        inputs, _ = input_messages(source)
        s = RosSession("wbt_test_publisher")
        try:
            publisher = InputPublisher(s, inputs, namespace="rec1")
            publisher.wait_for_subscribers(30)
            # 20 ms apart within an event, each acknowledged by the recorder before the next: DDS
            # orders per topic only, and on a loaded machine a retransmitted sample of one topic
            # can be received after the next topic's (the recorder stamps receive times).
            publish_timed(s, publisher, inputs, rate=5, on_published=lambda n, item: publisher.wait_all_acked(10))
            assert publisher.wait_all_acked(10)
        finally:
            s.close()
        assert not out.exists()  # only a complete bag appears under the name
        assert _stop(proc) == 0, log.read_text()
    finally:
        _stop(proc, signal.SIGKILL)
        fh.close()
    assert "stopped (SIGINT); wrote 19 message(s)" in log.read_text()
    recorded = read_bag(out)
    assert sorted(recorded.topics) == sorted(f"/rec1/{t}" for t in recorded_topics(False))
    assert {
        "interaction/contributor",
        "interaction/robot_action",
        "interaction/rider_intention",
        "interaction/scooter_action",
        "interaction/rider_report",
    } <= set(recorded_topics(False))
    times = [m.log_time for m in recorded.messages]
    assert times == sorted(times) and times[0] > 1_700_000_000 * 10**9  # receive times, wall clock
    assert sorted(p.name for p in out.iterdir()) == ["field_run_0.mcap", "metadata.yaml"]
    assert_rosbags_reads_like_us(out)
    replayed = replay_offline(recorded, shipped_model)
    golden = read_golden(BAG_DIR / "demo.golden.json")["rows"]
    strip = lambda row: {k: v for k, v in row.items() if k != "time_s"}  # noqa: E731
    # the golden was written on another machine: floats within 1e-12, the rest exact
    assert rows_differ([strip(r.as_dict()) for r in replayed.rows], [strip(r) for r in golden]) == []
    assert replayed.namespace == "/rec1"


def test_recorder_stopped_by_sigterm_or_duration_leaves_a_complete_bag(tmp_path):
    out = tmp_path / "term"
    proc, log, fh = _start_recorder(tmp_path, "--out", str(out), "--outputs")
    try:
        _wait_for_text(log, f"recording {len(recorded_topics(True))} topic(s)", proc, 60)
        assert _stop(proc, signal.SIGTERM) == 0, log.read_text()
    finally:
        _stop(proc, signal.SIGKILL)
        fh.close()
    bag = read_bag(out)  # complete and indexed, even with nothing recorded
    assert len(bag.topics) == len(recorded_topics(True)) and "/diagnostics" in bag.topics
    assert_rosbags_reads_like_us(out)
    # the real distribution, as rosbag2 writes it (rosbags' writer said `rosbags`; issue 31)
    assert "\n  ros_distro: jazzy\n" in (out / "metadata.yaml").read_text()
    from mcap.reader import make_reader

    with open(next(out.glob("*.mcap")), "rb") as fh:
        (record,) = [m for m in make_reader(fh).iter_metadata() if m.name == "rosbag2"]
    assert "ros_distro: jazzy\n" in record.metadata["serialized_metadata"] + "\n"
    timed = subprocess.run(
        [*WBT, "record", "--out", str(tmp_path / "d.mcap"), "--duration", "0.5"],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=REPO_ROOT,
    )
    assert timed.returncode == 0 and "stopped (duration)" in timed.stderr
    assert read_bag(tmp_path / "d.mcap").messages is not None  # a name ending in .mcap: one MCAP file
    assert sorted(p.name for p in tmp_path.iterdir() if p.name != "record.log") == ["d.mcap", "term"]


@pytest.mark.parametrize("name", ["keep.mcap", "keep_folder"])
def test_recorder_refuses_to_overwrite_an_existing_bag(tmp_path, name):
    out = tmp_path / name
    out.write_bytes(b"old")
    proc = subprocess.run(
        [*WBT, "record", "--out", str(out), "--duration", "1"],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=REPO_ROOT,
    )
    assert proc.returncode == 2 and "refusing to overwrite" in proc.stderr and "Traceback" not in proc.stderr
    assert out.read_bytes() == b"old"


def test_wbt_demo_runs_the_node_and_matches_the_offline_replay(node):
    env = {k: v for k, v in os.environ.items() if k != "ROS_DOMAIN_ID"}
    proc = subprocess.run(
        [*WBT, "demo", "--rate", "10"], capture_output=True, text=True, timeout=120, cwd=REPO_ROOT, env=env
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    domain = int(proc.stdout.split("ROS_DOMAIN_ID=")[1].split(",")[0])
    assert 101 <= domain <= 180 and str(domain) != os.environ["ROS_DOMAIN_ID"]
    rows = [line for line in proc.stdout.splitlines() if line[:3].strip().isdigit()]
    assert len(rows) == 20  # prior + 19 messages
    assert "scooter_action: unyield" in proc.stdout and "bit for bit" in proc.stdout
    assert "Traceback" not in proc.stderr


def test_live_replay_with_no_node_listening_fails_in_one_line():
    proc = subprocess.run(
        [*WBT, "replay", str(BAG_DIR / "demo"), "--live", "--namespace", "nobody_here", "--wait", "1"],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=REPO_ROOT,
    )
    assert proc.returncode == 2
    assert proc.stderr.startswith("wbt replay: error: no subscriber on /nobody_here/interaction/")
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr


@pytest.mark.parametrize(
    "args",
    [
        ["record", "--out", "{tmp}/x.mcap", "--duration", "1"],
        ["replay", str(BAG_DIR / "demo"), "--live", "--wait", "1"],
    ],
)
def test_ros_start_failures_are_one_line_and_leave_no_file(tmp_path, args):
    env = dict(os.environ, ROS_DOMAIN_ID="not-a-number")
    proc = subprocess.run(
        [*WBT, *[a.format(tmp=tmp_path) for a in args]],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=REPO_ROOT,
        env=env,
    )
    assert proc.returncode == 2 and "cannot start ROS: ROS_DOMAIN_ID is not an integral number" in proc.stderr
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr
    assert list(tmp_path.iterdir()) == []


def test_replay_live_waits_for_the_recorder_too_with_min_subscribers(tmp_path):
    """Two subscribers per topic (here two recorders; in the field the node and a recorder):
    with --min-subscribers 2 neither misses the first messages of the replay."""
    bag = BAG_DIR / "study_rY_sUY_iYU"
    short = subprocess.run(
        [*WBT, "replay", str(bag), "--live", "--namespace", "rec_min", "--min-subscribers", "0"],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=REPO_ROOT,
    )
    assert short.returncode == 2 and "--min-subscribers must be >= 1" in short.stderr
    first = tmp_path / "a"
    first.mkdir()
    procs = []
    try:
        procs.append(_start_recorder(first, "--out", str(first / "a.mcap"), "--namespace", "rec_min"))
        _wait_for_text(first / "record.log", f"recording {len(recorded_topics(False))} topic(s)", procs[0][0], 60)
        lonely = subprocess.run(
            [*WBT, "replay", str(bag), "--live", "--namespace", "rec_min", "--wait", "2", "--min-subscribers", "2"],
            capture_output=True,
            text=True,
            timeout=60,
            cwd=REPO_ROOT,
        )
        assert lonely.returncode == 2 and "fewer than 2 subscribers on /rec_min/interaction/" in lonely.stderr
        assert lonely.stderr.count("\n") == 1
        second = tmp_path / "b"
        second.mkdir()
        procs.append(_start_recorder(second, "--out", str(second / "b.mcap"), "--namespace", "rec_min"))
        _wait_for_text(second / "record.log", f"recording {len(recorded_topics(False))} topic(s)", procs[1][0], 60)
        sent = subprocess.run(
            [
                *WBT,
                "replay",
                str(bag),
                "--live",
                "--namespace",
                "rec_min",
                "--rate",
                "5",
                # --wait also bounds the wait for a node's /diagnostics, which never come here (no
                # node, only recorders): the replay waits that long, warns and goes on; 10 s, not 30
                "--wait",
                "10",
                "--min-subscribers",
                "2",
            ],
            capture_output=True,
            text=True,
            timeout=90,
            cwd=REPO_ROOT,
        )
        assert sent.returncode == 0, sent.stderr
        for proc, log, _ in procs:
            assert _stop(proc) == 0, log.read_text()
    finally:
        for proc, _, fh in procs:
            _stop(proc, signal.SIGKILL)
            fh.close()

    def contents(path):
        return sorted((m.relative_topic, message_text(m.message.value)) for m in input_messages(read_bag(path))[0])

    want = contents(bag)
    for out in (first / "a.mcap", second / "b.mcap"):
        got = contents(out)
        assert len(want) == 10 and got == want, out  # every message, none missed at the start
