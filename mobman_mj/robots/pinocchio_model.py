"""The Pinocchio nominal model of a described robot, from the same URDF text as the MuJoCo plant.

``pinocchio.buildModelFromXML`` (the URDF parser of ``buildModelFromUrdf``, given the repaired text of
``urdf.load_urdf``, so that both engines read the same numbers) with a planar root joint ``root`` on the
platform body, then ``buildReducedModel`` locks the held joints at their values. A frame ``tip`` is
added at the tip sphere's centre (``tip_offset_m`` in the tool link's frame).

Coordinates (Pinocchio's): ``q = [x, y, cos theta, sin theta, ...]``, ``v = [v_x, v_y, omega, ...]``
with the planar velocity in the platform's frame. The remaining joints follow in the URDF's tree
order; a URDF ``continuous`` joint (the wheels) is Pinocchio's unbounded revolute joint, two entries
``(cos phi, sin phi)`` in ``q`` and one in ``v``. Use ``joint_slices`` rather than offsets.
Units: SI.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from mobman_mj.errors import ModelFileError, UnknownNameError
from mobman_mj.robots.description import RobotDescription
from mobman_mj.robots.urdf import RobotURDF, load_urdf

ROOT_JOINT = "root"
TIP_FRAME = "tip"


@dataclass
class NominalRobot:
    """Pinocchio's reduced model of a robot and the frames the testbed uses.

    model, data: the reduced model (held joints locked). tip_frame, sensor_frame: frame ids of the tip
    and of the wrist sensor's link. description: the robot's record.
    """

    model: pin.Model
    data: pin.Data
    tip_frame: int
    sensor_frame: int
    description: RobotDescription

    def joint_slices(self, name: str) -> tuple[slice, slice]:
        """``(q slice, v slice)`` of joint ``name`` in this model."""
        if not self.model.existJointName(name):
            raise UnknownNameError("joint", name, list(self.model.names)[1:])
        j = self.model.joints[self.model.getJointId(name)]
        return slice(j.idx_q, j.idx_q + j.nq), slice(j.idx_v, j.idx_v + j.nv)

    def neutral(self) -> np.ndarray:
        """Pinocchio's neutral configuration of the reduced model (q,)."""
        return pin.neutral(self.model)

    def configuration(self, arm: np.ndarray, *, x: float = 0.0, y: float = 0.0, theta: float = 0.0) -> np.ndarray:
        """``q`` with the platform at ``(x, y, theta)``, the arm at ``arm`` (rad), the wheels at 0."""
        q = self.neutral()
        q[:4] = (x, y, math.cos(theta), math.sin(theta))
        for name, value in zip(self.description.arm_joints, np.asarray(arm, dtype=float), strict=True):
            q[self.joint_slices(name)[0]] = value
        return q


def build_nominal(desc: RobotDescription, *, urdf: RobotURDF | None = None) -> NominalRobot:
    """The nominal model of ``desc`` (see the module docstring)."""
    urdf = urdf or load_urdf(desc)
    try:
        full = pin.buildModelFromXML(urdf.text, pin.JointModelPlanar(), ROOT_JOINT)
    except Exception as exc:
        raise ModelFileError(f"Pinocchio cannot parse {urdf.path}: {exc}") from exc
    q_ref = pin.neutral(full)
    lock = []
    for name, value in desc.held_joints:
        if not full.existJointName(name):
            raise UnknownNameError("joint", name, list(full.names)[1:])
        jid = full.getJointId(name)
        joint = full.joints[jid]
        if joint.nq != 1:
            raise ModelFileError(f"{desc.name}: held joint {name!r} ({joint.shortname()}) is not a 1-dof joint")
        q_ref[joint.idx_q] = value
        lock.append(jid)
    model = pin.buildReducedModel(full, lock, q_ref)
    model.name = desc.name
    for name in desc.actuated_joints:
        if not model.existJointName(name):
            raise UnknownNameError("joint", name, list(model.names)[1:])
    for name in (desc.tool_body, desc.sensor_body):
        if not model.existFrame(name):
            raise UnknownNameError("frame", name, [f.name for f in model.frames])
    tool_id = model.getFrameId(desc.tool_body)
    tool = model.frames[tool_id]
    offset = pin.SE3(np.eye(3), np.array(desc.tip_offset_m, dtype=float))
    tip = model.addFrame(
        pin.Frame(TIP_FRAME, tool.parentJoint, tool_id, tool.placement * offset, pin.FrameType.OP_FRAME)
    )
    return NominalRobot(model, model.createData(), tip, model.getFrameId(desc.sensor_body), desc)
