"""The spec layer (stage 1): the task specification as typed objects, YAML in and out.

Build a spec in Python with the constructors, or load it from YAML; both give equal
objects::

    from taskdsl.spec import Spec, TaskSpec, check_spec, dump_spec, loads_spec

    spec = Spec(name="reach", tasks=(TaskSpec("reach", "position", frame="tool", target=(0.8, 0.0, 0.3)),))
    check_spec(spec)  # the loader's consistency checks, for specs built in Python
    assert loads_spec(dump_spec(spec)) == spec

This layer knows no robot: frame names and joint counts are checked when the spec is bound
to a robot model.
"""

from taskdsl.spec.check import check_spec
from taskdsl.spec.dump import dump_spec
from taskdsl.spec.load import load_spec, loads_spec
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
    "dump_spec",
    "check_spec",
    "json_schema",
]
