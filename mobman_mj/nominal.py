"""Pinocchio side: the nominal model of any robot, built from the same file as the plant, its error knobs, dynamics.

``robots.pinocchio_model.build_nominal`` is the one builder of a robot's nominal model: from a robot written in
MJCF (the seed's 2-link robot; ``NominalModel.from_mjcf`` of one of its scenes, Pinocchio's MJCF parser with a planar
root joint) or read from a URDF (``robots.pinocchio_model.urdf_model``: the URDF parser with a planar root joint,
the held joints locked, a tip frame added). Both give a ``NominalModel``.

The free functions take ``(model, data, q, v)`` like Pinocchio's own API and
return arrays in Pinocchio's coordinates (see ``coordinates.py``):
``q`` (nq,), ``v`` (nv,). Units: SI (kg, m, s, N, N m).

Equation of motion of the unconstrained robot (seed eq. (1) without the
constraint forces): ``M(q) v' + C(q, v) v + G(q) = tau``.
"""

from __future__ import annotations

import math
import tempfile
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import pinocchio as pin

from mobman_mj.errors import InvalidParameterError, ModelFileError, UnknownNameError
from mobman_mj.fixed_order import matmul_t
from mobman_mj.mjcf import compile_spec, flattened_xml, load_spec
from mobman_mj.variation import InertialVariation

ROOT_JOINTS = ("planar", "freeflyer", "fixed")


def _mj_body_inertia(m: mujoco.MjModel, body: int) -> pin.Inertia:
    """The body's spatial inertia in its own frame, from MuJoCo's compiled (full-precision) values."""
    R = np.empty(9)
    mujoco.mju_quat2Mat(R, m.body_iquat[body])
    R = R.reshape(3, 3)
    I_c = np.empty((3, 3))
    matmul_t(R * m.body_inertia[body], R, I_c)  # R diag(I) R^T in a fixed order (fixed_order)
    return pin.Inertia(float(m.body_mass[body]), m.body_ipos[body].copy(), I_c)


def build_pinocchio(
    path: str | Path,
    *,
    root_joint: str = "planar",
    root_name: str = "root",
) -> tuple[pin.Model, mujoco.MjModel]:
    """Pinocchio's model of an MJCF file, and MuJoCo's compiled model of the same file.

    ``root_joint``: "planar" or "freeflyer" replace the root body's free joint;
    "fixed" keeps the file's own root (a fixed base, or a free joint that
    Pinocchio turns into its own). Works around two parser gaps: Pinocchio
    ignores a root joint when the base carries a free joint (we drop the free
    joint first), and it drops the base body's position under a root joint
    (we restore it from MuJoCo's compiled model).
    """
    if root_joint not in ROOT_JOINTS:
        raise UnknownNameError("root joint", root_joint, ROOT_JOINTS)
    path = Path(path)
    mj_model = compile_spec(load_spec(path), path)
    xml, _had_free = flattened_xml(path, drop_root_freejoint=root_joint != "fixed")
    with tempfile.TemporaryDirectory() as tmp:
        flat = Path(tmp) / path.name
        flat.write_text(xml)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)
            try:
                if root_joint == "fixed":
                    model = pin.buildModelFromMJCF(str(flat))
                else:
                    jm = pin.JointModelPlanar() if root_joint == "planar" else pin.JointModelFreeFlyer()
                    model = pin.buildModelFromMJCF(str(flat), jm, root_name)
            except Exception as exc:
                raise ModelFileError(f"Pinocchio cannot parse {path}: {exc}") from exc
    if isinstance(model, tuple):
        model = model[0]
    if root_joint != "fixed":
        # the root body's placement in the world, which the parser drops under a root joint
        root_body = int(mj_model.body_rootid[1]) if mj_model.nbody > 1 else 0
        R = np.empty(9)
        mujoco.mju_quat2Mat(R, mj_model.body_quat[root_body])
        model.jointPlacements[1] = pin.SE3(R.reshape(3, 3), mj_model.body_pos[root_body].copy())
    return model, mj_model


