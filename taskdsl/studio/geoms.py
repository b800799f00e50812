"""The scene's geoms for the page's WebGL view: shapes once, poses per frame.

The page draws MuJoCo's own geoms (boxes, spheres, cylinders, capsules, ellipsoids, planes,
meshes) at the poses MuJoCo computed, so what is seen is what collides.
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

_TYPES = {
    mujoco.mjtGeom.mjGEOM_PLANE: "plane",
    mujoco.mjtGeom.mjGEOM_SPHERE: "sphere",
    mujoco.mjtGeom.mjGEOM_CAPSULE: "capsule",
    mujoco.mjtGeom.mjGEOM_ELLIPSOID: "ellipsoid",
    mujoco.mjtGeom.mjGEOM_CYLINDER: "cylinder",
    mujoco.mjtGeom.mjGEOM_BOX: "box",
    mujoco.mjtGeom.mjGEOM_MESH: "mesh",
}
#: MuJoCo's convention: geom groups 0-2 are visible by default, 3-5 are hidden.
_VISIBLE_GROUPS = 3
#: A mesh above this many triangles is drawn as its bounding box (the page stays light).
MAX_MESH_FACES = 20_000


def visible_geoms(model: mujoco.MjModel) -> list[int]:
    """The geoms the page draws: of a drawable type, in a visible group, not transparent."""
    return [
        g
        for g in range(model.ngeom)
        if int(model.geom_type[g]) in _TYPES and model.geom_group[g] < _VISIBLE_GROUPS and model.geom_rgba[g][3] > 0
    ]


def scene_geometry(model: mujoco.MjModel) -> list[dict[str, Any]]:
    """Per drawn geom: its name, type, size (MuJoCo's convention), colour and, for a mesh,
    its vertices and triangles (in the geom's frame)."""
    out = []
    for g in visible_geoms(model):
        kind = _TYPES[int(model.geom_type[g])]
        item: dict[str, Any] = {
            "name": mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom{g}",
            "type": kind,
            "size": [round(float(v), 6) for v in model.geom_size[g]],
            "rgba": [round(float(v), 3) for v in model.geom_rgba[g]],
            "static": int(model.geom_bodyid[g]) == 0,
        }
        if kind == "mesh":
            mesh = int(model.geom_dataid[g])
            v0, nv = int(model.mesh_vertadr[mesh]), int(model.mesh_vertnum[mesh])
            f0, nf = int(model.mesh_faceadr[mesh]), int(model.mesh_facenum[mesh])
            if nf > MAX_MESH_FACES:
                item["type"] = "box"
                item["size"] = [round(float(v), 6) for v in model.geom_aabb[g][3:]]
            else:
                item["vertices"] = np.round(model.mesh_vert[v0 : v0 + nv], 6).reshape(-1).tolist()
                item["faces"] = model.mesh_face[f0 : f0 + nf].reshape(-1).tolist()
        out.append(item)
    return out


class GeomPoses:
    """The drawn geoms' world poses from a model's data, as the page takes them."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        self.data = data
        self.ids = np.asarray(visible_geoms(model), dtype=int)

    def poses(self) -> list[float]:
        """Per drawn geom, 12 numbers: position (3) then the rotation matrix, row-major (9)."""
        d = self.data
        flat = np.concatenate([d.geom_xpos[self.ids], d.geom_xmat[self.ids]], axis=1)
        return np.round(flat, 5).reshape(-1).tolist()
