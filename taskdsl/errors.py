"""Errors shared by every stage of the pipeline.

User mistakes are reported as :class:`SpecError` carrying one or more located
:class:`Diagnostic` lines (``file:line:col: what is wrong; what is allowed``). The CLI prints
them and exits with status 2; it never shows a traceback for them.

Each class of failure has its own exit status, the ``exit_code`` of its class here;
:data:`EXIT_CODES` lists them all (the CLI's ``--help`` and the README show that table).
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

    #: The CLI's exit status for this class of failure.
    exit_code = 1
    #: What the status means, for the table of :data:`EXIT_CODES`.
    exit_meaning = (
        "another failure the message explains (e.g. a folder that is not a compiled controller, "
        "a file that cannot be read or written); compare: a strategy did not run"
    )


class SpecError(TaskdslError):
    """One or more located problems in a spec (or scene) given by the user."""

    exit_code = 2
    exit_meaning = "the spec or the command line is wrong: file:line:col messages (or the usage)"

    def __init__(self, diagnostics: list[Diagnostic] | Diagnostic | str, location: Location | None = None):
        if isinstance(diagnostics, str):
            diagnostics = [Diagnostic(location, diagnostics)]
        elif isinstance(diagnostics, Diagnostic):
            diagnostics = [diagnostics]
        self.diagnostics: list[Diagnostic] = list(diagnostics)
        super().__init__("\n".join(str(d) for d in self.diagnostics))


class ToolchainError(TaskdslError):
    """A compiler, library or build step that taskdsl needs is missing or failed."""

    exit_code = 3
    exit_meaning = (
        "a tool taskdsl needs is missing: no C compiler ($CC, cc, gcc, clang), no g++ or headers for the bridge"
    )


class CompileError(TaskdslError):
    """Code generation or the C build failed for a valid spec (a bug or a toolchain problem)."""

    exit_code = 4
    exit_meaning = "the C build failed (the compiler's command and messages are printed)"


class SimulationError(TaskdslError):
    """The simulation cannot run as asked (e.g. ``--viewer`` without a display); the
    subclass :class:`SimulationUnstable` is a run that stopped on the way."""

    exit_code = 6
    exit_meaning = (
        "the simulation cannot run as asked: --viewer without a display, --video without a renderer or ffmpeg"
    )


class SimulationUnstable(SimulationError):
    """The simulation could not continue: it went unstable, or the controller returned a
    non-finite velocity; the log so far is kept (marked partial)."""

    exit_code = 5
    exit_meaning = (
        "the simulation went unstable or the controller returned a non-finite velocity; the partial log is written"
    )


class ClientSilent(TaskdslError):
    """``taskdsl serve``: the client stopped answering during the run; the arm held position."""


class ConcurrentUseError(TaskdslError, RuntimeError):
    """A compiled Controller was called from a second thread while a call was running."""


class InternalError(TaskdslError):
    """Not raised: the class of every unexpected exception (a bug), for its exit status."""

    exit_code = 70
    exit_meaning = "internal error, a bug in taskdsl: the traceback is printed; please report it"


class Interrupted(KeyboardInterrupt):
    """Ctrl-C stopped a run; ``.log`` (when set) is the partial log, already written."""

    exit_code = 130
    exit_meaning = "interrupted (Ctrl-C); a simulation writes its partial log first"


#: Every exit status of the CLI and its meaning, in order (0 is success).
EXIT_CODES: tuple[tuple[int, str], ...] = ((0, "success"),) + tuple(
    sorted(
        (cls.exit_code, cls.exit_meaning)
        for cls in (
            TaskdslError,
            SpecError,
            ToolchainError,
            CompileError,
            SimulationUnstable,
            SimulationError,
            InternalError,
            Interrupted,
        )
    )
)


def exit_code_of(exc: BaseException) -> int:
    """The CLI's exit status for ``exc``: its class's ``exit_code``; 1 for an ``OSError``
    (a file that cannot be written), 130 for Ctrl-C, 70 for anything else (a bug)."""
    if isinstance(exc, (TaskdslError, Interrupted)):
        return exc.exit_code
    if isinstance(exc, KeyboardInterrupt):
        return Interrupted.exit_code
    if isinstance(exc, OSError):
        return TaskdslError.exit_code
    return InternalError.exit_code


def exit_code_help() -> str:
    """The table of :data:`EXIT_CODES` as text (the CLI's ``--help`` epilog)."""
    return "exit status:\n" + "\n".join(f"  {code:>3}  {meaning}" for code, meaning in EXIT_CODES)