def apply_variation(model: pin.Model, mj_model: mujoco.MjModel, variation: InertialVariation) -> None:
    """Apply an inertial variation to ``model`` in place.

    Each joint's inertia is the sum of the inertias of the MJCF bodies that
    move with it; a body's factor scales its mass and rotational inertia, its
    centre of mass stays where it is. The overall ``scale`` multiplies every
    joint inertia exactly by that number.
    """
    body_names = {mj_model.body(b).name for b in range(1, mj_model.nbody)}
    for name in variation.body_scales:
        if name not in body_names:
            raise UnknownNameError("body", name, body_names)
    for b in range(1, mj_model.nbody):
        name = mj_model.body(b).name
        extra = variation.body_scales.get(name, 1.0)
        if extra == 1.0:
            continue
        fid = model.getFrameId(name, pin.FrameType.BODY)
        frame = model.frames[fid]
        I_b = frame.placement.act(_mj_body_inertia(mj_model, b))
        J = model.inertias[frame.parentJoint]
        model.inertias[frame.parentJoint] = _scaled_sum(J, I_b, extra)
    if variation.scale != 1.0:
        s = variation.scale
        for j in range(1, model.njoints):
            J = model.inertias[j]
            model.inertias[j] = pin.Inertia(s * J.mass, J.lever.copy(), s * J.inertia)
    p = variation.payload
    if p.body not in body_names:  # checked even for a massless payload, as the plant does
        raise UnknownNameError("body", p.body, body_names)
    if p.mass_kg > 0.0:
        fid = model.getFrameId(p.body, pin.FrameType.BODY)
        frame = model.frames[fid]
        I_p = frame.placement.act(pin.Inertia(p.mass_kg, np.array(p.pos_m), np.diag(p.inertia_diag)))
        model.inertias[frame.parentJoint] = model.inertias[frame.parentJoint] + I_p


def _scaled_sum(J: pin.Inertia, I_b: pin.Inertia, factor: float) -> pin.Inertia:
    """``J - I_b + factor * I_b``: replace body inertia ``I_b`` inside joint inertia ``J`` by its scaled copy.

    Done on the dynamic parameters ``(m, m c, I_origin)``, which are linear in the inertia: Pinocchio
    refuses to build the intermediate ``-I_b`` ("The 3d inertia should be positive").
    """
    return pin.Inertia.FromDynamicParameters(J.toDynamicParameters() + (factor - 1.0) * I_b.toDynamicParameters())


#: the description of each MJCF scene whose robot ``robots.pinocchio_model.build_nominal`` has built (resolved path
#: -> ``robots.RobotDescription``): a later ``NominalModel.from_mjcf`` of the same scene (a payload step's rebuild)
#: knows its robot too
SCENE_ROBOTS: dict[str, Any] = {}


