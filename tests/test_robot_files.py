"""Robot description files: read, validated against the robot's own URDF, registered, named by scenarios.

A user's robot is written here as a new user would bring it: a small differential-drive rover with a 3-joint
arm (``ROVER_URDF``), its URDF and description file in a folder outside the package. The checks of what the
files hold use MuJoCo's reading of the URDF as the independent reference (the description is read with
ElementTree and solved on Pinocchio).
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from pathlib import Path

import mujoco
import numpy as np
import pytest
from helpers import cli

from mobman_mj import robots
from mobman_mj import scenario as scn
from mobman_mj.plant import Plant
from mobman_mj.robots import description_file
from mobman_mj.robots.description_file import RobotFileError
from mobman_mj.robots.mujoco_model import TIP_SITE, build_model

NAMES = sorted(robots.registered())

ROVER_URDF = """<?xml version="1.0"?>
<robot name="rover">
  <link name="base_link">
    <inertial><origin xyz="0 0 0.2"/><mass value="20"/>
    <inertia ixx="0.4" iyy="0.5" izz="0.6" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 0 0.2"/><geometry><box size="0.5 0.4 0.2"/></geometry></collision>
  </link>
  <link name="wheel_r_link">
    <inertial><mass value="1"/><inertia ixx="0.003" iyy="0.005" izz="0.003" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin rpy="1.5708 0 0"/><geometry><cylinder radius="0.1" length="0.04"/></geometry></collision>
  </link>
  <link name="wheel_l_link">
    <inertial><mass value="1"/><inertia ixx="0.003" iyy="0.005" izz="0.003" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin rpy="1.5708 0 0"/><geometry><cylinder radius="0.1" length="0.04"/></geometry></collision>
  </link>
  <link name="caster_link">
    <inertial><mass value="0.2"/><inertia ixx="0.0002" iyy="0.0002" izz="0.0002" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><geometry><sphere radius="0.05"/></geometry></collision>
  </link>
  <link name="caster_front_link">
    <inertial><mass value="0.2"/><inertia ixx="0.0002" iyy="0.0002" izz="0.0002" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><geometry><sphere radius="0.05"/></geometry></collision>
  </link>
  <link name="link1">
    <inertial><origin xyz="0 0 0.05"/><mass value="2"/>
    <inertia ixx="0.01" iyy="0.01" izz="0.005" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <link name="link2">
    <inertial><origin xyz="0.2 0 0"/><mass value="1.5"/>
    <inertia ixx="0.002" iyy="0.02" izz="0.02" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <link name="link3">
    <inertial><origin xyz="0.15 0 0"/><mass value="1"/>
    <inertia ixx="0.001" iyy="0.008" izz="0.008" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <link name="sensor_link">
    <inertial><mass value="0.1"/><inertia ixx="0.0001" iyy="0.0001" izz="0.0001" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <link name="tool_link">
    <inertial><mass value="0.1"/><inertia ixx="0.0001" iyy="0.0001" izz="0.0001" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="wheel_r_joint" type="continuous"><parent link="base_link"/><child link="wheel_r_link"/>
    <origin xyz="0 -0.2 0.1"/><axis xyz="0 1 0"/><limit effort="20" velocity="10"/></joint>
  <joint name="wheel_l_joint" type="continuous"><parent link="base_link"/><child link="wheel_l_link"/>
    <origin xyz="0 0.2 0.1"/><axis xyz="0 1 0"/><limit effort="20" velocity="10"/></joint>
  <joint name="caster_joint" type="fixed"><parent link="base_link"/><child link="caster_link"/>
  <origin xyz="-0.2 0 0.05"/></joint>
  <joint name="caster_front_joint" type="fixed"><parent link="base_link"/><child link="caster_front_link"/>
  <origin xyz="0.2 0 0.05"/></joint>
  <joint name="j1" type="revolute"><parent link="base_link"/><child link="link1"/><origin xyz="0.1 0 0.3"/>
    <axis xyz="0 0 1"/><limit lower="-2.5" upper="2.5" effort="40" velocity="2"/></joint>
  <joint name="j2" type="revolute"><parent link="link1"/><child link="link2"/><origin xyz="0 0 0.1"/>
    <axis xyz="0 1 0"/><limit lower="-2.0" upper="2.0" effort="40" velocity="2"/></joint>
  <joint name="j3" type="revolute"><parent link="link2"/><child link="link3"/><origin xyz="0.4 0 0"/>
    <axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="20" velocity="2"/></joint>
  <joint name="ft_joint" type="fixed"><parent link="link3"/><child link="sensor_link"/><origin xyz="0.3 0 0"/></joint>
  <joint name="tool_joint" type="fixed"><parent link="sensor_link"/><child link="tool_link"/>
  <origin xyz="0.02 0 0"/></joint>
