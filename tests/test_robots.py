"""Real robots (mobman_mj.robots), each built at run time from its installed URDF: every registered robot.

The installed URDF is also read here independently (the raw file, with ElementTree), so that what the
models hold is compared with what the file says, not with the builder's own reading of it.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from importlib import metadata

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from mobman_mj import check, cli
from mobman_mj.errors import RobotDataMissingError
from mobman_mj.robots import get, registered, urdf, written_in_mjcf
from mobman_mj.robots.engines import RobotPair
from mobman_mj.robots.mujoco_model import (
    FLOOR_GEOM,
    ROOT_JOINT,
    SURFACE_GEOM,
    TIP_GEOM,
    build_model,
    wheel_geom,
)
from mobman_mj.robots.pinocchio_model import build_nominal
from mobman_mj.robots.wrist_force import press_on_table

#: the robots read from a URDF (these tests compare the engines' readings of one); the seed's, written in MJCF, has
#: its own (tests/test_plant.py, tests/test_nominal.py, mobman check)
NAMES = sorted(n for n in registered() if not written_in_mjcf(n))


@pytest.fixture(scope="module", params=NAMES, ids=NAMES)
def robot(request):
    """(description, MuJoCo model, NominalModel, the raw installed URDF's root element)."""
    desc = get(request.param)
    path, _version = urdf.urdf_path(desc)
    return desc, build_model(desc), build_nominal(desc), ET.parse(path).getroot()


def _rest(m: mujoco.MjModel) -> mujoco.MjData:
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    return d


def _raw_joint(root: ET.Element, name: str) -> ET.Element:
    return next(j for j in root.findall("joint") if j.get("name") == name)


def test_joints_in_both_engines(robot):
    desc, m, nominal, _root = robot
    mj_joints = [m.joint(j).name for j in range(m.njnt)]
    assert m.jnt_type[m.joint(ROOT_JOINT).id] == mujoco.mjtJoint.mjJNT_FREE
    assert sorted(mj_joints) == sorted([ROOT_JOINT, *desc.actuated_joints])
    assert m.nv == 6 + len(desc.actuated_joints)
    pin_joints = list(nominal.model.names)[2:]  # universe, root
    assert sorted(pin_joints) == sorted(desc.actuated_joints)
    assert nominal.model.joints[1].shortname() == "JointModelPlanar"
    assert nominal.model.nv == 3 + len(desc.actuated_joints)
    for name, _value in desc.held_joints:
        assert name not in mj_joints and name not in pin_joints


def test_held_joints_hold_their_value_in_both_engines(robot):
    """The child bodies of the held joints sit where the full model puts them at the held values."""
    desc, m, nominal, _root = robot
    text = urdf.load_urdf(desc).text
    full = pin.buildModelFromXML(text, pin.JointModelPlanar())
    fd = full.createData()
    q_full = pin.neutral(full)
    for name, value in desc.held_joints:
        q_full[full.joints[full.getJointId(name)].idx_q] = value
    pin.framesForwardKinematics(full, fd, q_full)
    d = _rest(m)
    pin.framesForwardKinematics(nominal.model, nominal.data, nominal.neutral())
    for name, _value in desc.held_joints:
        child = next(
            f.name for f in full.frames if f.type == pin.FrameType.BODY and f.parentJoint == full.getJointId(name)
        )
        expected = fd.oMf[full.getFrameId(child)].translation
        reduced = nominal.data.oMf[nominal.model.getFrameId(child)].translation
        np.testing.assert_allclose(reduced, expected, atol=1e-12)
        if (b := mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, child)) >= 0:  # else fused into its parent
            np.testing.assert_allclose(d.xpos[b], expected, atol=1e-12)


def test_casters_are_frictionless_in_their_contacts(robot):
    desc, m, _nominal, _root = robot
    d = _rest(m)
    floor = m.geom(FLOOR_GEOM).id
    assert m.geom_friction[floor][0] > 0  # the floor has friction: the casters' priority must win over it
    for body in desc.caster_bodies:
        g = m.geom(wheel_geom(body)).id
        assert m.geom_priority[g] > m.geom_priority[floor]
        contacts = [c for c in d.contact[: d.ncon] if {int(c.geom[0]), int(c.geom[1])} == {g, floor}]
        assert len(contacts) == 1, body
        # condim 1: a normal force only (MuJoCo still stores its minimal mu, 1e-5, in the contact, unused)
        assert contacts[0].dim == 1 and not np.any(m.geom_friction[g]), body


