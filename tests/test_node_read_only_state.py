"""A valid checkpoint in a read-only directory, over real rclpy (issue 28 item 3): a node
restarted there restores the belief (not "bad checkpoint"), and /diagnostics is WARN "cannot
write" with checkpoints paused.  Root writes anywhere, so when the test runs as root the node
runs without CAP_DAC_OVERRIDE (``setpriv``): the directory's mode bits then hold for it too."""

from __future__ import annotations

import os
import shutil
import signal
import time

import pytest

pytest.importorskip("wbt_msgs.msg", reason="wbt_msgs is not built here (python3 bootstrap.py setup builds it)")

from node_launch import launch, model_files, ros  # noqa: E402,F401
from ros_fixtures import WAIT_S, unique_namespace, wait_until  # noqa: E402,F401
from wbt_ros.engine.events import RobotAction  # noqa: E402
from wbt_ros.timeline import StampedEvent  # noqa: E402

#: ``python -c`` then the node's own arguments: re-exec the node without the capabilities that let
#: root ignore a directory's mode (the same pid, so the fixture's signals reach the node).
WITHOUT_DAC_OVERRIDE = (
    "-c",
    "import os, sys; os.execvp('setpriv', ['setpriv', '--bounding-set=-dac_override,-dac_read_search', '--', "
    "sys.executable, *sys.argv[1:]])",
)


def test_a_checkpoint_in_a_read_only_directory_is_restored_and_reported_as_cannot_write(model_files, tmp_path, launch):
    if os.geteuid() == 0 and shutil.which("setpriv") is None:
        pytest.skip("running as root, and setpriv (util-linux) is missing: root would write to the read-only directory")
    path, _ = model_files[0]
    folder = tmp_path / "state"
    folder.mkdir()
    state = folder / "belief.json"
    ns = unique_namespace("ro")
    params = dict(model_file=path, state_file=state, reorder_window_s=0.1, diagnostics_period_s=0.1)
    first, probe = launch(ns, **params)
    try:
        t = time.time_ns()
        for k in range(3):
            probe.send(StampedEvent(t + k * 1_000_000, RobotAction(1), producer="p"))
        assert wait_until(lambda: probe.states and probe.states[-1]["events_applied"] == 3, WAIT_S), first.log()
    finally:
        probe.close()
    assert first.stop(signal.SIGINT) == 0, first.log()
    for p in folder.iterdir():
        p.chmod(0o444)
    folder.chmod(0o555)
    try:
        flags = WITHOUT_DAC_OVERRIDE if os.geteuid() == 0 else ()
        second, probe = launch(ns, python_flags=flags, **params)
        try:
            diag = probe.diagnostics_where(lambda d: "cannot write" in d["message"], timeout=20.0)
            assert diag, second.log()
            assert diag["level"] == "WARN" and "paused" in diag["values"]["checkpoint"]
            log = second.log()
            assert "restored belief" in log and "bad checkpoint" not in log and "quarantin" not in log, log
            t = time.time_ns()
            probe.send(StampedEvent(t, RobotAction(0), producer="p"))  # the restored belief goes on
            assert wait_until(lambda: probe.states and probe.states[-1]["events_applied"] == 4, WAIT_S), log
        finally:
            probe.close()
            second.stop(signal.SIGINT)
    finally:
        folder.chmod(0o755)
