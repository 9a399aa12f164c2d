#!/usr/bin/env python3
"""Set up a private venv (.venv) with everything, then run the demo or the test suite.

    python3 bootstrap.py demo    # the main job on the shipped default model
    python3 bootstrap.py test    # the whole test suite (what .ci/run runs)

Only Python >= 3.11 is needed; pip installs the rest (ROS 2 Jazzy rclpy wheels included).
Extra arguments after the command go to ``wbt demo`` or ``pytest``.

Set-up also builds the ``wbt_msgs`` interface package (``interfaces/wbt_msgs``) into the venv
when cmake and a C/C++ compiler are on PATH (about 30-60 s, once; cached until its sources
or the venv's Python change).  Without them it says so and carries on: the node then serves
only its std_msgs topics, and the tests that need wbt_msgs are skipped with that reason.
``WBT_SKIP_INTERFACES=1`` skips the build on purpose.  The build itself is
``wbt_ros/interface_build.py`` (``wbt build-msgs`` runs the same code in any venv); it is
loaded here by its path, since nothing is installed yet on a fresh clone.

The venv is ``.venv`` in the clone, or ``$WBT_VENV``.  ``python3 bootstrap.py venv-cache`` prints
a venv folder outside the tree named by a hash of every install input (this file, the build and
metadata files, the interface sources, the ROS tool sources, the Python version): ``.ci/run`` sets
``WBT_VENV`` to it, so a fresh clone reuses the last run's installation (about 20 s instead of about
5 min cold) and any change to an input starts a new one.  A reused venv's editable install is
pointed at the clone that uses it (``pip install --no-deps -e .``).  ``WBT_COLD=1`` deletes the
venv first and builds everything again (the cold path, what a new machine does).

Where ``../shared/ros-src`` exists beside the clone (CI has it; ``WBT_ROS_SRC`` names another
folder), set-up also installs the unmodified ROS 2 Jazzy tools there -- launch, launch_ros,
ros2cli and its verbs, rosidl_runtime_py (pip, from a copy: pip writes ``build/`` into the
folder it installs) and composition_interfaces (built like wbt_msgs) -- into the venv, for the
tests that run ``ros2 launch`` and ``ros2 param|service|topic|lifecycle|interface``; cached
like the wbt_msgs build.  Without the folder those tests skip with the reason.
"""

import hashlib
import importlib.util
import json
import os
import shutil
import subprocess
import sys
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parent
VENV = Path(os.environ.get("WBT_VENV", ROOT / ".venv"))
BIN = VENV / "bin"
#: What the installation depends on: a change to any of them reinstalls.
INSTALL_INPUTS = ("pyproject.toml", "ros/pip_backend.py", "ros/wbt_ros/setup.py", "ros/wbt_ros/setup.cfg")
#: Where ``venv-cache`` venvs live (each named by its inputs' hash); at most VENV_CACHE_KEEP kept.
VENV_CACHE = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "wbt_ros" / "venvs"
VENV_CACHE_KEEP = 3
INTERFACES = ROOT / "interfaces"
#: The interface packages built into the venv, in dependency order.
INTERFACE_PACKAGES = ("wbt_msgs",)
#: The upstream ROS 2 tools' sources (test dependencies; never copied into this repository).
ROS_SRC = Path(os.environ.get("WBT_ROS_SRC", ROOT.parent / "shared" / "ros-src"))
#: Its pure-Python packages (pip, --no-deps) and what they need from the package index.
#: Not launch_testing(_ros): their pytest plugin (an entry point every pytest run loads) uses a
#: hook argument pytest 9 rejects and stops the whole suite from starting.
ROS_TOOLS = (
    "rosidl_runtime_py",
    "launch",
    "launch_xml",
    "launch_yaml",
    "launch_ros",
    "ros2cli",
    "ros2launch",
    "ros2param",
    "ros2topic",
    "ros2service",
    "ros2node",
    "ros2lifecycle",
    "ros2run",
    "ros2pkg",
    "ros2interface",
)
ROS_TOOLS_INDEX_REQUIREMENTS = (
    "osrf-pycommon",
    "lark",
    "argcomplete",
    "psutil",
    "packaging",
    "importlib-metadata",
    "PyYAML",
    "wheel",  # --no-build-isolation builds with the venv's setuptools, which needs it for bdist_wheel
)
#: Its interface packages, built like wbt_msgs (launch_ros imports composition_interfaces).
ROS_TOOLS_INTERFACES = ("composition_interfaces",)
ROS_TOOLS_STAMP = ".wbt-ros-tools-installed"