def test_each_wheel_touches_the_floor_at_one_point_with_friction(robot):
    desc, m, _nominal, _root = robot
    d = _rest(m)
    floor = m.geom(FLOOR_GEOM).id
    for joint in desc.wheel_joints:
        body = m.jnt_bodyid[m.joint(joint).id]
        geoms = [
            g for g in range(m.ngeom) if m.geom_bodyid[g] == body and m.geom_contype[g] & m.geom_conaffinity[floor]
        ]
        assert len(geoms) == 1 and m.geom_type[geoms[0]] == mujoco.mjtGeom.mjGEOM_SPHERE, joint
        assert m.geom_size[geoms[0]][0] == desc.wheel_radius_m
        contacts = [c for c in d.contact[: d.ncon] if {int(c.geom[0]), int(c.geom[1])} == {geoms[0], floor}]
        assert len(contacts) == 1 and contacts[0].dim == 3 and contacts[0].friction[0] > 0, joint
        assert abs(contacts[0].dist) < 1e-9  # the platform's origin on the floor puts the wheels on it


def test_wheel_radius_and_track_are_the_urdfs(robot):
    desc, _m, _nominal, root = robot
    ys = []
    for name in desc.wheel_joints:
        joint = _raw_joint(root, name)
        child = next(li for li in root.findall("link") if li.get("name") == joint.find("child").get("link"))
        assert float(child.find("collision/geometry/cylinder").get("radius")) == desc.wheel_radius_m
        ys.append(float(joint.find("origin").get("xyz").split()[1]))
    assert abs(ys[0] - ys[1]) == pytest.approx(desc.wheel_track_m, abs=1e-12)


def test_motor_limits_are_the_urdfs_effort_limits(robot):
    desc, m, _nominal, root = robot
    assert m.nu == len(desc.actuated_joints)
    for name in desc.actuated_joints:
        effort = float(_raw_joint(root, name).find("limit").get("effort"))
        a = m.actuator(name).id
        assert m.actuator_trnid[a][0] == m.joint(name).id
        assert m.actuator_ctrllimited[a]
        assert tuple(m.actuator_ctrlrange[a]) == (-effort, effort), name


def test_unreadable_collision_meshes_are_fitted_primitives(robot):
    desc, m, _nominal, _root = robot
    assert not any(str(m.mesh(i).name).endswith(".dae") for i in range(m.nmesh))
    for link, kind in desc.collision_primitives:
        g = m.geom(f"{link}_collision").id
        assert m.geom_type[g] == getattr(mujoco.mjtGeom, f"mjGEOM_{kind.upper()}"), link
        assert np.all(m.geom_size[g][: 3 if kind in ("box", "ellipsoid") else 2] > 0.01), link


def test_the_tip_touches_the_table_at_the_press_configuration(robot):
    desc, m, nominal, _root = robot
    q = nominal.configuration(np.array(desc.press_configuration))
    pin.framesForwardKinematics(nominal.model, nominal.data, q)
    tip = nominal.data.oMf[nominal.tip_frame].translation
    assert tip[2] - desc.tip_radius_m - desc.surface.height_m == pytest.approx(0.0, abs=1e-5)
    s = desc.surface
    assert abs(tip[0] - s.centre_xy_m[0]) < s.half_size_xy_m[0] and abs(tip[1] - s.centre_xy_m[1]) < s.half_size_xy_m[1]
    d = mujoco.MjData(m)
    for name, value in zip(desc.arm_joints, desc.press_configuration, strict=True):
        j = m.joint(name).id
        lo, hi = m.jnt_range[j]
        assert lo < value < hi, name
        d.qpos[m.jnt_qposadr[j]] = value
    mujoco.mj_forward(m, d)
    gap = mujoco.mj_geomDistance(m, d, m.geom(TIP_GEOM).id, m.geom(SURFACE_GEOM).id, 0.1, None)
    assert gap == pytest.approx(0.0, abs=1e-5)  # MuJoCo's tip sphere touches its table there too


def test_engines_agree_within_1e9(robot):
    desc = robot[0]
    pair = RobotPair(desc)
    _ctx, checks = check.run_checks(pair.source, n_states=10, seed=3, pair=pair)
    by_name = {c.name: c for c in checks}
    for name in (
        "mass matrix M (rel)",
        "bias C v + G (rel)",
        "gravity G (rel)",
        "tip position (m)",
        "tip Jacobian (rel)",
    ):
        assert by_name[name].limit <= 1e-9 and by_name[name].ok, by_name[name]
    assert all(c.ok for c in checks), [c for c in checks if not c.ok]


def test_engines_disagree_with_a_wrong_nominal_model(robot):
    pair = RobotPair(robot[0], nominal_scale=1.01)
    _ctx, checks = check.run_checks(pair.source, n_states=3, seed=3, pair=pair)
    by_name = {c.name: c for c in checks}
    assert not by_name["mass matrix M (rel)"].ok
    assert by_name["mass matrix M (rel)"].value == pytest.approx(0.01, rel=1e-6)


