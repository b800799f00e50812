"""Read a YAML spec into typed :class:`~taskdsl.spec.types.Spec` objects.

The YAML is composed into nodes (not constructed into Python objects) so that every value
keeps its line and column. The loader reads every section, collects every problem it
finds and raises them together as one :class:`~taskdsl.errors.SpecError`; each message
says what is wrong and what is allowed, at ``file:line:col``. Nothing is ever evaluated.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from typing import Any

import yaml
from yaml.constructor import SafeConstructor
from yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode

from taskdsl.errors import Diagnostic, Location, SpecError
from taskdsl.files import read_user_file
from taskdsl.spec import check
from taskdsl.spec.keys import KEYS, REQUIRED, ROW_DIMENSIONS, unique
from taskdsl.spec.types import (
    FORMAT_VERSION,
    ROW_NAMES,
    ControllerSpec,
    DisturbanceSpec,
    GhcSpec,
    LimitsSpec,
    ObstacleSpec,
    PriorityRelation,
    PriorityStage,
    ReversePrioritySpec,
    RobotSpec,
    SceneSpec,
    Spec,
    TaskSpec,
    ToolSpec,
)
from taskdsl.spec.units import Dimension, UnitError, describe_value, parse_quantity

_Pair = tuple[Node, Node]  # (key node, value node)


def load_spec(path: str | os.PathLike[str]) -> Spec:
    """Load a spec file.

    Args:
        path: the YAML file; relative paths inside it are resolved against its folder.

    Returns:
        The spec, with SI values and source locations.

    Raises:
        SpecError: the file cannot be read (missing, not a regular file, over
            :data:`MAX_BYTES`), or lists every problem found in it.
    """
    filename = os.fspath(path)
    # Read by bytes, at most MAX_BYTES + 1 of them: st_size is 0 for /dev/zero, and a FIFO
    # or a device is refused before it is read (files.read_user_file).
    data = read_user_file(filename, what="spec file", limit=MAX_BYTES, loc=Location(filename, 1, 1))
    return loads_spec(data, filename)


def loads_spec(text: str | bytes, filename: str = "<string>") -> Spec:
    """Load a spec from YAML text.

    Args:
        text: the YAML document (``bytes`` must be UTF-8).
        filename: name used in messages; unless it looks like ``<string>`` it is also the
            spec's ``source``, the folder of which relative robot paths are resolved against.

    Returns:
        The spec, with SI values and source locations.

    Raises:
        SpecError: listing every problem found, sorted by position in the file.
    """
    return _Loader(filename).load(text)


# Upper bound on a document's values with aliases expanded (a spec has a few hundred).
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


class _Loader:
    def __init__(self, filename: str) -> None:
        self.filename = filename
        self.source = None if filename.startswith("<") else filename
        self.diagnostics: list[Diagnostic] = []
        self._constructor = SafeConstructor()
        self._skip: set[Location] = set()  # values that did not load: no consistency messages there

    # -- entry -----------------------------------------------------------------------------

    def load(self, text: str | bytes) -> Spec:
        if isinstance(text, bytes):
            decoded = self._decode(text)
            if decoded is None:
                self._raise()
            text = decoded
        root = self._compose(text)
        if root is None:
            if not self.diagnostics:
                self.error(
                    Location(self.filename, 1, 1),
                    "empty spec; expected a mapping with the keys taskdsl, name and tasks",
                )
            self._raise()
        spec = self._spec(root)
        if self.diagnostics or spec is None:
            self._raise()
        return spec

    def _raise(self) -> None:
        def order(diagnostic: Diagnostic) -> tuple[int, int, int]:
            loc = diagnostic.location
            return (0, loc.line, loc.col) if loc is not None else (1, 0, 0)

        raise SpecError(sorted(self.diagnostics, key=order))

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
                            self._mark(token.start_mark),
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
            self.error(self._mark(mark) if mark else Location(self.filename), f"YAML syntax error: {problem}{context}")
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
                    f"the YAML expands to more than {MAX_NODES} values through anchors, aliases and merge keys; write the spec out",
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

    # -- helpers ---------------------------------------------------------------------------

    def error(self, where: Node | Location | None, message: str) -> None:
        location = self.loc(where) if isinstance(where, Node) else where
        self.diagnostics.append(Diagnostic(location, message))

    def _mark(self, mark: Any) -> Location:
        return Location(self.filename, mark.line + 1, mark.column + 1)

    def loc(self, node: Node) -> Location:
        return self._mark(node.start_mark)

    def _value(self, node: Node) -> Any:
        """The Python value of a scalar node (int, float, str, bool, None...)."""
        try:
            return self._constructor.construct_object(node, deep=True)
        except ValueError:  # an integer of thousands of digits (Python's int() limit)
            self.error(node, "number too long; write it with at most 20 digits (SI units)")
            return math.nan

    def _describe(self, node: Node) -> str:
        if isinstance(node, MappingNode):
            return "a mapping"
        if isinstance(node, SequenceNode):
            return "a list"
        return describe_value(self._value(node))

    def _is_null(self, node: Node) -> bool:
        return isinstance(node, ScalarNode) and node.tag == "tag:yaml.org,2002:null"

    def mapping(self, node: Node, section: str, what: str) -> dict[str, _Pair] | None:
        """The entries of a mapping node; reports unknown, duplicate and missing keys."""
        if not isinstance(node, MappingNode):
            self.error(
                node, f"{what} must be a mapping of keys ({', '.join(KEYS[section])}), got {self._describe(node)}"
            )
            return None
        try:
            # Resolve YAML merge keys (<<: *anchor) like the YAML constructor would.
            self._constructor.flatten_mapping(node)
        except yaml.MarkedYAMLError as exc:
            self.error(self._mark(exc.problem_mark) if exc.problem_mark else node, f"YAML merge error: {exc.problem}")
            return None
        allowed = KEYS[section]
        entries: dict[str, _Pair] = {}
        for key_node, value_node in node.value:
            key = key_node.value if isinstance(key_node, ScalarNode) else None
            if not isinstance(key, str) or key_node.tag != "tag:yaml.org,2002:str":
                self.error(key_node, f"keys of {what} must be names; allowed: {', '.join(allowed)}")
                continue
            if key not in allowed:
                self.error(key_node, f"unknown key '{key}' in {what}; {check.one_of(key, allowed)}")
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
                    f"{what} is missing the required key '{key}' ({allowed[key][0].lower()}{allowed[key][1:].rstrip('.')})",
                )
        return entries

    def string(self, node: Node, what: str) -> str | None:
        if isinstance(node, ScalarNode) and node.tag == "tag:yaml.org,2002:str":
            return node.value
        self.error(node, f"{what} must be a string, got {self._describe(node)}")
        return None

    def choice(self, node: Node, what: str, allowed: tuple[str, ...], context: str = "") -> str | None:
        value = self.string(node, what)
        if value is not None and value not in allowed:
            self.error(node, f"unknown {what} '{value}'{context}; {check.one_of(value, allowed)}")
            return None
        return value

    def number(self, node: Node, dims: Dimension | tuple[Dimension, ...], what: str) -> float | None:
        if not isinstance(node, ScalarNode) or self._is_null(node):
            self.error(node, f"{what} must be a number, got {self._describe(node)}")
            return None
        try:
            return parse_quantity(self._value(node), dims)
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
            self.error(node, f"{what} must be a number or a non-empty list of numbers, got {self._describe(node)}")
            return None
        dims = dims_for(len(items)) if callable(dims_for) else [dims_for] * len(items)
        values = []
        for item, item_dims in zip(items, dims, strict=False):
            if not isinstance(item, ScalarNode):
                self.error(item, f"{what} must be a list of numbers, but one item is {self._describe(item)}")
                return None
            values.append(self.number(item, item_dims, what))
        return None if any(v is None for v in values) else tuple(values)

    def boolean(self, node: Node, what: str) -> bool | None:
        if isinstance(node, ScalarNode) and node.tag == "tag:yaml.org,2002:bool":
            return bool(self._value(node))
        self.error(node, f"{what} must be true or false, got {self._describe(node)}")
        return None

    def integer(self, node: Node, what: str) -> Any:
        value = self._value(node) if isinstance(node, ScalarNode) else None
        if isinstance(node, ScalarNode) and isinstance(value, (int, float)) and not isinstance(value, bool):
            return value  # the check reports non-integers and values < 1 with the allowed range
        self.error(node, f"{what} must be a positive integer, got {self._describe(node)}")
        return None

    # -- sections --------------------------------------------------------------------------

    def _spec(self, root: Node) -> Spec | None:
        if not isinstance(root, MappingNode):
            self.error(
                root,
                f"the spec must be a mapping with the keys {', '.join(KEYS['spec'])}, got {self._describe(root)}",
            )
            return None
        entries = self.mapping(root, "spec", "the spec")
        if entries is None:
            return None
        version = FORMAT_VERSION
        if "taskdsl" in entries:
            node = entries["taskdsl"][1]
            value = self._value(node) if isinstance(node, ScalarNode) else None
            if value != FORMAT_VERSION or isinstance(value, bool) or not isinstance(value, int):
                shown = node.value if isinstance(node, ScalarNode) else self._describe(node)
                self.error(
                    node,
                    f"unsupported format version {shown}; this taskdsl reads version {FORMAT_VERSION} (taskdsl: {FORMAT_VERSION})",
                )
        name = ""
        if "name" in entries:
            node = entries["name"][1]
            name = self.string(node, "spec name") or ""
            if name and not check.IDENTIFIER.match(name):
                self.error(node, f"spec name must be {check.IDENTIFIER_RULE}, got {name!r}")
        robot = self._robot(entries["robot"][1]) if "robot" in entries else RobotSpec()
        controller = self._controller(entries["controller"][1]) if "controller" in entries else ControllerSpec()
        limits = self._limits(entries["limits"][1]) if "limits" in entries else LimitsSpec()
        tasks = self._tasks(entries["tasks"][1]) if "tasks" in entries else ()
        scene = None
        if "scene" in entries and not self._is_null(entries["scene"][1]):
            scene = self._scene(entries["scene"][1])
        spec = Spec(
            name=name,
            tasks=tasks,
            robot=robot,
            controller=controller,
            limits=limits,
            scene=scene,
            version=version,
            source=self.source,
            loc=self.loc(root),
        )
        if robot is not None and robot.loc is not None:
            self.diagnostics += check.robot_diagnostics(robot, spec.base_dir)
        if controller.ghc is not None:  # task names are known only now
            self._check(check.ghc_task_diagnostics(controller.ghc, tasks))
        self._check(check.gain_rate_diagnostics(spec))  # gains against the rate
        return spec

    def _check(self, diagnostics: list[Diagnostic]) -> None:
        """Add consistency diagnostics, except those located at values that did not load.

        A key that failed to load was left at its default, so a message located at it would
        be about the default rather than the user's value; when a required key is missing,
        the same holds for messages located at the record itself.
        """
        self.diagnostics += [d for d in diagnostics if d.location not in self._skip]

    def _skip_failed(self, record: Any, failed: set[str], entries: dict[str, _Pair] | None, section: str) -> None:
        self._skip.update(record.where(key) for key in failed)
        if entries is None or any(key not in entries for key in REQUIRED.get(section, ())):
            self._skip.add(record.loc)

    def _robot(self, node: Node) -> RobotSpec:
        if isinstance(node, ScalarNode):
            name = self.string(node, "robot")
            if name is None:
                return RobotSpec()
            return RobotSpec(builtin=name, loc=self.loc(node), field_locs={"builtin": self.loc(node)})
        entries = self.mapping(node, "robot", "robot")
        if entries is None or "urdf" not in entries:
            return RobotSpec()
        value = entries["urdf"][1]
        path = self.string(value, "robot 'urdf'")
        if path is None:
            return RobotSpec()
        return RobotSpec(builtin=None, urdf=path, loc=self.loc(node), field_locs={"urdf": self.loc(value)})

    def _controller(self, node: Node) -> ControllerSpec:
        entries = self.mapping(node, "controller", "controller")
        if entries is None:
            return ControllerSpec()
        values: dict[str, Any] = {}
        readers: dict[str, Callable[[Node], Any]] = {
            "rate": lambda n: self.number(n, Dimension.FREQUENCY, "controller rate"),
            "stiffness": lambda n: self.vector(n, Dimension.STIFFNESS, "controller stiffness"),
            "regularization": lambda n: self.number(n, Dimension.DIMENSIONLESS, "controller regularization"),
            "strategy": lambda n: self.string(n, "controller strategy"),
            "solver": lambda n: self.string(n, "controller solver"),
            "reverse_priority": lambda n: None if self._is_null(n) else self._reverse_priority(n),
            "ghc": lambda n: None if self._is_null(n) else self._ghc(n),
        }
        failed: set[str] = set()
        field_locs = self._read(entries, readers, values, failed)
        failed.discard("reverse_priority")  # a broken entry keeps its defaults; its own values are skipped
        failed.discard("ghc")  # likewise
        controller = ControllerSpec(**values, loc=self.loc(node), field_locs=field_locs)
        self._skip_failed(controller, failed, entries, "controller")
        self._check(check.controller_diagnostics(controller))
        return controller

    def _reverse_priority(self, node: Node) -> ReversePrioritySpec:
        """``controller.reverse_priority``: the settings of that strategy (plain SI numbers)."""
        entries = self.mapping(node, "reverse_priority", "controller reverse_priority")
        if entries is None:
            return ReversePrioritySpec()
        what = "reverse_priority"
        readers: dict[str, Callable[[Node], Any]] = {
            "lambda": lambda n: self.number(n, Dimension.DIMENSIONLESS, f"{what} lambda"),
            "damping": lambda n: self.number(n, Dimension.DIMENSIONLESS, f"{what} damping"),
            "threshold": lambda n: self.number(n, Dimension.DIMENSIONLESS, f"{what} threshold"),
            "activation_buffer": lambda n: self.number(n, Dimension.ANY, f"{what} activation_buffer"),
            "deactivation_buffer": lambda n: self.number(n, Dimension.ANY, f"{what} deactivation_buffer"),
            "joint_buffer": lambda n: self.number(n, Dimension.ANGULAR_VELOCITY, f"{what} joint_buffer"),
            "blend": lambda n: self.boolean(n, f"{what} blend"),
        }
        values: dict[str, Any] = {}
        failed: set[str] = set()
        field_locs = self._read(entries, readers, values, failed)
        if "lambda" in values:  # a Python keyword: the field is lambda_
            values["lambda_"] = values.pop("lambda")
        settings = ReversePrioritySpec(**values, loc=self.loc(node), field_locs=field_locs)
        self._skip_failed(settings, failed, entries, "reverse_priority")
        self._check(check.reverse_priority_diagnostics(settings))
        return settings

    def _ghc(self, node: Node) -> GhcSpec:
        """``controller.ghc``: the priority matrix, its schedule and the Gram-Schmidt tolerance."""
        entries = self.mapping(node, "ghc", "controller ghc")
        if entries is None:
            return GhcSpec()
        readers: dict[str, Callable[[Node], Any]] = {
            "tolerance": lambda n: self.number(n, Dimension.DIMENSIONLESS, "ghc tolerance"),
            "priorities": lambda n: self._relations(n, "ghc priorities"),
            "absent": lambda n: self._names(n, "ghc absent"),
            "schedule": lambda n: self._stages(n),
        }
        values: dict[str, Any] = {}
        failed: set[str] = set()
        field_locs = self._read(entries, readers, values, failed)
        settings = GhcSpec(**values, loc=self.loc(node), field_locs=field_locs)
        self._skip_failed(settings, failed, entries, "ghc")
        self._check(check.ghc_diagnostics(settings))
        return settings

    def _names(self, node: Node, what: str) -> tuple[str, ...] | None:
        """A task name or a list of task names."""
        if self._is_null(node):
            return ()
        items = node.value if isinstance(node, SequenceNode) else [node]
        names = [self.string(item, f"{what} (task names)") for item in items]
        return None if any(name is None for name in names) else tuple(names)

    def _relations(self, node: Node, what: str) -> tuple[PriorityRelation, ...] | None:
        """A list of 'a > b > c', 'a = b' or {'a > b': alpha} items (one item alone is a list too)."""
        if self._is_null(node):
            return ()
        items = node.value if isinstance(node, SequenceNode) else [node]
        relations = [self._relation(item, what) for item in items]
        return None if any(r is None for r in relations) else tuple(relations)

    def _relation(self, node: Node, what: str) -> PriorityRelation | None:
        forms = "'a > b > c' (strict), 'a = b' (weighted) or {'a > b': alpha} (soft, alpha in [0, 1])"
        if isinstance(node, MappingNode) and len(node.value) == 1:
            key_node, value_node = node.value[0]
            names = self._chain(key_node, what, forms, ">")
            if names is None:
                return None
            if len(names) != 2:
                self.error(
                    key_node, f"{what}: a soft priority relates two tasks, as {{'a > b': alpha}}; got {len(names)}"
                )
                return None
            alpha = self.number(value_node, Dimension.DIMENSIONLESS, f"{what} alpha of '{names[0]} > {names[1]}'")
            if alpha is None:
                return None
            return PriorityRelation(
                names, "soft", alpha, loc=self.loc(key_node), field_locs={"alpha": self.loc(value_node)}
            )
        if not (isinstance(node, ScalarNode) and node.tag == "tag:yaml.org,2002:str"):
            self.error(node, f"{what}: each item must be {forms}, got {self._describe(node)}")
            return None
        operator = "=" if "=" in node.value and ">" not in node.value else ">"
        names = self._chain(node, what, forms, operator)
        if names is None:
            return None
        return PriorityRelation(names, "equal" if operator == "=" else "strict", loc=self.loc(node))

    def _chain(self, node: Node, what: str, forms: str, operator: str) -> tuple[str, ...] | None:
        text = node.value if isinstance(node, ScalarNode) and isinstance(node.value, str) else None
        parts = [part.strip() for part in text.split(operator)] if text is not None else []
        if len(parts) < 2 or not all(check.IDENTIFIER.match(part) for part in parts):
            self.error(
                node, f"{what}: expected {forms}, got {text!r}" if text is not None else f"{what}: expected {forms}"
            )
            return None
        return tuple(parts)

    def _stages(self, node: Node) -> tuple[PriorityStage, ...] | None:
        if self._is_null(node):
            return ()
        if not isinstance(node, SequenceNode):
            self.error(
                node,
                f"ghc schedule must be a list of {{at, duration, priorities, insert, remove}}, got {self._describe(node)}",
            )
            return None
        return tuple(self._stage(item, index) for index, item in enumerate(node.value, start=1))

    def _stage(self, node: Node, index: int) -> PriorityStage:
        what = f"ghc schedule entry {index}"
        return self._record(
            node,
            "ghc_stage",
            what,
            {
                "at": lambda n: self.number(n, Dimension.TIME, f"{what} 'at'"),
                "duration": lambda n: self.number(n, Dimension.TIME, f"{what} duration"),
                "priorities": lambda n: self._relations(n, f"{what} priorities"),
                "insert": lambda n: self._names(n, f"{what} insert"),
                "remove": lambda n: self._names(n, f"{what} remove"),
            },
            lambda values, **where: PriorityStage(**{"at": 0.0, **values}, **where),
        )

    def _read(
        self,
        entries: dict[str, _Pair],
        readers: dict[str, Callable[[Node], Any]],
        values: dict[str, Any],
        failed: set[str],
    ) -> dict[str, Location]:
        """Read each present key with its reader into ``values``; add keys that did not load to ``failed``.

        Returns:
            The location of each key's value, plus ``key[i]`` for the items of list values.
        """
        field_locs: dict[str, Location] = {}
        for key, (_, value_node) in entries.items():
            field_locs.update(self._value_locs(key, value_node))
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

    def _value_locs(self, key: str, node: Node) -> dict[str, Location]:
        locs = {key: self.loc(node)}
        if isinstance(node, SequenceNode):
            locs.update({f"{key}[{index}]": self.loc(item) for index, item in enumerate(node.value)})
        return locs

    def _limits(self, node: Node) -> LimitsSpec:
        entries = self.mapping(node, "limits", "limits")
        if entries is None:
            return LimitsSpec()
        values: dict[str, Any] = {}
        readers: dict[str, Callable[[Node], Any]] = {
            "position": self._position_limits,
            "velocity": lambda n: (
                None if self._is_null(n) else self.vector(n, Dimension.ANGULAR_VELOCITY, "velocity limit")
            ),
            "acceleration": lambda n: (
                None if self._is_null(n) else self.vector(n, Dimension.ANGULAR_ACCELERATION, "acceleration limit")
            ),
            "torque": lambda n: None if self._is_null(n) else self.vector(n, Dimension.TORQUE, "torque limit"),
        }
        failed: set[str] = set()
        field_locs = self._read(entries, readers, values, failed)
        limits = LimitsSpec(**values, loc=self.loc(node), field_locs=field_locs)
        self._skip_failed(limits, failed, entries, "limits")
        self._check(check.limits_diagnostics(limits))
        return limits

    def _position_limits(self, node: Node) -> tuple[tuple[float, ...], tuple[float, ...]] | None:
        if self._is_null(node):
            return None
        if isinstance(node, ScalarNode):
            bound = self.number(node, Dimension.ANGLE, "position limit")
            return None if bound is None else ((-abs(bound),), (abs(bound),))
        if not isinstance(node, SequenceNode) or len(node.value) != 2:
            count = f"{len(node.value)} values" if isinstance(node, SequenceNode) else self._describe(node)
            self.error(
                node,
                f"position limits: expected a pair [lower, upper] (each a number or a per-joint list) or one number for +-value, got {count}",
            )
            return None
        lower = self.vector(node.value[0], Dimension.ANGLE, "lower position limit")
        upper = self.vector(node.value[1], Dimension.ANGLE, "upper position limit")
        return None if lower is None or upper is None else (lower, upper)

    def _tasks(self, node: Node) -> tuple[TaskSpec, ...]:
        if not isinstance(node, SequenceNode):
            self.error(node, f"'tasks' must be a list of tasks, got {self._describe(node)}")
            return ()
        if not node.value:
            self.error(node, "'tasks' is empty; a spec needs at least one task")
            return ()
        tasks = tuple(self._task(item, index) for index, item in enumerate(node.value, start=1))
        self._check(check.duplicate_name_diagnostics(tasks, "task"))
        return tasks

    def _task(self, node: Node, index: int) -> TaskSpec:
        entries = self.mapping(node, "task", self._task_label(node, index))
        if entries is None:
            return TaskSpec(name="", type="")
        name_node = entries["name"][1] if "name" in entries else None
        name = self.string(name_node, "task name") if name_node is not None else None
        label = f"task '{name}'" if name else f"task {index}"
        task_type = None
        if "type" in entries:
            task_type = self.choice(entries["type"][1], "task type", tuple(ROW_DIMENSIONS), f" in {label}")
        # The subspace decides which unit each target/min/max value takes, so it goes first.
        subspace = None
        failed: set[str] = set()
        if "subspace" in entries:
            before = len(self.diagnostics)
            subspace = self._subspace(entries["subspace"][1], label)
            if len(self.diagnostics) > before:
                failed.add("subspace")
        dims_for = self._row_dims(task_type, subspace) if task_type else Dimension.ANY

        def bound(key: str) -> Callable[[Node], Any]:
            def read(value_node: Node) -> Any:
                if self._is_null(value_node):
                    return None
                if key == "target" and isinstance(value_node, ScalarNode) and value_node.value == "initial":
                    return "initial"
                return self.vector(value_node, dims_for, f"'{key}' of {label}")

            return read

        readers: dict[str, Callable[[Node], Any]] = {
            "priority": lambda n: self.integer(n, f"priority of {label}"),
            "frame": lambda n: None if self._is_null(n) else self.string(n, f"'frame' of {label}"),
            "target": bound("target"),
            "min": bound("min"),
            "max": bound("max"),
            "gain": lambda n: self._gain(n, label),
            "weight": lambda n: self.number(n, Dimension.DIMENSIONLESS, f"weight of {label}"),
            "expr": lambda n: None if self._is_null(n) else self.string(n, f"'expr' of {label}"),
        }
        values: dict[str, Any] = {}
        field_locs = self._read(entries, readers, values, failed)
        task = TaskSpec(
            name=name or "",
            type=task_type or "",
            subspace=subspace,
            **values,
            loc=self.loc(node),
            field_locs=field_locs,
        )
        if name is None and name_node is not None:
            failed.add("name")
        if task_type is None:
            return task  # without a known type, sizes and units cannot be checked
        self._skip_failed(task, failed, entries, "task")
        self._check(check.task_diagnostics(task))
        return task

    @staticmethod
    def _task_label(node: Node, index: int) -> str:
        """``task 'reach'`` if the task's name can be read, else ``task 3`` (its position in the list)."""
        if isinstance(node, MappingNode):
            for key_node, value_node in node.value:
                if (
                    getattr(key_node, "value", None) == "name"
                    and isinstance(value_node, ScalarNode)
                    and value_node.value
                ):
                    return f"task '{value_node.value}'"
        return f"task {index}"

    def _row_dims(self, task_type: str, subspace: Any) -> Callable[[int], list[tuple[Dimension, ...]]]:
        """Unit kinds of a target/min/max list of a given length (full space or subspace rows)."""
        full_dims = ROW_DIMENSIONS[task_type]
        full_names = ROW_NAMES.get(task_type)
        every = unique(full_dims)

        def dims_for(count: int) -> list[tuple[Dimension, ...]]:
            if full_names is not None and count == len(full_names) and count > 1:
                return [(dim,) for dim in full_dims]
            if full_names is not None and subspace and isinstance(subspace[0], str) and count == len(subspace):
                return [(full_dims[full_names.index(name)],) if name in full_names else every for name in subspace]
            return [every] * count

        return dims_for

    def _subspace(self, node: Node, label: str) -> tuple | None:
        what = f"subspace of {label}"
        if self._is_null(node):
            return None
        if isinstance(node, ScalarNode):
            name = self.string(node, what)
            return None if name is None else (name,)
        if not isinstance(node, SequenceNode) or not node.value:
            self.error(
                node, f"{what} must be a list of row names or a matrix (a list of rows), got {self._describe(node)}"
            )
            return None
        if all(isinstance(item, SequenceNode) for item in node.value):
            rows = [self.vector(row, Dimension.DIMENSIONLESS, f"row of the {what}") for row in node.value]
            return None if any(row is None for row in rows) else tuple(rows)
        names = []
        for item in node.value:
            if not (isinstance(item, ScalarNode) and item.tag == "tag:yaml.org,2002:str"):
                self.error(
                    item,
                    f"{what} must be row names (e.g. [x, z]) or a matrix [[...], [...]], got {self._describe(item)}",
                )
                return None
            names.append(item.value)
        return tuple(names)

    def _gain(self, node: Node, label: str) -> Any:
        what = f"gain of {label}"
        if isinstance(node, SequenceNode) and node.value and all(isinstance(row, SequenceNode) for row in node.value):
            rows = [self.vector(row, Dimension.RATE, what) for row in node.value]
            return None if any(row is None for row in rows) else tuple(rows)
        if isinstance(node, ScalarNode):
            return self.number(node, Dimension.RATE, what)
        return self.vector(node, Dimension.RATE, what)

    def _scene(self, node: Node) -> SceneSpec:
        entries = self.mapping(node, "scene", "scene")
        if entries is None:
            return SceneSpec()
        values: dict[str, Any] = {}
        readers: dict[str, Callable[[Node], Any]] = {
            "initial": lambda n: None if self._is_null(n) else self.vector(n, Dimension.ANGLE, "initial configuration"),
            "duration": lambda n: self.number(n, Dimension.TIME, "scene duration"),
            "timestep": lambda n: self.number(n, Dimension.TIME, "scene timestep"),
            "tool": lambda n: None if self._is_null(n) else self._tool(n),
            "obstacles": lambda n: self._list(n, "obstacles", self._obstacle),
            "disturbances": lambda n: self._list(n, "disturbances", self._disturbance),
        }
        failed: set[str] = set()
        field_locs = self._read(entries, readers, values, failed)
        # A list with a broken record still loads (the record keeps its defaults and its
        # failed values are skipped), so that the other records are checked.
        failed -= {"tool", "obstacles", "disturbances"}
        scene = SceneSpec(**values, loc=self.loc(node), field_locs=field_locs)
        self._skip_failed(scene, failed, entries, "scene")
        self._check(check.scene_diagnostics(scene))
        return scene

    def _list(self, node: Node, what: str, read: Callable[[Node, int], Any]) -> tuple:
        if self._is_null(node):
            return ()
        if not isinstance(node, SequenceNode):
            self.error(node, f"scene '{what}' must be a list, got {self._describe(node)}")
            return ()
        return tuple(read(item, index) for index, item in enumerate(node.value, start=1))

    def _record(
        self, node: Node, section: str, what: str, readers: dict[str, Callable[[Node], Any]], make: Callable[..., Any]
    ) -> Any:
        """Read one scene record (tool, obstacle, disturbance) and build it with ``make``."""
        entries = self.mapping(node, section, what)
        values: dict[str, Any] = {}
        failed: set[str] = set()
        field_locs = self._read(entries, readers, values, failed) if entries is not None else {}
        record = make(values, loc=self.loc(node), field_locs=field_locs)
        self._skip_failed(record, failed, entries, section)
        return record

    def _tool(self, node: Node) -> ToolSpec:
        return self._record(
            node,
            "tool",
            "scene tool",
            {
                "frame": lambda n: self.string(n, "tool frame"),
                "type": lambda n: self.string(n, "tool type"),
                "size": lambda n: self.vector(n, Dimension.LENGTH, "tool size"),
                "offset": lambda n: self.vector(n, Dimension.LENGTH, "tool offset"),
            },
            lambda values, **where: ToolSpec(**values, **where),
        )

    def _obstacle(self, node: Node, index: int) -> ObstacleSpec:
        return self._record(
            node,
            "obstacle",
            f"obstacle {index}",
            {
                "name": lambda n: self.string(n, "obstacle name"),
                "type": lambda n: self.string(n, "obstacle type"),
                "position": lambda n: self.vector(n, Dimension.LENGTH, "obstacle position"),
                "size": lambda n: self.vector(n, Dimension.LENGTH, "obstacle size"),
                "normal": lambda n: self.vector(n, Dimension.DIMENSIONLESS, "plane normal"),
                "friction": lambda n: self.number(n, Dimension.DIMENSIONLESS, "obstacle friction"),
            },
            lambda values, **where: ObstacleSpec(**{"name": "", "type": "box", **values}, **where),
        )

    def _disturbance(self, node: Node, index: int) -> DisturbanceSpec:
        return self._record(
            node,
            "disturbance",
            f"disturbance {index}",
            {
                "body": lambda n: self.string(n, "disturbance body"),
                "force": lambda n: self.vector(n, Dimension.FORCE, "disturbance force"),
                "torque": lambda n: self.vector(n, Dimension.TORQUE, "disturbance torque"),
                "start": lambda n: self.number(n, Dimension.TIME, "disturbance start"),
                "end": lambda n: self.number(n, Dimension.TIME, "disturbance end"),
            },
            lambda values, **where: DisturbanceSpec(**{"body": "", **values}, **where),
        )
