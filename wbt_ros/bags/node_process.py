"""Run ``wbt-node`` as a child process (the demo and the live tests): start, wait until ready, stop.

The node gets a parameter file written here (model, decision settings, no checkpoint: nothing
random, nothing left behind) and the caller's environment, so it shares the caller's
``ROS_DOMAIN_ID`` / ``ROS_AUTOMATIC_DISCOVERY_RANGE``.  Its log goes to a file; the node
prints ``ready:`` once it is subscribed and publishing.  ``stop()`` sends SIGINT (the node
shuts down cleanly on it), then escalates to SIGTERM and SIGKILL if needed.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from ..contract import NODE_NAME, READY_MARK


class NodeStartError(RuntimeError):
    """The node exited or did not become ready; ``str()`` is one line (the node's own error if any)."""


# Run the node so that it dies with us: on Linux, PR_SET_PDEATHSIG (kept across exec) kills it
# if this process is itself killed before it could call stop() (e.g. a test runner timeout).
_DIE_WITH_PARENT = (
    "import ctypes, os, sys\n"
    "try:\n    ctypes.CDLL(None, use_errno=True).prctl(1, 9)\nexcept Exception:\n    pass\n"
    "os.execv(sys.argv[1], sys.argv[1:])\n"
)


def node_command() -> list[str]:
    script = Path(sys.executable).with_name("wbt-node")
    cmd = [str(script)] if script.exists() else [sys.executable, "-m", "wbt_ros.node"]
    if sys.platform.startswith("linux"):
        cmd = [sys.executable, "-c", _DIE_WITH_PARENT] + ([sys.executable] + cmd if cmd[0] != sys.executable else cmd)
    return cmd


def params_text(
    model_file: str | os.PathLike,
    objective: str = "wellbeing",
    yield_cost: float = 0.0,
    report_sd_bins: float = 0.5,
    extra: dict[str, str] | None = None,
) -> str:
    """``extra``: further parameters as YAML scalars (e.g. ``{"diagnostics_period_s": "0.5"}``)."""
    return (
        f"/**/{NODE_NAME}:\n  ros__parameters:\n"
        f"    model_file: {str(Path(model_file).resolve())!r}\n"
        f"    objective: {objective}\n"
        f"    yield_cost: {float(yield_cost)!r}\n"
        f"    report_sd_bins: {float(report_sd_bins)!r}\n"
        "    state_file: ''\n" + "".join(f"    {k}: {v}\n" for k, v in (extra or {}).items())
    )


class NodeProcess:
    def __init__(
        self,
        model_file: str | os.PathLike,
        objective: str = "wellbeing",
        yield_cost: float = 0.0,
        report_sd_bins: float = 0.5,
        namespace: str = "",
        extra_params: dict[str, str] | None = None,
    ):
        self._dir = tempfile.TemporaryDirectory(prefix="wbt-node-")
        d = Path(self._dir.name)
        self.params_file = d / "params.yaml"
        self.params_file.write_text(params_text(model_file, objective, yield_cost, report_sd_bins, extra_params))
        self.log_file = d / "node.log"
        cmd = node_command() + ["--ros-args", "--params-file", str(self.params_file)]
        ns = namespace.strip("/")
        if ns:
            cmd += ["-r", f"__ns:=/{ns}"]
        self.command = cmd
        self._log = open(self.log_file, "wb")
        env = dict(os.environ, PYTHONUNBUFFERED="1", RCUTILS_COLORIZED_OUTPUT="0")
        self.proc = subprocess.Popen(cmd, stdout=self._log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, env=env)

    def log_text(self) -> str:
        try:
            return self.log_file.read_text(errors="replace")
        except OSError:
            return ""

    def wait_ready(self, timeout_s: float = 30.0) -> str:
        """The node's ``ready:`` log line; NodeStartError if it exits or times out first."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            for line in self.log_text().splitlines():
                if READY_MARK in line:
                    return line[line.index(READY_MARK) :]
            if self.proc.poll() is not None:
                lines = [line for line in self.log_text().splitlines() if line.strip()]
                last = lines[-1] if lines else "(no output)"
                raise NodeStartError(f"wbt-node exited with status {self.proc.returncode}: {last}")
            time.sleep(0.05)
        raise NodeStartError(f"wbt-node not ready after {timeout_s:g} s (log: {self.log_file})")

    def stop(self, timeout_s: float = 10.0) -> int:
        """SIGINT, then SIGTERM, then SIGKILL; returns the exit status."""
        if self.proc.poll() is None:
            for sig, wait in ((signal.SIGINT, timeout_s), (signal.SIGTERM, 5.0), (signal.SIGKILL, 5.0)):
                try:
                    self.proc.send_signal(sig)
                    self.proc.wait(timeout=wait)
                    break
                except subprocess.TimeoutExpired:
                    continue
                except ProcessLookupError:
                    break
        self._log.close()
        return self.proc.returncode

    def cleanup(self) -> None:
        self.stop()
        self._dir.cleanup()

    def __enter__(self) -> NodeProcess:
        return self

    def __exit__(self, *exc) -> None:
        self.cleanup()
