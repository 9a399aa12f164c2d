"""The house of wbt_ros/fitting/: its subpackages, their layers, no cycles, no hidden imports.

The offline side is grouped by concept into subpackages that form layers (:data:`LAYERS`, lowest
first, the order of docs/contributing.md's layout table): a module imports from its own
subpackage and from earlier layers only, so nothing climbs back up.  The graph is read from the
source with ``ast`` (nothing is imported), so a function-local import counts too: such an import
only defers a cycle to the first call.
"""

from __future__ import annotations

import ast
import importlib
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGE_DIR = REPO / "wbt_ros"
FITTING = "wbt_ros.fitting"
FITTING_DIR = PACKAGE_DIR / "fitting"
#: The subpackages of wbt_ros/fitting/, lowest layer first: each may import from itself and the
#: ones before it, never from one after it.
LAYERS = ("data", "estimators", "crossval", "baselines", "paper", "selection", "evaluation", "off_policy", "report")
#: What the offline side never imports: the node, its bags and its command line sit above it.
NOT_FROM_FITTING = ("wbt_ros.node", "wbt_ros.bags", "wbt_ros.cli", "msg_adapters")


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE_DIR.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for p in sorted(PACKAGE_DIR.rglob("*.py"))}


def _imported_names(node: ast.AST, module: str, is_package: bool) -> list[str]:
    """The dotted names one import statement may load (a module, or a module of a package)."""
    if isinstance(node, ast.Import):
        return [alias.name for alias in node.names]
    assert isinstance(node, ast.ImportFrom)
    if node.level:
        base = module.split(".") if is_package else module.split(".")[:-1]
        base = base[: len(base) - node.level + 1]
        target = ".".join(base + ([node.module] if node.module else []))
    else:
        target = node.module or ""
    return [target] + [f"{target}.{alias.name}" for alias in node.names]


def import_graph() -> dict[str, set[str]]:
    """Module -> the wbt_ros modules it imports anywhere in its source (module level or not)."""
    modules = _modules()
    graph = {}
    for name, path in modules.items():
        deps = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import | ast.ImportFrom):
                deps.update(n for n in _imported_names(node, name, path.name == "__init__.py") if n in modules)
        # importing a.b.c runs a.b's __init__ first: an edge to it, unless the importer lives in a.b
        deps |= {
            parent
            for dep in list(deps)
            for parent in _parents(dep)
            if parent in modules and not name.startswith(parent + ".")
        }
        deps.discard(name)
        graph[name] = deps
    return graph


def _parents(module: str) -> list[str]:
    parts = module.split(".")
    return [".".join(parts[:n]) for n in range(1, len(parts))]


def _layer(module: str) -> str | None:
    """The fitting subpackage a module belongs to (None outside wbt_ros.fitting.<sub>)."""
    parts = module.split(".")
    return parts[2] if module.startswith(FITTING + ".") and len(parts) > 2 else None


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found = []
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = len(index)
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph[child]))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.append(member)
                    if member == node:
                        break
                if len(component) > 1:
                    found.append(sorted(component))
    return found


def test_the_cycle_finder_finds_a_cycle_through_three_modules_and_ignores_a_chain():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": {"c"}, "c": set()}) == []


def test_the_graph_sees_relative_and_function_local_imports():
    graph = import_graph()
    # module level, relative: the baselines' features use the engine's kernel numbering
    assert "wbt_ros.engine.kernel_layout" in graph["wbt_ros.fitting.baselines.features"]
    # ``from . import metrics as M`` names the module, not only the package
    assert "wbt_ros.fitting.crossval.metrics" in graph["wbt_ros.fitting.crossval.scoring"]


def test_fitting_is_the_subpackages_of_the_layers_and_nothing_else():
    subpackages = sorted(p.parent.name for p in FITTING_DIR.glob("*/__init__.py"))
    assert subpackages == sorted(LAYERS)
    top = sorted(p.name for p in FITTING_DIR.glob("*.py"))
    assert top == ["__init__.py"], f"modules at the top of wbt_ros/fitting/ (put them in a subpackage): {top}"
    nested = sorted(str(p.relative_to(FITTING_DIR)) for p in FITTING_DIR.glob("*/*/*.py"))
    assert nested == [], f"one level of subpackages only: {nested}"


