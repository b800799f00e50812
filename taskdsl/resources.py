"""Where the non-Python parts of taskdsl live once installed, and the cache of build products.

The C side (``codegen/``) and the MuJoCo assets (``sim/``) sit at the top of the repository
and are installed as data inside the package (see ``pyproject.toml``). What taskdsl builds
once per environment (the C++ bridge, the robot functions, DAQP, the simulation loop) lives
in :func:`cache_dir`, one folder per entry, filled by :func:`build_once` and checked against
the digests it recorded before anything in it is used.
"""

from __future__ import annotations

import fcntl
import hashlib
import importlib.util
import os
import shutil
import tempfile
from collections.abc import Callable, Iterable
from pathlib import Path

from taskdsl.errors import ToolchainError


def codegen_dir() -> Path:
    """The installed ``codegen/`` folder: C templates, the C++ bridge, vendored DAQP."""
    return _data_package("taskdsl._codegen")


def sim_dir() -> Path:
    """The installed ``sim/`` folder: MuJoCo scene assets."""
    return _data_package("taskdsl._sim")


def robots_dir() -> Path:
    """Built-in robot model files (URDF)."""
    return Path(__file__).parent / "model" / "robots"


def _data_package(name: str) -> Path:
    # Installed, the data folders are namespace packages inside taskdsl (no __init__.py):
    # ask the import system where they are. Run from a source checkout (the checkout's
    # taskdsl/ shadowing the installed mapping), they are the top-level folders beside it.
    try:
        spec = importlib.util.find_spec(name)
    except ImportError:
        spec = None
    if spec is not None and spec.submodule_search_locations:
        return Path(next(iter(spec.submodule_search_locations)))
    return Path(__file__).resolve().parent.parent / {"taskdsl._codegen": "codegen", "taskdsl._sim": "sim"}[name]


def cache_dir() -> Path:
    """Per-user cache of build products that outlive one compile ($TASKDSL_CACHE overrides)."""
    root = os.environ.get("TASKDSL_CACHE")
    return Path(root).expanduser() if root else Path.home() / ".cache" / "taskdsl"


#: The file in every cache entry that lists the sha256 of each of its files, written when the
#: entry is built and checked before any of them is used (see :func:`build_once`).
MANIFEST = "SHA256SUMS"
_MANIFEST_HEADER = "taskdsl cache entry "
_CLEAR_HINT = "delete that folder (taskdsl rebuilds it) or set TASKDSL_CACHE to another folder"


def build_once(final: Path, build: Callable[[Path], None], *, adopt: Callable[[Path], bool] | None = None) -> None:
    """Make ``final`` (a folder) hold a verified copy of what ``build(tmp)`` writes.

    ``build`` fills a fresh temporary folder, whose files are then listed with their sha256 in
    :data:`MANIFEST` and which is renamed into place, so no process sees a half-written entry;
    a lock file makes a second process wait for the first one's build instead of repeating
    it. An existing entry is used only if every file still matches the list and the list
    names this entry (a folder copied over another's does not); otherwise it is rebuilt
    (and the damaged copy deleted). Entries of taskdsl versions that wrote no list are
    rebuilt too, unless ``adopt(final)`` accepts them (then their digests are recorded as
    found; meant for entries that take minutes to build and that ``adopt`` can sanity-check).

    Raises:
        ToolchainError: the cache folder cannot be created or written (it is a file, or not
            writable); the message names the folder and how to fix it.
    """
    problem = damage(final)
    if problem is None:
        return
    try:
        final.parent.mkdir(parents=True, exist_ok=True)
        lock = open(final.parent / f".{final.name}.lock", "w")
    except OSError as exc:
        raise ToolchainError(_unwritable(final, exc, problem)) from None
    with lock:
        # A second process (CI beside a user) waits here instead of compiling the same thing
        # on the same two cores; the rename below still guards file systems without flock.
        fcntl.flock(lock, fcntl.LOCK_EX)
        problem = damage(final)
        if problem is None:
            return
        damaged = os.path.lexists(final)
        if problem == NO_MANIFEST and adopt is not None and adopt(final):
            try:
                _write_manifest(final, final.name)
            except OSError as exc:
                raise ToolchainError(_unwritable(final, exc, problem)) from None
            return
        try:
            tmp = Path(tempfile.mkdtemp(prefix=f".{final.name}.", dir=final.parent))
        except OSError as exc:
            raise ToolchainError(_unwritable(final, exc, problem)) from None
        try:
            try:
                build(tmp)
                _write_manifest(tmp, final.name)
            except OSError as exc:
                raise ToolchainError(
                    f"building the cache entry {final} failed ({exc}); check that {final.parent} is writable "
                    "and has free space, or set TASKDSL_CACHE to another folder"
                ) from None
            _move_into_place(tmp, final, damaged=damaged)
        finally:
            shutil.rmtree(tmp, ignore_errors=True)


