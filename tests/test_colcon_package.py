"""The repository as a ROS 2 package: ``colcon build`` (plain and ``--symlink-install``) of a
workspace holding a copy of this checkout, then the installed node started the way
``ros2 run wbt_ros wbt-node`` starts it (``install/setup.bash`` sourced, the executable from
``lib/wbt_ros/``) up to its ready line.

colcon comes from pip (``colcon-common-extensions``, in the ``interop`` extra that
``bootstrap.py`` installs); if it is missing it is installed into the running venv first.
ros2cli is not installable here, so the executable is run directly from where ``ros2 run``
finds it (``<prefix>/lib/<package>/<executable>``).
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from xml.etree import ElementTree

import pytest

from wbt_ros import __version__

pytestmark = pytest.mark.colcon
REPO_ROOT = Path(__file__).resolve().parents[1]
VENV_BIN = Path(sys.executable).parent
#: Not part of the package source (venvs, caches, earlier builds).
IGNORED = shutil.ignore_patterns(
    ".venv",
    ".git",
    "__pycache__",
    "*.egg-info",
    "build",
    "install",
    "log",
    ".pytest_cache",
    "node_modules",
    ".npm-cache",
)


def colcon_executable() -> Path:
    colcon = VENV_BIN / "colcon"
    if not colcon.exists():
        subprocess.run(
            [sys.executable, "-m", "pip", "install", "-q", "--disable-pip-version-check", "colcon-common-extensions"],
            check=True,
        )
    assert colcon.exists(), f"{colcon} missing after installing colcon-common-extensions"
    return colcon


@pytest.fixture(scope="module")
def colcon():
    pytest.importorskip("rclpy", reason="ROS 2 rclpy (optional group 'ros') is needed to start the installed node")
    return colcon_executable()


def workspace(root: Path) -> Path:
    """A colcon workspace with this checkout copied to ``src/wbt_ros``."""
    src = root / "src"
    src.mkdir(parents=True)
    shutil.copytree(REPO_ROOT, src / "wbt_ros", ignore=IGNORED, symlinks=True)
    return root


def bash(script: str, cwd: Path, timeout: float = 300.0) -> subprocess.CompletedProcess:
    env = {**os.environ, "PATH": f"{VENV_BIN}{os.pathsep}{os.environ.get('PATH', '')}"}
    for name in ("AMENT_PREFIX_PATH", "COLCON_PREFIX_PATH", "PYTHONPATH"):
        env.pop(name, None)
    return subprocess.run(["bash", "-c", script], cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)


#: The interface package (issue 9), built in the same workspace when present.
WBT_MSGS = REPO_ROOT / "interfaces" / "wbt_msgs"


def with_wbt_msgs() -> bool:
    return (WBT_MSGS / "package.xml").exists() and all(shutil.which(t) for t in ("cmake", "make", "c++"))


def build(colcon: Path, ws: Path, symlink: bool) -> Path:
    """``colcon build`` of the workspace: wbt_ros, and wbt_msgs (ament_cmake, rosidl) from
    ``src/wbt_ros/interfaces``; ament_cmake and rosidl come from the venv's ROS wheels."""
    paths = "src/wbt_ros" + (" src/wbt_ros/interfaces" if with_wbt_msgs() else "")
    prefix = f"export AMENT_PREFIX_PATH='{sys.prefix}' CMAKE_PREFIX_PATH='{sys.prefix}'; "
    result = bash(
        prefix + f"'{colcon}' build --event-handlers console_direct- --base-paths {paths} "
        f"{'--symlink-install' if symlink else ''} "
        f"--cmake-args -DBUILD_TESTING=OFF -DPython3_EXECUTABLE='{sys.executable}'",
        ws,
        timeout=900,
    )
    assert result.returncode == 0, f"colcon build failed:\n{result.stdout}\n{result.stderr}"
    return ws / "install" / "wbt_ros"


def test_package_xml_is_format_3_and_matches_the_python_version():
    root = ElementTree.parse(REPO_ROOT / "package.xml").getroot()
    assert root.get("format") == "3"
    assert root.findtext("name") == "wbt_ros"
    assert root.findtext("version") == __version__  # one version, as colcon and pip see it
    assert root.find("export/build_type").text == "ament_python"
    depends = {e.text for e in root.iter("exec_depend")}
    assert {"rclpy", "std_msgs", "std_srvs", "diagnostic_msgs", "lifecycle_msgs"} <= depends
    assert (REPO_ROOT / "resource" / "wbt_ros").is_file()


@pytest.mark.parametrize("symlink", [False, True], ids=["plain", "symlink-install"])
def test_colcon_build_installs_a_runnable_node(colcon, tmp_path, symlink):
    ws = workspace(tmp_path / "ws")
    prefix = build(colcon, ws, symlink)
    share = prefix / "share" / "wbt_ros"
    # What ros2 run / ros2 launch / ament_index look for.
    assert (prefix / "share" / "ament_index" / "resource_index" / "packages" / "wbt_ros").exists()
    for name in ("package.xml", "params/scooter.yaml", "params/default_model.yaml", "launch/wbt.launch.py"):
        assert (share / name).exists(), name
    executables = {p.name for p in (prefix / "lib" / "wbt_ros").iterdir()}
    assert {"wbt", "wbt-node", "wbt-lifecycle-node"} <= executables

    # The sourced workspace imports the installed copies, not this checkout's editable install.
    modules = ["wbt_ros"] + (["wbt_msgs.msg"] if with_wbt_msgs() else [])
    where = bash(
        ". install/setup.bash && python -c 'import importlib, sys; "
        f"print(*(importlib.import_module(m).__file__ for m in {json.dumps(modules)}))'",
        ws,
    )
    assert where.returncode == 0, where.stderr
    for located in map(Path, where.stdout.split()):
        located = located.resolve()
        assert REPO_ROOT not in located.parents, located
        assert ws.resolve() in located.parents, located
    if with_wbt_msgs():
        assert (ws / "install" / "wbt_msgs" / "share" / "wbt_msgs" / "msg" / "InteractionEvent.msg").exists()

    # Started as `ros2 run wbt_ros wbt-node` would, with no parameters: it must find its
    # default model in the workspace (package data of the install; the source tree under
    # --symlink-install), not in this checkout.
    log_path = tmp_path / "node.log"
    with open(log_path, "wb") as log:
        proc = subprocess.Popen(
            [
                "bash",
                "-c",
                f". install/setup.bash && exec '{prefix}/lib/wbt_ros/wbt-node' --ros-args "
                f"-r __ns:=/colcon_{os.getpid()}",
            ],
            cwd=ws,
            stdout=log,
            stderr=subprocess.STDOUT,
            env={**os.environ, "PYTHONUNBUFFERED": "1", "PATH": f"{VENV_BIN}{os.pathsep}{os.environ.get('PATH', '')}"},
        )
    try:
        deadline = time.monotonic() + 60
        while "ready:" not in log_path.read_text(errors="replace") and time.monotonic() < deadline:
            assert proc.poll() is None, f"installed node exited early:\n{log_path.read_text()}"
            time.sleep(0.05)
        text = log_path.read_text(errors="replace")
        assert "ready:" in text, text
        model = Path(text.split("ready: model ", 1)[1].split(" (fingerprint", 1)[0])
        assert model.name == "default_model.yaml" and ws.resolve() in model.resolve().parents, text
        assert REPO_ROOT not in model.resolve().parents, text
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
        try:
            rc = proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            rc = proc.wait()
    assert rc == 0, log_path.read_text()