def test_no_fitting_module_imports_from_a_later_layer():
    climbs = [
        f"{module} -> {dep}"
        for module, deps in import_graph().items()
        if _layer(module)
        for dep in deps
        if _layer(dep) and LAYERS.index(_layer(dep)) > LAYERS.index(_layer(module))
    ]
    assert climbs == [], "imports that climb back up the layers of wbt_ros/fitting/:\n" + "\n".join(climbs)


def test_the_layer_checker_sees_a_climb():
    assert _layer("wbt_ros.fitting.report.text") == "report"
    assert _layer("wbt_ros.fitting") is None and _layer("wbt_ros.engine.batch") is None
    graph = import_graph()
    # report is the top layer: it reads the evaluation, the off-policy estimates and the data
    assert "wbt_ros.fitting.evaluation.evaluate" in graph["wbt_ros.fitting.report.reproduction"]
    assert LAYERS.index("report") > LAYERS.index("evaluation") > LAYERS.index("data")


def test_the_offline_side_imports_nothing_of_the_node_bags_or_cli():
    offenders = [
        f"{module} -> {dep}"
        for module, deps in import_graph().items()
        if module.startswith(FITTING)
        for dep in deps
        if dep.startswith(NOT_FROM_FITTING)
    ]
    assert offenders == []


def test_the_fitting_init_files_import_nothing():
    """So importing one light module (data.event_log) loads only what it needs, and a public name
    has one home: the module docs/fitting.md names."""
    importing = [
        str(p.relative_to(REPO))
        for p in sorted(FITTING_DIR.rglob("__init__.py"))
        if any(isinstance(n, ast.Import | ast.ImportFrom) for n in ast.walk(ast.parse(p.read_text(encoding="utf-8"))))
    ]
    assert importing == []


def _layout_rows() -> dict[str, str]:
    """docs/contributing.md's layout table: path -> what it holds."""
    text = (REPO / "docs" / "contributing.md").read_text(encoding="utf-8")
    section = text.split("## Repository layout", 1)[1].split("\n## ", 1)[0]
    rows = [line.split("|") for line in section.splitlines() if line.startswith("| `")]
    return {row[1].strip().strip("`"): row[2] for row in rows}


def test_the_contributing_layout_lists_the_layers_in_order_and_names_every_module():
    rows = _layout_rows()
    listed = [path.split("/")[2] for path in rows if path.startswith("wbt_ros/fitting/") and path.count("/") == 3]
    assert listed == list(LAYERS), "docs/contributing.md's layout rows for wbt_ros/fitting/ must follow LAYERS"
    unnamed = [
        str(p.relative_to(REPO))
        for sub in LAYERS
        for p in sorted((FITTING_DIR / sub).glob("*.py"))
        if p.name != "__init__.py" and f"`{p.name}`" not in rows[f"wbt_ros/fitting/{sub}/"]
    ]
    assert unnamed == [], "modules docs/contributing.md's layout section does not name"
    named = {
        (sub, name.strip("`"))
        for sub in LAYERS
        for name in rows[f"wbt_ros/fitting/{sub}/"].split()
        if name.strip("`(),;").endswith(".py")
    }
    missing = [
        f"{sub}/{name.strip('`(),;')}"
        for sub, name in sorted(named)
        if not (FITTING_DIR / sub / name.strip("`(),;")).exists()
    ]
    assert missing == [], f"docs/contributing.md names modules that do not exist: {missing}"


def _public_api() -> list[tuple[str, list[str]]]:
    """docs/fitting.md's public API table: (module, names)."""
    text = (REPO / "docs" / "fitting.md").read_text(encoding="utf-8")
    section = text.split("## Where the code lives", 1)[1].split("\n## ", 1)[0]
    out = []
    for line in section.splitlines():
        cells = [c.strip() for c in line.split("|")]
        if len(cells) == 5 and cells[2].startswith("`wbt_ros.fitting."):
            out.append((cells[2].strip("`"), [n.strip().strip("`") for n in cells[3].split(",")]))
    return out


