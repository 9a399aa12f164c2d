"""What a new user meets in the first hour (issue 31), the parts that need no ROS graph: the
ROS wheels' CMake fix run from its file in an underlay without ``wbt``, the default other road
user named one way, and the wording that described the node as it was before the journal.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from wbt_ros.interface_build import WHEEL_BUILD_INCLUDES
from wbt_ros.paths import REPO_ROOT
from wbt_ros.timeline import road_user_label


def test_patch_cmake_only_runs_from_the_file_where_wbt_ros_cannot_be_imported(tmp_path):
    """A ROS underlay has the ROS wheels and numpy, not wbt: the documented form is the file."""
    prefix = tmp_path / "venv"
    (prefix / "bin").mkdir(parents=True)
    (prefix / "bin" / "python").symlink_to(sys.executable)
    cmake = prefix / "share" / "rosidl_generator_py" / "cmake" / "x.cmake"
    cmake.parent.mkdir(parents=True)
    cmake.write_text("".join(f"set(X {old})\n" for old, _ in WHEEL_BUILD_INCLUDES))
    block = tmp_path / "block"
    block.mkdir()
    (block / "sitecustomize.py").write_text(
        "import sys\nsys.modules['wbt_ros'] = None\nsys.modules['msg_adapters'] = None\n"
    )
    script = tmp_path / "src" / "wbt_ros" / "wbt_ros" / "interface_build.py"  # as in a colcon workspace
    script.parent.mkdir(parents=True)
    script.write_text((REPO_ROOT / "wbt_ros" / "interface_build.py").read_text())
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    env["PYTHONPATH"] = str(block)
    cmd = [sys.executable, "src/wbt_ros/wbt_ros/interface_build.py", "--patch-cmake-only", "--prefix", str(prefix)]
    proc = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "pointed 1 CMake file(s)" in proc.stdout
    assert not any(old in cmake.read_text() for old, _ in WHEEL_BUILD_INCLUDES)
    again = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
    assert again.returncode == 0 and "pointed 0 CMake file(s)" in again.stdout  # idempotent
    bad = subprocess.run([*cmd[:3], "--prefix", str(tmp_path)], cwd=tmp_path, env=env, capture_output=True, text=True)
    assert bad.returncode == 2 and "not a venv" in bad.stderr and "Traceback" not in bad.stderr
    docs = (REPO_ROOT / "docs" / "node.md").read_text()
    assert "python3 src/wbt_ros/wbt_ros/interface_build.py --patch-cmake-only" in docs


def test_the_default_other_road_user_reads_as_the_messages_carry_it():
    assert road_user_label("") == road_user_label(None) == "'' (the default)"
    assert road_user_label("bus-3") == "'bus-3'"


def test_no_doc_still_describes_the_node_before_its_journal():
    yaml_text = (REPO_ROOT / "params" / "scooter.yaml").read_text()
    comment = yaml_text.split("state_file:", 1)[0].rsplit("\n\n", 1)[1]
    assert "journal" in comment and "snapshot" in comment and "(JSON)" not in comment
    contributing = (REPO_ROOT / "docs" / "contributing.md").read_text()
    assert "does not use it yet" not in contributing
    performance = (REPO_ROOT / "docs" / "performance.md").read_text()
    assert "handles inputs one at a time" not in performance
    journal_doc = (REPO_ROOT / "wbt_ros" / "durable" / "timeline_log.py").read_text()
    assert "657" not in journal_doc and "benchmarks/journal_record_size.py" in journal_doc


def test_the_journal_sizes_in_the_docstring_are_what_the_benchmark_prints():
    proc = subprocess.run(
        [sys.executable, str(REPO_ROOT / "benchmarks" / "journal_record_size.py")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    if proc.returncode and "wbt_msgs" in proc.stderr:
        import pytest

        pytest.skip("wbt_msgs is not built here: the benchmark reads a real InteractionEvent")
    assert proc.returncode == 0, proc.stderr
    first = proc.stdout.splitlines()[0]
    doc = " ".join((REPO_ROOT / "wbt_ros" / "durable" / "timeline_log.py").read_text().split())
    one = first.split("one input ")[1].split(" bytes")[0]
    per_record = first.split(", ")[-1].split(" inputs")[0]
    assert f"is {one} bytes of compact JSON" in doc and f"{per_record} in the first" in doc, (first, doc[:400])


def test_setup_cost_measures_an_existing_venv():
    venv = Path(sys.prefix)
    proc = subprocess.run(
        [sys.executable, str(REPO_ROOT / "benchmarks" / "setup_cost.py"), "--venv", str(venv)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("date: ") and "\nvenv: " in proc.stdout and " MB (" in proc.stdout
