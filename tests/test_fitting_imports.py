"""The import graph of wbt_ros/fitting/: no cycles, and no hidden (function-local) imports.

Read from the source with ``ast`` (nothing is imported), so a cycle through a function-local
import counts too: such an import only defers the cycle to the first call.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parents[1] / "wbt_ros"
FITTING = "wbt_ros.fitting"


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
        deps.discard(name)
        graph[name] = deps
    return graph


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
                found.append(f"{path.name}:{sub.lineno}: {lines[sub.lineno - 1].strip()}")
    return found


def test_fitting_modules_import_at_the_top_unless_a_comment_says_why_not():
    fitting = PACKAGE_DIR / "fitting"
    offenders = [hit for path in sorted(fitting.glob("*.py")) for hit in _local_imports_without_a_reason(path)]
    assert offenders == [], "function-local imports without a reason:\n" + "\n".join(offenders)
    dunder = [p.name for p in sorted(fitting.glob("*.py")) if "__import__(" in p.read_text(encoding="utf-8")]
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
