"""Load a YAML spec: read it into typed :class:`~taskdsl.spec.types.Spec` records, then check it.

Loading is two steps, each its own module: reading (:func:`read_spec`: the hardened YAML
intake of :mod:`taskdsl.spec.yaml_intake` and the section readers of
:mod:`taskdsl.spec.sections`; it reports what it cannot read) and the check pass
(:func:`taskdsl.spec.check.spec_diagnostics`, the same for specs built in Python).
:func:`load_spec` and :func:`loads_spec` run both and raise every problem together as one
:class:`~taskdsl.errors.SpecError`, sorted by position; each message says what is wrong
and what is allowed, at ``file:line:col``. Nothing is ever evaluated.

The names later layers own (robot models, strategies) are any identifier here;
``taskdsl.pipeline.load`` checks them too.
"""

from __future__ import annotations

import os

from taskdsl.errors import Diagnostic, Location, SpecError
from taskdsl.files import read_user_file
from taskdsl.spec.check import by_position, raise_if_any, spec_diagnostics
from taskdsl.spec.sections import SpecReader
from taskdsl.spec.types import Spec
from taskdsl.spec.yaml_intake import MAX_BYTES, MAX_DEPTH, MAX_NODES

__all__ = ["MAX_BYTES", "MAX_DEPTH", "MAX_NODES", "load_spec", "loads_spec", "read_spec", "read_spec_file"]


def read_spec_file(path: str | os.PathLike[str]) -> tuple[Spec | None, list[Diagnostic]]:
    """Read a spec file without checking it: the spec (if one could be read) and what could not be read.

    Raises:
        SpecError: the file cannot be read (missing, not a regular file, over :data:`MAX_BYTES`).
    """
    filename = os.fspath(path)
    # Read by bytes, at most MAX_BYTES + 1 of them: st_size is 0 for /dev/zero, and a FIFO
    # or a device is refused before it is read (files.read_user_file).
    data = read_user_file(filename, what="spec file", limit=MAX_BYTES, loc=Location(filename, 1, 1))
    return read_spec(data, filename)


def read_spec(text: str | bytes, filename: str = "<string>") -> tuple[Spec | None, list[Diagnostic]]:
    """Read YAML text into a spec without checking it.

    Args:
        text: the YAML document (``bytes`` must be UTF-8).
        filename: name used in messages; unless it looks like ``<string>`` it is also the
            spec's ``source``, the folder of which relative robot paths are resolved against.

    Returns:
        ``(spec, diagnostics)``: the spec is ``None`` when the document is not a spec at
        all (not YAML, not a mapping of its keys); the diagnostics say what could not be
        read. Where a value could not be read the spec holds a default, and
        ``spec.unloaded`` says where, so that the check pass says nothing about it.
    """
    reader = SpecReader(filename)
    root = reader.compose(text)
    spec = reader.spec(root) if root is not None else None
    return spec, reader.diagnostics


def load_spec(path: str | os.PathLike[str]) -> Spec:
    """Load and check a spec file.

    Args:
        path: the YAML file; relative paths inside it are resolved against its folder.

    Returns:
        The spec, with SI values and source locations.

    Raises:
        SpecError: the file cannot be read (missing, not a regular file, over
            :data:`MAX_BYTES`), or lists every problem found in it.
    """
    return _checked(*read_spec_file(path))


def loads_spec(text: str | bytes, filename: str = "<string>") -> Spec:
    """Load and check a spec from YAML text (arguments as :func:`read_spec`).

    Returns:
        The spec, with SI values and source locations.

    Raises:
        SpecError: listing every problem found, sorted by position in the file.
    """
    return _checked(*read_spec(text, filename))


def _checked(spec: Spec | None, found: list[Diagnostic]) -> Spec:
    if spec is None:  # not a spec at all: found says why
        raise SpecError(by_position(found))
    raise_if_any(found + spec_diagnostics(spec))
    return spec
