"""The test categories cannot go stale: every test file has an entry in tests/conftest.py's
MODULE_MARKERS, every entry names a file (and test) that exists, and a file that starts ROS nodes
or processes carries ``ros`` / ``slow``, so ``pytest -m "not ros and not slow"`` (the inner loop)
never starts one.  A new file without an entry stops the whole run at collection, with the fix."""

from __future__ import annotations

import ast
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import conftest

TESTS = Path(__file__).resolve().parent
REPO = TESTS.parent
#: Text in a test file that means it starts a ROS node or joins DDS (the ros fixtures, rclpy itself).
STARTS_NODES = re.compile(
    r"\b(node_launch|node_factory|probe_factory|process_factory|RosSession|rclpy\.init|create_node)\b"
)
#: ... or starts a long-lived process: a node or replay subprocess, ros2 launch, a kill -9 loop.
STARTS_PROCESSES = re.compile(r"\b(process_factory|subprocess\.Popen|Launched|NodeProcess)\b")


def test_every_test_file_has_a_category_and_every_entry_a_file():
    files = {path.stem for path in TESTS.glob("test_*.py")}
    modules = {key.split("::")[0] for key in conftest.MODULE_MARKERS}
    assert files - modules == set(), conftest.missing_entry_message(sorted(files - modules))
    assert modules - files == set(), f"MODULE_MARKERS names test files that do not exist: {sorted(modules - files)}"
    for key in conftest.MODULE_MARKERS:
        if "::" in key:
            module, function = key.split("::")
            assert re.search(rf"^\s*def {function}\(", (TESTS / f"{module}.py").read_text(), re.M), key


def test_the_xdist_groups_name_test_files_and_the_first_groups_are_groups():
    """A renamed or merged file must not leave a group behind that no longer exists (its tests
    would silently lose their place in the schedule, benchmarks/suite_timeline.py)."""
    files = {path.stem for path in TESTS.glob("test_*.py")}
    assert set(conftest.XDIST_GROUPS) <= files, sorted(set(conftest.XDIST_GROUPS) - files)
    groups = (files - set(conftest.XDIST_GROUPS)) | set(conftest.XDIST_GROUPS.values())
    assert set(conftest.FIRST_GROUPS) <= groups, sorted(set(conftest.FIRST_GROUPS) - groups)
    assert len(set(conftest.FIRST_GROUPS)) == len(conftest.FIRST_GROUPS)


def test_categories_are_the_registered_markers():
    registered = {
        line.split(":")[0]
        for line in tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["pytest"]["ini_options"]["markers"]
    }
    assert set(conftest.CATEGORIES) <= registered
    for key, markers in conftest.MODULE_MARKERS.items():
        assert set(markers) <= set(conftest.CATEGORIES), key


def _test_functions(path: Path) -> dict[str, str]:
    """Each top-level test function of a file -> its source (decorators included)."""
    text = path.read_text()
    tree = ast.parse(text)
    return {
        node.name: "\n".join(text.splitlines()[node.lineno - 1 - len(node.decorator_list) : node.end_lineno])
        for node in tree.body
        if isinstance(node, ast.FunctionDef) and node.name.startswith("test_")
    }


def test_a_file_that_starts_nodes_or_processes_is_marked_so():
    for path in sorted(TESTS.glob("test_*.py")):
        if path.name == Path(__file__).name:
            continue  # names the patterns
        module = path.stem
        marks = set(conftest.MODULE_MARKERS.get(module, ()))
        for name, source in _test_functions(path).items():
            own = marks | set(conftest.MODULE_MARKERS.get(f"{module}::{name}", ()))
            if STARTS_NODES.search(source):
                assert "ros" in own, f"{path.name}::{name} starts ROS nodes: give it 'ros' in MODULE_MARKERS"
            if STARTS_PROCESSES.search(source):
                assert "slow" in own or "pytest.mark.slow" in source, (
                    f"{path.name}::{name} starts processes: give it 'slow' in MODULE_MARKERS (the module, or "
                    f'"{module}::{name}": ("slow",))'
                )


def test_a_new_test_file_without_a_category_stops_the_run_with_the_fix(tmp_path):
    shutil.copy(TESTS / "conftest.py", tmp_path / "conftest.py")
    (tmp_path / "test_brand_new.py").write_text("def test_nothing():\n    assert True\n")
    result = subprocess.run(
        [sys.executable, "-m", "pytest", "--collect-only", "-q", "-p", "no:cacheprovider", "-p", "no:xdist", "."],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
    )
    out = result.stdout + result.stderr
    assert result.returncode != 0, out
    assert 'add "test_brand_new": ("ros", "slow"),' in out, out


def test_each_xdist_worker_gets_its_own_ros_domain_within_1_to_101():
    for run_id in ("a", "b" * 32, "0123456789abcdef"):
        domains = [conftest._worker_domain(run_id, f"gw{i}") for i in range(8)]
        assert len(set(domains)) == 8, domains
        assert all(1 <= d <= conftest.DOMAIN_COUNT for d in domains), domains
    assert {conftest._worker_domain(str(i), "gw0") for i in range(2000)} == set(range(1, 102))
