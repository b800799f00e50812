"""Hardened YAML intake of spec files: bounded, located, never evaluated.

The YAML is composed into nodes (not constructed into Python objects) so that every value
keeps its line and column. :class:`NodeReader` refuses what could exhaust memory, the stack
or time (:data:`MAX_BYTES`, :data:`MAX_DEPTH`, :data:`MAX_NODES`), reports unknown,
duplicate and missing keys, and reads typed values (strings, quantities with units,
vectors) from nodes. It collects every problem as a located
:class:`~taskdsl.errors.Diagnostic` instead of stopping at the first. The sections of the
spec format are read with it by :mod:`taskdsl.spec.sections`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, TypeVar

import yaml
from yaml import MappingNode, Node, ScalarNode, SequenceNode

from taskdsl.errors import Diagnostic, Location
from taskdsl.spec.check import one_of
from taskdsl.spec.keys import KEYS, REQUIRED
from taskdsl.spec.units import Dimension, UnitError, describe_value, parse_quantity

Pair = tuple[Node, Node]  # (key node, value node)
Reader = Callable[[Node], Any]  # reads one key's value node
T = TypeVar("T")


def all_read(values: list[T | None]) -> tuple[T, ...] | None:
    """The values as a tuple, or ``None`` if one of them did not read (and was reported)."""
    read = [value for value in values if value is not None]
    return tuple(read) if len(read) == len(values) else None


MAX_NODES = 100_000
# Upper bound on a spec file's size (the shipped ones have about 2 kB).
MAX_BYTES = 1_000_000
# Upper bound on nesting (a spec needs about 5 levels).
MAX_DEPTH = 50
# libyaml's parser when PyYAML was built with it (about 10x faster on large specs; same marks).
_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
_OPENING = (
    yaml.BlockMappingStartToken,
    yaml.BlockSequenceStartToken,
    yaml.FlowMappingStartToken,
    yaml.FlowSequenceStartToken,
)
_CLOSING = (yaml.BlockEndToken, yaml.FlowMappingEndToken, yaml.FlowSequenceEndToken)


class NodeReader:
    """Reads YAML text into nodes and nodes into values, collecting located diagnostics.

    Attributes:
        filename: the name used in locations.
        diagnostics: every problem found so far.
        unloaded: locations of values that did not load (a default stands there instead);
            the check pass says nothing there (``Spec.unloaded``).
    """

    def __init__(self, filename: str) -> None:
        self.filename = filename
        self.diagnostics: list[Diagnostic] = []
        self.unloaded: set[Location] = set()
        self._constructor = yaml.constructor.SafeConstructor()

    # -- text to nodes ---------------------------------------------------------------------

    def compose(self, text: str | bytes) -> Node | None:
        """The document's root node, or ``None`` (with diagnostics) when there is none to read."""
        if isinstance(text, bytes):
            decoded = self._decode(text)
            if decoded is None:
                return None
            text = decoded
        root = self._compose(text)
        if root is None and not self.diagnostics:
            self.error(
                Location(self.filename, 1, 1),
                "empty spec; expected a mapping with the keys taskdsl, name and tasks",
            )
        return root

    def _decode(self, data: bytes) -> str | None:
        try:
            return data.decode("utf-8-sig")
        except UnicodeDecodeError as exc:
            line = data.count(b"\n", 0, exc.start) + 1
            col = exc.start - (data.rfind(b"\n", 0, exc.start) + 1) + 1
            self.error(
                Location(self.filename, line, col),
                f"the file is not UTF-8 text (byte 0x{data[exc.start]:02x}); save it with UTF-8 encoding",
            )
            return None

    def _too_deep(self, text: str) -> bool:
        """Reports nesting deeper than MAX_DEPTH, found by the (iterative) YAML scanner.

        The composer recurses once per level: thousands of levels would exhaust Python's
        stack, slowly, so they are refused before it runs.
        """
        depth = 0
        try:
            for token in yaml.scan(text, Loader=_LOADER):
                if isinstance(token, _OPENING):
                    depth += 1
                    if depth > MAX_DEPTH:
                        self.error(
                            self.mark(token.start_mark),
                            f"the YAML is nested more than {MAX_DEPTH} levels deep; a spec needs a few",
                        )
                        return True
                elif isinstance(token, _CLOSING):
                    depth -= 1
        except yaml.YAMLError:
            return False  # the composer reports it, located
        return False

    def _compose(self, text: str) -> Node | None:
        if self._too_deep(text):
            return None
        try:
            root = yaml.compose(text, Loader=_LOADER)
        except yaml.MarkedYAMLError as exc:
            mark = exc.problem_mark or exc.context_mark
            problem = exc.problem or "invalid YAML"
            context = f" ({exc.context})" if exc.context else ""
            self.error(self.mark(mark) if mark else Location(self.filename), f"YAML syntax error: {problem}{context}")
        except yaml.reader.ReaderError as exc:
            line = text.count("\n", 0, exc.position) + 1
            col = exc.position - (text.rfind("\n", 0, exc.position) + 1) + 1
            self.error(
                Location(self.filename, line, col),
                f"YAML syntax error: control character {exc.character!r} is not allowed",
            )
        except yaml.YAMLError as exc:
            self.error(Location(self.filename), f"YAML syntax error: {exc}")
        else:
            # Merge keys are expanded in place by the loader (aliases elsewhere are not):
            # only then can a small file grow without bound.
            if root is not None and "<<" in text and self._expands_too_far(root):
                self.error(
                    self.loc(root),
                    f"the YAML expands to more than {MAX_NODES} values through anchors, aliases and merge keys; "
                    "write the spec out",
                )
                return None
            return root
        return None

    @staticmethod
    def _expands_too_far(root: Node) -> bool:
        """Whether the document, with every alias expanded, has more than MAX_NODES nodes."""
        # Counting with repetition, as the aliases would be expanded ("billion laughs"),
        # iteratively: a deep document must not overflow the stack here either.
        count, stack = 0, [root]
        while stack:
            node = stack.pop()
            count += 1
            if count > MAX_NODES:
                return True
            if isinstance(node, SequenceNode):
                stack.extend(node.value)
            elif isinstance(node, MappingNode):
                for key, value in node.value:
                    stack.append(key)
                    stack.append(value)
        return False

    # -- nodes to values -------------------------------------------------------------------

    def error(self, where: Node | Location | None, message: str) -> None:
        location = self.loc(where) if isinstance(where, Node) else where
        self.diagnostics.append(Diagnostic(location, message))

    def mark(self, mark: Any) -> Location:
        return Location(self.filename, mark.line + 1, mark.column + 1)

    def loc(self, node: Node) -> Location:
        return self.mark(node.start_mark)

    def value(self, node: Node) -> Any:
        """The Python value of a scalar node (int, float, str, bool, None...)."""
        try:
            return self._constructor.construct_object(node, deep=True)
        except ValueError:  # an integer of thousands of digits (Python's int() limit)
            self.error(node, "number too long; write it with at most 20 digits (SI units)")
            return math.nan

    def describe(self, node: Node) -> str:
        if isinstance(node, MappingNode):
            return "a mapping"
        if isinstance(node, SequenceNode):
            return "a list"
        return describe_value(self.value(node))

    def is_null(self, node: Node) -> bool:
        return isinstance(node, ScalarNode) and node.tag == "tag:yaml.org,2002:null"

    def mapping(self, node: Node, section: str, what: str) -> dict[str, Pair] | None:
        """The entries of a mapping node; reports unknown, duplicate and missing keys."""
        if not isinstance(node, MappingNode):
            self.error(
                node, f"{what} must be a mapping of keys ({', '.join(KEYS[section])}), got {self.describe(node)}"
            )
            return None
        try:
            # Resolve YAML merge keys (<<: *anchor) like the YAML constructor would.
            self._constructor.flatten_mapping(node)
        except yaml.MarkedYAMLError as exc:
            self.error(self.mark(exc.problem_mark) if exc.problem_mark else node, f"YAML merge error: {exc.problem}")
            return None
        allowed = KEYS[section]
        entries: dict[str, Pair] = {}
        for key_node, value_node in node.value:
            key = key_node.value if isinstance(key_node, ScalarNode) else None
            if not isinstance(key, str) or key_node.tag != "tag:yaml.org,2002:str":
                self.error(key_node, f"keys of {what} must be names; allowed: {', '.join(allowed)}")
                continue
            if key not in allowed:
                self.error(key_node, f"unknown key '{key}' in {what}; {one_of(key, allowed)}")
                continue
            if key in entries:
                first = self.loc(entries[key][0])
                self.error(
                    key_node, f"duplicate key '{key}' in {what} (first given at line {first.line}); give each key once"
                )
                continue
            entries[key] = (key_node, value_node)
        for key in REQUIRED.get(section, ()):
            if key not in entries:
                self.error(
                    node,
                    f"{what} is missing the required key '{key}' "
                    f"({allowed[key][0].lower()}{allowed[key][1:].rstrip('.')})",
                )
        return entries

    def string(self, node: Node, what: str) -> str | None:
        if isinstance(node, ScalarNode) and node.tag == "tag:yaml.org,2002:str":
            return node.value
        self.error(node, f"{what} must be a string, got {self.describe(node)}")
        return None

    def choice(self, node: Node, what: str, allowed: tuple[str, ...], context: str = "") -> str | None:
        value = self.string(node, what)
        if value is not None and value not in allowed:
            self.error(node, f"unknown {what} '{value}'{context}; {one_of(value, allowed)}")
            return None
        return value

    def number(self, node: Node, dims: Dimension | tuple[Dimension, ...], what: str) -> float | None:
        if not isinstance(node, ScalarNode) or self.is_null(node):
            self.error(node, f"{what} must be a number, got {self.describe(node)}")
            return None
        try:
            return parse_quantity(self.value(node), dims)
        except UnitError as exc:
            self.error(node, f"{what}: {exc}")
            return None
        except (ValueError, TypeError) as exc:  # odd YAML scalars (e.g. a malformed timestamp)
            self.error(node, f"{what} must be a number, got {node.value!r} ({exc})")
            return None

    def vector(
        self,
        node: Node,
        dims_for: Callable[[int], list[tuple[Dimension, ...]]] | Dimension | tuple[Dimension, ...],
        what: str,
    ) -> tuple[float, ...] | None:
        """A number (-> 1-tuple) or a flat list of numbers; ``dims_for(n)`` gives each item's kind."""
        items = node.value if isinstance(node, SequenceNode) else [node]
        if isinstance(node, MappingNode) or not items:
            self.error(node, f"{what} must be a number or a non-empty list of numbers, got {self.describe(node)}")
            return None
        dims = dims_for(len(items)) if callable(dims_for) else [dims_for] * len(items)
        values = []
        for item, item_dims in zip(items, dims, strict=False):
            if not isinstance(item, ScalarNode):
                self.error(item, f"{what} must be a list of numbers, but one item is {self.describe(item)}")
                return None
            values.append(self.number(item, item_dims, what))
        return all_read(values)

    def boolean(self, node: Node, what: str) -> bool | None:
        if isinstance(node, ScalarNode) and node.tag == "tag:yaml.org,2002:bool":
            return bool(self.value(node))
        self.error(node, f"{what} must be true or false, got {self.describe(node)}")
        return None

    def integer(self, node: Node, what: str) -> Any:
        value = self.value(node) if isinstance(node, ScalarNode) else None
        if isinstance(node, ScalarNode) and isinstance(value, (int, float)) and not isinstance(value, bool):
            return value  # the check reports non-integers and values < 1 with the allowed range
        self.error(node, f"{what} must be a positive integer, got {self.describe(node)}")
        return None

    # -- records ---------------------------------------------------------------------------

    def read(
        self, entries: dict[str, Pair], readers: dict[str, Reader], values: dict[str, Any], failed: set[str]
    ) -> dict[str, Location]:
        """Read each present key with its reader into ``values``; add keys that did not load to ``failed``.

        Returns:
            The location of each key's value, plus ``key[i]`` for the items of list values.
        """
        field_locs: dict[str, Location] = {}
        for key, (_, value_node) in entries.items():
            field_locs.update(self.value_locs(key, value_node))
            reader = readers.get(key)
            if reader is None:
                continue
            before = len(self.diagnostics)
            value = reader(value_node)
            if len(self.diagnostics) > before:
                failed.add(key)
            elif value is not None:
                values[key] = value
        return field_locs

    def value_locs(self, key: str, node: Node) -> dict[str, Location]:
        locs = {key: self.loc(node)}
        if isinstance(node, SequenceNode):
            locs.update({f"{key}[{index}]": self.loc(item) for index, item in enumerate(node.value)})
        return locs

    def mark_unloaded(self, record: Any, failed: set[str], entries: dict[str, Pair] | None, section: str) -> None:
        """Record where ``record`` holds defaults instead of the user's values.

        A key that failed to load was left at its default, so a message located at it would
        be about the default rather than the user's value; when a required key is missing (or
        the record is not a mapping), the same holds for messages located at the record itself.
        """
        self.unloaded.update(record.where(key) for key in failed)
        if entries is None or any(key not in entries for key in REQUIRED.get(section, ())):
            self.unloaded.add(record.loc)

    def record(self, node: Node, section: str, what: str, readers: dict[str, Reader], make: Callable[..., Any]) -> Any:
        """Read one mapping of a section with its readers and build it with ``make(values, loc=, field_locs=)``."""
        entries = self.mapping(node, section, what)
        values: dict[str, Any] = {}
        failed: set[str] = set()
        field_locs = self.read(entries, readers, values, failed) if entries is not None else {}
        built = make(values, loc=self.loc(node), field_locs=field_locs)
        self.mark_unloaded(built, failed, entries, section)
        return built