def test_wrist_sensor_differs_from_the_contact_force_by_the_weight_beyond_it(robot):
    desc, m = robot[0], robot[1]
    r = press_on_table(desc, model=m, settle_s=0.4, window_s=0.1)
    weight = r.mass_beyond_sensor_kg * float(np.linalg.norm(m.opt.gravity))
    assert weight > 0
    for phase in (r.static, r.driving):
        assert phase.in_contact_steps == phase.steps and phase.clipped_steps == 0
    s = r.static
    assert s.contact_force[2] == pytest.approx(r.push_n, rel=0.01)
    # the wrist reading is not the contact force: it is short by the weight of what lies beyond the sensor
    np.testing.assert_allclose(s.difference, s.gravity_term, atol=0.005 * weight)
    assert s.difference[2] == pytest.approx(-weight, rel=0.005)
    # and what remains, at rest and while driving, is the parts' inertia (MuJoCo's own accelerations)
    for phase in (r.static, r.driving):
        np.testing.assert_allclose(phase.residual, 0.0, atol=1e-6 * weight)
        np.testing.assert_allclose(phase.torque_residual, 0.0, atol=1e-8)
    assert r.driving.max_abs_platform_accel > 0.1  # the driving phase does accelerate the tool


def test_check_cli_robot(capsys):
    assert cli.main(["check", "--robot", NAMES[0], "--states", "3"]) == 0
    out = capsys.readouterr().out
    assert f"robot {NAMES[0]}" in out and "checks ok" in out


def test_unknown_robot_is_exit_2(capsys):
    assert cli.main(["check", "--robot", "no_such_robot"]) == 2
    err = capsys.readouterr().err
    assert "unknown robot 'no_such_robot'" in err and "Traceback" not in err


def _missing(name):
    raise metadata.PackageNotFoundError(name)


def test_missing_package_is_a_clean_error(monkeypatch, capsys):
    monkeypatch.setattr(urdf.metadata, "distribution", _missing)
    with pytest.raises(RobotDataMissingError, match=r"pip install 'mobman-mj\[robots\]'"):
        urdf.load_urdf(get(NAMES[0]))
    assert cli.main(["check", "--robot", NAMES[0]]) == 2
    err = capsys.readouterr().err
    assert "is not installed" in err and "pip install 'mobman-mj[robots]'" in err and "Traceback" not in err


def test_package_without_the_file_is_a_clean_error(monkeypatch):
    class Empty:
        version, files = "0.0", []

    monkeypatch.setattr(urdf.metadata, "distribution", lambda name: Empty())
    desc = get(NAMES[0])
    with pytest.raises(RobotDataMissingError, match=f"has no file '{desc.urdf_file}'"):
        build_model(desc)


def test_urdf_repairs_are_reported():
    """The in-memory changes both engines see are listed (TIAGo: two antennas, three point masses)."""
    repairs = urdf.load_urdf(get("tiago")).repairs
    text = " ".join(repairs)
    assert "base_antenna_left_link: inertia not positive definite" in text
    for link in ("arm_tool_link", "wrist_ft_link", "wrist_ft_tool_link"):
        assert f"{link}: 0.1 kg without inertia" in text
    assert math.isclose(0.1 * (3 * 0.0225**2 + 0.0157**2) / 12, 1.4710333333333336e-05, rel_tol=1e-12)


def test_link_primitives_clear_the_floor_and_the_table_at_the_press_configuration(robot):
    """With the links allowed to touch the floor and the table, none does there: only wheels and casters touch the
    floor, and only the tip the table (it is placed on it there, within 1e-5 m: MuJoCo 4.2 finds that contact at a
    depth of 1e-8 m, 4.0 found none)."""
    desc = robot[0]
    m = build_model(desc, link_contacts=True)
    d = mujoco.MjData(m)
    for name, value in zip(desc.arm_joints, desc.press_configuration, strict=True):
        d.qpos[m.jnt_qposadr[m.joint(name).id]] = value
    mujoco.mj_forward(m, d)
    floor_contacts = {m.geom(wheel_geom(m.body(m.jnt_bodyid[m.joint(j).id]).name)).id for j in desc.wheel_joints}
    floor_contacts |= {m.geom(wheel_geom(b)).id for b in desc.caster_bodies}
    press = {m.geom(TIP_GEOM).id, m.geom(SURFACE_GEOM).id}
    pairs = [{int(g) for g in c.geom} for c in d.contact[: d.ncon]]
    assert all(pair == press for pair in pairs if pair & press), "something but the tip touches the table"
    touching = {g for pair in pairs if pair != press for g in pair} - {m.geom(FLOOR_GEOM).id}
    assert touching == floor_contacts
