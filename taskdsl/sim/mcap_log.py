"""MCAP export of a run with ROS 2 message schemas, for Foxglove, PlotJuggler and ``ros2 bag``.

Optional: needs the ``mcap`` and ``mcap-ros2-support`` packages (``pip install 'taskdsl[mcap]'``).
Topics, one message per control step, stamped with the run's time from 0 (log time = stamp):

===========================  ==============================  ==========================================
topic                        type                            content
===========================  ==============================  ==========================================
``/joint_states``            ``sensor_msgs/msg/JointState``  position q (rad), velocity qdot (rad/s), effort tau (Nm)
``/joint_command``           ``sensor_msgs/msg/JointState``  position q_v (rad), velocity qdot_v (rad/s; sim only)
``/tool_wrench``             ``geometry_msgs/msg/WrenchStamped``  the measured contact wrench (N, Nm), world axes
``/tasks/NAME/value``        ``std_msgs/msg/Float64MultiArray``  the task's sigma (its rows: the dimension's label)
``/tasks/NAME/lower|upper``  ``std_msgs/msg/Float64MultiArray``  its bounds (sim only)
===========================  ==============================  ==========================================
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from taskdsl.errors import ToolchainError
from taskdsl.sim.log import SimLog, replaced_atomically
from taskdsl.sim.udp_robot import ServeRecord

_SEPARATOR = "\n" + "=" * 80 + "\n"
_TIME = "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec"
_HEADER = "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id"
_VECTOR3 = "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z"

#: The ROS 2 message definitions (with their dependencies, as ``ros2 bag`` writes them).
MESSAGE_DEFINITIONS = {
    "sensor_msgs/msg/JointState": _SEPARATOR.join(
        [
            "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort",
            _HEADER,
            _TIME,
        ]
    ),
    "geometry_msgs/msg/WrenchStamped": _SEPARATOR.join(
        [
            "std_msgs/Header header\ngeometry_msgs/Wrench wrench",
            _HEADER,
            _TIME,
            "MSG: geometry_msgs/Wrench\ngeometry_msgs/Vector3 force\ngeometry_msgs/Vector3 torque",
            _VECTOR3,
        ]
    ),
    "std_msgs/msg/Float64MultiArray": _SEPARATOR.join(
        [
            "std_msgs/MultiArrayLayout layout\nfloat64[] data",
            "MSG: std_msgs/MultiArrayLayout\nstd_msgs/MultiArrayDimension[] dim\nuint32 data_offset",
            "MSG: std_msgs/MultiArrayDimension\nstring label\nuint32 size\nuint32 stride",
        ]
    ),
}


def require_mcap() -> None:
    """Raises ToolchainError (exit status 3) naming the install command when mcap is missing."""
    try:
        import mcap  # noqa: F401
        import mcap_ros2.writer  # noqa: F401
    except ImportError:
        raise ToolchainError(
            "MCAP export needs the mcap and mcap-ros2-support packages: pip install 'taskdsl[mcap]'"
        ) from None


def _stamp(t: float) -> dict[str, int]:
    ns = int(round(t * 1e9))
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


def write_mcap(
    path: str | Path,
    *,
    t: np.ndarray,
    joint_names: Sequence[str],
    q: np.ndarray,
    qdot: np.ndarray,
    tau: np.ndarray,
    q_v: np.ndarray,
    qdot_v: np.ndarray | None = None,
    wrench: np.ndarray | None = None,
    tasks: Mapping[str, tuple[Sequence[str], np.ndarray, np.ndarray | None, np.ndarray | None]] | None = None,
    frame: str = "world",
) -> Path:
    """Writes one run as MCAP to ``path`` (whole or not at all: a temporary name, then renamed).

    Args:
        t: time of each row, s (first axis of every other array).
        tasks: name -> (row names, value (N, m), lower or None, upper or None).
        wrench: (N, 6) fx fy fz tx ty tz; rows with a NaN are left out (no tool frame).
        frame: the headers' ``frame_id`` (the axes of the wrench).

    Raises:
        ToolchainError: mcap or mcap-ros2-support is not installed.
    """
    require_mcap()
    from mcap_ros2.writer import Writer

    final = Path(path)
    names = [str(n) for n in joint_names]
    with replaced_atomically(final, ".tmp.mcap") as tmp, open(tmp, "wb") as stream:
        writer = Writer(stream)
        schemas = {name: writer.register_msgdef(name, text) for name, text in MESSAGE_DEFINITIONS.items()}
        joint_state, wrench_stamped, array = (
            schemas["sensor_msgs/msg/JointState"],
            schemas["geometry_msgs/msg/WrenchStamped"],
            schemas["std_msgs/msg/Float64MultiArray"],
        )
        task_items = list((tasks or {}).items())
        for k in range(len(t)):
            stamp = _stamp(float(t[k]))
            log_time = stamp["sec"] * 1_000_000_000 + stamp["nanosec"]

            def write(topic: str, schema: Any, message: dict, log_time: int = log_time, k: int = k) -> None:
                writer.write_message(topic, schema, message, log_time=log_time, publish_time=log_time, sequence=k)

            header = {"stamp": stamp, "frame_id": frame}
            write(
                "/joint_states",
                joint_state,
                {
                    "header": header,
                    "name": names,
                    "position": q[k].tolist(),
                    "velocity": qdot[k].tolist(),
                    "effort": tau[k].tolist(),
                },
            )
            command = {"header": header, "name": names, "position": q_v[k].tolist(), "velocity": [], "effort": []}
            if qdot_v is not None:
                command["velocity"] = qdot_v[k].tolist()
            write("/joint_command", joint_state, command)
            if wrench is not None and np.all(np.isfinite(wrench[k])):
                f = wrench[k]
                write(
                    "/tool_wrench",
                    wrench_stamped,
                    {
                        "header": header,
                        "wrench": {
                            "force": {"x": f[0], "y": f[1], "z": f[2]},
                            "torque": {"x": f[3], "y": f[4], "z": f[5]},
                        },
                    },
                )
            for name, (rows, value, lower, upper) in task_items:
                for part, values in (("value", value), ("lower", lower), ("upper", upper)):
                    if values is None:
                        continue
                    layout = {
                        "dim": [{"label": ",".join(rows), "size": len(rows), "stride": len(rows)}],
                        "data_offset": 0,
                    }
                    write(f"/tasks/{name}/{part}", array, {"layout": layout, "data": values[k].tolist()})
        writer.finish()
    return final


def write_sim_mcap(log: SimLog, path: str | Path) -> Path:
    """The MCAP file of a simulation log (``taskdsl sim --mcap``)."""
    tasks = {}
    row_names = log.meta.get("task_rows", {})
    for name in log.task_names:
        value, lower, upper = log.task(name)
        rows = row_names.get(name) or [str(i) for i in range(value.shape[1])]
        tasks[name] = ([str(r) for r in rows], value, lower, upper)
    return write_mcap(
        path,
        t=log.t,
        joint_names=log.meta["joint_names"],
        q=log["q"],
        qdot=log["qdot"],
        tau=log["tau"],
        q_v=log["q_v"],
        qdot_v=log["qdot_v"],
        wrench=log["wrench_measured"],
        tasks=tasks,
    )


def write_serve_mcap(path: str | Path, record: ServeRecord, manifest: Mapping[str, Any]) -> Path:
    """The MCAP file of a ``taskdsl serve`` run: the robot's side, and the task values the
    client reported in its commands."""
    tasks = {
        task["name"]: (
            [str(r) for r in task["rows"]],
            record.sigma[:, task["offset"] : task["offset"] + task["dim"]],
            None,
            None,
        )
        for task in manifest["tasks"]
    }
    return write_mcap(
        path,
        t=record.t,
        joint_names=manifest["joint_names"],
        q=record.q,
        qdot=record.qdot,
        tau=record.tau,
        q_v=record.q_v,
        wrench=record.wrench,
        tasks=tasks,
    )
