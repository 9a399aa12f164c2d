"""`wbt record` on a live ROS graph: a recorder stopped by SIGTERM or by --duration leaves a
complete bag, it never overwrites one, ROS start failures are one line, and with
``--min-subscribers`` a live replay waits for every recorder.  (A recording replayed to its
golden is tests/test_bags_live.py's record_then_replay; the QoS it writes,
tests/test_bags_record_qos.py.)"""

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
from wbt_ros.bags.mcap_io import read_bag
from wbt_ros.bags.recorder import recorded_topics
from wbt_ros.bags.replay import input_messages, message_text
from wbt_ros.paths import BAG_DIR, REPO_ROOT

WBT = [sys.executable, "-m", "wbt_ros.cli"]


def wait_for_text(path: Path, text: str, proc: subprocess.Popen, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if text in path.read_text(errors="replace"):
            return
        assert proc.poll() is None, f"recorder exited early: {path.read_text()}"
        time.sleep(0.05)
    raise AssertionError(f"no {text!r} in {path.read_text()!r} after {timeout_s} s")


def start_recorder(tmp_path, *args):
    log = tmp_path / "record.log"
    fh = open(log, "w")
    proc = subprocess.Popen([*WBT, "record", *args], stdout=fh, stderr=subprocess.STDOUT, cwd=REPO_ROOT)
    return proc, log, fh


def stop(proc, sig=signal.SIGINT, timeout=30, kill=False):
    """Stop ``proc`` with ``sig`` (SIGKILL with ``kill``); its return code."""
    sig = signal.SIGKILL if kill else sig
    if proc.poll() is None:
        proc.send_signal(sig)
        try:
            proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    return proc.returncode


def test_recorder_stopped_by_sigterm_or_duration_leaves_a_complete_bag(tmp_path):
    out = tmp_path / "term"
    proc, log, fh = start_recorder(tmp_path, "--out", str(out), "--outputs")
    try:
        wait_for_text(log, f"recording {len(recorded_topics(True))} topic(s)", proc, 60)
        assert stop(proc, signal.SIGTERM) == 0, log.read_text()
    finally:
        stop(proc, kill=True)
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
        procs.append(start_recorder(first, "--out", str(first / "a.mcap"), "--namespace", "rec_min"))
        wait_for_text(first / "record.log", f"recording {len(recorded_topics(False))} topic(s)", procs[0][0], 60)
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
        procs.append(start_recorder(second, "--out", str(second / "b.mcap"), "--namespace", "rec_min"))
        wait_for_text(second / "record.log", f"recording {len(recorded_topics(False))} topic(s)", procs[1][0], 60)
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
            assert stop(proc) == 0, log.read_text()
    finally:
        for proc, _, fh in procs:
            stop(proc, kill=True)
            fh.close()

    def contents(path):
        return sorted((m.relative_topic, message_text(m.message.value)) for m in input_messages(read_bag(path))[0])

    want = contents(bag)
    for out in (first / "a.mcap", second / "b.mcap"):
        got = contents(out)
        assert len(want) == 10 and got == want, out  # every message, none missed at the start
