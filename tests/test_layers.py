"""The package's folders are its pipeline: each layer imports only from the layers before it.

spec -> model -> tasks -> levels -> codegen -> runtime -> sim, then the passes that
chain the stages (the pipeline, the comparison), then the tools built on them (studio,
sweep). The cross-cutting modules (errors, files, outdir, resources) may be imported by
any layer; only the entry points (the command line: ``taskdsl.cli`` and each command's
``cli`` module, and ``__init__``) import from everywhere. The
package root itself (``from taskdsl import __version__``) is lazy and may be imported anywhere.
An import inside a function counts for the layers too (it still makes the stage depend on
a later one) but not for cycles (it does not run at import time).
"""

from __future__ import annotations

import ast
from pathlib import Path

import taskdsl

PACKAGE = Path(taskdsl.__file__).parent
LAYERS = ("spec", "model", "tasks", "levels", "codegen", "runtime", "sim", "pipeline", "comparison", "studio", "sweep")
CROSS_CUTTING = {"errors", "files", "outdir", "resources"}
ENTRY_POINTS = {"__init__", "__main__", "cli"}


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: Path, top_level: bool) -> set[str]:
    """The taskdsl modules ``path`` imports (``top_level``: when it is imported, not inside functions)."""
    found: set[str] = set()
    tree = ast.parse(path.read_text(encoding="utf-8"))
    for node in tree.body if top_level else ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.add(node.module)
            found.update(f"{node.module}.{alias.name}" for alias in node.names)
    return {name for name in found if name == "taskdsl" or name.startswith("taskdsl.")}


def _modules(top_level: bool) -> dict[str, set[str]]:
    modules = {_module_name(path): _imports(path, top_level) for path in PACKAGE.rglob("*.py")}
    # Keep only names that are modules (``from taskdsl.levels import Hierarchy`` is the package).
    return {name: {imp for imp in imports if imp in modules} for name, imports in modules.items()}


def _part(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def test_each_layer_imports_only_from_the_layers_before_it():
    wrong = []
    for module, imports in _modules(top_level=False).items():
        part = _part(module)
        if part in ENTRY_POINTS or module.endswith(".cli"):
            continue
        for imported in imports:
            target = _part(imported)
            if imported == "taskdsl" or target in CROSS_CUTTING or target == part:
                continue
            if part in CROSS_CUTTING:
                wrong.append(f"{module} (cross-cutting) imports {imported}")
            elif target in ENTRY_POINTS or LAYERS.index(target) > LAYERS.index(part):
                wrong.append(f"{module} ({part}) imports {imported} ({target})")
    assert not wrong, "\n".join(sorted(wrong))


def test_no_import_cycle():
    graph = _modules(top_level=True)
    cycles = []
    state: dict[str, int] = {}  # 1: on the current path, 2: done

    def visit(module: str, path: list[str]) -> None:
        state[module] = 1
        for imported in sorted(graph[module]):
            if imported == module or imported.startswith(module + "."):
                continue  # a package importing its own submodules is not a cycle
            if state.get(imported) == 1:
                cycles.append(" -> ".join([*path[path.index(imported) :], imported]))
            elif imported not in state:
                visit(imported, [*path, imported])
        state[module] = 2

    for module in sorted(graph):
        if module not in state:
            visit(module, [module])
    assert not cycles, "\n".join(cycles)
