"""Stage 6: running compiled controllers from Python, and the reference solver."""

from taskdsl.runtime.controller import Controller, StepResult, TaskValue

__all__ = ["Controller", "StepResult", "TaskValue"]
