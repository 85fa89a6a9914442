"""Bad input raises the typed errors of errors.py, and each message names the problem."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import pytest
from helpers import MODELS, SURFACE

from mobman_mj.contact import ContactParams
from mobman_mj.errors import InvalidParameterError, MobmanError, ModelFileError, UnknownNameError
from mobman_mj.mjcf import load_spec
from mobman_mj.nominal import NominalModel, build_pinocchio
from mobman_mj.plant import Plant
from mobman_mj.variation import InertialVariation, Payload

BUILDERS = {
    "plant": lambda path, **kw: Plant.from_mjcf(path, **kw),
    "nominal": lambda path, **kw: NominalModel.from_mjcf(path, **kw),
}


@pytest.fixture(params=sorted(BUILDERS))
def build(request):
    return BUILDERS[request.param]


def _scene_copy(tmp_path: Path, robot_edit=None) -> Path:
    """A copy of the surface scene and the robot in tmp_path; ``robot_edit`` rewrites robot.xml's text."""
    shutil.copy(SURFACE, tmp_path / SURFACE.name)
    text = (MODELS / "robot.xml").read_text()
    (tmp_path / "robot.xml").write_text(robot_edit(text) if robot_edit else text)
    return tmp_path / SURFACE.name


def test_the_copy_itself_builds(tmp_path):
    path = _scene_copy(tmp_path)
    Plant.from_mjcf(path)
    NominalModel.from_mjcf(path)


def test_missing_file(build, tmp_path):
    path = tmp_path / "no_such_scene.xml"
    with pytest.raises(ModelFileError, match="not found") as info:
        build(path)
    assert str(path) in str(info.value)


def test_malformed_xml(build, tmp_path):
    path = tmp_path / "broken.xml"
    path.write_text('<mujoco><worldbody><body name="a"><geom size="0.1"/></body></worldbody>\n')  # unclosed
    with pytest.raises(ModelFileError, match="cannot parse") as info:
        build(path)
    assert str(path) in str(info.value) and "XML" in str(info.value)


def test_malformed_included_file(build, tmp_path):
    path = _scene_copy(tmp_path, lambda t: t.replace("</mujoco>", ""))
    with pytest.raises(ModelFileError, match=r"robot\.xml|XML"):
        build(path)


def test_model_that_does_not_compile(build, tmp_path):
    """The robot with a motor on a joint that does not exist: MuJoCo's compiler rejects it."""
    path = _scene_copy(tmp_path, lambda t: t.replace('joint="theta2" ctrlrange', 'joint="theta9" ctrlrange'))
    with pytest.raises(ModelFileError, match="cannot compile") as info:
        build(path)
    assert "theta9" in str(info.value) and str(path) in str(info.value)


def test_model_without_the_robots_parts(tmp_path):
    """A file that compiles but is not the robot: the missing part is named, with the valid names."""
    path = tmp_path / "arm.xml"
    path.write_text(
        '<mujoco><worldbody><body name="link2"><joint name="j" type="hinge"/><geom name="ball" size="0.1"/>'
        "</body></worldbody></mujoco>"
    )
    with pytest.raises(UnknownNameError, match="unknown geom 'tip'") as info:
        Plant.from_mjcf(path)
    assert "valid geom names: ball" in str(info.value)
    # with a tip and a surface, but no platform (the seed's description's first part the plant looks up)
    text = path.read_text().replace('name="ball"', 'name="tip"')
    path.write_text(text.replace("</worldbody>", '<geom name="surface" type="plane" size="1 1 1"/></worldbody>'))
    with pytest.raises(UnknownNameError, match="unknown body 'platform'") as info:
        Plant.from_mjcf(path)
    assert "valid body names: link2, payload, world" in str(info.value)
    with pytest.raises(UnknownNameError, match="frame 'tip'"):
        NominalModel.from_mjcf(path)


def test_unknown_body_in_body_scales(build):
    with pytest.raises(UnknownNameError, match="unknown body 'ballas'") as info:
        build(SURFACE, variation=InertialVariation(body_scales={"ballas": 2.0}))
    assert "ballast" in str(info.value)  # the valid names are listed
    assert isinstance(info.value, KeyError) and isinstance(info.value, MobmanError)
    assert not str(info.value).startswith('"')  # not KeyError's quoted repr


