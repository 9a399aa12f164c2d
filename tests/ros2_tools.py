"""The real Jazzy ``ros2`` command (ros2cli, ros2launch and their verbs, launch, launch_ros) for
the tests: ``bootstrap.py setup`` installs them into the venv from ``../shared/ros-src`` (the
unmodified upstream sources) when that folder exists; without them the tests that need them
skip with :data:`SKIP_REASON`.

``ros2 launch`` and ``ros2 run`` find a package through the ament index of the prefixes in
``AMENT_PREFIX_PATH``.  An editable install has no ``share/wbt_ros`` (pip installs no data
files for it), so :func:`ament_prefix` lays out the few files a colcon install would put
there, as symlinks into this checkout (launch file, parameters, package.xml) and the venv
(executables in ``lib/wbt_ros/``): the launch file under test is the checkout's own.
"""

from __future__ import annotations

import os
import shlex
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]
PACKAGE_FOLDER = REPO_ROOT / "ros" / "wbt_ros"
VENV_BIN = Path(sys.executable).parent
ROS2 = VENV_BIN / "ros2"
SKIP_REASON = (
    "the ROS 2 launch/ros2cli tools are not installed (python3 bootstrap.py setup installs them "
    "from ../shared/ros-src when it exists)"
)


def require_ros2_tools() -> None:
    """Skip the calling test or module unless ``ros2`` with the launch verb is in this venv."""
    if not ROS2.exists():
        pytest.skip(SKIP_REASON)
    pytest.importorskip("launch_ros", reason=SKIP_REASON)
    pytest.importorskip("ros2launch", reason=SKIP_REASON)


def installed_executable(name: str) -> Path:
    """``wbt``/``wbt-node``/``wbt-lifecycle-node`` as installed: beside this Python (the venv), else
    in a prefix of ``AMENT_PREFIX_PATH`` (``colcon test`` of a workspace: ``install/wbt_ros/lib/wbt_ros``),
    else on PATH.  Skips the test when none has it (the package is not installed here)."""
    candidates = [VENV_BIN / name]
    candidates += [
        Path(p) / "lib" / "wbt_ros" / name for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p
    ]
    found = shutil.which(name)
    candidates += [Path(found)] if found else []
    for path in candidates:
        if path.is_file() and os.access(path, os.X_OK):
            return path
    pytest.skip(f"{name} is not installed beside {sys.executable}, in AMENT_PREFIX_PATH's lib/wbt_ros nor on PATH")


def ament_prefix(root: Path) -> Path:
    """An install prefix for wbt_ros made of symlinks: what ``ros2 launch wbt_ros ...`` looks for."""
    (root / "share" / "ament_index" / "resource_index" / "packages").mkdir(parents=True)
    (root / "share" / "ament_index" / "resource_index" / "packages" / "wbt_ros").touch()
    share = root / "share" / "wbt_ros"
    share.mkdir(parents=True)
    (share / "package.xml").symlink_to(PACKAGE_FOLDER / "package.xml")
    (share / "launch").mkdir()  # a real folder: ros2 launch does not walk into symlinked ones
    for launch_file in (PACKAGE_FOLDER / "launch").glob("*.launch.py"):
        (share / "launch" / launch_file.name).symlink_to(launch_file)
    (share / "params").symlink_to(REPO_ROOT / "params", target_is_directory=True)
    lib = root / "lib" / "wbt_ros"
    lib.mkdir(parents=True)
    for name in ("wbt", "wbt-node", "wbt-lifecycle-node"):
        (lib / name).symlink_to(installed_executable(name))
    return root


def ros2_env(*prefixes: Path) -> dict[str, str]:
    """The environment of a sourced install: the prefixes first, then the venv (the ROS wheels)."""
    env = dict(os.environ)
    env["AMENT_PREFIX_PATH"] = os.pathsep.join([*(str(p) for p in prefixes), sys.prefix])
    env["PATH"] = f"{VENV_BIN}{os.pathsep}{env.get('PATH', '')}"
    env["PYTHONUNBUFFERED"] = "1"
    env.pop("COLCON_PREFIX_PATH", None)
    return env


