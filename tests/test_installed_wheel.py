"""The package as a user gets it, away from the source tree: an sdist is built from a copy of
the tracked files, a wheel from that sdist, the wheel installed (with the 'ros' and 'bags'
extras) into a fresh venv in a temporary directory; then, from there, ``wbt-node`` reaches
its ready line on the shipped model and stops on SIGINT, and ``wbt demo`` completes.

Minutes (a venv, pip installs from the cache): runs when CI=true (``.ci/run``) or
WBT_WHEEL_TEST=1, else skipped with that reason.
"""

from __future__ import annotations

import os
import random
import shutil
import signal
import subprocess
import venv
from pathlib import Path

import pytest

from node_ready import wait_ready

REPO_ROOT = Path(__file__).resolve().parents[1]
pytestmark = [pytest.mark.wheel, pytest.mark.slow]
if not (os.environ.get("CI") == "true" or os.environ.get("WBT_WHEEL_TEST") == "1"):
    pytest.skip("builds and installs a wheel (minutes): runs with CI=true or WBT_WHEEL_TEST=1", allow_module_level=True)


def _env(**extra: str) -> dict[str, str]:
    """No PYTHONPATH and no venv leaking in from the test run: only the fresh install counts."""
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV", "PYTHONHOME")}
    env.update(extra)
    return env


