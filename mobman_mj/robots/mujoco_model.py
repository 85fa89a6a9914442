"""The MuJoCo plant of a described robot, built at run time from its installed URDF with ``MjSpec``.

From MuJoCo's own URDF import (``MjSpec.from_string`` of the text of ``urdf.load_urdf``), the spec
is changed so that the robot is the seed's plant:

* a free joint ``root`` on the platform body (its origin on the floor at rest);
* each held joint removed, its child body placed at the held value;
* collision meshes MuJoCo cannot read (COLLADA) replaced by the description's primitive for the link,
  fitted by MuJoCo's compiler to the link's visual mesh (``fitaabb``: the mesh's bounding box in its
  principal frame);
* the wheels' collision cylinders replaced by spheres of the wheel radius, so that each wheel touches
  the floor at one point (a cylinder touches at two rim points and adds a yaw scrub torque that no
  nominal model has); they roll by friction (``condim`` 3, friction 1, priority 1, the stiff
  contact of ``contact.STIFF``);
* the casters' balls frictionless (``condim`` 1, friction 0) with priority 2, so that MuJoCo's
  mixing (which takes the larger friction) does not give them the floor's, and softer
  (``contact.CASTER``) so that the driven wheels carry most of the weight;
* a tip sphere on the tool (``contact.TIP``, frictionless), a site ``tip`` at its centre;
* a site ``wrist_ft`` at the sensor body's origin with MuJoCo ``force`` and ``torque`` sensors
  (``wrist_force``, ``wrist_torque``): the force and torque that the sensor body's parent exerts on
  the sensor body's subtree, in the site's frame (N, N m);
* a torque motor on each actuated joint, its control range the URDF's ``effort`` limit (N m);
* the floor and a table (a box ``surface``) that only the tip touches.

Collision bits (``contype``/``conaffinity``): 1 = floor contacts (wheels, casters), 2 = the tip on the
table, 4 = every other collision shape of the robot (the URDF's and the fitted primitives), which
collides with nothing unless ``link_contacts=True`` lets it touch the floor and the table.
The joints keep the URDF's damping and friction (``<dynamics>``): the plant's, not the nominal model's.
"""

from __future__ import annotations

import mujoco
import numpy as np

from mobman_mj import mjwarnings  # noqa: F401 (MuJoCo warnings to the log, not a file)
from mobman_mj.contact import CASTER, STIFF, TIP, ContactParams
from mobman_mj.errors import ModelFileError, UnknownNameError
from mobman_mj.mjcf import compile_spec
from mobman_mj.robots.description import RobotDescription
from mobman_mj.robots.urdf import RobotURDF, load_urdf

ROOT_JOINT = "root"
TIP_GEOM = "tip"
TIP_SITE = "tip"
SURFACE_GEOM = "surface"
FLOOR_GEOM = "floor"
SENSOR_SITE = "wrist_ft"
FORCE_SENSOR = "wrist_force"
TORQUE_SENSOR = "wrist_torque"
PAYLOAD_BODY = "payload"
FLOOR_BIT, TIP_BIT, LINK_BIT = 1, 2, 4
#: the same solver settings as the testbed's own scenes (models/scene_surface.xml)
TIMESTEP_S = 0.001
WHEEL_FRICTION = (1.0, 0.005, 0.0001)

_PRIMITIVE = {
    "box": mujoco.mjtGeom.mjGEOM_BOX,
    "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
    "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
    "ellipsoid": mujoco.mjtGeom.mjGEOM_ELLIPSOID,
}


def wheel_geom(body: str) -> str:
    """Name of the wheel sphere (or caster ball) on ``body``."""
    return f"{body}_contact"


def _contact(geom: mujoco.MjsGeom, params: ContactParams) -> None:
    geom.solref = list(params.solref)
    geom.solimp = list(params.solimp)


def _body(spec: mujoco.MjSpec, name: str) -> mujoco.MjsBody:
    body = spec.body(name)
    if body is None:
        raise UnknownNameError("body", name, [b.name for b in spec.bodies])
    return body


def _joint(spec: mujoco.MjSpec, name: str) -> mujoco.MjsJoint:
    joint = spec.joint(name)
    if joint is None:
        raise UnknownNameError("joint", name, [j.name for j in spec.joints])
    return joint


