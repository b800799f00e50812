"""Synthetic serial chains and specs for the scaling benchmark.

A chain of ``n`` revolute joints with alternating z / y axes (like the LWR's), equal link
lengths summing to 1.2 m, cylinder inertias from the link geometry, and a fixed ``tool``
link at the end. A spec with ``k`` levels takes levels 1..k-1 from :data:`_TASKS` and the
posture as level k (``k = 1``: posture only).
"""

from __future__ import annotations

from pathlib import Path

import yaml

_LENGTH = 1.2  # m, base to flange
_MASS = 13.0  # kg, all links


def chain_urdf(n: int, folder: Path) -> Path:
    """Writes ``chain<n>.urdf`` into ``folder`` and returns its path."""
    length, mass, radius = _LENGTH / n, _MASS / n, 0.06
    ixx = mass * (3 * radius**2 + length**2) / 12.0
    izz = mass * radius**2 / 2.0
    parts = [f'<?xml version="1.0"?>\n<robot name="chain{n}">', '  <link name="base_link"/>']
    parent = "base_link"
    for i in range(1, n + 1):
        axis = "0 0 1" if i % 2 else "0 1 0"
        origin = "0 0 0" if i == 1 else f"0 0 {length:.6f}"
        parts.append(
            f'  <link name="link{i}"><inertial><origin xyz="0 0 {length / 2:.6f}"/><mass value="{mass:.6f}"/>'
            f'<inertia ixx="{ixx:.6g}" iyy="{ixx:.6g}" izz="{izz:.6g}" ixy="0" ixz="0" iyz="0"/></inertial></link>'
        )
        parts.append(
            f'  <joint name="j{i}" type="revolute"><parent link="{parent}"/><child link="link{i}"/>'
            f'<origin xyz="{origin}"/><axis xyz="{axis}"/>'
            f'<limit lower="-2.9" upper="2.9" velocity="2.0" effort="100"/></joint>'
        )
        parent = f"link{i}"
    parts.append('  <link name="tool"/>')
    parts.append(
        f'  <joint name="tool_joint" type="fixed"><parent link="{parent}"/><child link="tool"/>'
        f'<origin xyz="0 0 {length:.6f}"/></joint>'
    )
    parts.append("</robot>\n")
    path = folder / f"chain{n}.urdf"
    path.write_text("\n".join(parts))
    return path


def _tasks(n: int) -> list[dict]:
    """The task list levels 1..k-1 draw from, in order (equalities and inequalities mixed)."""
    half, quarter = max(1, n // 2), max(1, n // 4)
    return [
        {"name": "tool_position", "type": "position", "frame": "tool", "target": [0.5, 0.1, 0.6], "gain": 3},
        {"name": "tool_orientation", "type": "orientation", "frame": "tool", "target": "initial", "gain": 3},
        {
            "name": "mid_height",
            "type": "position",
            "frame": f"link{half}",
            "subspace": ["z"],
            "min": 0.3,
            "max": 0.9,
            "gain": 5,
        },
        {
            "name": "joint_range",
            "type": "joint_position",
            "subspace": [f"j{i}" for i in range(1, half + 1)],
            "min": -1.5,
            "max": 1.5,
            "gain": 2,
        },
        {
            "name": "elbow_position",
            "type": "position",
            "frame": f"link{3 * n // 4 or 1}",
            "target": [0.3, 0.0, 0.5],
            "gain": 1,
        },
        {
            "name": "low_xy",
            "type": "position",
            "frame": f"link{quarter}",
            "subspace": ["x", "y"],
            "min": -0.2,
            "max": 0.2,
            "gain": 2,
        },
        {
            "name": "wrist_zero",
            "type": "joint_position",
            "subspace": [f"j{i}" for i in range(n - 2, n + 1)],
            "target": 0,
            "gain": 1,
        },
    ]


def chain_spec(urdf: Path, n: int, levels: int, folder: Path) -> Path:
    """Writes the spec of chain ``n`` with ``levels`` priority levels; returns its path."""
    tasks = [dict(task, priority=i + 1) for i, task in enumerate(_tasks(n)[: levels - 1])]
    tasks.append({"name": "posture", "type": "joint_position", "priority": levels, "target": 0, "gain": 0.3})
    spec = {
        "taskdsl": 1,
        "name": f"chain{n}_levels{levels}",
        "robot": {"urdf": str(urdf)},
        "controller": {"rate": "500 Hz", "stiffness": "200 Nm/rad", "regularization": 0.01, "strategy": "cascade"},
        "limits": {
            "position": ["-120 deg", "120 deg"],
            "velocity": "20 deg/s",
            "acceleration": "1000 deg/s^2",
            "torque": "15 Nm",
        },
        "tasks": tasks,
    }
    path = folder / f"chain{n}_levels{levels}.yaml"
    path.write_text(yaml.safe_dump(spec, sort_keys=False))
    return path
