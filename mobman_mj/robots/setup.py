"""A described robot as the seed's Section II: its sizes, its nominal reduction, its plant, its initial state.

``robot_dims`` names the coordinates (the arm's joints without their ``_joint`` suffix) and picks the dependent
coordinate: the arm joint with the largest ``|dh/dq|`` at the start (the one the constraint is best solved for;
eq. (14) needs ``J^1_dep != 0``), unless one is declared. ``build_robot`` gives what ``runner.build`` gives for the
2-link scenes: the MuJoCo plant (``plant.Plant``, built by ``build_plant`` from the URDF), the reduction of the
Pinocchio nominal model (``robot_model``: with its inertial error) and the initial state on the table, for a
description without a scenario (``robots.checks``, ``robots.bench``). A scenario's run is built by
``runner.build`` from the same parts (``runner.compile_plant``, ``runner.compile_model``), for every robot.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np
import pinocchio as pin

from mobman_mj.constraints import DriveGeometry, PlaneSurface
from mobman_mj.dims import Dims
from mobman_mj.errors import InvalidParameterError
from mobman_mj.fixed_order import dot
from mobman_mj.loop import initial_state
from mobman_mj.nominal import NominalModel
from mobman_mj.plant import Plant, PlantParts
from mobman_mj.reduction import Reduction
from mobman_mj.robots.description import RobotDescription
from mobman_mj.robots.mujoco_model import (
    FORCE_SENSOR,
    PAYLOAD_BODY,
    ROOT_JOINT,
    SENSOR_SITE,
    SURFACE_GEOM,
    TIP_GEOM,
    build_model,
    wheel_geom,
)
from mobman_mj.robots.pinocchio_model import build_nominal
from mobman_mj.robots.urdf import RobotURDF, load_urdf
from mobman_mj.variation import Payload


def arm_names(desc: RobotDescription) -> tuple[str, ...]:
    """The arm's coordinate names: its joints without the ``_joint`` suffix."""
    return tuple(j.removesuffix("_joint") for j in desc.arm_joints)


def drive_geometry(desc: RobotDescription) -> DriveGeometry:
    """The platform's half track l and wheel radius r (m)."""
    return DriveGeometry(half_axle_m=0.5 * desc.wheel_track_m, wheel_radius_m=desc.wheel_radius_m)


def table_plane(desc: RobotDescription) -> PlaneSurface:
    """The table's top as the constraint's plane: normal +z, the tip sphere's radius (eq. (8))."""
    s = desc.surface
    return PlaneSurface(normal=(0.0, 0.0, 1.0), point_m=(*s.centre_xy_m, s.height_m), tip_radius_m=desc.tip_radius_m)


def add_payload(nominal: NominalModel, mass_kg: float, radius_m: float) -> None:
    """A payload the nominal model assumes: a solid sphere of ``mass_kg`` (kg), radius ``radius_m`` (m), at the tip's
    centre, rigidly on the tool's joint (the same body the plant's ``mujoco_model.add_payload`` adds)."""
    model = nominal.model
    tip = model.frames[nominal.tip_frame]
    model.appendBodyToJoint(tip.parentJoint, pin.Inertia.FromSphere(mass_kg, radius_m), tip.placement)
    nominal.data = model.createData()


def scale_inertias(model: pin.Model, factor: float) -> None:
    """Every joint inertia of ``model`` (mass and rotational inertia) times ``factor``: the nominal model's error."""
    if not (math.isfinite(factor) and factor > 0):
        raise InvalidParameterError("nominal.scale", factor, "must be a positive finite number")
    for j in range(1, model.njoints):
        J = model.inertias[j]
        model.inertias[j] = pin.Inertia(factor * J.mass, J.lever.copy(), factor * J.inertia)