@pytest.mark.parametrize("mass_kg", [0.0, 0.5])
def test_unknown_payload_body(build, mass_kg):
    with pytest.raises(UnknownNameError, match="unknown body 'gripper'") as info:
        build(SURFACE, variation=InertialVariation(payload=Payload(mass_kg=mass_kg, body="gripper")))
    assert "link2" in str(info.value)


@pytest.mark.parametrize("bad", [0.0, -0.7, math.nan, math.inf])
def test_bad_scale(bad):
    with pytest.raises(InvalidParameterError, match=r"^scale = .*positive finite") as info:
        InertialVariation(scale=bad)
    assert isinstance(info.value, ValueError)
    assert info.value.name == "scale"


@pytest.mark.parametrize("bad", [0.0, -2.0, math.nan])
def test_bad_body_scale(bad):
    with pytest.raises(InvalidParameterError, match=r"body_scales\['ballast'\] = .*positive finite"):
        InertialVariation(body_scales={"ballast": bad})


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"mass_kg": -0.1}, "payload.mass_kg"),
        ({"mass_kg": math.nan}, "payload.mass_kg"),
        ({"radius_m": 0.0}, "payload.radius_m"),
        ({"pos_m": (0.0, math.inf, 0.0)}, "payload.pos_m"),
    ],
)
def test_bad_payload(kwargs, field):
    with pytest.raises(InvalidParameterError, match=field.replace(".", r"\.")):
        Payload(**kwargs)


def test_bad_runtime_payload_mass():
    plant = Plant.from_mjcf(SURFACE)
    with pytest.raises(InvalidParameterError, match="payload mass_kg = -1"):
        plant.set_payload_mass(-1.0)


def test_bad_tip_friction():
    with pytest.raises(InvalidParameterError, match=r"tip_friction = -0\.2"):
        Plant.from_mjcf(SURFACE, tip_friction=-0.2)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"timeconst_s": 0.0}, "timeconst_s"),
        ({"damping_ratio": -1.0}, "damping_ratio"),
        ({"impedance": 1.0}, "impedance"),
        ({"width_m": 0.0}, "width_m"),
    ],
)
def test_bad_contact_params(kwargs, field):
    with pytest.raises(InvalidParameterError, match=f"^{field} = "):
        ContactParams(**kwargs)


def test_bad_stiffness_and_effective_mass():
    with pytest.raises(InvalidParameterError, match="stiffness_n_per_m"):
        ContactParams.from_stiffness(stiffness_n_per_m=0.0, damping_ratio=1.0, effective_mass_kg=1.0)
    with pytest.raises(InvalidParameterError, match="effective_mass_kg"):
        ContactParams().static_stiffness(0.0)


def test_unknown_tip_frame_and_root_joint():
    with pytest.raises(UnknownNameError, match="unknown frame 'tool0'") as info:
        NominalModel.from_mjcf(SURFACE, tip="tool0")
    assert "tip" in info.value.valid
    with pytest.raises(UnknownNameError, match="unknown root joint 'floating'"):
        build_pinocchio(SURFACE, root_joint="floating")


def test_load_spec_errors(tmp_path):
    with pytest.raises(ModelFileError, match="not found"):
        load_spec(tmp_path / "nothing.xml")
    d = tmp_path / "a_directory.xml"
    d.mkdir()
    with pytest.raises(ModelFileError, match="not found"):
        load_spec(d)


def test_layout_needs_the_free_root_joint():
    import mujoco

    from mobman_mj.coordinates import MjLayout

    hinge_root = mujoco.MjModel.from_xml_string(
        '<mujoco><worldbody><body><joint name="root" type="hinge"/><geom size="0.1"/></body></worldbody></mujoco>'
    )
    with pytest.raises(UnknownNameError, match="unknown free joint 'root'"):
        MjLayout.from_model(hinge_root)
    no_root = mujoco.MjModel.from_xml_string(
        '<mujoco><worldbody><body><joint name="hip" type="hinge"/><geom size="0.1"/></body></worldbody></mujoco>'
    )
    with pytest.raises(UnknownNameError, match="unknown joint 'root'; valid joint names: hip"):
        MjLayout.from_model(no_root)
