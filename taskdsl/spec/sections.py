"""The sections of the spec format: YAML nodes read into the typed records of :mod:`taskdsl.spec.types`.

Each section reader takes the node of one key and returns its record, with the location
of the record and of each of its values; what it cannot read it reports and leaves at the
default (remembered in ``NodeReader.unloaded``). Readers check only what reading needs
(the node's shape, numbers and units, known keys and task types); whether the values go
together is the check pass's job (:mod:`taskdsl.spec.check`), the same for YAML and Python.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from typing import Any

from yaml import MappingNode, Node, ScalarNode, SequenceNode

from taskdsl.errors import Location
from taskdsl.spec.check import IDENTIFIER
from taskdsl.spec.keys import KEYS
from taskdsl.spec.task_types import TASK_TYPES
from taskdsl.spec.types import (
    FORMAT_VERSION,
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
from taskdsl.spec.units import Dimension, unit_dimension
from taskdsl.spec.yaml_intake import NodeReader, Reader, all_read


class SpecReader(NodeReader):
    """Reads a whole spec document, section by section (:meth:`spec` is the entry)."""

    def __init__(self, filename: str) -> None:
        super().__init__(filename)
        self.source = None if filename.startswith("<") else filename

    def spec(self, root: Node) -> Spec | None:
        """The spec of a document's root node (``None`` when the root is not a mapping of its keys)."""
        if not isinstance(root, MappingNode):
            self.error(
                root,
                f"the spec must be a mapping with the keys {', '.join(KEYS['spec'])}, got {self.describe(root)}",
            )
            return None
        entries = self.mapping(root, "spec", "the spec")
        if entries is None:
            return None
        version = FORMAT_VERSION
        if "taskdsl" in entries:
            node = entries["taskdsl"][1]
            value = self.value(node) if isinstance(node, ScalarNode) else None
            if value != FORMAT_VERSION or isinstance(value, bool) or not isinstance(value, int):
                shown = node.value if isinstance(node, ScalarNode) else self.describe(node)
                self.error(
                    node,
                    f"unsupported format version {shown}; this taskdsl reads version {FORMAT_VERSION} (taskdsl: "
                    f"{FORMAT_VERSION})",
                )
        field_locs = {key: self.loc(value) for key, (_, value) in entries.items()}
        failed: set[str] = set()
        name = ""
        if "name" in entries:
            read = self.string(entries["name"][1], "spec name")
            if read is None:
                failed.add("name")
            name = read or ""
        robot = self._robot(entries["robot"][1]) if "robot" in entries else RobotSpec()
        controller = self._controller(entries["controller"][1]) if "controller" in entries else ControllerSpec()
        limits = self._limits(entries["limits"][1]) if "limits" in entries else LimitsSpec()
        tasks: tuple[TaskSpec, ...] = ()
        if "tasks" in entries:
            tasks = self._tasks(entries["tasks"][1])
            if not tasks:  # not a list, or empty: said
                failed.add("tasks")
        scene = None
        if "scene" in entries and not self.is_null(entries["scene"][1]):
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
            field_locs=field_locs,
        )
        self.mark_unloaded(spec, failed, entries, "spec")
        return replace(spec, unloaded=frozenset(self.unloaded)) if self.unloaded else spec

    def _robot(self, node: Node) -> RobotSpec:
        if isinstance(node, ScalarNode):
            name = self.string(node, "robot")
            if name is None:
                return RobotSpec()
            return RobotSpec(builtin=name, loc=self.loc(node), field_locs={"builtin": self.loc(node)})
        entries = self.mapping(node, "robot", "robot")
        if entries is None:
            return RobotSpec()
        files = [key for key in ("urdf", "mjcf") if key in entries]
        if len(files) != 1:
            self.error(
                node, "robot needs one robot file: {urdf: path} or {mjcf: path}" + (", not both" if files else "")
            )
            return RobotSpec()
        values: dict[str, Any] = {}
        readers: dict[str, Reader] = {
            "urdf": lambda n: self.string(n, "robot 'urdf'"),
            "mjcf": lambda n: self.string(n, "robot 'mjcf'"),
            "package_dirs": lambda n: self._strings(n, "robot 'package_dirs'"),
            "locked_joints": self._locked_joints,
        }
        failed: set[str] = set()
        field_locs = self.read(entries, readers, values, failed)
        if files[0] in failed:
            return RobotSpec()
        if "locked_joints" in entries and isinstance(entries["locked_joints"][1], MappingNode):
            # Each locked joint's own location, for "unknown joint" errors of the model layer.
            for key_node, _ in entries["locked_joints"][1].value:
                if isinstance(key_node, ScalarNode):
                    field_locs[f"locked_joints.{key_node.value}"] = self.loc(key_node)
        robot = RobotSpec(builtin=None, **values, loc=self.loc(node), field_locs=field_locs)
        self.mark_unloaded(robot, failed, entries, "robot")
        return robot

    def _strings(self, node: Node, what: str) -> tuple[str, ...] | None:
        items = node.value if isinstance(node, SequenceNode) else [node]
        values = [self.string(item, what) for item in items]
        return all_read(values)

    def _locked_joints(self, node: Node) -> tuple[tuple[str, float], ...] | None:
        if self.is_null(node):
            return ()
        if not isinstance(node, MappingNode):
            self.error(node, f"robot 'locked_joints' must be a mapping {{joint: value}}, got {self.describe(node)}")
            return None
        pairs: list[tuple[str, float] | None] = []
        for key_node, value_node in node.value:
            name = self.string(key_node, "a locked joint's name")
            value = self.number(value_node, (Dimension.ANGLE, Dimension.LENGTH), f"locked joint '{name}'")
            pairs.append(None if name is None or value is None else (name, value))
        read = all_read(pairs)
        return None if read is None else tuple(read)

    def _controller(self, node: Node) -> ControllerSpec:
        entries = self.mapping(node, "controller", "controller")
        if entries is None:
            return ControllerSpec()
        values: dict[str, Any] = {}
        readers: dict[str, Reader] = {
            "rate": lambda n: self.number(n, Dimension.FREQUENCY, "controller rate"),
            "stiffness": lambda n: self.vector(n, Dimension.STIFFNESS, "controller stiffness"),
            "regularization": lambda n: self.number(n, Dimension.DIMENSIONLESS, "controller regularization"),
            "strategy": lambda n: self.string(n, "controller strategy"),
            "solver": lambda n: self.string(n, "controller solver"),
            "reverse_priority": lambda n: None if self.is_null(n) else self._reverse_priority(n),
            "ghc": lambda n: None if self.is_null(n) else self._ghc(n),
        }
        failed: set[str] = set()
        field_locs = self.read(entries, readers, values, failed)
        failed.discard("reverse_priority")  # a broken entry keeps its defaults; its own values are skipped
        failed.discard("ghc")  # likewise
        controller = ControllerSpec(**values, loc=self.loc(node), field_locs=field_locs)
        self.mark_unloaded(controller, failed, entries, "controller")
        return controller

    def _reverse_priority(self, node: Node) -> ReversePrioritySpec:
        """``controller.reverse_priority``: the settings of that strategy (plain SI numbers)."""
        entries = self.mapping(node, "reverse_priority", "controller reverse_priority")
        if entries is None:
            return ReversePrioritySpec()
        what = "reverse_priority"
        readers: dict[str, Reader] = {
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
        field_locs = self.read(entries, readers, values, failed)
        if "lambda" in values:  # a Python keyword: the field is lambda_
            values["lambda_"] = values.pop("lambda")
        settings = ReversePrioritySpec(**values, loc=self.loc(node), field_locs=field_locs)
        self.mark_unloaded(settings, failed, entries, "reverse_priority")
        return settings

    def _ghc(self, node: Node) -> GhcSpec:
        """``controller.ghc``: the priority matrix, its schedule and the Gram-Schmidt tolerance."""
        entries = self.mapping(node, "ghc", "controller ghc")
        if entries is None:
            return GhcSpec()
        readers: dict[str, Reader] = {
            "tolerance": lambda n: self.number(n, Dimension.DIMENSIONLESS, "ghc tolerance"),
            "priorities": lambda n: self._relations(n, "ghc priorities"),
            "absent": lambda n: self._names(n, "ghc absent"),
            "schedule": lambda n: self._stages(n),
        }
        values: dict[str, Any] = {}
        failed: set[str] = set()
        field_locs = self.read(entries, readers, values, failed)
        settings = GhcSpec(**values, loc=self.loc(node), field_locs=field_locs)
        self.mark_unloaded(settings, failed, entries, "ghc")
        return settings

    def _names(self, node: Node, what: str) -> tuple[str, ...] | None:
        """A task name or a list of task names."""
        if self.is_null(node):
            return ()
        items = node.value if isinstance(node, SequenceNode) else [node]
        return all_read([self.string(item, f"{what} (task names)") for item in items])

    def _relations(self, node: Node, what: str) -> tuple[PriorityRelation, ...] | None:
        """A list of 'a > b > c', 'a = b' or {'a > b': alpha} items (one item alone is a list too)."""
        if self.is_null(node):
            return ()
        items = node.value if isinstance(node, SequenceNode) else [node]
        return all_read([self._relation(item, what) for item in items])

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
            self.error(node, f"{what}: each item must be {forms}, got {self.describe(node)}")
            return None
        operator = "=" if "=" in node.value and ">" not in node.value else ">"
        names = self._chain(node, what, forms, operator)
        if names is None:
            return None
        return PriorityRelation(names, "equal" if operator == "=" else "strict", loc=self.loc(node))

    def _chain(self, node: Node, what: str, forms: str, operator: str) -> tuple[str, ...] | None:
        text = node.value if isinstance(node, ScalarNode) and isinstance(node.value, str) else None
        parts = [part.strip() for part in text.split(operator)] if text is not None else []
        if len(parts) < 2 or not all(IDENTIFIER.match(part) for part in parts):
            self.error(
                node, f"{what}: expected {forms}, got {text!r}" if text is not None else f"{what}: expected {forms}"
            )
            return None
        return tuple(parts)

    def _stages(self, node: Node) -> tuple[PriorityStage, ...] | None:
        if self.is_null(node):
            return ()
        if not isinstance(node, SequenceNode):
            self.error(
                node,
                f"ghc schedule must be a list of {{at, duration, priorities, insert, remove}}, got "
                f"{self.describe(node)}",
            )
            return None
        return tuple(self._stage(item, index) for index, item in enumerate(node.value, start=1))

    def _stage(self, node: Node, index: int) -> PriorityStage:
        what = f"ghc schedule entry {index}"
        return self.record(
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

    def _limits(self, node: Node) -> LimitsSpec:
        entries = self.mapping(node, "limits", "limits")
        if entries is None:
            return LimitsSpec()
        values: dict[str, Any] = {}
        by_joint: list[tuple[str, str, float, str]] = []
        joint_locs: dict[str, Location] = {}
        readers: dict[str, Reader] = {
            "position": self._position_limits,
            **{
                key: self._joint_limit_reader(key, rotational, linear, by_joint, joint_locs)
                for key, rotational, linear in (
                    ("velocity", Dimension.ANGULAR_VELOCITY, Dimension.LINEAR_VELOCITY),
                    ("acceleration", Dimension.ANGULAR_ACCELERATION, Dimension.LINEAR_ACCELERATION),
                    ("torque", Dimension.TORQUE, Dimension.FORCE),
                )
            },
        }
        failed: set[str] = set()
        field_locs = self.read(entries, readers, values, failed)
        values = {key: value for key, value in values.items() if value != ()}  # a mapping: by joint only
        field_locs.update(joint_locs)
        limits = LimitsSpec(**values, by_joint=tuple(by_joint), loc=self.loc(node), field_locs=field_locs)
        self.mark_unloaded(limits, failed, entries, "limits")
        return limits

    def _joint_limit_reader(
        self,
        key: str,
        rotational: Dimension,
        linear: Dimension,
        by_joint: list[tuple[str, str, float, str]],
        joint_locs: dict[str, Location],
    ) -> Reader:
        """A limit: one value, one per joint, or a mapping {joint: value} in the joint's own units (rotational
        or linear); a mapping's entries go to ``by_joint`` and the reader returns ``()``."""

        def read(node: Node) -> tuple[float, ...] | None:
            if self.is_null(node):
                return None
            if not isinstance(node, MappingNode):
                return self.vector(node, rotational, f"{key} limit")
            for key_node, value_node in node.value:
                joint = self.string(key_node, f"a joint name in the {key} limit")
                value = self.number(value_node, (rotational, linear), f"{key} limit of '{joint}'")
                if joint is None or value is None:
                    continue
                dimension = unit_dimension(self.value(value_node))
                kind = "number" if dimension is None else ("rotational" if dimension == rotational else "linear")
                by_joint.append((key, joint, value, kind))
                joint_locs[f"{key}.{joint}"] = self.loc(key_node)
            return ()

        return read

    def _position_limits(self, node: Node) -> tuple[tuple[float, ...], tuple[float, ...]] | None:
        if self.is_null(node):
            return None
        if isinstance(node, ScalarNode):
            bound = self.number(node, Dimension.ANGLE, "position limit")
            return None if bound is None else ((-abs(bound),), (abs(bound),))
        if not isinstance(node, SequenceNode) or len(node.value) != 2:
            count = f"{len(node.value)} values" if isinstance(node, SequenceNode) else self.describe(node)
            self.error(
                node,
                "position limits: expected a pair [lower, upper] (each a number or a per-joint list) or one number "
                f"for +-value, got {count}",
            )
            return None
        lower = self.vector(node.value[0], Dimension.ANGLE, "lower position limit")
        upper = self.vector(node.value[1], Dimension.ANGLE, "upper position limit")
        return None if lower is None or upper is None else (lower, upper)

    def _tasks(self, node: Node) -> tuple[TaskSpec, ...]:
        if not isinstance(node, SequenceNode):
            self.error(node, f"'tasks' must be a list of tasks, got {self.describe(node)}")
            return ()
        if not node.value:
            self.error(node, "'tasks' is empty; a spec needs at least one task")
            return ()
        return tuple(self._task(item, index) for index, item in enumerate(node.value, start=1))

    def _task(self, node: Node, index: int) -> TaskSpec:
        entries = self.mapping(node, "task", self._task_label(node, index))
        if entries is None:
            broken = TaskSpec(name="", type="", loc=self.loc(node))
            self.unloaded.add(self.loc(node))
            return broken
        name_node = entries["name"][1] if "name" in entries else None
        name = self.string(name_node, "task name") if name_node is not None else None
        label = f"task '{name}'" if name else f"task {index}"
        task_type = None
        if "type" in entries:
            task_type = self.choice(entries["type"][1], "task type", tuple(TASK_TYPES), f" in {label}")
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
                if self.is_null(value_node):
                    return None
                if key == "target" and isinstance(value_node, ScalarNode) and value_node.value == "initial":
                    return "initial"
                return self.vector(value_node, dims_for, f"'{key}' of {label}")

            return read

        readers: dict[str, Reader] = {
            "priority": lambda n: self.integer(n, f"priority of {label}"),
            "frame": lambda n: None if self.is_null(n) else self.string(n, f"'frame' of {label}"),
            "target": bound("target"),
            "min": bound("min"),
            "max": bound("max"),
            "gain": lambda n: self._gain(n, label),
            "weight": lambda n: self.number(n, Dimension.DIMENSIONLESS, f"weight of {label}"),
            "expr": lambda n: None if self.is_null(n) else self.string(n, f"'expr' of {label}"),
        }
        values: dict[str, Any] = {}
        field_locs = self.read(entries, readers, values, failed)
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
        if task_type is None and "type" in entries:
            failed.add("type")  # the check pass skips the task: without a type, sizes and units are unknown
        self.mark_unloaded(task, failed, entries, "task")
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
        described = TASK_TYPES[task_type]
        full_dims, full_names, every = described.dimensions, described.rows, described.distinct_dimensions

        def dims_for(count: int) -> list[tuple[Dimension, ...]]:
            if full_names is not None and count == len(full_names) and count > 1:
                return [(dim,) for dim in full_dims]
            if full_names is not None and subspace and isinstance(subspace[0], str) and count == len(subspace):
                return [(full_dims[full_names.index(name)],) if name in full_names else every for name in subspace]
            return [every] * count

        return dims_for

    def _subspace(self, node: Node, label: str) -> tuple | None:
        what = f"subspace of {label}"
        if self.is_null(node):
            return None
        if isinstance(node, ScalarNode):
            name = self.string(node, what)
            return None if name is None else (name,)
        if not isinstance(node, SequenceNode) or not node.value:
            self.error(
                node, f"{what} must be a list of row names or a matrix (a list of rows), got {self.describe(node)}"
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
                    f"{what} must be row names (e.g. [x, z]) or a matrix [[...], [...]], got {self.describe(item)}",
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
        readers: dict[str, Reader] = {
            "initial": lambda n: None if self.is_null(n) else self.vector(n, Dimension.ANGLE, "initial configuration"),
            "duration": lambda n: self.number(n, Dimension.TIME, "scene duration"),
            "timestep": lambda n: self.number(n, Dimension.TIME, "scene timestep"),
            "tool": lambda n: None if self.is_null(n) else self._tool(n),
            "obstacles": lambda n: self._list(n, "obstacles", self._obstacle),
            "disturbances": lambda n: self._list(n, "disturbances", self._disturbance),
            **{key: self._joint_values(key) for key in ("armature", "damping", "friction")},
        }
        failed: set[str] = set()
        field_locs = self.read(entries, readers, values, failed)
        # A list with a broken record still loads (the record keeps its defaults and its
        # failed values are skipped), so that the other records are checked.
        failed -= {"tool", "obstacles", "disturbances"}
        scene = SceneSpec(**values, loc=self.loc(node), field_locs=field_locs)
        self.mark_unloaded(scene, failed, entries, "scene")
        return scene

    def _joint_values(self, key: str) -> Reader:
        """Reader of a scene key with one value or one per joint, in SI units (armature, damping, friction)."""

        def read(node: Node) -> tuple[float, ...] | None:
            return None if self.is_null(node) else self.vector(node, Dimension.DIMENSIONLESS, f"scene {key}")

        return read

    def _list(self, node: Node, what: str, read: Callable[[Node, int], Any]) -> tuple:
        if self.is_null(node):
            return ()
        if not isinstance(node, SequenceNode):
            self.error(node, f"scene '{what}' must be a list, got {self.describe(node)}")
            return ()
        return tuple(read(item, index) for index, item in enumerate(node.value, start=1))

    def _tool(self, node: Node) -> ToolSpec:
        return self.record(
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
        return self.record(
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
        return self.record(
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