def robot_model(
    desc: RobotDescription, *, urdf: RobotURDF | None = None, scale: float = 1.0, payload_kg: float | None = None
) -> NominalModel:
    """A Pinocchio model of the URDF robot ``desc`` (``pinocchio_model.build_nominal``) with every joint inertia
    times ``scale`` (``scale_inertias``: the nominal model's error, or ``[plant] scale`` for the ideal engine's
    true robot, as the MuJoCo plant scales its bodies) and a payload of ``payload_kg`` (kg) at the tip
    (``add_payload``, a sphere of ``variation.Payload``'s radius, not scaled; None: no payload body)."""
    model = build_nominal(desc, urdf=urdf)
    scale_inertias(model.model, scale)
    if payload_kg is not None:
        add_payload(model, payload_kg, Payload().radius_m)
    return model


def constraint_levers(nominal: NominalModel, desc: RobotDescription, arm: Sequence[float]) -> np.ndarray:
    """``dh/dq_a`` (n,) (m/rad) of each arm joint with the platform at the origin and the arm at ``arm``."""
    model, data = nominal.model, nominal.data
    q = nominal.configuration(np.asarray(arm, dtype=float))
    J = pin.computeFrameJacobian(model, data, q, nominal.tip_frame, pin.LOCAL_WORLD_ALIGNED)
    n = np.asarray(table_plane(desc).normal, dtype=float)
    return np.array([dot(n, np.ascontiguousarray(J[:3, nominal.joint_slices(j)[1].start])) for j in desc.arm_joints])


def robot_dims(
    desc: RobotDescription, nominal: NominalModel, *, arm: Sequence[float], dependent: str | None = None
) -> Dims:
    """The robot's ``Dims``: the dependent coordinate ``dependent`` (a coordinate name of ``arm_names``), or the
    arm joint with the largest ``|dh/dq|`` at ``arm``."""
    names = arm_names(desc)
    if dependent is None:
        k = int(np.argmax(np.abs(constraint_levers(nominal, desc, arm))))
    elif dependent in names:
        k = names.index(dependent)
    else:
        raise InvalidParameterError("dependent", dependent, f"must be an arm coordinate: {', '.join(names)}")
    return Dims(arm=names, dependent=k, along=desc.forward_axis, n_floor=2 + len(desc.caster_bodies),
                actuators=desc.actuated_joints)  # fmt: skip


def plant_parts(desc: RobotDescription, model: mujoco.MjModel, *, payload_radius_m: float | None) -> PlantParts:
    """The roles of the parts of ``model`` (``mujoco_model.build_model`` of ``desc``): the free joint, the wheels'
    and the casters' contact spheres, the tip, the table, the wrist sensor, the payload body (where
    ``payload_radius_m`` is not None)."""
    wheel_bodies = [model.body(model.jnt_bodyid[model.joint(j).id]).name for j in desc.wheel_joints]
    return PlantParts(
        root_joint=ROOT_JOINT, forward_axis=desc.forward_axis, actuated_joints=desc.actuated_joints,
        floor_geoms=tuple(wheel_geom(b) for b in (*wheel_bodies, *desc.caster_bodies)), tip_geom=TIP_GEOM,
        surface_geom=SURFACE_GEOM, payload_body=PAYLOAD_BODY if payload_radius_m is not None else "",
        payload_radius_m=payload_radius_m or 0.0, force_site=SENSOR_SITE, force_sensor=FORCE_SENSOR,
    )  # fmt: skip


