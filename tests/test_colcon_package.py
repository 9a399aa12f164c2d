"""The repository as ROS 2 packages: a plain ``colcon build`` of a fresh workspace holding a
copy of this checkout's files (what ``git clone`` gives) in ``src/`` finds and builds both
``wbt_ros`` (``ros/wbt_ros``, ament_python) and ``wbt_msgs`` (``interfaces/wbt_msgs``,
ament_cmake/rosidl) -- as ``catkin_pkg`` (rosdep's crawl) finds them -- and ``colcon test``
passes; the installed node, started by ``ros2 run`` (or ``ros2 launch``) from the sourced
workspace, serves the typed topics.  ``--symlink-install`` is built too.

colcon comes from pip (``colcon-common-extensions``, in the ``interop`` extra that
``bootstrap.py`` installs); if it is missing it is installed into the running venv first.
ament_cmake and rosidl are the venv's ROS wheels, as a pip-installed ROS would have them
(``bootstrap.py``/``wbt build-msgs --patch-cmake-only`` has applied their CMake fix).  ros2cli
comes from ``../shared/ros-src`` (tests/ros2_tools.py); without it the executable is run
from where ``ros2 run`` would find it.

Also here: the suite collects, and skips with a reason, when only what ``package.xml``
declares is installed (the pip-only extras made unimportable by tests/import_blocker.py).
"""

from __future__ import annotations

import ast
import json
import os
import re
import shutil
import signal
import subprocess
import sys
from pathlib import Path
from xml.etree import ElementTree

import pytest

from node_ready import wait_ready
from ros2_tools import ROS2, installed_executable, ros2_until, stop_daemon
from wbt_ros import __version__

pytestmark = pytest.mark.colcon
REPO_ROOT = Path(__file__).resolve().parents[1]
VENV_BIN = Path(sys.executable).parent
PACKAGE_FOLDER = REPO_ROOT / "ros" / "wbt_ros"
WBT_MSGS = REPO_ROOT / "interfaces" / "wbt_msgs"
#: What package.xml cannot declare (no rosdep keys: the Python modules of the pip extras fit and bags).
PIP_ONLY = (
    "pgmpy", "pandas", "scipy", "sklearn", "matplotlib", "statsmodels", "tqdm", "threadpoolctl",
    "mcap", "mcap_ros2", "rosbags", "dask", "distributed", "pyarrow",
)  # fmt: skip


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


def can_build_wbt_msgs() -> bool:
    return all(shutil.which(t) for t in ("cmake", "make", "c++"))


