"""The strategy registry: one place registers every strategy, no import cycle, every template on the core."""

from __future__ import annotations

import ast
import dataclasses
import subprocess
import sys
from pathlib import Path

import pytest

from taskdsl import pipeline
from taskdsl.errors import SpecError
from taskdsl.levels import STRATEGIES, Strategy, register, strategy_of
from taskdsl.resources import codegen_dir
from tests.conftest import ROOT, SPECS

LEVELS = ROOT / "taskdsl" / "levels"


def imports_of(path: Path) -> set[str]:
    """The taskdsl.levels modules that ``path`` imports at module level (the package itself as
    ``taskdsl.levels``); imports under ``if TYPE_CHECKING:`` do not run and are left out."""
    found: set[str] = set()
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("taskdsl.levels"):
            if node.module == "taskdsl.levels":
                found |= {f"taskdsl.levels.{a.name}" for a in node.names if (LEVELS / f"{a.name}.py").exists()}
                if any(not (LEVELS / f"{a.name}.py").exists() for a in node.names):
                    found.add("taskdsl.levels")
            else:
                found.add(node.module)
        elif isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.startswith("taskdsl.levels")}
    return found


def test_levels_modules_import_without_a_cycle():
    graph = {
        ("taskdsl.levels" if path.stem == "__init__" else f"taskdsl.levels.{path.stem}"): imports_of(path)
        for path in LEVELS.glob("*.py")
    }
    # The package imports its modules; a module importing the package back would be a cycle.
    state: dict[str, str] = {}

    def visit(module: str, trail: tuple[str, ...]) -> None:
        if state.get(module) == "done":
            return
        assert state.get(module) != "open", f"import cycle: {' -> '.join((*trail, module))}"
        state[module] = "open"
        for target in sorted(graph.get(module, ())):
            visit(target, (*trail, module))
        state[module] = "done"

    for module in sorted(graph):
        visit(module, ())


@pytest.mark.parametrize("module", ["strategy", "hqp", "ghc", "reverse_priority", "cascade", "hierarchy"])
def test_each_module_imports_first_in_a_fresh_interpreter(module):
    code = f"import taskdsl.levels.{module}; from taskdsl.levels import STRATEGIES; print(','.join(STRATEGIES))"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False, cwd=ROOT)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "cascade,ghc,hqp,reverse_priority"


def test_registration_happens_only_in_the_package_init():
    for path in LEVELS.glob("*.py"):
        calls = [
            node
            for node in ast.walk(ast.parse(path.read_text()))
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "register"
        ]
        assert not calls or path.name == "__init__.py", f"{path.name} registers a strategy"


@pytest.mark.parametrize("name", sorted(STRATEGIES))
def test_every_template_is_on_the_shared_core(name):
    text = (codegen_dir() / "templates" / STRATEGIES[name].template).read_text()
    assert '{% include "_core.c.j2" %}' in text
    assert text.rstrip().endswith('{% include "_step_call.c.j2" %}')
    # The task data comes from the core only: no template calls the problem function itself.
    assert "_problem(" not in text


def test_a_second_strategy_of_a_registered_name_is_refused():
    with pytest.raises(ValueError, match="'hqp' is registered already"):
        register(Strategy("hqp", "cascade.c.j2"))
    assert register(STRATEGIES["hqp"]) is STRATEGIES["hqp"]  # the same one again is harmless


def test_an_unregistered_strategy_is_a_located_error_listing_the_registered_ones():
    spec = pipeline.load(SPECS / "table2_point_to_point.yaml")
    spec = dataclasses.replace(spec, controller=dataclasses.replace(spec.controller, strategy="mine"))
    with pytest.raises(SpecError) as info:
        strategy_of(spec)
    message = str(info.value)
    assert "table2_point_to_point.yaml:" in message
    assert "strategy 'mine' is not available; available: cascade, ghc, hqp, reverse_priority" in message
