"""Scene geometry that plant faults add through ``mujoco.MjSpec`` before the plant is compiled.

- ``add_surface_tiles``: the surface plane cut at an edge into two boxes ("tiles") whose top faces lie in the
  plane, the far one raised or lowered by a height (a step) or moved on by a width (a gap). The tiles are named
  ``plant.SURFACE_PART_PREFIX + tag + "_" + j``: the plant measures their contact with the tip as the surface's,
  and ``Plant.use_surface(tag)`` swaps them in for the plane (and back) during the fault. The nominal model keeps
  the plane.
- ``add_floor_patch``: a thin see-through box on the floor that shows a patch in the viewer and the recording
  (it collides with nothing).

The edge is the line where a world axis (``"x"``, ``"y"`` or ``"z"``, which must lie in the surface plane) takes
the value ``edge_m``; "beyond" is the side where that coordinate is larger.
"""

from __future__ import annotations

import mujoco
import numpy as np

from mobman_mj.errors import InvalidParameterError
from mobman_mj.fixed_order import dot
from mobman_mj.plant import SURFACE_GEOM, SURFACE_PART_PREFIX

AXES = {"x": np.array([1.0, 0.0, 0.0]), "y": np.array([0.0, 1.0, 0.0]), "z": np.array([0.0, 0.0, 1.0])}
#: half sizes of a tile (m): along the edge's normal and along the edge; half its thickness
TILE_HALF_LENGTH_M = 20.0
TILE_HALF_THICKNESS_M = 0.05


def _plane_frame(spec: mujoco.MjSpec) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """The surface plane's point (3,), rotation (3, 3) (its z axis the normal), rgba and collision affinity, from
    a compiled copy."""
    m = spec.compile()
    g = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, SURFACE_GEOM)
    if g < 0 or m.geom_bodyid[g] != 0 or m.geom_type[g] != mujoco.mjtGeom.mjGEOM_PLANE:
        raise InvalidParameterError("scene", SURFACE_GEOM, "needs a plane geom 'surface' in the world body")
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, m.geom_quat[g])
    return m.geom_pos[g].copy(), R.reshape(3, 3), m.geom_rgba[g].copy(), int(m.geom_conaffinity[g])


def add_surface_tiles(
    spec: mujoco.MjSpec, tag: str, *, edge_axis: str, edge_m: float, height_m: float = 0.0, gap_m: float = 0.0
) -> None:
    """Two tiles replacing the surface plane during a fault: the near one up to the edge in the plane, the far
    one from ``edge_m + gap_m`` on, its top ``height_m`` above the plane (along its normal; m). They are compiled
    able to collide with the tip (MuJoCo builds its collision structures from the compiled flags; the plant then
    turns them off until ``use_surface``)."""
    p0, R, rgba, affinity = _plane_frame(spec)
    n = R[:, 2]
    a = AXES[edge_axis]
    if abs(dot(a, np.ascontiguousarray(n))) > 1e-9:
        why = f"must lie in the surface plane (its normal is {n.round(3).tolist()})"
        raise InvalidParameterError("edge_axis", edge_axis, why)
    b = np.cross(n, a)
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.column_stack([a, b, n]).ravel())
    u_edge = edge_m - dot(a, np.ascontiguousarray(p0, dtype=float))  # the edge's offset from the plane's point along a
    L, T = TILE_HALF_LENGTH_M, TILE_HALF_THICKNESS_M
    near = p0 + (u_edge - L) * a - T * n
    far = p0 + (u_edge + gap_m + L) * a + (height_m - T) * n
    parent = spec.worldbody
    for j, centre in enumerate((near, far)):
        parent.add_geom(
            name=f"{SURFACE_PART_PREFIX}{tag}_{j}", type=mujoco.mjtGeom.mjGEOM_BOX, size=[L, L, T],
            pos=centre.tolist(), quat=quat.tolist(), contype=0, conaffinity=affinity, friction=[0.0, 0.0, 0.0],
            rgba=[float(rgba[0]), float(rgba[1]), float(rgba[2]), float(rgba[3])],
        )  # fmt: skip


def add_floor_patch(spec: mujoco.MjSpec, tag: str, *, x_m: tuple[float, float], y_m: tuple[float, float]) -> None:
    """A see-through marker of the rectangle x_m x y_m (m) on the floor (z = 0); collides with nothing."""
    hx, hy = (x_m[1] - x_m[0]) / 2, (y_m[1] - y_m[0]) / 2
    spec.worldbody.add_geom(
        name=f"patch_{tag}", type=mujoco.mjtGeom.mjGEOM_BOX, size=[hx, hy, 0.001],
        pos=[(x_m[0] + x_m[1]) / 2, (y_m[0] + y_m[1]) / 2, 0.001], contype=0, conaffinity=0, group=2,
        rgba=[0.2, 0.4, 0.9, 0.35],
    )  # fmt: skip
