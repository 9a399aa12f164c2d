"""The two imports that climbed back up are gone (read from the source with ``ast``, function-local
imports included): the simulation does not import the offline fitting side, and the node does not
import the bag tools (both use :mod:`wbt_ros.ros_session`, below them)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE_DIR = Path(__file__).resolve().parents[1] / "wbt_ros"


def _imports(folder: str) -> set[tuple[str, str]]:
    """(file, imported module as written, relative dots resolved to 'wbt_ros.') of ``folder``."""
    found = set()
    for path in sorted((PACKAGE_DIR / folder).rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom):
                depth = len(path.relative_to(PACKAGE_DIR).parts) - 1  # packages between wbt_ros and the file
                base = "wbt_ros" if node.level and node.level > depth else ""
                if node.level and node.level <= depth:
                    parts = path.relative_to(PACKAGE_DIR.parent).parts[: -node.level]
                    base = ".".join(parts)
                found.add((path.name, f"{base}.{node.module}" if base else str(node.module)))
            elif isinstance(node, ast.Import):
                found.update((path.name, alias.name) for alias in node.names)
    return found


@pytest.mark.parametrize(("folder", "forbidden"), [("simulation", "wbt_ros.fitting"), ("node", "wbt_ros.bags")])
def test_no_import_climbs_back_up(folder, forbidden):
    climbing = sorted(f"{name}: {module}" for name, module in _imports(folder) if module.startswith(forbidden))
    assert climbing == [], f"wbt_ros/{folder} imports {forbidden}: {climbing}"