def _hold(spec: mujoco.MjSpec, name: str, value: float) -> None:
    """Remove joint ``name``, placing its body where the joint's value ``value`` would hold it."""
    joint = _joint(spec, name)
    body = joint.parent
    if joint.type == mujoco.mjtJoint.mjJNT_SLIDE:
        R = np.empty(9)
        mujoco.mju_quat2Mat(R, np.asarray(body.quat, dtype=float))
        body.pos = np.asarray(body.pos) + value * (R.reshape(3, 3) @ np.asarray(joint.axis))
    elif joint.type == mujoco.mjtJoint.mjJNT_HINGE:
        turn = np.empty(4)
        mujoco.mju_axisAngle2Quat(turn, np.asarray(joint.axis, dtype=float), value)
        quat = np.empty(4)
        mujoco.mju_mulQuat(quat, np.asarray(body.quat, dtype=float), turn)
        body.quat = quat
    else:
        raise ModelFileError(f"joint {name!r} of type {joint.type.name} cannot be held")
    spec.delete(joint)


def _replace_unreadable_meshes(spec: mujoco.MjSpec, desc: RobotDescription, urdf: RobotURDF) -> None:
    unreadable = {m.name for m in spec.meshes if m.file.lower().endswith(".dae")}
    kinds = dict(desc.collision_primitives)
    fitted: dict[str, mujoco.MjsGeom] = {}
    for geom in list(spec.geoms):
        if geom.type != mujoco.mjtGeom.mjGEOM_MESH or geom.meshname not in unreadable:
            continue
        link = geom.parent.name
        if link not in kinds:
            raise ModelFileError(
                f"{desc.name}: link {link!r} has a collision mesh MuJoCo cannot read ({geom.meshname}); "
                f"name a primitive for it in collision_primitives"
            )
        if link in fitted:  # one primitive per link, for all its unreadable meshes
            spec.delete(geom)
            continue
        if link not in urdf.visual_meshes:
            raise ModelFileError(f"{desc.name}: link {link!r} has no visual mesh to fit its collision primitive to")
        mesh = spec.add_mesh(name=f"{link}_visual", file=str(urdf.visual_meshes[link]))
        geom.type = _PRIMITIVE[kinds[link]]
        geom.meshname = mesh.name
        geom.name = f"{link}_collision"
        fitted[link] = geom
    for mesh in list(spec.meshes):
        if mesh.name in unreadable:
            spec.delete(mesh)
    missing = sorted(set(kinds) - set(fitted))
    if missing:
        raise ModelFileError(f"{desc.name}: collision_primitives names links without unreadable meshes: {missing}")


