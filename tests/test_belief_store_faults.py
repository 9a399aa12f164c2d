"""The node's BeliefStore over the real file system, without ROS (issue 28): a read-only
directory restores the checkpoint and pauses checkpoints ("cannot write", a warning, not
"bad checkpoint"), storage faults are logged throttled and their end once, and a run-time
state file held by another owner is refused naming its pid."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from wbt_ros.durable.timeline_log import insert_batch_records
from wbt_ros.engine import BeliefTracker, CompiledModel, RobotAction
from wbt_ros.model import load_model
from wbt_ros.node import belief_store as belief_store_module
from wbt_ros.node.belief_store import BeliefStore
from wbt_ros.paths import DEFAULT_MODEL
from wbt_ros.timeline import StampedEvent, Timeline


def _timeline() -> Timeline:
    return Timeline(BeliefTracker(CompiledModel.from_model(load_model(DEFAULT_MODEL))), reorder_window_s=3600.0)


def _one_input(timeline: Timeline) -> list[dict]:
    se = StampedEvent(time.time_ns(), RobotAction(1), producer="p")
    timeline.insert_batch([(se, se.stamp_ns)])
    return insert_batch_records([(se, se.stamp_ns)])


def _wait(cond, timeout_s: float = 10.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not cond():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.01)


def test_storage_faults_are_logged_throttled_and_their_end_once(tmp_path, monkeypatch):
    monkeypatch.setattr(belief_store_module, "SNAPSHOT_RETRY_S", 0.05)
    folder = tmp_path / "d"
    folder.mkdir()
    lines: list[tuple[str, str]] = []
    store = BeliefStore(folder / "belief.json", fsync=False, log=lambda level, line: lines.append((level, line)))
    timeline, line = store.restore(_timeline)
    assert "started from the prior" in line
    shutil.rmtree(folder)
    for _ in range(20):  # twenty wake-ups while the directory is gone
        store.submit(_one_input(timeline), None)
        store.snapshot_if_due(timeline)
        time.sleep(0.01)
    _wait(lambda: store.last_error is not None)
    store.snapshot_if_due(timeline)
    warnings = [line for level, line in lines if level == "warning"]
    assert 1 <= len(warnings) <= 2 and all(line.startswith("checkpoint: ") for line in warnings)
    assert store.failures >= 2  # more failures than lines: throttled
    folder.mkdir()

    def recovered() -> bool:
        store.snapshot_if_due(timeline)
        return store.last_error is None and any("again" in line for level, line in lines if level == "info")

    _wait(recovered)
    store.close()
    again = BeliefStore(folder / "belief.json", fsync=False)
    restored, line = again.restore(_timeline)
    assert "restored belief" in line
    assert restored.tracker.events_processed == timeline.tracker.events_processed == 20
    again.close()


def test_a_run_time_state_file_held_by_another_owner_is_refused_naming_its_pid(tmp_path):
    owner = BeliefStore(tmp_path / "belief.json", fsync=False)
    owner.restore(_timeline)
    other = BeliefStore(tmp_path / "belief.json", fsync=False)
    problem = other.start_fresh(_timeline())
    assert problem is not None and f"in use by process {os.getpid()}" in problem and "\n" not in problem
    owner.close()
    other.close()
    fresh = BeliefStore(tmp_path / "new.json", fsync=False)
    assert fresh.start_fresh(_timeline()) is None and (tmp_path / "new.json.lock").exists()
    fresh.close()


READ_ONLY = textwrap.dedent(
    """
    import json, os, sys
    from test_belief_store_faults import _timeline
    from wbt_ros.node.belief_store import BeliefStore
    made = [_timeline()]  # the model is read before the user changes
    if os.getuid() == 0:  # root writes anywhere: be nobody (after the imports)
        os.setgid(65534); os.setuid(65534)
    store = BeliefStore(sys.argv[1], fsync=False)
    timeline, line = store.restore(lambda: made.pop() if made else _timeline())
    print(json.dumps({"line": line, "warning": store.warning, "error": store.last_error,
                      "quarantined": str(store.quarantined_to), "events": timeline.tracker.events_processed,
                      "describe": store.describe(), "needs_snapshot": store.needs_snapshot}))
    """
)


def test_a_read_only_directory_restores_the_checkpoint_and_pauses_checkpoints(tmp_path):
    folder = Path(f"/tmp/wbt-ro-bs-{os.getpid()}")
    folder.mkdir(mode=0o755)
    try:
        store = BeliefStore(folder / "belief.json", fsync=False)
        timeline, _ = store.restore(_timeline)
        for _ in range(3):
            store.submit(_one_input(timeline), None)
        store.close()
        for p in folder.iterdir():
            p.chmod(0o644)
        folder.chmod(0o555)
        here = Path(__file__).resolve().parent
        env = {**os.environ, "PYTHONPATH": f"{here.parent}{os.pathsep}{here}"}
        done = subprocess.run(
            [sys.executable, "-c", READ_ONLY, str(folder / "belief.json")],
            capture_output=True,
            text=True,
            env=env,
            timeout=120,
        )
        assert done.returncode == 0, done.stderr
        out = json.loads(done.stdout)
        assert out["events"] == 3 and out["quarantined"] == "None" and out["error"] is None
        assert "restored belief" in out["line"] and "bad checkpoint" not in out["line"]
        assert "cannot write" in out["warning"] and "paused" in out["warning"] and "retried" in out["warning"]
        assert out["describe"].startswith("WARN: cannot write") and out["needs_snapshot"]
    finally:
        folder.chmod(0o755)
        shutil.rmtree(folder)


FULL_DISK = textwrap.dedent(
    """
    import json, os, sys, time
    from test_belief_store_faults import _one_input, _timeline, _wait
    from wbt_ros.node import belief_store as bs
    bs.SNAPSHOT_RETRY_S = 0.05
    folder = sys.argv[1]
    lines = []
    store = bs.BeliefStore(os.path.join(folder, "belief.json"), fsync=False, log=lambda lv, ln: lines.append([lv, ln]))
    timeline, _ = store.restore(_timeline)
    fd = os.open(os.path.join(folder, "filler"), os.O_WRONLY | os.O_CREAT)  # fill the file system
    try:
        while True:
            os.write(fd, b"x" * 4096)
    except OSError:
        os.close(fd)
    def failing():
        store.submit(_one_input(timeline), None)
        store.snapshot_if_due(timeline)
        return store.last_error is not None
    _wait(failing, 30.0)
    full = list(lines)
    os.unlink(os.path.join(folder, "filler"))
    def back():
        store.snapshot_if_due(timeline)
        return store.last_error is None and any("again" in ln for _, ln in lines)
    _wait(back, 30.0)
    store.close()
    print(json.dumps({"full": full, "after": lines[len(full):], "events": timeline.tracker.events_processed}))
    """
)


def test_a_full_file_system_is_logged_and_recovers(tmp_path):
    """ENOSPC on a 256 KiB tmpfs in a private mount namespace (root only: ``unshare -m``)."""
    if os.getuid() != 0 or shutil.which("unshare") is None:
        pytest.skip("needs root and unshare to mount a small private tmpfs")
    folder = tmp_path / "small"
    folder.mkdir()
    here = Path(__file__).resolve().parent
    env = {**os.environ, "PYTHONPATH": f"{here.parent}{os.pathsep}{here}"}
    script = f'mount -t tmpfs -o size=256k tmpfs {folder} && exec {sys.executable} -c "$0" {folder}'
    done = subprocess.run(
        ["unshare", "-m", "sh", "-c", script, FULL_DISK], capture_output=True, text=True, env=env, timeout=120
    )
    if done.returncode != 0 and "mount" in done.stderr and "permission" in done.stderr.lower():
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.strip()[:200]}")
    assert done.returncode == 0, done.stderr
    out = json.loads(done.stdout)
    warnings = [line for level, line in out["full"] if level == "warning"]
    assert warnings and "No space left on device" in warnings[0]
    assert any(level == "info" and "again" in line for level, line in out["after"])
    assert out["events"] >= 1