def build_plant(
    desc: RobotDescription,
    *,
    urdf: RobotURDF | None = None,
    force_sensor: str = "wrist",
    inertia_scale: float = 1.0,
    timestep_s: float | None = None,
    payload: tuple[float, float] | None = None,
) -> Plant:
    """The MuJoCo plant of a described robot (``mujoco_model.build_model``) behind the loop's interface.

    force_sensor: "wrist" or "contact" (``plant.FORCE_SENSORS``); inertia_scale: every body's mass and inertia
    times this (the true robot's deviation from its URDF, 1); timestep_s: MuJoCo's dt (None: the model's);
    payload: (mass kg, radius m) of a payload at the tip whose mass may change during the run
    (``Plant.set_payload_mass``; the wrist sensor's weight compensation stays the one at the start, as a sensor
    tared once), or None for none.
    """
    if not (math.isfinite(inertia_scale) and inertia_scale > 0):
        raise InvalidParameterError("plant.scale", inertia_scale, "must be a positive finite number")
    m = build_model(desc, urdf=urdf, payload=payload)
    if timestep_s:
        m.opt.timestep = timestep_s
    if inertia_scale != 1.0:
        m.body_mass[1:] *= inertia_scale
        m.body_inertia[1:] *= inertia_scale
        if payload is not None:  # the payload is as given, not scaled with the robot
            b = m.body(PAYLOAD_BODY).id
            m.body_mass[b] = payload[0]
            m.body_inertia[b] = 0.4 * payload[0] * payload[1] ** 2
    mujoco.mj_setConst(m, mujoco.MjData(m))
    if m.opt.cone != mujoco.mjtCone.mjCONE_ELLIPTIC:
        raise InvalidParameterError("cone", int(m.opt.cone), "the robot plant needs MuJoCo's elliptic cones")
    parts = plant_parts(desc, m, payload_radius_m=None if payload is None else payload[1])
    return Plant(m, parts, force_sensor=force_sensor, source=str(desc.urdf_path or desc.urdf_file))


@dataclass
class RobotSetup:
    """What a run needs of a robot: its plant, the nominal reduction, the initial state q0 (5 + n,), the sizes."""

    plant: Plant
    reduction: Reduction
    q0: np.ndarray
    dims: Dims
    nominal: NominalModel


def build_robot(
    desc: RobotDescription,
    *,
    x: float = 0.0,
    y: float = 0.0,
    theta: float = 0.0,
    arm: Sequence[float] | None = None,
    dependent: str | None = None,
    nominal_scale: float = 1.0,
    plant_scale: float = 1.0,
    force_sensor: str = "wrist",
    timestep_s: float | None = None,
    urdf: RobotURDF | None = None,
    nominal_payload_kg: float = 0.0,
    plant_payload_kg: float | None = None,
) -> RobotSetup:
    """The robot's plant, nominal reduction and initial state (see the module docstring).

    x, y (m), theta (rad): the platform's start; arm (n,) rad: the arm's start (default: the description's
    ``press_configuration``; the dependent coordinate is solved onto the table); nominal_scale: the nominal
    model's inertias times this (0.7: 30 % model error); plant_scale: the plant's; force_sensor: what
    lambda_sensed reads ("wrist" or "contact", ``plant.FORCE_SENSORS``); nominal_payload_kg: the payload at the tip the
    nominal model assumes (kg); plant_payload_kg: the plant's payload at the tip (kg; None: the plant has no payload
    body, 0: one of no mass now, for payload steps). Both payloads are spheres of ``variation.Payload``'s radius."""
    urdf = urdf or load_urdf(desc)
    arm = desc.press_configuration if arm is None else tuple(arm)
    if len(arm) != len(desc.arm_joints):
        raise InvalidParameterError("initial.arm", list(arm), f"needs one value per arm joint ({len(desc.arm_joints)})")
    nominal = robot_model(desc, urdf=urdf, scale=nominal_scale,
                          payload_kg=nominal_payload_kg if nominal_payload_kg > 0 else None)  # fmt: skip
    dims = robot_dims(desc, nominal, arm=arm, dependent=dependent)  # (the levers are kinematic: the scale is moot)
    radius = Payload().radius_m
    red = Reduction(nominal, drive_geometry(desc), table_plane(desc), dims=dims, joints=desc.actuated_joints)
    q0 = initial_state(red, x=x, y=y, theta=theta, arm=arm)
    plant = build_plant(desc, urdf=urdf, force_sensor=force_sensor, inertia_scale=plant_scale, timestep_s=timestep_s,
                        payload=None if plant_payload_kg is None else (plant_payload_kg, radius))  # fmt: skip
    if plant.n_floor != dims.n_floor:
        raise InvalidParameterError("dims.n_floor", dims.n_floor, f"the robot has {plant.n_floor} floor contacts")
    return RobotSetup(plant, red, q0, dims, nominal)