def build_spec(desc: RobotDescription, *, urdf: RobotURDF | None = None, link_contacts: bool = False) -> mujoco.MjSpec:
    """The plant's ``MjSpec`` (uncompiled; see the module docstring). ``urdf``: a loaded URDF to reuse."""
    urdf = urdf or load_urdf(desc)
    try:
        spec = mujoco.MjSpec.from_string(urdf.text)
    except Exception as exc:
        raise ModelFileError(f"MuJoCo cannot import {urdf.path}: {exc}") from exc
    spec.modelname = desc.name
    spec.compiler.fitaabb = True
    opt = spec.option
    opt.timestep = TIMESTEP_S
    opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    opt.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    opt.impratio = 100.0

    _replace_unreadable_meshes(spec, desc, urdf)
    for geom in spec.geoms:  # every URDF collision shape: bit 4 (see the module docstring)
        geom.contype, geom.conaffinity, geom.group = LINK_BIT, 0, 1
    _body(spec, desc.platform_body).add_freejoint(name=ROOT_JOINT)
    for name, value in desc.held_joints:
        _hold(spec, name, value)

    for name in desc.wheel_joints:
        body = _joint(spec, name).parent
        for geom in list(body.geoms):
            spec.delete(geom)
        g = body.add_geom(
            name=wheel_geom(body.name), type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[desc.wheel_radius_m, 0, 0]
        )
        g.contype, g.conaffinity, g.group, g.priority, g.condim = FLOOR_BIT, 0, 3, 1, 3
        g.friction = list(WHEEL_FRICTION)
        _contact(g, STIFF)
    for name in desc.caster_bodies:
        balls = [g for g in _body(spec, name).geoms if g.type == mujoco.mjtGeom.mjGEOM_SPHERE]
        if len(balls) != 1:
            raise ModelFileError(f"{desc.name}: caster body {name!r} has {len(balls)} collision spheres, not one")
        g = balls[0]
        g.name = wheel_geom(name)
        g.contype, g.conaffinity, g.group, g.priority, g.condim = FLOOR_BIT, 0, 3, 2, 1
        g.friction = [0.0, 0.0, 0.0]
        _contact(g, CASTER)

    tool = _body(spec, desc.tool_body)
    tip = tool.add_geom(name=TIP_GEOM, type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[desc.tip_radius_m, 0, 0])
    tip.pos = list(desc.tip_offset_m)
    tip.contype, tip.conaffinity, tip.priority, tip.condim = TIP_BIT, 0, 1, 1
    tip.friction, tip.rgba, tip.mass = [0.0, 0.0, 0.0], [0.9, 0.1, 0.1, 1.0], 0.0
    _contact(tip, TIP)
    tool.add_site(name=TIP_SITE, pos=list(desc.tip_offset_m), size=[0.005, 0, 0])
    _body(spec, desc.sensor_body).add_site(name=SENSOR_SITE, size=[0.01, 0, 0])
    for name, kind in ((FORCE_SENSOR, mujoco.mjtSensor.mjSENS_FORCE), (TORQUE_SENSOR, mujoco.mjtSensor.mjSENS_TORQUE)):
        spec.add_sensor(name=name, type=kind, objtype=mujoco.mjtObj.mjOBJ_SITE, objname=SENSOR_SITE)

    for name in desc.actuated_joints:
        _joint(spec, name)
        if name not in urdf.efforts:
            raise ModelFileError(f"{desc.name}: joint {name!r} has no effort limit in {urdf.path}")
        effort = urdf.efforts[name]
        act = spec.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.ctrlrange = [-effort, effort]
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE

    world = spec.worldbody
    reach = LINK_BIT if link_contacts else 0
    world.add_light(pos=[0, 0, 4], dir=[0, 0, -1])
    floor = world.add_geom(name=FLOOR_GEOM, type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.1])
    floor.contype, floor.conaffinity, floor.friction = 0, FLOOR_BIT | reach, list(WHEEL_FRICTION)
    s = desc.surface
    table = world.add_geom(name=SURFACE_GEOM, type=mujoco.mjtGeom.mjGEOM_BOX)
    table.size = [*s.half_size_xy_m, 0.5 * s.thickness_m]
    table.pos = [*s.centre_xy_m, s.height_m - 0.5 * s.thickness_m]
    table.contype, table.conaffinity = 0, TIP_BIT | reach
    table.friction, table.rgba = [0.0, 0.0, 0.0], [0.55, 0.4, 0.25, 1.0]
    return spec


def add_payload(spec: mujoco.MjSpec, desc: RobotDescription, mass_kg: float, radius_m: float) -> None:
    """A body ``PAYLOAD_BODY`` welded to the tool at the tip's centre: a solid sphere of ``mass_kg`` (kg) and radius
    ``radius_m`` (m) as inertia, no geometry (it touches nothing); beyond the wrist sensor, which weighs it."""
    body = _body(spec, desc.tool_body).add_body(name=PAYLOAD_BODY, pos=list(desc.tip_offset_m))
    body.mass = mass_kg
    body.inertia = [0.4 * mass_kg * radius_m * radius_m] * 3
    body.explicitinertial = True


def build_model(
    desc: RobotDescription,
    *,
    urdf: RobotURDF | None = None,
    link_contacts: bool = False,
    payload: tuple[float, float] | None = None,
) -> mujoco.MjModel:
    """The compiled plant of ``desc`` (see ``build_spec``); ``payload``: (mass kg, radius m) of a payload body at the
    tip (``add_payload``), or None for none (the model then has no such body at all)."""
    urdf = urdf or load_urdf(desc)
    spec = build_spec(desc, urdf=urdf, link_contacts=link_contacts)
    if payload is not None:
        add_payload(spec, desc, *payload)
        spec.compiler.fusestatic = False  # the payload stays a body of its own (its mass changes during a run)
    return compile_spec(spec, urdf.path)


def arm_qpos_addresses(model: mujoco.MjModel, desc: RobotDescription) -> np.ndarray:
    """The ``qpos`` addresses of the arm's joints, in ``desc.arm_joints`` order (int array)."""
    return np.array([model.jnt_qposadr[model.joint(n).id] for n in desc.arm_joints])


def arm_dof_addresses(model: mujoco.MjModel, desc: RobotDescription) -> np.ndarray:
    """The ``qvel`` addresses of the arm's joints, in ``desc.arm_joints`` order (int array)."""
    return np.array([model.jnt_dofadr[model.joint(n).id] for n in desc.arm_joints])
