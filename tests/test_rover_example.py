"""The example robot of ``examples/rover/``: a URDF made for the example (a differential-drive base carrying a
UR5 arm in primitives), its description file ``rover.toml`` and its drive-and-press scenario.

What holds: the URDF loads in both engines with the same masses; its arm is example-robot-data's UR5 (joint
origins, axes, limits, efforts, inertial parameters); the description's keys are a description file's
(``description_file.KEYS``) and the package's loader reads it; its press configuration puts the tip sphere on the
table top with the tool pointing down; the scenario's gains are given only as ``scale_by_inertia``; copied to a
folder of its own, ``mobman check --scenario`` passes and adaptive_robust_plus completes a run."""

from __future__ import annotations

import math
import tomllib
import xml.etree.ElementTree as ET
from importlib import metadata
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin
import pytest
from helpers import REPO, cli

from mobman_mj.robots.description_file import KEYS, SURFACE_KEYS, load

ROVER = REPO / "examples" / "rover"
URDF = ROVER / "rover.urdf"
DESC = tomllib.loads((ROVER / "rover.toml").read_text())
UR5_JOINTS = ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint",
              "wrist_3_joint")  # fmt: skip


def _urdf_masses(path: Path) -> dict[str, float]:
    root = ET.parse(path).getroot()
    return {ln.get("name"): float(ln.find("inertial/mass").get("value")) for ln in root.findall("link")}


def _pinocchio() -> pin.Model:
    return pin.buildModelFromUrdf(str(URDF), pin.JointModelPlanar())


def test_the_urdf_loads_in_both_engines_with_the_same_mass():
    declared = sum(_urdf_masses(URDF).values())
    model = _pinocchio()
    spec = mujoco.MjSpec.from_file(str(URDF))
    spec.body(DESC["platform_body"]).add_freejoint()  # (without, the root would be fused into the world)
    mj = spec.compile()  # (the fixed links are fused into their parents, their masses kept)
    assert sum(I.mass for I in model.inertias) == pytest.approx(declared, rel=1e-12)
    assert float(mj.body_mass.sum()) == pytest.approx(declared, rel=1e-12)
    assert 60.0 < declared < 75.0  # a 40 kg chassis, 21 kg of UR5, wheels, casters, sensor and tool


def _ur5() -> ET.Element:
    try:
        dist = metadata.distribution("example-robot-data")
    except metadata.PackageNotFoundError:
        pytest.skip("example-robot-data is not installed (pip install 'mobman-mj[robots]')")
    files = [f for f in dist.files or [] if Path(str(f)).name == "ur5_robot.urdf"]
    if not files:
        pytest.skip("this example-robot-data has no ur5_robot.urdf")
    return ET.parse(dist.locate_file(files[0])).getroot()


@pytest.mark.parametrize("name", UR5_JOINTS)
def test_the_arm_is_example_robot_datas_ur5(name):
    """Each UR5 joint's origin, axis, limit and effort, and its child link's inertial parameters, as the installed
    ur5_robot.urdf gives them."""
    ur5, rover = _ur5(), ET.parse(URDF).getroot()

    def joint(root):
        return next(j for j in root.findall("joint") if j.get("name") == name)

    def numbers(el, attr):
        return [float(x) for x in el.get(attr).split()]

    a, b = joint(ur5), joint(rover)
    for tag, attr in (("origin", "xyz"), ("origin", "rpy"), ("axis", "xyz")):
        np.testing.assert_allclose(numbers(b.find(tag), attr), numbers(a.find(tag), attr), atol=1e-11)
    for attr in ("lower", "upper", "effort"):
        assert float(b.find("limit").get(attr)) == float(a.find("limit").get(attr))
    child = a.find("child").get("link")
    la = next(ln for ln in ur5.findall("link") if ln.get("name") == child).find("inertial")
    lb = next(ln for ln in rover.findall("link") if ln.get("name") == child).find("inertial")
    assert float(lb.find("mass").get("value")) == float(la.find("mass").get("value"))
    np.testing.assert_allclose(numbers(lb.find("origin"), "xyz"), numbers(la.find("origin"), "xyz"), atol=0)
    for k in ("ixx", "iyy", "izz", "ixy", "ixz", "iyz"):
        assert float(lb.find("inertia").get(k)) == float(la.find("inertia").get(k))


