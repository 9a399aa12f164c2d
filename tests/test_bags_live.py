"""Live replay equals offline replay, every way a bag reaches the real node (a subprocess), one
parametrised test (issue 30: it was four files):

* ``lockstep``: each input of a std_msgs bag published by an rclpy publisher and waited for:
  the node's every output stream equals offline replay's, bit for bit (same machine);
* ``replay_live``: ``wbt replay --live`` of a std_msgs bag: the same streams;
* ``replay_live_typed``: ``wbt replay --live`` of a typed bag, which shifts the recorded stamps to
  now (keeping their lateness); the node, putting them in order itself, ends at offline's belief;
* ``replay_clock``: ``wbt replay --live --clock`` keeps the recorded stamps and publishes the
  bag's time on ``/clock`` (as ``ros2 bag play --clock``); the node on ``use_sim_time:=true``
  ends at offline's belief, and what it rejected the replay reports;
* ``record_outputs``: the tool that made the committed recording of the node's outputs
  (bag_replays/recorded/trip_mixed_node: node + recorder + ``--live --clock``), run again,
  gives that recording's golden;
* ``record_then_replay``: a real ``wbt record`` of a real publisher sending the demo bag: the
  bag it writes replays offline to the demo's golden, and ``rosbags`` reads it as we do.

Also here: ``wbt demo`` end to end, and a live replay with no node listening.  The recorder's
own behaviour is tests/test_bags_record.py; the playback clock's, tests/test_bags_clock.py.
Domains: tests/conftest.py gives each worker its own ROS_DOMAIN_ID on localhost; `wbt demo`
runs without one so it picks its own (101..180), away from this module's node.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

pytest.importorskip("rclpy", reason="ROS 2 rclpy (optional group 'ros') is not installed")
pytest.importorskip("mcap_ros2", reason="the MCAP libraries (optional group 'bags') are not installed")
pytest.importorskip("rosbags", reason="rosbags (optional group 'bags') is not installed: it writes and reads the bags")

from bag_readers import assert_rosbags_reads_like_us
from test_bags_record import start_recorder, stop, wait_for_text
from wbt_ros.bags.golden_compare import rows_differ, values_differ
from wbt_ros.bags.live import InputPublisher, NodeBarrier, publish_lockstep, publish_timed, reset_node
from wbt_ros.bags.mcap_io import read_bag
from wbt_ros.bags.node_outputs import OutputWatcher
from wbt_ros.bags.node_process import NodeProcess
from wbt_ros.bags.recorder import recorded_topics
from wbt_ros.bags.replay import input_messages, replay_offline
from wbt_ros.bags.replay_table import read_golden
from wbt_ros.model import load_model
from wbt_ros.node.remote import RemoteNode
from wbt_ros.paths import BAG_DIR, DEFAULT_MODEL, REPO_ROOT
from wbt_ros.ros_session import RosSession

WBT = [sys.executable, "-m", "wbt_ros.cli"]
SUMMARY_KEYS = ("mean_w", "sd_w", "mean_t", "sd_t", "mean_wO", "sd_wO", "p_intention_yield")
#: The module's node (std_msgs bags), in a namespace of its own: record_outputs starts one at the root.
NS = "live_shared"

#: (way, bag): every way a bag reaches the node, on the bags that show what it must keep.
SCENARIOS = [
    # First, before the module's node starts: the recorder takes every node's /diagnostics (a
    # global topic), and the golden holds the recording node's only
    ("record_outputs", "trip_mixed"),
    *(("lockstep", n) for n in ("demo", "rejected_inputs", "trip_mixed", "study_rU_sYU_iUY")),
    ("lockstep", "fig5_unyield_not_aligned"),
    ("replay_live", "study_rY_sUY_iYU"),
    ("replay_live_typed", "typed_late_intention"),
    ("replay_live_typed", "typed_multi_agent"),
    ("replay_clock", "typed_late_intention"),
    ("replay_clock", "typed_duplicates_too_old"),
    ("replay_clock", "typed_stale_decision"),
    ("record_then_replay", "demo"),
]  # fmt: skip


@pytest.fixture(scope="module")
def node():
    proc = NodeProcess(DEFAULT_MODEL, namespace=NS)
    try:
        proc.wait_ready(60)
        yield proc
    finally:
        proc.cleanup()


@pytest.fixture(scope="module")
def session(node):
    s = RosSession("wbt_test_bags_live", NS)
    try:
        watcher = OutputWatcher(s, NS)
        barrier = NodeBarrier(s, NS)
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
    reset_node(session, NS, 30, session.watcher)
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


def final_belief(row):
    return (list(row.p_w), list(row.p_t), list(row.p_wO))


def run_replay(name: str, ns: str, *args: str, timeout: float = 180) -> subprocess.CompletedProcess:
    return subprocess.run(
        [*WBT, "replay", str(BAG_DIR / name), "--live", "--namespace", ns, "--wait", "30", *args],
        capture_output=True,
        text=True,
        cwd=REPO_ROOT,
        timeout=timeout,
    )


def lockstep(request, name, model, tmp_path):
    session = request.getfixturevalue("session")
    bag = read_bag(BAG_DIR / name)
    offline = replay_offline(bag, model)
    inputs, _ = input_messages(bag)
    publisher = InputPublisher(session, inputs, NS)
    publisher.wait_for_subscribers(30)
    fresh_outputs(session)
    publish_lockstep(session, publisher, session.watcher, session.barrier, inputs, offline.rows, timeout_s=30)
    want = expected_streams(offline.rows)
    assert len(want[0]) > 0 and len(want[1]) > 0
    assert received_streams(session.watcher.outputs) == want  # summary, EU, action, belief: exact float64


def replay_live(request, name, model, tmp_path):
    session = request.getfixturevalue("session")
    want = expected_streams(replay_offline(BAG_DIR / name, model).rows)
    fresh_outputs(session)
    # rate 2, not 10: std_msgs inputs are stamped on arrival and DDS orders per topic only, so 32 ms
    # between messages of different topics let a loaded machine swap two (a CI run under load did)
    proc = subprocess.Popen(
        [*WBT, "replay", str(BAG_DIR / name), "--live", "--rate", "2", "--wait", "30", "--namespace", NS],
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


def _own_node(ns, name, model, params, *replay_args):
    """A node of its own in namespace ``ns`` with ``params``, the replay run against it, waited
    until the node's last belief is offline's; (offline result, replay, node, session)."""
    offline = replay_offline(BAG_DIR / name, model)
    proc = NodeProcess(DEFAULT_MODEL, namespace=ns, extra_params=params)
    session = None
    try:
        proc.wait_ready(60)
        session = RosSession(f"wbt_test_{name}", ns)
        watcher = OutputWatcher(session, ns)
        assert watcher.wait_connected(30)
        replay = run_replay(name, ns, *replay_args)

        def arrived():
            b = watcher.outputs.belief[-1] if watcher.outputs.belief else None
            return b is not None and (b["w"].tolist(), b["t"].tolist(), b["wO"].tolist()) == final_belief(
                offline.rows[-1]
            )

        assert session.spin_until(arrived, 30), (watcher.outputs.belief[-1:], proc.log_text())
        return offline, replay, proc, session
    except BaseException:
        if session is not None:
            session.close()
        proc.cleanup()
        raise


def replay_live_typed(request, name, model, tmp_path):
    # A 1 s window (default 0.25 s): these bags' events are at most 30 ms late, which the node
    # still puts in order; the rest is room for a replay process starved of CPU on a loaded
    # machine, whose late sends are the producer's, not the node's (issue 18's decomposition).
    offline, replay, proc, session = _own_node(f"typed_{name}", name, model, {"reorder_window_s": "1.0"})
    try:
        assert replay.returncode == 0, replay.stderr
    finally:
        session.close()
        proc.cleanup()


def replay_clock(request, name, model, tmp_path):
    """Late events put in order, a too-old one rejected and a decision timeout fired, all on the
    bag's own time.  Rate 1: the reorder window (0.25 s of bag time) is 0.25 s of wall time, so a
    message the loaded machine delivers after a later /clock tick still fits in it."""
    params = {"use_sim_time": "true"}
    offline, replay, proc, session = _own_node(f"clock_{name}", name, model, params, "--clock", "--rate", "1")
    try:
        assert "/clock at 40 Hz" in replay.stderr, replay.stderr
        # what the node (a fresh process) rejected, by its own count: the replay says so and exits 1 (issue 31)
        rejected = int(
            RemoteNode(session, f"/clock_{name}/wbt_decision_support", 30).status()["values"]["inputs_rejected"]
        )
        assert replay.returncode == (1 if rejected else 0), replay.stderr
        assert (f"the node rejected {rejected} of" in replay.stderr) == bool(rejected), replay.stderr
        log = proc.log_text()
        too_old = [r for r in offline.rows if "older than the reorder window" in r.reason]
        assert ("older than the reorder window" in log) == bool(too_old), log
        if name == "typed_stale_decision":
            assert "decision timeout" in log, log
    finally:
        session.close()
        proc.cleanup()


def record_outputs(request, name, model, tmp_path):
    from wbt_ros.bags.output_recording import NAME, RECORDED_DIR, golden_path, record_node_outputs, recorded_outputs

    assert name == "trip_mixed"  # the source of the committed recording
    # rate 1: the bag's 0.25 s reorder window is 0.25 s of wall time, room for a loaded machine's
    # delivery lag behind /clock (the committed recording was made at the tool's default, 4)
    bag = record_node_outputs(tmp_path / NAME, rate=1.0)
    golden = json.loads(golden_path(RECORDED_DIR / NAME).read_text(encoding="utf-8"))
    assert values_differ(recorded_outputs(bag), golden) == []


def record_then_replay(request, name, model, tmp_path):
    """A real `wbt record` in namespace /rec1; a real rclpy publisher sends the bag there.
    The bag folder it writes is also read with the independent `rosbags` library."""
    out = tmp_path / "field_run"
    proc, log, fh = start_recorder(tmp_path, "--out", str(out), "--namespace", "rec1")
    try:
        wait_for_text(log, f"recording {len(recorded_topics(False))} topic(s)", proc, 60)
        inputs, _ = input_messages(read_bag(BAG_DIR / name))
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
        assert stop(proc) == 0, log.read_text()
    finally:
        stop(proc, kill=True)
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
    replayed = replay_offline(recorded, model)
    golden = read_golden(BAG_DIR / f"{name}.golden.json")["rows"]
    strip = lambda row: {k: v for k, v in row.items() if k != "time_s"}  # noqa: E731
    # the golden was written on another machine: floats within 1e-12, the rest exact
    assert rows_differ([strip(r.as_dict()) for r in replayed.rows], [strip(r) for r in golden]) == []
    assert replayed.namespace == "/rec1"


WAYS = {
    f.__name__: f for f in (lockstep, replay_live, replay_live_typed, replay_clock, record_outputs, record_then_replay)
}


@pytest.mark.parametrize("way, name", SCENARIOS, ids=[f"{w}-{n}" for w, n in SCENARIOS])
def test_live_replay_equals_offline_replay(way, name, request, shipped_model, tmp_path):
    WAYS[way](request, name, shipped_model, tmp_path)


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
