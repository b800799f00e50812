"""The spec layer (stage 1): the task specification as typed objects, YAML in and out.

Build a spec in Python with the constructors, or load it from YAML; both give equal
objects::

    from taskdsl.spec import Spec, TaskSpec, check_spec, dump_spec, loads_spec

    spec = Spec(name="reach", tasks=(TaskSpec("reach", "position", frame="tool", target=(0.8, 0.0, 0.3)),))
    check_spec(spec)  # the check pass of this layer, as load_spec runs it on a file
    assert loads_spec(dump_spec(spec)) == spec

This layer knows no robot and no strategy: ``robot:`` and ``controller.strategy`` are names
here, which ``taskdsl.pipeline.check`` (run by ``load``, ``validate`` and ``compile`` on
every spec) looks up in the model's and the levels' registries; frame names and joint
counts are checked when the spec is bound to a robot model. The task types are the table
of :mod:`taskdsl.spec.task_types`.
"""

from taskdsl.spec.check import check_spec
from taskdsl.spec.dump import dump_spec
from taskdsl.spec.load import load_spec, loads_spec, read_spec
from taskdsl.spec.schema import json_schema
from taskdsl.spec.types import (
    ControllerSpec,
    DisturbanceSpec,
    LimitsSpec,
    ObstacleSpec,
    ReversePrioritySpec,
    RobotSpec,
    SceneSpec,
    Spec,
    TaskSpec,
    ToolSpec,
)

__all__ = [
    "Spec",
    "TaskSpec",
    "RobotSpec",
    "ControllerSpec",
    "LimitsSpec",
    "ReversePrioritySpec",
    "SceneSpec",
    "ObstacleSpec",
    "ToolSpec",
    "DisturbanceSpec",
    "load_spec",
    "loads_spec",
    "read_spec",
    "dump_spec",
    "check_spec",
    "json_schema",
]