def test_the_description_writes_the_files_keys_and_the_loader_reads_it():
    """rover.toml writes only keys of a description file (``description_file.KEYS``, ``[surface]``'s
    ``SURFACE_KEYS``), every required one, and the loader reads it into the roles it names."""
    assert set(DESC) <= set(KEYS), set(DESC) - set(KEYS)
    assert {k for k, key in KEYS.items() if key.required} <= set(DESC)
    assert set(DESC["surface"]) <= set(SURFACE_KEYS)
    assert len(DESC["press_configuration"]) == len(DESC["arm_joints"])
    desc = load(ROVER / "rover.toml")
    assert desc.arm_joints == tuple(DESC["arm_joints"]) and desc.wheel_joints == tuple(DESC["wheel_joints"])
    assert desc.press_configuration == tuple(DESC["press_configuration"]) and desc.press_seed == ()  # given


def _press_state() -> tuple[pin.Model, pin.Data, np.ndarray]:
    model = _pinocchio()
    q = pin.neutral(model)
    values = {**dict(zip(DESC["arm_joints"], DESC["press_configuration"], strict=True)), **DESC["held_joints"]}
    for name, v in values.items():
        q[model.joints[model.getJointId(name)].idx_q] = v
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    return model, data, q


def test_the_press_configuration_touches_the_table_tool_down():
    """At the press configuration (the platform at the origin) the tip sphere's centre is its radius above the
    table top, over the table, and the tool's axis points straight down."""
    model, data, _ = _press_state()
    tool = data.oMf[model.getFrameId(DESC["tool_body"])]
    tip = tool.act(np.array(DESC["tip_offset_m"]))
    s = DESC["surface"]
    assert tip[2] - DESC["tip_radius_m"] == pytest.approx(s["height_m"], abs=1e-6)
    for i in range(2):
        assert abs(tip[i] - s["centre_xy_m"][i]) < s["half_size_xy_m"][i] - 0.05  # 5 cm inside the edges
    np.testing.assert_allclose(tool.rotation[:, 2], [0.0, 0.0, -1.0], atol=1e-6)


def test_the_press_configuration_is_inside_the_joint_limits():
    model, _, q = _press_state()
    for name in DESC["arm_joints"]:
        j = model.joints[model.getJointId(name)]
        lo, hi = model.lowerPositionLimit[j.idx_q], model.upperPositionLimit[j.idx_q]
        assert lo + 0.25 <= q[j.idx_q] <= hi - 0.25, name


def test_the_scenario_gives_its_gains_only_as_scale_by_inertia():
    sc = tomllib.loads((ROVER / "rover_press.toml").read_text())
    assert sc["robot"] == "rover.toml" and "adaptive_robust_plus" in sc["controllers"]
    gains = [v for table in sc["gains"].values() for v in table.values()]
    assert gains and all(isinstance(v, dict) and set(v) == {"scale_by_inertia"} for v in gains)
    assert all(math.isfinite(v["scale_by_inertia"]) and v["scale_by_inertia"] > 0 for v in gains)


def test_mobman_check_scenario_passes_on_the_rover_from_a_folder_of_its_own(tmp_path, capsys, monkeypatch):
    """Tried as a new user would: the three files copied to a folder outside the project, the scenario named by
    its path; every check of ``mobman check --scenario`` passes."""
    import shutil

    for name in ("rover.urdf", "rover.toml", "rover_press.toml"):
        shutil.copy(ROVER / name, tmp_path / name)
    monkeypatch.chdir(tmp_path)
    rc, out, _ = cli(["check", "--scenario", "rover_press.toml", "--states", "8"], capsys)
    assert rc == 0 and "all 14 checks ok" in out, out


def test_adaptive_robust_plus_drives_and_presses_on_the_rover():
    """A short run of the scenario: adaptive_robust_plus completes with the tip on the table (the full run's
    figures are in docs/tiago.md)."""
    from mobman_mj import scenario as scn
    from mobman_mj.runner import run_scenario

    res = run_scenario(scn.resolve(str(ROVER / "rover_press.toml")), "adaptive_robust_plus", duration_s=1.0,
                       record=False, figures=False)  # fmt: skip
    assert res.metrics["status"] == "completed", res.metrics.get("reason")
    assert res.metrics["contact"] == {"losses": 0, "lost_time_s": 0.0}
