"""The house of wbt_ros/engine/ and wbt_ros/timeline/: no import circle anywhere in wbt_ros/, the
filter never imports the timeline, and everything outside the timeline package uses it through
its interface (``wbt_ros.timeline``'s ``__all__``), never a module of it.

The graph is read from the source with ``ast`` (tests/test_fitting_imports.py's reader: nothing
is imported, a function-local import counts too).
"""

from __future__ import annotations

import ast
from pathlib import Path

from test_fitting_imports import PACKAGE_DIR, REPO, cycles, import_graph

TIMELINE = "wbt_ros.timeline"
ENGINE = "wbt_ros.engine"


def _package(module: str) -> str:
    return ".".join(module.split(".")[:2])


def module_graph() -> dict[str, set[str]]:
    """test_fitting_imports' graph without the edges to a module's own packages: ``from . import
    belief`` inside wbt_ros.engine names the package, whose ``__init__`` has run before any of
    its modules (not a circle)."""
    return {m: {d for d in deps if not m.startswith(d + ".")} for m, deps in import_graph().items()}


def test_no_module_of_wbt_ros_is_in_an_import_circle():
    known = [["wbt_ros.bags.bag_writer", "wbt_ros.bags.mcap_io"]]  # mcap_io's re-export shim (issue 27)
    assert [c for c in cycles(module_graph()) if c not in known] == []


def test_no_two_packages_of_wbt_ros_import_each_other_in_a_circle():
    graph = module_graph()
    packages: dict[str, set[str]] = {}
    for module, deps in graph.items():
        mine = _package(module)
        packages.setdefault(mine, set()).update(_package(d) for d in deps if _package(d) != mine)
    assert cycles(packages) == []


def test_the_engine_never_imports_the_timeline_or_the_node():
    for module, deps in module_graph().items():
        if module == ENGINE or module.startswith(ENGINE + "."):
            climbing = sorted(d for d in deps if _package(d) in (TIMELINE, "wbt_ros.node", "wbt_ros.durable"))
            assert climbing == [], f"{module} imports {climbing}"


def _from_imports(path: Path) -> list[tuple[int, str]]:
    """(line, absolute module) of every ``from X import`` in ``path`` (relative ones resolved)."""
    parts = path.relative_to(REPO).with_suffix("").parts
    package = parts[:-1] if parts[-1] != "__init__" else parts[:-1]
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = list(package[: len(package) - node.level + 1])
                name = ".".join(base + ([node.module] if node.module else []))
            else:
                name = node.module or ""
            out.append((node.lineno, name))
        elif isinstance(node, ast.Import):
            out.extend((node.lineno, alias.name) for alias in node.names)
    return out


def test_outside_the_timeline_package_only_its_interface_is_imported():
    offenders = []
    for root in (PACKAGE_DIR, REPO / "msg_adapters", REPO / "benchmarks"):
        for path in sorted(root.rglob("*.py")):
            if path.is_relative_to(PACKAGE_DIR / "timeline"):
                continue
            for line, name in _from_imports(path):
                if name.startswith(TIMELINE + "."):
                    offenders.append(f"{path.relative_to(REPO)}:{line}: {name}")
    assert offenders == []


def test_the_interfaces_are_listed_and_importable():
    import wbt_ros.engine as engine
    import wbt_ros.timeline as timeline

    for package in (engine, timeline):
        assert package.__all__ and all(hasattr(package, name) for name in package.__all__)
    contributing = (REPO / "docs" / "contributing.md").read_text(encoding="utf-8")
    for name in ("Timeline", "StampedEvent", "InsertResult", "Committed", "TripModels", "BeliefTracker"):
        assert f"`{name}`" in contributing, name