def repository_files() -> list[str]:
    """The checkout's files as a clone has them: tracked, plus new ones not ignored."""
    out = subprocess.run(
        ["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
        cwd=REPO_ROOT,
        capture_output=True,
        check=True,
    ).stdout
    return [name for name in out.decode().split("\0") if name and os.path.lexists(REPO_ROOT / name)]


def workspace(root: Path) -> Path:
    """A colcon workspace with this checkout's files (symlinks kept) in ``src/wbt_ros``."""
    if not (REPO_ROOT / ".git").exists():
        pytest.skip("not a git checkout: the clone's file list comes from git ls-files")
    clone = root / "src" / "wbt_ros"
    for name in repository_files():
        source, target = REPO_ROOT / name, clone / name
        target.parent.mkdir(parents=True, exist_ok=True)
        if source.is_symlink():
            target.symlink_to(os.readlink(source))
        else:
            shutil.copy2(source, target)
    return root


def bash(script: str, cwd: Path, timeout: float = 300.0) -> subprocess.CompletedProcess:
    """A shell with the venv as the ROS underlay (as a sourced pip-installed ROS would be)."""
    env = {**os.environ, "PATH": f"{VENV_BIN}{os.pathsep}{os.environ.get('PATH', '')}"}
    for name in ("COLCON_PREFIX_PATH", "PYTHONPATH"):
        env.pop(name, None)
    env["AMENT_PREFIX_PATH"] = env["CMAKE_PREFIX_PATH"] = sys.prefix
    return subprocess.run(["bash", "-c", script], cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)


def build(colcon: Path, ws: Path, symlink: bool) -> Path:
    """``colcon build`` in the workspace, no paths or package names given (BUILD_TESTING on)."""
    result = bash(
        f"'{colcon}' build --event-handlers console_direct- {'--symlink-install' if symlink else ''}", ws, timeout=900
    )
    assert result.returncode == 0, f"colcon build failed:\n{result.stdout}\n{result.stderr}"
    assert "Summary: 2 packages finished" in result.stdout, result.stdout
    return ws / "install" / "wbt_ros"


def test_package_xml_files_are_format_3_with_the_standard_schema_and_one_version():
    root = ElementTree.parse(PACKAGE_FOLDER / "package.xml").getroot()
    assert root.get("format") == "3"
    assert root.findtext("name") == "wbt_ros"
    assert root.findtext("version") == __version__  # one version, as colcon and pip see it
    assert root.find("export/build_type").text == "ament_python"
    depends = {e.text for e in root.iter("exec_depend")}
    assert {"rclpy", "std_msgs", "std_srvs", "diagnostic_msgs", "lifecycle_msgs", "wbt_msgs"} <= depends
    assert {"python3-pytest", "ros2launch", "ros2param", "ros2lifecycle"} <= {e.text for e in root.iter("test_depend")}
    assert (PACKAGE_FOLDER / "resource" / "wbt_ros").is_file()
    for manifest in (PACKAGE_FOLDER / "package.xml", WBT_MSGS / "package.xml"):
        head = manifest.read_text().split("<package", 1)[0]
        # REP 149's schema declaration: "schematypens" (a misspelt attribute makes xmllint skip it)
        assert 'schematypens="http://www.w3.org/2001/XMLSchema"' in head, manifest
        assert "package_format3.xsd" in head, manifest
    assert not (REPO_ROOT / "package.xml").exists()  # it would hide interfaces/ from the crawl


def test_catkin_pkg_and_colcon_find_both_packages(colcon, tmp_path):
    """rosdep install --from-paths src crawls with catkin_pkg; colcon with its own crawl."""
    find_packages = pytest.importorskip("catkin_pkg.packages", reason="catkin_pkg is not installed").find_packages
    ws = workspace(tmp_path / "ws")
    found = {path: package.name for path, package in find_packages(str(ws / "src")).items()}
    assert found == {"wbt_ros/ros/wbt_ros": "wbt_ros", "wbt_ros/interfaces/wbt_msgs": "wbt_msgs"}
    listed = bash(f"'{colcon}' list", ws)
    assert listed.returncode == 0, listed.stderr
    rows = sorted(line.split("\t")[:3] for line in listed.stdout.splitlines())
    assert rows == [
        ["wbt_msgs", "src/wbt_ros/interfaces/wbt_msgs", "(ros.ament_cmake)"],
        ["wbt_ros", "src/wbt_ros/ros/wbt_ros", "(ros.ament_python)"],
    ]


def start_installed_node(ws: Path, prefix: Path, namespace: str, log_path: Path) -> subprocess.Popen:
    """``ros2 run wbt_ros wbt-node`` from the sourced workspace (the file it runs, without ros2cli)."""
    command = "ros2 run wbt_ros wbt-node" if ROS2.exists() else f"'{prefix}/lib/wbt_ros/wbt-node'"
    with open(log_path, "wb") as log:
        return subprocess.Popen(
            ["bash", "-c", f". install/setup.bash && exec {command} --ros-args -r __ns:=/{namespace}"],
            cwd=ws,
            stdout=log,
            stderr=subprocess.STDOUT,
            env={**os.environ, "PYTHONUNBUFFERED": "1", "PATH": f"{VENV_BIN}{os.pathsep}{os.environ.get('PATH', '')}"},
            start_new_session=True,
        )


def stop(proc: subprocess.Popen) -> int:
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGINT)
    try:
        return proc.wait(timeout=20)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        return proc.wait()


@pytest.fixture(scope="module")
def plain_build(colcon, tmp_path_factory):
    """One plain ``colcon build`` of both packages for the module: (workspace, wbt_ros prefix).
    The ``--symlink-install`` test builds wbt_ros on top of it, as a chained workspace, instead of
    building wbt_msgs (the minute of cmake and C++) a second time."""
    if not can_build_wbt_msgs():
        pytest.skip("cmake, make or c++ is missing: wbt_msgs cannot be built here")
    ws = workspace(tmp_path_factory.mktemp("colcon") / "ws")
    return ws, build(colcon, ws, symlink=False)