def ros2(command: str, env: dict[str, str], timeout: float = 60.0) -> subprocess.CompletedProcess:
    """Run a ``ros2 ...`` command line exactly as written (shell words), with the venv's ros2."""
    words = shlex.split(command)
    assert words[0] == "ros2", command
    return subprocess.run(
        [str(ROS2), *words[1:]], env=env, capture_output=True, text=True, timeout=timeout, cwd=REPO_ROOT
    )


#: What ros2cli prints before the daemon knows the node or its service.
NOT_FOUND = ("Node not found", "not found", "Unknown topic", "waiting for service to become available")


def ros2_until(command: str, env: dict[str, str], expected: str, deadline_s: float = 60.0) -> str:
    """``ros2 ...`` until it succeeds with ``expected`` in its output; its output.

    Repeated only while the node is not found: the ros2cli daemon needs a moment to discover
    a new node (and to forget one that left under the same name); any other answer is final.
    """
    deadline = time.monotonic() + deadline_s
    while True:
        result = ros2(command, env)
        out = result.stdout + result.stderr
        if result.returncode == 0 and expected in result.stdout:
            return out
        if not any(text in out for text in NOT_FOUND):
            raise AssertionError(f"{command!r} printed no {expected!r} (exit {result.returncode}):\n{out}")
        if time.monotonic() > deadline:
            raise AssertionError(f"{command!r} never printed {expected!r}; last output:\n{out}")
        time.sleep(0.5)


def stop_daemon(env: dict[str, str]) -> None:
    """The ros2cli daemon (started by the first ``ros2 param|topic|...``) of this test domain."""
    ros2("ros2 daemon stop", env, timeout=30)


def signal_state(pid: int) -> str:
    """A process's signal masks (/proc: ignored, blocked, caught), for a failure message."""
    try:
        lines = Path(f"/proc/{pid}/status").read_text().splitlines()
    except OSError as exc:
        return f"(no /proc/{pid}: {exc})"
    return " ".join(line.replace("\t", "") for line in lines if line.startswith(("SigIgn", "SigBlk", "SigCgt")))


class Launched:
    """``ros2 launch ARGS`` in its own process group, its output in a log file.  launch acts on
    SIGINT only through Python's own handler: ``tests/conftest.py`` makes sure this process
    does not pass SIGINT on ignored."""

    def __init__(self, args: list[str], env: dict[str, str], log: Path):
        self.log = log
        self._fh = open(log, "wb")
        self.proc = subprocess.Popen(
            [str(ROS2), "launch", *args],
            env=env,
            stdout=self._fh,
            stderr=subprocess.STDOUT,
            start_new_session=True,
            cwd=REPO_ROOT,
        )

    def text(self) -> str:
        return self.log.read_text(errors="replace")

    def wait_for(self, expected: str, count: int = 1, timeout: float = 120.0) -> str:
        """The output once ``expected`` appears ``count`` times (fails if launch exits first)."""
        deadline = time.monotonic() + timeout
        while self.text().count(expected) < count:
            if self.proc.poll() is not None:
                raise AssertionError(f"ros2 launch exited ({self.proc.returncode}) before {expected!r}:\n{self.text()}")
            if time.monotonic() > deadline:
                raise AssertionError(f"no {expected!r} (x{count}) within {timeout} s:\n{self.text()}")
            time.sleep(0.1)
        return self.text()

    def wait_exit(self, timeout: float = 120.0) -> int:
        try:
            return self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            raise AssertionError(f"ros2 launch still running after {timeout} s:\n{self.text()}") from None

    def stop(self) -> int:
        """SIGINT to launch alone (it stops its nodes), SIGKILL to the group if that does not end it.

        Not to the group: a node that gets the SIGINT itself exits before launch has seen it, and
        a ``respawn:=true`` launch then starts it again and never ends (the 30 s wait below).
        """
        if self.proc.poll() is None:
            os.kill(self.proc.pid, signal.SIGINT)
            try:
                self.proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                with open(self.log, "a") as fh:  # in the text the test prints
                    fh.write(
                        f"(test) launch ignored SIGINT for 30 s: {signal_state(self.proc.pid)}; "
                        f"this process: {signal_state(os.getpid())}\n"
                    )
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait()
        try:
            os.killpg(self.proc.pid, signal.SIGKILL)  # anything of the group left behind
        except ProcessLookupError:
            pass
        self._fh.close()
        return self.proc.returncode
