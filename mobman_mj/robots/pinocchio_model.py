"""The nominal model of any described robot (``build_nominal``, the one builder), and a URDF robot's.

``build_nominal`` builds a robot written in MJCF (the seed's) with ``nominal.NominalModel.from_mjcf`` of its scene,
and a robot read from a URDF with ``urdf_model``:

``pinocchio.buildModelFromXML`` (the URDF parser of ``buildModelFromUrdf``, given the repaired text of
``urdf.load_urdf``, so that both engines read the same numbers) with a planar root joint ``root`` on the
platform body, then ``buildReducedModel`` locks the held joints at their values. A frame ``tip`` is
added at the tip sphere's centre (``tip_offset_m`` in the tool link's frame).

Coordinates (Pinocchio's): ``q = [x, y, cos theta, sin theta, ...]``, ``v = [v_x, v_y, omega, ...]``
with the planar velocity in the platform's frame. The remaining joints follow in the URDF's tree
order; a URDF ``continuous`` joint (the wheels) is Pinocchio's unbounded revolute joint, two entries
``(cos phi, sin phi)`` in ``q`` and one in ``v``. Use ``NominalModel.joint_slices`` rather than offsets.
Units: SI.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin

from mobman_mj.errors import InvalidParameterError, ModelFileError, UnknownNameError
from mobman_mj.nominal import SCENE_ROBOTS, NominalModel
from mobman_mj.robots.description import RobotDescription
from mobman_mj.robots.urdf import RobotURDF, load_urdf
from mobman_mj.variation import InertialVariation

ROOT_JOINT = "root"
TIP_FRAME = "tip"


def urdf_model(desc: RobotDescription, *, urdf: RobotURDF | None = None) -> NominalModel:
    """The nominal model of ``desc``, read from its URDF (see the module docstring); ``build_nominal`` calls it for
    a robot read from a URDF."""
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
    sensor = model.getFrameId(desc.sensor_body)
    return NominalModel(model, model.createData(), tip, source=urdf.path, sensor_frame=sensor, description=desc)


def build_nominal(
    desc: RobotDescription,
    *,
    scene: str | Path | None = None,
    variation: InertialVariation | None = None,
    urdf: RobotURDF | None = None,
) -> NominalModel:
    """The nominal model of the robot ``desc`` (``robots.RobotDescription``), the one builder for every robot.

    A robot written in MJCF: Pinocchio's model of its scene ``scene`` (a name of its ``scenes`` or an MJCF file;
    default its first) with the inertial ``variation``, the tip frame its site named as its ``tip_geom``. A robot
    read from a URDF (``urdf_model``; ``urdf``: its loaded text to reuse): the held joints locked, the tip frame at
    ``tip_offset_m`` in the tool's frame; ``variation`` must be None there (``robots.setup`` scales it).
    """
    if desc.is_mjcf:
        scenes = dict(desc.scenes)
        path = Path(scenes.get(str(scene), scene)) if scene else Path(desc.scenes[0][1])
        SCENE_ROBOTS[str(path.resolve())] = desc
        return NominalModel.from_mjcf(path, variation=variation, tip=desc.tip_geom)
    if variation is not None or scene is not None:
        raise InvalidParameterError("variation, scene", (variation, scene), f"do not apply to {desc.name}, read from "
                                    "a URDF (its table comes with its description)")  # fmt: skip
    return urdf_model(desc, urdf=urdf)
