"""The shipped files are found wherever the package runs from (source tree or editable here;
the installed wheel in tests/test_installed_wheel.py), and there is one version."""

import re
import subprocess
import sys
from pathlib import Path

import wbt_ros
from wbt_ros import paths

REPO_ROOT = Path(__file__).resolve().parents[1]


def test_shipped_files_exist_and_come_from_the_source_tree_when_not_installed():
    for path in (
        paths.DEFAULT_MODEL,
        paths.PARAMS_FILE,
        paths.DEMO_BAG / "metadata.yaml",
        paths.DEMO_BAG / "demo_0.mcap",
        paths.BAG_DIR / "demo.golden.json",
    ):
        assert path.is_file(), path
    if not (Path(wbt_ros.__file__).parent / paths.SHIPPED_PACKAGE_DIR).is_dir():  # source tree / editable
        assert paths.PARAMS_DIR == REPO_ROOT / "params" and paths.BAG_DIR == REPO_ROOT / "bag_replays"


def test_python_m_wbt_ros_paths_lists_them_from_a_plain_source_tree(tmp_path):
    """No install at all: PYTHONPATH pointing at the checkout, run from elsewhere."""
    proc = subprocess.run(
        [sys.executable, "-m", "wbt_ros.paths"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        env={"PYTHONPATH": str(REPO_ROOT), "PATH": "/usr/bin:/bin"},
        timeout=60,
    )
    assert proc.returncode == 0, proc.stderr
    assert "(missing)" not in proc.stdout and f"{REPO_ROOT / 'params' / 'default_model.yaml'}" in proc.stdout


def test_one_version_source():
    """setup.py reads wbt_ros.__version__ (pyproject has no [project] table: colcon could not
    read it); package.xml must say the same (the copy ROS tools read; see
    test_package_xml_and_changelog_agree_with_the_version)."""
    import tomllib

    doc = tomllib.loads((REPO_ROOT / "pyproject.toml").read_text())
    assert "project" not in doc
    setup_text = (REPO_ROOT / "ros" / "wbt_ros" / "setup.py").read_text()
    assert "version=VERSION" in setup_text and '__version__ = "([^"]+)"' in setup_text
    assert 'version="' not in setup_text and "version='" not in setup_text
    assert re.fullmatch(r"\d+\.\d+\.\d+", wbt_ros.__version__)


def test_package_xml_and_changelog_agree_with_the_version():
    """The two places that must repeat the version: package.xml (colcon and rosdep cannot run
    Python) and the CHANGELOG's newest release heading (entries since then sit under Unreleased)."""
    from xml.etree import ElementTree

    assert (
        ElementTree.parse(REPO_ROOT / "ros" / "wbt_ros" / "package.xml").getroot().findtext("version")
        == wbt_ros.__version__
    )
    releases = re.findall(r"^## \[(\d+\.\d+\.\d+)\]", (REPO_ROOT / "CHANGELOG.md").read_text(), re.M)
    assert releases and releases[0] == wbt_ros.__version__, f"newest CHANGELOG release {releases[:1]}"
