"""Reading the files a user names (spec, URDF, meshes): regular files only, of bounded size.

A path may name anything: a folder, ``/dev/zero`` (endless), a FIFO (a read blocks until
someone writes), a file far too big. ``st_size`` says nothing about devices (it is 0), so
the size is bounded by reading at most ``limit + 1`` bytes, and anything but a regular
file is refused before it is opened for reading. Every refusal is a located
:class:`~taskdsl.errors.SpecError` that says what the path is.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from taskdsl.errors import Location, SpecError

_KINDS = (
    (stat.S_ISDIR, "a directory"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISFIFO, "a FIFO (named pipe)"),
    (stat.S_ISSOCK, "a socket"),
)


def read_user_file(path: str | os.PathLike[str], *, what: str, limit: int, loc: Location | None) -> bytes:
    """The bytes of a regular file of at most ``limit`` bytes.

    Args:
        path: the file.
        what: what the file is, for messages ("spec file", "robot file").
        limit: the largest size accepted, bytes.
        loc: where the path was given (the spec entry; or the file itself), for the error.

    Raises:
        SpecError: at ``loc``: the path does not exist, is not a regular file (a directory,
            a device, a FIFO, a socket), cannot be read, or holds more than ``limit`` bytes.
    """
    _regular_file_size(path, what, loc)
    try:
        # O_NONBLOCK: should a FIFO have replaced the file since the check, opening it does
        # not wait for a writer (fstat below then refuses it).
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
    except OSError as exc:
        raise _refusal(path, what, loc, exc.strerror or str(exc)) from None
    with os.fdopen(fd, "rb") as f:
        problem = _problem(os.fstat(fd).st_mode)
        if problem is not None:
            raise _refusal(path, what, loc, problem)
        try:
            data = f.read(limit + 1)
        except OSError as exc:
            raise _refusal(path, what, loc, exc.strerror or str(exc)) from None
    if len(data) > limit:
        raise _refusal(
            path, what, loc, f"it has more than {_size(limit)}; {what}s of at most {_size(limit)} are accepted"
        )
    return data


def check_user_file(path: str | os.PathLike[str], *, what: str, limit: int, loc: Location | None) -> None:
    """Refuse what another library would read from ``path`` if it is not a regular file of at
    most ``limit`` bytes (a regular file's ``st_size`` is its size).

    Raises:
        SpecError: as :func:`read_user_file`.
    """
    size = _regular_file_size(path, what, loc)
    if size > limit:
        raise _refusal(path, what, loc, f"it has {_size(size)}; {what}s of at most {_size(limit)} are accepted")


def problem_with(path: str | os.PathLike[str]) -> str | None:
    """Why ``path`` is not a regular file to read ("not found", "is a directory, ..."), or None.

    For checks that collect messages instead of raising (``taskdsl.spec.check``).
    """
    try:
        kind = _kind(os.stat(path).st_mode)
    except FileNotFoundError:
        return "not found"
    except OSError as exc:
        return f"cannot be read ({exc.strerror or exc})"
    return None if kind is None else f"is {kind}, not a regular file"


def _regular_file_size(path: str | os.PathLike[str], what: str, loc: Location | None) -> int:
    try:
        st = os.stat(path)
    except FileNotFoundError:
        if loc is not None and loc.file == os.fspath(path):
            raise _refusal(path, what, loc, "No such file or directory") from None
        raise SpecError(f"{what} not found: {path}", loc) from None
    except OSError as exc:
        raise _refusal(path, what, loc, exc.strerror or str(exc)) from None
    problem = _problem(st.st_mode)
    if problem is not None:
        raise _refusal(path, what, loc, problem)
    return st.st_size


def _kind(mode: int) -> str | None:
    """What a file that is not a regular one is ("a directory", ...); None for a regular file."""
    return next((kind for test, kind in _KINDS if test(mode)), None)


def _problem(mode: int) -> str | None:
    kind = _kind(mode)
    return None if kind is None else f"it is {kind}, not a regular file; give the path of a file"


def _refusal(path: str | os.PathLike[str], what: str, loc: Location | None, reason: str) -> SpecError:
    # A location that is the file itself (a spec) already names it.
    named = what if loc is not None and loc.file == os.fspath(path) else f"{what} '{Path(path)}'"
    return SpecError(f"cannot read {named}: {reason}", loc)


def _size(n: int) -> str:
    return f"{n // 1_000_000} MB" if n and n % 1_000_000 == 0 else f"{n} bytes"
