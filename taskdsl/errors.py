"""Errors shared by every stage of the pipeline.

User mistakes are reported as :class:`SpecError` carrying one or more located
:class:`Diagnostic` lines (``file:line:col: what is wrong; what is allowed``). The CLI prints
them and exits with status 2; it never shows a traceback for them.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Location:
    """A place in a spec file (1-based line and column)."""

    file: str
    line: int = 0
    col: int = 0

    def __str__(self) -> str:
        if self.line <= 0:
            return self.file
        return f"{self.file}:{self.line}:{self.col}"


@dataclass(frozen=True)
class Diagnostic:
    location: Location | None
    message: str

    def __str__(self) -> str:
        return f"{self.location}: {self.message}" if self.location else self.message


class TaskdslError(Exception):
    """Base class of every error taskdsl raises on purpose."""


class SpecError(TaskdslError):
    """One or more located problems in a spec (or scene) given by the user."""

    def __init__(self, diagnostics: list[Diagnostic] | Diagnostic | str, location: Location | None = None):
        if isinstance(diagnostics, str):
            diagnostics = [Diagnostic(location, diagnostics)]
        elif isinstance(diagnostics, Diagnostic):
            diagnostics = [diagnostics]
        self.diagnostics: list[Diagnostic] = list(diagnostics)
        super().__init__("\n".join(str(d) for d in self.diagnostics))


class ToolchainError(TaskdslError):
    """A compiler, library or build step that taskdsl needs is missing or failed."""


class CompileError(TaskdslError):
    """Code generation or the C build failed for a valid spec (a bug or a toolchain problem)."""


class SimulationError(TaskdslError):
    """The simulation could not continue (e.g. it went unstable); the log so far is kept."""


class ConcurrentUseError(TaskdslError, RuntimeError):
    """A compiled Controller was called from a second thread while a call was running."""
