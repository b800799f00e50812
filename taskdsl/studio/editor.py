"""The page's spec editor: validation of unsaved text, saving, and compiled builds by content.

Text is checked as ``taskdsl validate`` checks the file (the same passes, the same
messages, located in the spec's file name), without writing it anywhere. A save writes the
file atomically and compiles it into a build folder named by the text's digest, so going
back to an earlier version reuses its build.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from taskdsl import pipeline
from taskdsl.errors import Diagnostic, SpecError
from taskdsl.resources import cache_dir
from taskdsl.runtime import Controller
from taskdsl.spec import Spec
from taskdsl.spec.load import MAX_BYTES


def diagnostic_json(diagnostic: Diagnostic) -> dict[str, Any]:
    """A diagnostic for the page: its line and column (1-based; 0: not located) and the
    message exactly as ``taskdsl validate`` prints it."""
    loc = diagnostic.location
    return {
        "line": loc.line if loc else 0,
        "col": loc.col if loc else 0,
        "message": diagnostic.message,
        "text": str(diagnostic),
    }


@dataclass(frozen=True)
class Checked:
    """The outcome of checking a text: the spec, or the diagnostics."""

    spec: Spec | None
    diagnostics: tuple[Diagnostic, ...]


class SpecEditor:
    """Checks, saves and compiles versions of one spec file.

    Args:
        path: the spec file, as given on the command line (messages name it so).
        build_root: where the builds go, one folder per text digest.
    """

    def __init__(self, path: str, build_root: Path | None = None) -> None:
        self.path = path
        self.spec_name = Path(path).stem
        self.build_root = build_root or cache_dir() / "studio"
        self._controllers: dict[str, Controller] = {}

    def read(self) -> str:
        return Path(self.path).read_text(encoding="utf-8")

    def check(self, text: str) -> Checked:
        """The spec in ``text`` checked by every pass ``taskdsl validate`` runs."""
        if len(text.encode("utf-8")) > MAX_BYTES:
            return Checked(None, (Diagnostic(None, f"the spec is over {MAX_BYTES} bytes"),))
        try:
            spec = pipeline.loads(text, self.path)
            pipeline.validate(spec)
        except SpecError as exc:
            return Checked(None, tuple(exc.diagnostics))
        return Checked(spec, ())

    def save(self, text: str) -> None:
        """Writes ``text`` to the spec file atomically (a crash leaves the old file whole)."""
        target = Path(self.path)
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as handle:
                handle.write(text)
            if target.exists():
                os.chmod(tmp, target.stat().st_mode & 0o777)
            os.replace(tmp, target)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise

    def build(self, spec: Spec, text: str) -> Controller:
        """The compiled controller of ``text`` (reused when this text was compiled before).

        Raises:
            TaskdslError: the build failed (the compiler's message).
        """
        digest = hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]
        if digest not in self._controllers:
            folder = self.build_root / spec.name / digest
            self._controllers[digest] = pipeline.compile(spec, folder)
        return self._controllers[digest]

    def load(self) -> tuple[Spec, Controller]:
        """The file's spec and its controller (the studio's start).

        Raises:
            SpecError: the file does not validate (every message, located).
        """
        spec = pipeline.validate(self.path).spec  # as `taskdsl validate` reads the file
        return spec, self.build(spec, self.read())