def _run(cmd, cwd, timeout=900, **kw):
    proc = subprocess.run(
        [str(c) for c in cmd], cwd=cwd, capture_output=True, text=True, timeout=timeout, env=_env(), **kw
    )
    assert proc.returncode == 0, f"{cmd}: {proc.stdout[-2000:]}{proc.stderr[-2000:]}"
    return proc


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """(work dir, venv bin dir, wheel path); the work dir is outside the repository."""
    work = tmp_path_factory.mktemp("wheel_install").resolve()
    assert REPO_ROOT not in work.parents and work != REPO_ROOT
    tracked = subprocess.run(
        ["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
        cwd=REPO_ROOT,
        capture_output=True,
        check=True,
    ).stdout
    src = work / "src"
    for name in filter(None, tracked.decode().split("\0")):
        if (REPO_ROOT / name).is_file():
            (src / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(REPO_ROOT / name, src / name)
    env_dir = work / "venv"
    venv.EnvBuilder(with_pip=True).create(env_dir)
    bin_dir = env_dir / "bin"
    py = bin_dir / "python"
    pip = [py, "-m", "pip", "--disable-pip-version-check", "-q"]
    _run([*pip, "install", "setuptools>=68"], work)
    dist = work / "dist"
    # the sdist through the project's own PEP 517 backend, as a build frontend calls it
    frontend = (
        "import importlib, sys, tomllib; c = tomllib.load(open('pyproject.toml', 'rb'))['build-system']; "
        "sys.path[:0] = c.get('backend-path', []); "
        f"print(importlib.import_module(c['build-backend']).build_sdist({str(dist)!r}))"
    )
    _run([py, "-c", frontend], src)
    [sdist] = dist.glob("wbt_ros-*.tar.gz")
    _run([*pip, "wheel", "--no-deps", "-w", dist, sdist], work)  # the wheel built from the sdist
    [wheel] = dist.glob("wbt_ros-*.whl")
    shutil.rmtree(src)  # nothing of the source tree is left to fall back on
    _run([*pip, "install", f"{wheel}[ros,bags]"], work)
    return work, bin_dir, wheel


def test_the_wheel_carries_the_shipped_files_and_one_version(installed):
    import zipfile

    work, bin_dir, wheel = installed
    names = zipfile.ZipFile(wheel).namelist()
    for shipped in (
        "wbt_ros/shipped/params/default_model.yaml",
        "wbt_ros/shipped/params/selected_model.yaml",
        "wbt_ros/shipped/params/scooter.yaml",
        "wbt_ros/shipped/bag_replays/demo/demo_0.mcap",
        "wbt_ros/shipped/bag_replays/demo/metadata.yaml",
        "wbt_ros/shipped/bag_replays/demo.golden.json",
        "wbt_ros/fitting/report/templates/reproduction.md",
        "wbt_ros/shipped/interfaces/wbt_msgs/package.xml",
        "wbt_ros/shipped/interfaces/wbt_msgs/CMakeLists.txt",
        "wbt_ros/shipped/interfaces/wbt_msgs/msg/InteractionEvent.msg",
    ):
        assert shipped in names, shipped
    # the report template is found in site-packages, as wbt report reads it
    probe_template = (
        "from wbt_ros.fitting.report.markdown_template import Blocks; "
        "print(len(Blocks.packaged('reproduction.md').names()))"
    )
    assert int(_run([bin_dir / "python", "-c", probe_template], work).stdout) > 10
    paths = _run([bin_dir / "python", "-m", "wbt_ros.paths"], work).stdout
    site = str(work / "venv")
    lines = paths.splitlines()
    assert len(lines) >= 6 and "(missing)" not in paths and all(site in line for line in lines), paths
    probe = (
        "import importlib.metadata as m, wbt_ros, wbt_ros.paths as p; "
        "print(wbt_ros.__file__); print(m.version('wbt_ros'), wbt_ros.__version__)"
    )
    where, versions = _run([bin_dir / "python", "-c", probe], work).stdout.splitlines()
    assert where.startswith(site) and not where.startswith(str(REPO_ROOT))
    installed_version, module_version = versions.split()
    assert installed_version == module_version and f"-{module_version}-" in wheel.name
    assert _run([bin_dir / "wbt", "--version"], work).stdout.strip() == f"wbt_ros {module_version}"


def test_installed_wbt_replay_of_a_shipped_bag_matches_its_shipped_golden(installed):
    from wbt_ros.bags.golden_compare import rows_differ
    from wbt_ros.bags.replay_table import read_golden

    work, bin_dir, _ = installed
    [bags] = (work / "venv").glob("lib/python3*/site-packages/wbt_ros/shipped/bag_replays")
    _run([bin_dir / "wbt", "replay", bags / "trip_mixed", "--quiet", "--out", work / "trip.json"], work)
    assert (
        rows_differ(read_golden(work / "trip.json")["rows"], read_golden(bags / "trip_mixed.golden.json")["rows"]) == []
    )


def test_installed_wbt_node_reaches_ready_on_the_shipped_model_and_stops_on_sigint(installed):
    work, bin_dir, _ = installed
    env = _env(ROS_DOMAIN_ID=str(random.SystemRandom().randint(181, 230)), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    log = work / "node.log"
    with open(log, "w") as fh:
        proc = subprocess.Popen([str(bin_dir / "wbt-node")], cwd=work, stdout=fh, stderr=subprocess.STDOUT, env=env)
    try:
        text = wait_ready(log.read_text, proc, timeout=120)
        assert str(work / "venv") in text and "default_model.yaml" in text  # the shipped model, from site-packages
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=30) == 0, log.read_text()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert "Traceback" not in log.read_text()


def test_installed_wbt_demo_completes(installed):
    work, bin_dir, _ = installed
    env = {k: v for k, v in _env().items() if k != "ROS_DOMAIN_ID"}
    proc = subprocess.run(
        [str(bin_dir / "wbt"), "demo", "--rate", "10"], cwd=work, capture_output=True, text=True, timeout=300, env=env
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "bit for bit" in proc.stdout and "Traceback" not in proc.stderr
    assert "scooter_action: unyield" in proc.stdout


def test_installed_wbt_build_msgs_builds_wbt_msgs_into_the_venv_from_the_wheel(installed):
    """What a pip user runs for the typed interface: the wheel's copy of interfaces/wbt_msgs,
    built with the machine's cmake/g++ into the wheel's venv, then cached."""
    if not all(shutil.which(tool) for tool in ("cmake", "make", "c++")):
        pytest.skip("cmake, make or c++ is missing: wbt_msgs cannot be built here")
    work, bin_dir, _ = installed
    probe = [bin_dir / "python", "-c", "import wbt_msgs.msg as m; print(m.__file__)"]
    assert subprocess.run(probe, cwd=work, capture_output=True).returncode != 0  # not in the wheel
    first = _run([bin_dir / "wbt", "build-msgs"], work, timeout=1200)
    assert "wbt_msgs built and installed in" in first.stdout, first.stdout
    assert _run(probe, work).stdout.startswith(str(work / "venv"))
    again = _run([bin_dir / "wbt", "build-msgs"], work, timeout=600)
    assert "wbt_msgs already built" in again.stdout, again.stdout