@dataclass
class NominalModel:
    """The nominal model: Pinocchio's model and data, and the frames the reduction uses.

    tip_frame: the tip's frame id (at the tip sphere's centre). variation: the inertial variation applied (a URDF
    robot's error is applied by ``robots.setup`` instead). source: the file it was built from. sensor_frame: the
    wrist sensor's link's frame, -1 for none. description: the robot's record (``robots.RobotDescription``), None
    for a bare MJCF scene.
    """

    model: pin.Model
    data: pin.Data
    tip_frame: int
    variation: InertialVariation = field(default_factory=InertialVariation)
    source: Path = field(default_factory=Path)
    sensor_frame: int = -1
    description: Any = None

    def joint_slices(self, name: str) -> tuple[slice, slice]:
        """``(q slice, v slice)`` of joint ``name`` in this model."""
        if not self.model.existJointName(name):
            raise UnknownNameError("joint", name, list(self.model.names)[1:])
        j = self.model.joints[self.model.getJointId(name)]
        return slice(j.idx_q, j.idx_q + j.nq), slice(j.idx_v, j.idx_v + j.nv)

    def neutral(self) -> np.ndarray:
        """Pinocchio's neutral configuration (q,)."""
        return pin.neutral(self.model)

    def configuration(self, arm: np.ndarray, *, x: float = 0.0, y: float = 0.0, theta: float = 0.0) -> np.ndarray:
        """``q`` with the platform at ``(x, y, theta)``, the arm at ``arm`` (rad), the wheels at 0 (needs the
        ``description``: the arm's joint names)."""
        if self.description is None:
            raise InvalidParameterError("description", None, "configuration needs the robot's description")
        q = self.neutral()
        q[:4] = (x, y, math.cos(theta), math.sin(theta))
        for name, value in zip(self.description.arm_joints, np.asarray(arm, dtype=float), strict=True):
            q[self.joint_slices(name)[0]] = value
        return q

    @classmethod
    def from_mjcf(
        cls,
        path: str | Path,
        *,
        variation: InertialVariation | None = None,
        tip: str = "tip",
    ) -> NominalModel:
        """Build the nominal model of the scene ``path`` (planar root joint) with an inertial ``variation``."""
        variation = variation or InertialVariation()
        model, mj_model = build_pinocchio(path, root_joint="planar")
        apply_variation(model, mj_model, variation)
        frames = [f.name for f in model.frames]
        if tip not in frames:
            raise UnknownNameError("frame", tip, frames)
        return cls(model, model.createData(), model.getFrameId(tip), variation, Path(path),
                   description=SCENE_ROBOTS.get(str(Path(path).resolve())))  # fmt: skip

    def reset_data(self) -> None:
        """A fresh Pinocchio data (``model.createData()``), so that nothing an earlier evaluation left in the old
        one carries into the next; a ``Reduction`` over this model binds to it at its next evaluation."""
        self.data = self.model.createData()


# --- dynamics terms, Pinocchio style: free functions of (model, data, q, v) -------------


def mass_matrix(model: pin.Model, data: pin.Data, q: np.ndarray) -> np.ndarray:
    """``M(q)`` (nv, nv), symmetric (kg, kg m, kg m^2)."""
    M = pin.crba(model, data, q)
    return np.triu(M) + np.triu(M, 1).T


def bias(model: pin.Model, data: pin.Data, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``C(q, v) v + G(q)`` (nv,) (N, N m)."""
    return pin.nonLinearEffects(model, data, q, v).copy()


def gravity(model: pin.Model, data: pin.Data, q: np.ndarray) -> np.ndarray:
    """``G(q)`` (nv,) (N, N m)."""
    return pin.computeGeneralizedGravity(model, data, q).copy()


def coriolis_matrix(model: pin.Model, data: pin.Data, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``C(q, v)`` (nv, nv) with ``M' - 2 C`` skew-symmetric (Pinocchio's Christoffel-consistent choice)."""
    return pin.computeCoriolisMatrix(model, data, q, v).copy()


def frame_position(model: pin.Model, data: pin.Data, q: np.ndarray, frame: int) -> np.ndarray:
    """World position of a frame's origin (3,) (m)."""
    pin.framesForwardKinematics(model, data, q)
    return data.oMf[frame].translation.copy()


def frame_jacobian(model: pin.Model, data: pin.Data, q: np.ndarray, frame: int) -> np.ndarray:
    """Translational Jacobian of a frame's origin in world axes (3, nv): ``p' = J v``."""
    J = pin.computeFrameJacobian(model, data, q, frame, pin.LOCAL_WORLD_ALIGNED)
    # reshape: with nv = 1 Pinocchio returns the (6, 1) Jacobian as a (6,) array
    return np.reshape(J, (6, model.nv))[:3].copy()


def frame_drift(model: pin.Model, data: pin.Data, q: np.ndarray, v: np.ndarray, frame: int) -> np.ndarray:
    """``J'(q, v) v`` (3,) (m/s^2): the frame origin's world acceleration when ``v' = 0``."""
    pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
    return pin.getFrameClassicalAcceleration(model, data, frame, pin.LOCAL_WORLD_ALIGNED).linear.copy()