def symlink_build(colcon: Path, underlay: Path, root: Path) -> Path:
    """``colcon build --symlink-install`` of wbt_ros alone in a fresh workspace whose underlay is
    ``underlay`` (a sourced workspace with wbt_msgs): what an overlay of a built interface package
    does.  The install's package data are then the source tree's (the symlink-install case)."""
    ws = workspace(root)
    result = bash(
        f". '{underlay}/install/setup.bash' && '{colcon}' build --event-handlers console_direct- "
        "--symlink-install --packages-select wbt_ros",
        ws,
        timeout=900,
    )
    assert result.returncode == 0, f"colcon build failed:\n{result.stdout}\n{result.stderr}"
    assert "Summary: 1 package finished" in result.stdout, result.stdout
    return ws / "install" / "wbt_ros"


@pytest.mark.parametrize("symlink", [False, True], ids=["plain", "symlink-install"])
def test_plain_colcon_build_installs_both_packages_and_a_node_serving_the_typed_topics(
    colcon, plain_build, tmp_path, symlink
):
    ws, prefix = plain_build
    msgs_ws = ws  # where wbt_msgs is installed (the underlay of the symlink-install workspace)
    if symlink:
        ws = tmp_path / "ws"
        prefix = symlink_build(colcon, msgs_ws, ws)
        assert (prefix / "lib" / "python3").exists() or any(prefix.glob("lib/python3*/site-packages/*.egg-link"))
    share = prefix / "share" / "wbt_ros"
    # What ros2 run / ros2 launch / ament_index look for.
    assert (prefix / "share" / "ament_index" / "resource_index" / "packages" / "wbt_ros").exists()
    for name in ("package.xml", "params/scooter.yaml", "params/default_model.yaml", "launch/wbt.launch.py"):
        assert (share / name).exists(), name
    if symlink:  # the installed data files are links into the workspace's source tree
        assert (share / "params" / "default_model.yaml").is_symlink()
    executables = {p.name for p in (prefix / "lib" / "wbt_ros").iterdir()}
    assert {"wbt", "wbt-node", "wbt-lifecycle-node"} <= executables
    assert (msgs_ws / "install" / "wbt_msgs" / "share" / "wbt_msgs" / "msg" / "InteractionEvent.msg").exists()

    # The sourced workspace imports the installed copies, not this checkout's editable install.
    modules = ["wbt_ros", "wbt_msgs.msg"]
    where = bash(
        ". install/setup.bash && python -c 'import importlib, sys; "
        f"print(*(importlib.import_module(m).__file__ for m in {json.dumps(modules)}))'",
        ws,
    )
    assert where.returncode == 0, where.stderr
    for located, home in zip(map(Path, where.stdout.split()), (ws, msgs_ws)):
        located = located.resolve()
        assert REPO_ROOT not in located.parents, located
        assert home.resolve() in located.parents, located

    # Started with no parameters: it finds its default model in the workspace (package data of
    # the install; the source tree under --symlink-install), not in this checkout.
    namespace = f"colcon_{os.getpid()}_{int(symlink)}"
    log_path = tmp_path / "node.log"
    proc = start_installed_node(ws, prefix, namespace, log_path)
    try:
        text = wait_ready(lambda: log_path.read_text(errors="replace"), proc, timeout=90)
        assert "typed topics are not served" not in text and "wbt_msgs" not in text.split("ready:")[0], text
        model = Path(text.split("ready: model ", 1)[1].split(" (fingerprint", 1)[0])
        assert model.name == "default_model.yaml" and ws.resolve() in model.resolve().parents, text
        assert REPO_ROOT not in model.resolve().parents, text
        if ROS2.exists():  # the typed input is served with the workspace's wbt_msgs
            env = {**os.environ, "AMENT_PREFIX_PATH": f"{msgs_ws / 'install' / 'wbt_msgs'}{os.pathsep}{sys.prefix}"}
            env["PATH"] = f"{VENV_BIN}{os.pathsep}{os.environ.get('PATH', '')}"
            try:
                info = ros2_until(f"ros2 topic info /{namespace}/interaction/events", env, "Subscription count: 1")
                assert "Type: wbt_msgs/msg/InteractionEvent" in info
            finally:
                stop_daemon(env)
    finally:
        rc = stop(proc)
    assert rc == 0, log_path.read_text()

    if not symlink:
        # colcon test: wbt_msgs' own test (ctest), and wbt_ros's pytest run from the package
        # folder (a few files of the suite: the whole suite is what CI runs anyway)
        tested = bash(
            f"'{colcon}' test --event-handlers console_direct- --ctest-args --output-on-failure "
            "--pytest-args tests/test_paths.py tests/test_launch_file.py::test_launch_file_compiles "
            f"&& '{colcon}' test-result --verbose",
            ws,
            timeout=900,
        )
        assert tested.returncode == 0, f"{tested.stdout}\n{tested.stderr}"
        results = {p.parent.name: p.read_text() for p in (ws / "build").glob("*/pytest.xml")}
        assert set(results) == {"wbt_ros"} and 'failures="0"' in results["wbt_ros"], results
        assert 'errors="0"' in results["wbt_ros"] and 'tests="0"' not in results["wbt_ros"], results
        ctest = list((ws / "build" / "wbt_msgs" / "test_results" / "wbt_msgs").glob("test_wbt_msgs.xunit.xml"))
        assert ctest and 'failures="0"' in ctest[0].read_text() and 'tests="3"' in ctest[0].read_text(), ctest


