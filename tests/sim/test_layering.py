"""The simulation is a stage: it imports the stages before it, never the modules that cross
the stages (the pipeline, the comparison, the command line) or anything built on it."""

from __future__ import annotations

import ast
from pathlib import Path

import taskdsl.sim

SIM = Path(taskdsl.sim.__file__).parent
# The ``taskdsl sim`` command itself is part of the command line (it compiles, then simulates).
COMMAND_LINE = {"cli.py"}
CROSSING = ("taskdsl.pipeline", "taskdsl.comparison", "taskdsl.cli", "taskdsl.studio", "taskdsl.sweep")


def imported_modules(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
            names.update(f"{node.module}.{alias.name}" for alias in node.names)
    return names


def test_no_sim_module_imports_a_module_that_crosses_the_stages():
    offenders = {
        f"{path.name}: {name}"
        for path in sorted(SIM.glob("*.py"))
        if path.name not in COMMAND_LINE
        for name in imported_modules(path)
        if any(name == c or name.startswith(c + ".") for c in CROSSING)
    }
    assert offenders == set()
