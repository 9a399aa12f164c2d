"""docs/contributing.md's repository layout table against what git tracks.

Every top-level entry and every member of ``wbt_ros/`` is named by some row (or by a row for a
folder inside it), the engine, node and fleet rows name each of their modules (the fitting rows are
held by tests/test_fitting_imports.py), and every path a row names exists.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def _layout_cells() -> tuple[set[str], str]:
    text = (REPO / "docs" / "contributing.md").read_text(encoding="utf-8")
    section = text.split("## Repository layout", 1)[1].split("\n## ", 1)[0]
    firsts: set[str] = set()
    for line in section.splitlines():
        if line.startswith("| `"):
            first = line.split("|")[1]
            firsts.update(p.rstrip("/") for p in re.findall(r"`([^`]+)`", first))
    return firsts, section


def _tracked() -> list[str]:
    if shutil.which("git") is None or not (REPO / ".git").exists():
        pytest.skip("not a git checkout: the layout is checked against git ls-files")
    out = subprocess.run(["git", "ls-files"], cwd=REPO, capture_output=True, text=True, check=True).stdout
    return [line for line in out.splitlines() if line]


def test_every_top_level_entry_and_wbt_ros_member_has_a_layout_row():
    firsts, _ = _layout_cells()
    files = _tracked()
    tops = {f.split("/")[0] for f in files}
    members = {"wbt_ros/" + f.split("/")[1] for f in files if f.startswith("wbt_ros/") and f.count("/") >= 1}
    members.discard("wbt_ros/__init__.py")
    missing = sorted(p for p in tops | members if p not in firsts and not any(f.startswith(p + "/") for f in firsts))
    assert missing == [], f"docs/contributing.md's layout table has no row for {missing}"


@pytest.mark.parametrize("package", ["wbt_ros/engine", "wbt_ros/node", "wbt_ros/fleet"])
def test_the_engine_node_and_fleet_rows_name_every_module(package):
    _, section = _layout_cells()
    row = next(line for line in section.splitlines() if line.startswith(f"| `{package}/`"))
    named = set(re.findall(r"`([a-z_]+\.py)`", row))
    modules = {Path(f).name for f in _tracked() if f.startswith(package + "/") and f.endswith(".py")}
    modules -= {"__init__.py", "__main__.py"}
    assert sorted(modules - named) == [], f"{package}/ modules the layout row does not name"
    assert sorted(named - modules) == [], f"{package}/ row names modules that do not exist"


def test_every_path_a_layout_row_names_exists():
    firsts, _ = _layout_cells()
    missing = sorted(p for p in firsts if "/" in p or "." in p if not (REPO / p).exists())
    assert missing == [], f"docs/contributing.md's layout table names paths that do not exist: {missing}"