def test_the_suite_collects_without_what_package_xml_cannot_declare(tmp_path):
    """The pip-only extras made unimportable: collection has no errors (modules skip instead)."""
    env = {**os.environ, "WBT_BLOCK_IMPORTS": ",".join(PIP_ONLY), "PYTHONPATH": str(REPO_ROOT / "tests")}
    result = subprocess.run(
        [sys.executable, "-m", "pytest", "-p", "import_blocker", "--collect-only", "-q", "-rs", "tests"],
        cwd=REPO_ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert result.returncode == 0, result.stdout[-4000:] + result.stderr[-2000:]
    assert "error" not in result.stdout.lower().split("short test summary")[-1], result.stdout[-4000:]
    for module in ("test_families.py", "test_structures.py", "test_fit.py", "test_bags_replay.py", "test_bags_live.py"):
        assert f"tests/{module}" in result.stdout and "is not installed" in result.stdout, result.stdout[-4000:]


def _tests_that_skip_inside() -> list[str]:
    """The tests that skip for a pip-only module inside the test (an ``importorskip`` in its body)
    in files that otherwise run without those modules: where ``colcon test`` behaves differently
    from this venv beyond collection.  Found from the source, so the list cannot go stale."""
    found = []
    for path in sorted((REPO_ROOT / "tests").glob("test_*.py")):
        text = path.read_text()
        top = re.findall(r'^\S.*importorskip\(\s*"([A-Za-z_0-9]+)', text, re.M)
        if any(name in PIP_ONLY for name in top):
            continue  # the whole module skips: collection (the test above) covers it
        for node in ast.parse(text).body:
            if isinstance(node, ast.FunctionDef) and node.name.startswith("test_"):
                body = ast.get_source_segment(text, node) or ""
                if any(name in PIP_ONLY for name in re.findall(r'importorskip\(\s*"([A-Za-z_0-9]+)', body)):
                    found.append(f"tests/{path.name}::{node.name}")
    return found


def test_the_tests_that_reach_a_pip_only_module_skip_without_it():
    """What ``colcon test`` with only package.xml's dependencies runs differently from CI, run here
    with the pip-only extras blocked: skips, never failures."""
    tests = _tests_that_skip_inside()
    assert any(t.startswith("tests/test_rider_trips.py::") for t in tests), tests  # the search finds them
    env = {**os.environ, "WBT_BLOCK_IMPORTS": ",".join(PIP_ONLY), "PYTHONPATH": str(REPO_ROOT / "tests")}
    result = subprocess.run(
        [sys.executable, "-m", "pytest", "-p", "import_blocker", "-p", "no:cacheprovider", "-p", "no:xdist", "-q"]
        + ["-rs", *tests],
        cwd=REPO_ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert result.returncode == 0, result.stdout[-6000:] + result.stderr[-2000:]
    assert " skipped" in result.stdout.splitlines()[-1], result.stdout[-2000:]


def test_the_wheels_cmake_fix_is_a_command_and_leaves_no_build_machine_path():
    """What a colcon build on a pip-installed ROS needs first (docs/node.md): idempotent."""
    from wbt_ros.interface_build import WHEEL_BUILD_INCLUDES

    result = subprocess.run(
        [str(installed_executable("wbt")), "build-msgs", "--patch-cmake-only"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0 and "wbt build-msgs: pointed" in result.stdout, result.stdout + result.stderr
    for path in (Path(sys.prefix) / "share").rglob("*.cmake"):
        text = path.read_text(errors="replace")
        assert not any(old in text for old, _ in WHEEL_BUILD_INCLUDES), path
    again = subprocess.run(
        [str(installed_executable("wbt")), "build-msgs", "--patch-cmake-only"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert "pointed 0 CMake file(s)" in again.stdout, again.stdout