def read_verified(entry: Path, names: Iterable[str]) -> dict[str, bytes]:
    """The bytes of some files of a cache entry, each checked against the entry's digest list.

    Reading and checking the same bytes (rather than checking, then letting a library open
    the file) leaves no window in which a file could change in between.

    Raises:
        ToolchainError: a file is missing, unreadable or does not match; names the folder.
    """
    contents: dict[str, bytes] = {}
    try:
        recorded = _read_manifest(entry)
        for name in names:
            contents[name] = (entry / name).read_bytes()
            if recorded is None or recorded.get(name, ("",))[0] != hashlib.sha256(contents[name]).hexdigest():
                raise ToolchainError(
                    f"{name} in the build cache entry {entry} changed after it was built (its sha256 no longer "
                    f"matches {MANIFEST}); {_CLEAR_HINT}"
                )
    except OSError as exc:
        raise ToolchainError(f"cannot read the build cache entry {entry} ({exc}); {_CLEAR_HINT}") from None
    return contents


#: What :func:`damage` says of an entry built by a taskdsl that recorded no digests.
NO_MANIFEST = f"it has no {MANIFEST} (written by an older taskdsl)"


def damage(entry: Path) -> str | None:
    """What is wrong with a cache entry (missing, changed files, ...), or None if it is intact."""
    if not entry.exists():
        return "it does not exist"
    if not entry.is_dir():
        return "it is not a folder"
    try:
        if not (entry / MANIFEST).is_file():
            return NO_MANIFEST
        recorded = _read_manifest(entry)
        if recorded is None:
            return f"its {MANIFEST} is damaged or names another entry (a folder copied over this one?)"
        found = _files(entry)
        if set(found) != set(recorded):
            extra, missing = sorted(set(found) - set(recorded)), sorted(set(recorded) - set(found))
            return (
                f"its files differ from {MANIFEST} "
                f"(missing: {', '.join(missing) or 'none'}; unexpected: {', '.join(extra) or 'none'})"
            )
        for name, path in found.items():
            if _fingerprint(path) != recorded[name]:
                return f"{name} changed after it was built"
    except OSError as exc:
        return f"it cannot be read ({exc.strerror or exc})"
    return None


def _files(folder: Path) -> dict[str, Path]:
    return {
        p.relative_to(folder).as_posix(): p for p in sorted(folder.rglob("*")) if p.name != MANIFEST and not p.is_dir()
    }


def _fingerprint(path: Path) -> tuple[str, bool]:
    # The content, and whether it is executable: a bridge that lost its x bit would not run.
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest(), os.access(path, os.X_OK)


def _write_manifest(folder: Path, entry_name: str) -> None:
    lines = [f"# {_MANIFEST_HEADER}{entry_name}: sha256, executable (x) or not (-), file. DO NOT EDIT."]
    for name, path in _files(folder).items():
        digest, executable = _fingerprint(path)
        lines.append(f"{digest} {'x' if executable else '-'} {name}")
    (folder / MANIFEST).write_text("\n".join(lines) + "\n")


def _read_manifest(entry: Path) -> dict[str, tuple[str, bool]] | None:
    """{file: (sha256, executable)} of an entry; None if its list is unreadable or for another entry."""
    raw = (entry / MANIFEST).read_bytes()
    try:
        header, *rows = raw.decode("ascii").splitlines()
        if header.split(":")[0] != f"# {_MANIFEST_HEADER}{entry.name}":
            return None
        recorded: dict[str, tuple[str, bool]] = {}
        for row in rows:
            digest, mode, name = row.split(" ", 2)
            if len(digest) != 64 or mode not in ("x", "-"):
                return None
            recorded[name] = (digest, mode == "x")
        return recorded
    except ValueError:  # not ASCII, no header, a row without three fields
        return None


def _move_into_place(tmp: Path, final: Path, *, damaged: bool) -> None:
    """Rename the new entry ``tmp`` to ``final``, replacing ``final`` if it was ``damaged``."""
    if not damaged:
        try:
            # rename(2) of a folder onto an existing non-empty folder fails: if another
            # process (one without the lock) finished first, keep its copy (same inputs;
            # checked like any other when it is used).
            os.rename(tmp, final)
        except OSError as exc:
            if not final.is_dir():
                raise ToolchainError(
                    f"cannot create the build cache entry {final}: {exc.strerror or exc}; {_CLEAR_HINT}"
                ) from None
        return
    if not final.is_dir():
        raise ToolchainError(f"the build cache entry {final} is not a folder; {_CLEAR_HINT}")
    # A damaged entry that taskdsl made: set it aside, put the new one in its place, delete it.
    aside = Path(tempfile.mkdtemp(prefix=f".{final.name}.damaged.", dir=final.parent))
    try:
        os.rename(final, aside / final.name)
        os.rename(tmp, final)
    except OSError as exc:
        raise ToolchainError(
            f"cannot replace the damaged build cache entry {final} ({exc.strerror or exc}); {_CLEAR_HINT}"
        ) from None
    finally:
        shutil.rmtree(aside, ignore_errors=True)


def _unwritable(final: Path, exc: OSError, problem: str) -> str:
    folder = final.parent
    existing = next((p for p in (folder, *folder.parents) if p.exists()), None)
    if existing is not None and not existing.is_dir():
        what = f"{existing} is a file, not a folder"
    else:
        what = f"cannot write in {folder}: {exc.strerror or exc}"
    return (
        f"the build cache entry {final} must be built ({problem}), but {what}; "
        "set TASKDSL_CACHE to a writable folder (or make this one writable)"
    )