</robot>
"""

ROVER_TOML = """name = "rover"
urdf = "rover.urdf"
platform_body = "base_link"
forward_axis = "x"
wheel_joints = ["wheel_r_joint", "wheel_l_joint"]
wheel_radius_m = 0.1
wheel_track_m = 0.4
caster_bodies = ["caster_link", "caster_front_link"]
arm_joints = ["j1", "j2", "j3"]
sensor_body = "sensor_link"
tool_body = "tool_link"
tip_offset_m = [0.02, 0.0, 0.0]
tip_radius_m = 0.01

[surface]
height_m = 0.3
centre_xy_m = [0.75, 0.0]
half_size_xy_m = [0.3, 0.5]
"""


@pytest.fixture
def rover_dir(tmp_path) -> Path:
    """A folder outside the package holding rover.urdf and rover.toml."""
    (tmp_path / "rover.urdf").write_text(ROVER_URDF)
    (tmp_path / "rover.toml").write_text(ROVER_TOML)
    return tmp_path


def _write(folder: Path, table: dict, name: str = "bad.toml") -> Path:
    import tomli_w

    path = folder / name
    path.write_text(tomli_w.dumps(table))
    return path


def _rover_table() -> dict:
    return tomllib.loads(ROVER_TOML)


def _mujoco_tip(desc: robots.RobotDescription) -> np.ndarray:
    """The tip's centre (3,) (m) in MuJoCo's reading of the URDF, the platform at the origin, the arm at its press
    configuration (the independent reference for the description's numbers)."""
    m = build_model(desc)
    d = mujoco.MjData(m)
    for name, value in zip(desc.arm_joints, desc.press_configuration, strict=True):
        d.qpos[m.jnt_qposadr[m.joint(name).id]] = value
    mujoco.mj_kinematics(m, d)
    return d.site(TIP_SITE).xpos.copy()


@pytest.mark.parametrize("name", NAMES)
def test_a_registered_robot_loads_under_its_name(name):
    desc = robots.get(name)
    assert desc.name == name and desc.source.endswith(f"{name}.toml")


@pytest.mark.parametrize("name", NAMES)
def test_a_registered_robots_press_configuration_touches_its_table(name):
    """The tip sphere's lowest point is on the table top (to the 6 digits a given configuration is written with);
    a robot written in MJCF: on the plane of its first scene."""
    desc = robots.get(name)
    if desc.is_mjcf:
        from mobman_mj.constraints import PlaneSurface

        plant = Plant.from_mjcf(desc.scenes[0][1], description=desc)
        plant.pose(np.array([0.0, 0.0, 0.0, 0.0, 0.0, *desc.press_configuration]), np.zeros(5 + len(desc.arm_joints)))
        plane = PlaneSurface.from_model(plant.model, tip=desc.tip_geom)
        centre = plant.data.geom(desc.tip_geom).xpos
        gap = float(np.dot(plane.normal, centre - np.array(plane.point_m))) - desc.tip_radius_m
        assert abs(gap) < 1e-5, gap
        return
    tip = _mujoco_tip(desc)
    assert abs(tip[2] - desc.tip_radius_m - desc.surface.height_m) < 1e-5
    offset = np.abs(tip[:2] - np.array(desc.surface.centre_xy_m))
    assert np.all(offset < np.array(desc.surface.half_size_xy_m))


def test_tiago_file_holds_the_record_its_runs_were_made_with():
    """tiago.toml keeps the numbers of the record it replaced (the baselines of tiago_table were made with them)."""
    t = robots.get("tiago")
    assert (t.package, t.urdf_file, t.urdf_path) == ("example-robot-data", "tiago_no_hand.urdf", "")
    assert t.press_configuration == (0.247124, 0.589315, 0.040616, 1.354853, -1.524004, 0.806187, 0.192137)
    assert t.held_joints == (("torso_lift_joint", 0.15), ("head_1_joint", 0.0), ("head_2_joint", 0.0))
    assert t.surface == robots.Surface(0.72, (0.25, -0.7), (2.0, 0.3), 0.04)
    assert (t.wheel_radius_m, t.wheel_track_m, t.tip_offset_m, t.tip_radius_m) == (
        0.0985,
        0.4044,
        (0.014875, 0.0, 0.0),
        0.01,
    )
    assert len(t.collision_primitives) == 9 and t.press_seed == ()


def test_a_urdf_outside_installed_packages_loads(rover_dir):
    desc = description_file.load(rover_dir / "rover.toml")
    assert Path(desc.urdf_path) == (rover_dir / "rover.urdf").resolve() and desc.package == ""
    assert desc.arm_joints == ("j1", "j2", "j3") and desc.held_joints == ()


def test_a_left_out_press_configuration_is_solved_onto_the_table(rover_dir):
    desc = description_file.load(rover_dir / "rover.toml")
    assert desc.press_seed == (0.0, 0.0, 0.0)
    tip = _mujoco_tip(desc)
    assert abs(tip[2] - (desc.surface.height_m + desc.tip_radius_m)) < 1e-9


def test_a_press_seed_is_where_the_solver_starts(rover_dir):
    table = {**_rover_table(), "press_seed": [0.3, 0.4, 0.2]}
    desc = description_file.load(_write(rover_dir, table, "seeded.toml"))
    zero = description_file.load(rover_dir / "rover.toml")
    assert desc.press_seed == (0.3, 0.4, 0.2)
    assert abs(desc.press_configuration[0] - zero.press_configuration[0]) > 0.1  # j1 barely moves from its seed
    tip = _mujoco_tip(desc)
    assert abs(tip[2] - (desc.surface.height_m + desc.tip_radius_m)) < 1e-9


def test_a_given_press_configuration_is_kept(rover_dir):
    table = {**_rover_table(), "press_configuration": [0.0, 0.1, 0.05]}
    desc = description_file.load(_write(rover_dir, table, "given.toml"))
    assert desc.press_configuration == (0.0, 0.1, 0.05) and desc.press_seed == ()


def test_check_robot_file_prints_the_solved_press_configuration(rover_dir, capsys):
    rc, out, _err = cli(["check", "--robot", str(rover_dir / "rover.toml"), "--states", "2"], capsys)
    assert rc == 0, out
    line = next(x for x in out.splitlines() if "press configuration" in x)
    assert "solved from [0.0, 0.0, 0.0]" in line and "the table top at 0.3 m" in line


def _replace(table: dict, key: str, value) -> dict:
    out = {k: (dict(v) if isinstance(v, dict) else v) for k, v in table.items()}
    parts = key.split(".")
    target = out
    for p in parts[:-1]:
        target = target[p]
    if value is None:
        del target[parts[-1]]
    else:
        target[parts[-1]] = value
    return out


#: (key to change, its new value or None to remove it, the field the error must name, a fragment of its message)
BAD = [
    ("colour", "red", "colour", "unknown key; valid keys: name, urdf"),
    (
        "wheel_joints",
        ["wheel_r_joint", "x"],
        "wheel_joints[1]",
        "no joint 'x' in rover.urdf; its joints: wheel_r_joint",
    ),
    ("wheel_joints", ["wheel_r_joint"], "wheel_joints", "must have 2 names"),
    ("arm_joints", ["j1", "ft_joint", "j3"], "arm_joints[1]", "joint 'ft_joint' is fixed in rover.urdf"),
    ("arm_joints", ["j2", "j1", "j3"], "arm_joints[1]", "'j1' is not beyond 'j2'"),
    ("arm_joints", ["j1", "j2"], "held_joints", "joint 'j3' (revolute) in rover.urdf has no role"),
    ("held_joints", {"j3": 0.0}, "held_joints", "joint 'j3' is already in arm_joints"),
    ("platform_body", "link1", "platform_body", "'link1' is not the root link of rover.urdf (its root: 'base_link')"),
    ("caster_bodies", ["link1"], "caster_bodies[0]", "link 'link1' has 0 collision spheres"),
    ("sensor_body", "nowhere", "sensor_body", "no link 'nowhere' in rover.urdf; its links: base_link"),
    ("tool_body", "link2", "tool_body", "'link2' is not at or beyond the sensor's link 'sensor_link'"),
    ("forward_axis", "z", "forward_axis", 'must be "x" or "y"'),
    ("wheel_radius_m", 0.0, "wheel_radius_m", "must be > 0"),
    ("tip_offset_m", [0.0, 0.0], "tip_offset_m", "must have 3 numbers"),
    ("press_configuration", [0.0, 0.1], "press_configuration", "must have 3 numbers"),
    ("press_configuration", [0.0, 0.1, 9.0], "press_configuration[2]", "9.0 is outside j3's limits [-2.5, 2.5]"),
    ("collision_primitives", {"link1": "cone"}, "collision_primitives.link1", "must be one of box"),
    ("urdf", "missing.urdf", "urdf", "no file"),
    ("urdf", None, "urdf", "give either `urdf`"),
    ("package", "example-robot-data", "urdf", "not both"),
    ("mjcf", "robot.xml", "urdf", "does not apply to a robot written in MJCF (`mjcf`)"),
    ("wall", {"height_m": 1.0}, "wall", "not available on a robot read from a URDF yet"),
    ("surface.height_m", None, "surface.height_m", "missing (required)"),
    ("surface.depth_m", 1.0, "surface.depth_m", "unknown key"),
    ("surface.half_size_xy_m", [0.3, -0.5], "surface.half_size_xy_m[1]", "must be > 0"),
    ("surface.height_m", 5.0, "press_configuration", "not solved from the table's height"),
    ("surface.centre_xy_m", [-3.0, 0.0], "press_configuration", "off the table"),
    ("name", "my rover", "name", "must be a word"),
]


@pytest.mark.parametrize(("key", "value", "field", "fragment"), BAD, ids=[f"{b[0]}-{i}" for i, b in enumerate(BAD)])
def test_a_bad_description_names_the_key_and_what_the_urdf_has(rover_dir, key, value, field, fragment):
    path = _write(rover_dir, _replace(_rover_table(), key, value))
    with pytest.raises(RobotFileError) as info:
        description_file.load(path)
    assert info.value.field == field and info.value.source == str(path)
    assert fragment in str(info.value), str(info.value)


def test_a_bad_description_is_exit_2_naming_file_and_key(rover_dir, capsys):
    path = _write(rover_dir, _replace(_rover_table(), "wheel_joints", ["wheel_r_joint", "x"]))
    rc, _out, err = cli(["check", "--robot", str(path)], capsys)
    assert rc == 2
    assert f"{path}: wheel_joints[1]: no joint 'x' in rover.urdf" in err


def test_a_file_that_is_not_toml_is_exit_2(rover_dir, capsys):
    path = rover_dir / "broken.toml"
    path.write_text("name = \n")
    rc, _out, err = cli(["check", "--robot", str(path)], capsys)
    assert rc == 2 and "not valid TOML" in err


def _rover_scenario(folder: Path, **extra) -> Path:
    import tomli_w

    table = {"name": "rover_press", "robot": "rover.toml", "duration_s": 1.0, "controllers": ["pd"],
             "initial": {"x": 0.0, "y": 0.0, "theta": 0.0}, **extra}  # fmt: skip
    path = folder / "press.toml"
    path.write_text(tomli_w.dumps(table))
    return path


def test_a_scenario_names_a_description_file_relative_to_itself(rover_dir, monkeypatch, tmp_path_factory):
    path = _rover_scenario(rover_dir)
    monkeypatch.chdir(tmp_path_factory.mktemp("elsewhere"))
    sc = scn.load(path)
    assert scn.scenario_robot(sc).name == "rover"
    assert scn.scenario_dims(sc).nz == 1 + 3 and len(sc.reference.offset) == 4


def test_a_written_scenario_names_its_robot_file_absolutely(rover_dir, tmp_path_factory):
    sc = scn.load(_rover_scenario(rover_dir))
    other = tmp_path_factory.mktemp("written") / "resolved.toml"
    scn.write(sc, other)
    back = scn.load(other)
    assert back.robot == str((rover_dir / "rover.toml").resolve())
    assert scn.scenario_robot(back) == scn.scenario_robot(sc)


def test_a_scenario_naming_a_missing_robot_file_is_an_error_on_robot(rover_dir):
    with pytest.raises(scn.ScenarioError) as info:
        scn.load(_rover_scenario(rover_dir, robot="nothere.toml"))
    assert info.value.field == "robot" and "no robot description file" in str(info.value)


def test_an_unknown_robot_name_lists_the_registered_ones(rover_dir):
    with pytest.raises(scn.ScenarioError) as info:
        scn.load(_rover_scenario(rover_dir, robot="no_such_robot"))
    assert info.value.field == "robot" and all(n in str(info.value) for n in NAMES)


def test_check_scenario_on_a_users_robot(rover_dir, capsys):
    rc, out, _err = cli(["check", "--scenario", str(_rover_scenario(rover_dir)), "--states", "2"], capsys)
    assert rc == 0, out
    assert "rover: zeta = [x, theta" in out


#: keys of the 2-link robot that a described robot's scenario refuses, naming them
NOT_FOR_A_ROBOT = [
    ("scene", {"scene": "wall"}, "scene"),
    ("scene_surface", {"scene": "surface"}, "scene"),
    ("theta1", {"initial": {"theta1": 0.3}}, "initial.theta1"),
    ("dependent_empty", {"dependent": ""}, "dependent"),
]


@pytest.mark.parametrize(("case", "change", "field"), NOT_FOR_A_ROBOT, ids=[c[0] for c in NOT_FOR_A_ROBOT])
def test_a_key_that_does_not_apply_to_a_described_robot_is_refused(case, change, field):
    data = tomllib.loads(scn.shipped()["tiago_table"].read_text())
    for k, v in change.items():
        data[k] = {**data[k], **v} if isinstance(v, dict) else v
    with pytest.raises(scn.ScenarioError) as info:
        scn.from_dict(data, source="tiago_table.toml")
    message = str(info.value)
    assert info.value.field == field and ("does not apply" in message or "is empty" in message), message


def test_a_described_robots_scenario_round_trips_without_the_2_link_keys():
    sc = scn.resolve("tiago_table")
    d = scn.to_dict(sc)
    assert "scene" not in d and "theta1" not in d["initial"] and "dependent" not in d
    assert scn.from_dict(d, source=sc.source) == sc
    assert sc.with_overrides(duration_s=30.0).duration_s == 30.0


def test_an_entry_point_registers_a_robot(rover_dir, tmp_path, monkeypatch):
    """An installed package adds a robot through the ``mobman_mj.robots`` entry-point group (a fake distribution
    on sys.path, as pip would install it): here an object holding the path of its description file."""
    pkg = tmp_path / "roverpkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text(f"DESCRIPTION = {str(rover_dir / 'rover.toml')!r}\n")
    dist = tmp_path / "roverpkg-1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: roverpkg\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text("[mobman_mj.robots]\nrover = roverpkg:DESCRIPTION\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    robots._entry_points.cache_clear()
    try:
        assert "rover" in robots.registered() and "roverpkg" in robots.registered()["rover"]
        assert robots.get("rover").arm_joints == ("j1", "j2", "j3")
    finally:
        monkeypatch.undo()
        robots._entry_points.cache_clear()


def test_an_entry_point_whose_robot_has_another_name_is_refused(rover_dir, tmp_path, monkeypatch):
    pkg = tmp_path / "misnamed"
    pkg.mkdir()
    (pkg / "__init__.py").write_text(f"DESCRIPTION = {str(rover_dir / 'rover.toml')!r}\n")
    dist = tmp_path / "misnamed-1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: misnamed\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text("[mobman_mj.robots]\nother = misnamed:DESCRIPTION\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    robots._entry_points.cache_clear()
    try:
        with pytest.raises(robots.RobotLoadError, match="the entry point's name must match"):
            robots.get("other")
    finally:
        monkeypatch.undo()
        robots._entry_points.cache_clear()


def test_list_robots_reads_each_registered_robot(capsys):
    rc, out, _err = cli(["list", "--robots"], capsys)
    assert rc == 0
    section = out[out.index("robots (") :]
    for name in NAMES:
        d = robots.get(name)
        assert f"  {name} " in section and f"arm ({len(d.arm_joints)} joints)" in section


def test_a_description_equals_itself_read_twice(rover_dir):
    """Read once per file version: a changed file is read again."""
    path = rover_dir / "rover.toml"
    first = description_file.load(path)
    assert description_file.load(path) is first
    path.write_text(ROVER_TOML.replace("height_m = 0.3", "height_m = 0.31"))
    again = description_file.load(path)
    assert again.surface.height_m == 0.31 and dataclasses.replace(again, surface=first.surface,
        press_configuration=first.press_configuration) == first  # fmt: skip
    assert math.isfinite(again.press_configuration[1])


def test_package_meshes_of_a_urdf_outside_installed_packages_resolve_through_installed_ones(rover_dir):
    """A user's URDF may take its meshes from an installed distribution (``package://example-robot-data/...``)."""
    from mobman_mj.robots import urdf

    mesh = "package://example-robot-data/robots/tiago_description/meshes/pmb2/base/base.stl"
    text = ROVER_URDF.replace(
        '<collision><origin xyz="0 0 0.2"/><geometry><box size="0.5 0.4 0.2"/></geometry></collision>',
        f'<visual><geometry><mesh filename="{mesh}"/></geometry></visual>'
        '<collision><origin xyz="0 0 0.2"/><geometry><box size="0.5 0.4 0.2"/></geometry></collision>',
    )
    (rover_dir / "rover.urdf").write_text(text)
    desc = description_file.load(rover_dir / "rover.toml")
    resolved = urdf.load_urdf(desc).visual_meshes["base_link"]
    assert resolved.is_file() and resolved.parts[-4:] == ("meshes", "pmb2", "base", "base.stl")


# --- a robot written in MJCF (the seed's 2-link robot's description, models/two_link.toml) ---------------------
def _seed_table() -> dict:
    """The seed's description as data, its paths absolute (so that a copy elsewhere reads the same files)."""
    from mobman_mj.resources import models_dir

    table = tomllib.loads((models_dir() / "two_link.toml").read_text())
    table["mjcf"] = str(models_dir() / table["mjcf"])
    table["scenes"] = {k: str(models_dir() / v) for k, v in table["scenes"].items()}
    return table


def test_the_seed_robot_is_a_registered_description_written_in_mjcf():
    d = robots.get("two_link")
    assert d.is_mjcf and robots.written_in_mjcf("two_link") and not robots.written_in_mjcf("tiago")
    assert [n for n, _ in d.scenes] == ["surface", "wall"] and d.surface is None
    assert d.actuated_joints == ("wheel_R", "wheel_L", "theta1", "theta2")  # the seed's motors keep their names
    assert (d.tool_body, d.tip_offset_m, d.tip_radius_m) == ("link2", (0.0, 0.6, 0.0), 0.02)  # read from the MJCF


def test_the_seed_robot_is_the_robot_of_a_scenario_that_names_none():
    from mobman_mj.dims import TWO_LINK

    sc = scn.resolve("paper")
    assert scn.scenario_description(sc) is robots.get("two_link") and scn.scenario_dims(sc) == TWO_LINK
    assert scn.resolve("wall").scene_path == Path(dict(robots.get("two_link").scenes)["wall"])


BAD_MJCF = [
    ("urdf", "rover.urdf", "urdf", "does not apply to a robot written in MJCF"),
    ("surface", {"height_m": 1.0}, "surface", "does not apply to a robot written in MJCF"),
    ("colour", "red", "colour", "unknown key; valid keys: name, mjcf"),
    ("mjcf", "missing.xml", "mjcf", "no file"),
    ("platform_body", "link1", "platform_body", "body 'link1' has no free joint in robot.xml"),
    ("wheel_joints", ["wheel_R", "x"], "wheel_joints[1]", "no joint 'x' in robot.xml; its joints: root, wheel_R"),
    ("wheel_geoms", ["wheel_L_contact", "wheel_R_contact"], "wheel_geoms[0]", "is not on the body of 'wheel_R'"),
    ("wheel_geoms", ["wheel_R_tire", "wheel_L_contact"], "wheel_geoms[0]", "geom 'wheel_R_tire' is not a sphere"),
    ("wheel_radius_m", 0.9, "wheel_radius_m", "0.9 m, but wheel_geoms[0] 'wheel_R_contact' has radius 1.0 m"),
    ("wheel_track_m", 1.5, "wheel_track_m", "1.5 m, but the wheels' bodies are 2.0 m apart"),
    ("arm_joints", ["theta2", "theta1"], "arm_joints[1]", "'theta1' is not beyond 'theta2'"),
    ("arm_joints", ["theta1"], "arm_joints", "joint 'theta2' in robot.xml has no role"),
    ("tip_geom", "link1", "tip_geom", "geom 'link1' is not a sphere"),
    ("press_configuration", [0.0], "press_configuration", "must have 2 numbers"),
    ("scenes", {}, "scenes", "must name at least one scene"),
    ("scenes", {"surface": "robot.xml"}, "scenes.surface", "has no geom 'surface'"),
    ("scenes", {"bad name": "scene_surface.xml"}, "scenes.bad name", "must be a word"),
]


@pytest.mark.parametrize(("key", "value", "field", "fragment"), BAD_MJCF,
                         ids=[f"{b[0]}-{i}" for i, b in enumerate(BAD_MJCF)])  # fmt: skip
def test_a_bad_mjcf_description_names_the_key_and_what_the_mjcf_has(tmp_path, key, value, field, fragment):
    from mobman_mj.resources import models_dir

    table = _seed_table()
    if key == "scenes" and value:
        value = {k: str(models_dir() / v) for k, v in value.items()}
    if key in ("mjcf", "urdf"):
        value = str(tmp_path / value) if key == "mjcf" else value
    path = _write(tmp_path, _replace(table, key, value))
    with pytest.raises(RobotFileError) as info:
        description_file.load(path)
    assert info.value.field == field and info.value.source == str(path)
    assert fragment in str(info.value), str(info.value)


def test_a_users_copy_of_the_seed_description_runs_its_scenes(tmp_path):
    """A description file written in MJCF outside the package (relative paths from its own folder) names the
    scenes a scenario chooses with ``scene``; the run is the seed's own, to the bit."""
    import shutil

    from mobman_mj.resources import models_dir
    from mobman_mj.runner import run_scenario

    for f in ("robot.xml", "scene_surface.xml", "scene_wall.xml", "two_link.toml"):
        shutil.copy(models_dir() / f, tmp_path / f)
    text = (tmp_path / "two_link.toml").read_text().replace('name = "two_link"', 'name = "my_two_link"')
    (tmp_path / "two_link.toml").write_text(text)
    base = tomllib.loads(scn.shipped()["wall"].read_text())
    mine = {**base, "robot": "two_link.toml", "duration_s": 0.05}
    (tmp_path / "wall.toml").write_text(__import__("tomli_w").dumps(mine))
    sc = scn.load(tmp_path / "wall.toml")
    assert scn.scenario_robot(sc).name == "my_two_link" and sc.scene_path == (tmp_path / "scene_wall.xml").resolve()
    ours = scn.resolve("wall").with_overrides(duration_s=0.05)
    a = run_scenario(sc, "pd", record=False, figures=False, keep_rows=False).metrics
    b = run_scenario(ours, "pd", record=False, figures=False, keep_rows=False).metrics
    assert a["tracking"] == b["tracking"] and a["force"] == b["force"]
