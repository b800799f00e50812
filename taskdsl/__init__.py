"""taskdsl: prioritized inequality task hierarchies compiled to dependency-free C.

import taskdsl
controller = taskdsl.compile("specs/table2_point_to_point.yaml", "build/t2")
controller.reset(q0)
result = controller.step(q, q_v)      # result.qdot_v, result.status, result.tasks, ...
"""

__version__ = "0.1.0"

__all__ = ["Controller", "__version__", "compile", "load_spec"]


def __getattr__(name: str):
    # Lazy: `import taskdsl` (and the CLI's start) should not pay for casadi and Pinocchio.
    if name == "compile":
        from taskdsl.pipeline import compile

        return compile
    if name == "Controller":
        from taskdsl.runtime import Controller

        return Controller
    if name == "load_spec":
        from taskdsl.spec import load_spec

        return load_spec
    raise AttributeError(f"module 'taskdsl' has no attribute '{name}'")