def sh(*cmd: str) -> None:
    print("+", " ".join(cmd), flush=True)
    subprocess.run(cmd, check=True, cwd=ROOT)


def interface_build():
    """``wbt_ros/interface_build.py`` as a module, without importing ``wbt_ros`` (not installed yet)."""
    spec = importlib.util.spec_from_file_location("wbt_interface_build", ROOT / "wbt_ros" / "interface_build.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def install_inputs_digest() -> str:
    """sha256 over every file whose change alters the venv: the install inputs, this file, the
    interface packages' and the ROS tools' sources, and the Python running this."""
    files = [ROOT / name for name in INSTALL_INPUTS] + [Path(__file__).resolve()]
    for folder in [INTERFACES, *(ROS_SRC / name for name in (*ROS_TOOLS, *ROS_TOOLS_INTERFACES))]:
        if folder.is_dir():
            files += sorted(p for p in folder.rglob("*") if p.is_file() and "__pycache__" not in p.parts)
    digest = hashlib.sha256(sys.version.encode())
    for path in files:
        digest.update(str(path.relative_to(ROOT if ROOT in path.parents else ROS_SRC)).encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def venv_cache() -> Path:
    """The cached venv for these inputs; older ones beyond VENV_CACHE_KEEP are deleted."""
    target = VENV_CACHE / install_inputs_digest()[:16]
    if VENV_CACHE.is_dir():
        others = sorted((p for p in VENV_CACHE.iterdir() if p != target), key=lambda p: p.stat().st_mtime)
        for old in others[: max(0, len(others) - (VENV_CACHE_KEEP - 1))]:
            shutil.rmtree(old, ignore_errors=True)
    return target


def setup() -> None:
    if sys.version_info < (3, 11):  # noqa: UP036 -- runs on whatever python3 the user has
        sys.exit(f"bootstrap: Python >= 3.11 is required, this is {sys.version.split()[0]}")
    if os.environ.get("WBT_COLD") == "1" and VENV.exists():
        say(f"WBT_COLD=1: deleting {VENV} to build it again")
        shutil.rmtree(VENV)
    stamp = VENV / ".wbt-installed"
    inputs = hashlib.sha256("".join((ROOT / name).read_text() for name in INSTALL_INPUTS).encode()).hexdigest()
    try:
        installed = json.loads(stamp.read_text()) if stamp.exists() else {}
    except ValueError:
        installed = {}
    if installed == {"inputs": inputs, "root": str(ROOT)}:
        return
    if installed.get("inputs") == inputs:  # a reused venv (venv-cache): point its editable install here
        sh(str(BIN / "python"), "-m", "pip", "install", "-q", "--disable-pip-version-check", "--no-deps", "-e", ".")
        stamp.write_text(json.dumps({"inputs": inputs, "root": str(ROOT)}))
        return
    if not (BIN / "python").exists():
        venv.EnvBuilder(with_pip=True, clear=False).create(VENV)
    # A workspace's src/ may hold this clone: colcon and catkin_pkg must not crawl the venv
    # (the ROS wheels install share/*/package.xml files into it).
    for marker in ("COLCON_IGNORE", "AMENT_IGNORE", "CATKIN_IGNORE"):
        (VENV / marker).touch()
    sh(str(BIN / "python"), "-m", "pip", "install", "-q", "--disable-pip-version-check", "-e", ".[all]")
    stamp.write_text(json.dumps({"inputs": inputs, "root": str(ROOT)}))


def say(line: str) -> None:
    print(f"bootstrap: {line}", flush=True)


def build_interfaces() -> bool:
    """Build and install the interface packages into the venv (cached); False if not possible here."""
    if os.environ.get("WBT_SKIP_INTERFACES") == "1":
        say("WBT_SKIP_INTERFACES=1: wbt_msgs not built (std_msgs topics only)")
        return False
    build = interface_build()
    try:
        build.build_packages(
            [INTERFACES / name for name in INTERFACE_PACKAGES],
            python=BIN / "python",
            prefix=VENV,
            stamp=build.WBT_MSGS_STAMP,
            import_check="wbt_msgs.msg",
            say=say,
        )
    except build.InterfaceBuildError as exc:
        if build.missing_build_tools():
            say(f"wbt_msgs not built: {exc}. The node serves its std_msgs topics only; tests needing it are skipped.")
            return False
        sys.exit(f"bootstrap: {exc}")
    return True


def install_ros_tools(interfaces_built: bool) -> bool:
    """The upstream launch/ros2cli tools from ROS_SRC into the venv (cached); False if absent here."""
    if not (ROS_SRC / "launch" / "package.xml").is_file():
        say(f"no ROS 2 tool sources at {ROS_SRC}: the ros2 launch/ros2cli tests will be skipped")
        return False
    build = interface_build()
    if build.missing_build_tools():
        say(f"ROS 2 tools not installed: {', '.join(build.missing_build_tools())} not found on PATH")
        return False
    stamp = VENV / ROS_TOOLS_STAMP
    digest = build.sources_digest([ROS_SRC / name for name in ROS_TOOLS], BIN / "python")
    copy = VENV / "ros-src"
    if not (stamp.exists() and stamp.read_text() == digest):
        # pip writes build/ and *.egg-info into the folder it installs; CI's shared/ is read-only
        shutil.rmtree(copy, ignore_errors=True)
        shutil.copytree(ROS_SRC, copy, ignore=shutil.ignore_patterns("build", "*.egg-info", "__pycache__"))
        say(f"installing the ROS 2 tools from a copy of {ROS_SRC} into {VENV}")
        pip = [str(BIN / "python"), "-m", "pip", "install", "-q", "--disable-pip-version-check"]
        sh(*pip, *ROS_TOOLS_INDEX_REQUIREMENTS)
        sh(*pip, "--no-deps", "--no-build-isolation", *(str(copy / name) for name in ROS_TOOLS))
        stamp.write_text(digest)
    try:
        build.build_packages(
            [ROS_SRC / name for name in ROS_TOOLS_INTERFACES],
            python=BIN / "python",
            prefix=VENV,
            stamp=ROS_TOOLS_STAMP + "-interfaces",
            import_check="composition_interfaces.srv",
            install_requirements=not interfaces_built,  # the wbt_msgs build has just installed them
            say=say,
        )
    except build.InterfaceBuildError as exc:
        sys.exit(f"bootstrap: {exc}")
    return True


def main() -> int:
    if len(sys.argv) < 2 or sys.argv[1] not in ("demo", "test", "setup", "venv-cache"):
        print(__doc__)
        return 2
    cmd, rest = sys.argv[1], sys.argv[2:]
    if cmd == "venv-cache":
        print(venv_cache())
        return 0
    setup()
    built = build_interfaces()
    if cmd in ("setup", "test"):
        install_ros_tools(built)  # test dependencies only
    if cmd == "setup":
        return 0
    if cmd == "demo":
        return subprocess.call([str(BIN / "wbt"), "demo", *rest], cwd=ROOT)
    return subprocess.call([str(BIN / "python"), "-m", "pytest", *rest], cwd=ROOT)


if __name__ == "__main__":
    sys.exit(main())