def test_every_public_name_is_importable_from_the_module_docs_fitting_names():
    pytest.importorskip("pandas", reason="pandas (optional group 'fit') is not installed")
    api = _public_api()
    assert len(api) > 20 and {module.split(".")[2] for module, _ in api} == set(LAYERS)
    missing = [f"{m}.{n}" for m, names in api for n in names if not hasattr(importlib.import_module(m), n)]
    assert missing == [], f"docs/fitting.md names these, their modules do not have them: {missing}"


def test_fitting_modules_import_each_other_without_a_cycle():
    fitting_cycles = [c for c in cycles(import_graph()) if any(m.startswith(FITTING) for m in c)]
    assert fitting_cycles == [], f"import cycles through wbt_ros/fitting/: {fitting_cycles}"


def test_the_kernel_layout_lives_with_the_engine_and_knows_nothing_of_fitting():
    graph = import_graph()
    assert not any(m.startswith(FITTING) for m in graph["wbt_ros.engine.kernel_layout"])
    assert "wbt_ros.engine.kernel_layout" in graph["wbt_ros.fitting.data.event_arrays"]


def _local_imports_without_a_reason(path: Path) -> list[str]:
    """Imports inside functions whose line, or the comment above its group of imports, gives no reason.

    A reason is a comment saying ``local`` (e.g. ``# local: matplotlib only when drawing``).
    """
    lines = path.read_text(encoding="utf-8").splitlines()
    found = []
    for node in ast.walk(ast.parse("\n".join(lines))):
        if not isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            continue
        for sub in ast.walk(node):
            if not isinstance(sub, ast.Import | ast.ImportFrom):
                continue
            n = sub.lineno - 1
            reason = "# local" in lines[n]
            while not reason and n > 0:
                n -= 1
                above = lines[n].strip()
                if above.startswith("#"):
                    reason = "local" in above
                elif not above.startswith(("import ", "from ")):
                    break
            if not reason:
                found.append(f"{path.relative_to(REPO)}:{sub.lineno}: {lines[sub.lineno - 1].strip()}")
    return found


def test_fitting_modules_import_at_the_top_unless_a_comment_says_why_not():
    paths = sorted(FITTING_DIR.rglob("*.py"))
    assert len(paths) > 40
    offenders = [hit for path in paths for hit in _local_imports_without_a_reason(path)]
    assert offenders == [], "function-local imports without a reason:\n" + "\n".join(offenders)
    dunder = [p.name for p in paths if "__import__(" in p.read_text(encoding="utf-8")]
    assert dunder == []


def test_what_a_light_install_imports_from_fitting_loads_neither_pandas_nor_matplotlib():
    """cli/common.py and `wbt simulate` import these without the 'fit' extra (the reason for
    event_log's and figures' local imports)."""
    code = (
        "import sys, wbt_ros.fitting.data.event_log, wbt_ros.simulation.figure, wbt_ros.cli.common; "
        "print(sorted(m for m in ('pandas', 'matplotlib', 'scipy', 'pgmpy') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout + out.stderr


def test_no_fitting_file_passes_400_lines_and_no_function_60():
    """The house rule (docs/contributing.md: split by idea), held for the offline side."""
    too_long = []
    for path in sorted(FITTING_DIR.rglob("*.py")):
        text = path.read_text(encoding="utf-8")
        if len(text.splitlines()) > 400:
            too_long.append(f"{path.relative_to(REPO)}: {len(text.splitlines())} lines")
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef) and node.end_lineno - node.lineno >= 60:
                too_long.append(
                    f"{path.relative_to(REPO)}:{node.lineno}: {node.name} {node.end_lineno - node.lineno + 1} lines"
                )
    assert too_long == [], "split by idea:\n" + "\n".join(too_long)
