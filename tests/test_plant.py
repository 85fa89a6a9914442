"""The plant: rolling on the floor, and ``Plant.measure`` against a plain reference implementation."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from helpers import (
    MEASUREMENT_SIZE,
    MF_CP,
    MF_INC,
    MF_LAM,
    MF_Q,
    MF_QD,
    MF_SLIP,
    MF_TILT,
    MF_WN,
    SURFACE,
    WALL,
    random_robot_states,
)

from mobman_mj.coordinates import mj_to_coords, tilt_from_quat
from mobman_mj.dims import TWO_LINK
from mobman_mj.errors import InvalidParameterError, UnknownNameError
from mobman_mj.mjcf import compile_spec
from mobman_mj.plant import (
    FLOOR_CONTACTS,
    SURFACE_GEOM,
    TIP_GEOM,
    Measurement,
    Plant,
    build_spec,
    mjcf_parts,
    seed_description,
)
from mobman_mj.variation import InertialVariation

R_WHEEL = 1.0  # m
HALF_TRACK = 1.0  # m, wheel to axle centre
THETA2_UP = 0.3  # rad: the tip well above the surface (at theta2 = -30 deg it touches)


def _arm_hold(m: Measurement, theta2: float) -> tuple[float, float]:
    """PD on the arm with link 2's gravity compensated (m2 g l2c cos theta2, 1 kg, 0.3 m)."""
    tau1 = 200.0 * (0.0 - m.q[5]) - 20.0 * m.qd[5]
    tau2 = 200.0 * (theta2 - m.q[6]) - 20.0 * m.qd[6] + 9.81 * 0.3 * math.cos(m.q[6])
    return tau1, tau2


def drive(tau_r: float, tau_l: float, duration_s: float = 2.0, settle_s: float = 0.05) -> dict[str, np.ndarray]:
    """From rest on the surface scene, settle with zero wheel torque, then drive; one row per step."""
    plant = Plant.from_mjcf(SURFACE)
    assert (
        plant.model.geom_size[mujoco.mj_name2id(plant.model, mujoco.mjtObj.mjOBJ_GEOM, "wheel_R_contact")][0] == R_WHEEL
    )
    q0 = np.zeros(7)
    q0[6] = THETA2_UP
    plant.set_state(q0, np.zeros(7))
    m = Measurement.of(TWO_LINK)
    for _ in range(round(settle_s / plant.timestep)):
        plant.measure(m)
        plant.apply(np.array([0.0, 0.0, *_arm_hold(m, THETA2_UP)]))
        plant.step()
    plant.measure(m)
    heading0 = m.q[2]
    rows = {k: [] for k in ("q", "qd", "slip", "tilt", "normal", "in_contact", "md")}
    body = plant.platform_body
    d = plant.data
    mass = plant.model.body_subtreemass[body]
    for _ in range(round(duration_s / plant.timestep)):
        plant.measure(m)
        plant.apply(np.array([tau_r, tau_l, *_arm_hold(m, THETA2_UP)]))
        plant.step()
        plant.measure(m)
        th = m.q[2]
        fwd = np.array([-math.sin(th), math.cos(th)])
        rows["q"].append(m.q.copy())
        rows["qd"].append(m.qd.copy())
        rows["slip"].append(m.slip)
        rows["tilt"].append(m.tilt)
        rows["normal"].append(m.wheel_normal.copy())
        rows["in_contact"].append(m.in_contact)
        # mass times the forward offset of the centre of mass from the axle centre (kg m)
        rows["md"].append(mass * fwd @ (d.subtree_com[body][:2] - d.xpos[body][:2]))
    out = {k: np.array(v) for k, v in rows.items()}
    out["heading0"] = heading0
    out["dt"] = plant.timestep
    out["mass"] = mass
    th = out["q"][:, 2]
    out["v_fwd"] = -np.sin(th) * out["qd"][:, 0] + np.cos(th) * out["qd"][:, 1]
    return out


@pytest.fixture(scope="module")
def straight() -> dict[str, np.ndarray]:
    return drive(5.0, 5.0)


@pytest.fixture(scope="module")
def spin() -> dict[str, np.ndarray]:
    return drive(5.0, -5.0)


def test_equal_torques_drive_straight_without_slip(straight):
    r = straight
    assert r["v_fwd"][-1] > 1.0  # it moves: 5 N m per wheel for 2 s
    assert np.max(np.abs(r["slip"])) < 1e-3  # m/s
    assert np.max(np.abs(r["q"][:, 2] - r["heading0"])) < 1e-9  # rad
    moving = np.abs(r["v_fwd"]) > 0.05
    assert moving.sum() > 1500
    for k in (3, 4):  # wheel rate times r against the forward speed of the axle centre
        err = np.abs(r["qd"][moving, k] * R_WHEEL - r["v_fwd"][moving]) / np.abs(r["v_fwd"][moving])
        assert np.max(err) < 0.01


def test_driving_keeps_the_platform_level_and_every_floor_contact_loaded(straight, spin):
    for r in (straight, spin):
        assert np.max(r["tilt"]) < math.radians(1.0)
        assert r["normal"].shape[1] == len(FLOOR_CONTACTS) == 6
        assert np.min(r["normal"]) > 0.0
        assert not r["in_contact"].any()  # the tip stays above the surface


def test_opposite_torques_turn_the_platform(spin):
    r = spin
    assert r["qd"][-1, 2] > 1.0  # rad/s, counter-clockwise (right wheel forward)
    assert r["q"][-1, 2] - r["heading0"] > 1.0  # rad
    # the axle centre moves as the wheels roll: v = r (phi_R' + phi_L') / 2
    v_wheels = R_WHEEL * 0.5 * (r["qd"][:, 3] + r["qd"][:, 4])
    assert np.max(np.abs(v_wheels - r["v_fwd"])) < 0.01 * np.max(np.abs(r["qd"][:, 2])) * HALF_TRACK


def test_spin_drifts_forward_by_the_centripetal_coupling(spin):
    """Opposite torques give no net forward force, yet the axle centre creeps forward: the centre of mass
    sits ahead of the axle (m d > 0), and the nonholonomic dynamics reads
    (m + 2 I_w / r^2) v' = m d omega^2 (+ (tau_R + tau_L) / r = 0)."""
    r = spin
    i_w = 1.0  # kg m^2, wheel axial inertia
    v_pred = np.cumsum(r["md"] * r["qd"][:, 2] ** 2 * r["dt"]) / (r["mass"] + 2 * i_w / R_WHEEL**2)
    assert r["v_fwd"][-1] == pytest.approx(v_pred[-1], rel=0.02)
    assert r["v_fwd"][-1] > 0.1


def test_opposite_torques_do_not_turn_on_the_spot(spin):
    """The brief's requirement was an axle-centre speed below 1 % of the wheel-rim speed of the turn. The physics
    does not meet it: after 2 s of +-5 N m the axle centre moves at 0.42 m/s while the rim speed omega l is
    1.79 m/s (24 %), from the centripetal coupling m d omega^2 (the centre of mass is 0.23 m ahead of the axle);
    test_spin_drifts_forward_by_the_centripetal_coupling checks the cause."""
    r = spin
    ratio = np.max(np.abs(r["v_fwd"])) / (np.max(np.abs(r["qd"][:, 2])) * HALF_TRACK)
    assert 0.15 < ratio < 0.35, ratio


# --- Plant.measure against the reference ------------------------------------------------------------


def reference_measure(plant: Plant) -> dict[str, object]:
    """The measurement computed plainly: coordinates.mj_to_coords and one mj_contactForce per contact,
    contacts classified by their geoms' names."""
    m, d = plant.model, plant.data
    q, qd = np.zeros(7), np.zeros(7)
    mj_to_coords(plant.layout, d.qpos, d.qvel, q, qd)
    a, b = plant.layout.root_qpos, plant.layout.root_qvel
    w, x, y, z = d.qpos[a + 3 : a + 7]
    slip = (
        (1.0 - 2.0 * (y * y + z * z)) * d.qvel[b]
        + 2.0 * (x * y + w * z) * d.qvel[b + 1]
        + 2.0 * (x * z - w * y) * d.qvel[b + 2]
    )
    normal = [0.0] * len(FLOOR_CONTACTS)
    lam, pos = 0.0, None
    f6 = np.zeros(6)
    for i in range(d.ncon):
        mujoco.mj_contactForce(m, d, i, f6)
        names = {m.geom(int(g)).name for g in d.contact.geom[i]}
        if names == {TIP_GEOM, SURFACE_GEOM}:
            lam += f6[0]
            if pos is None:
                pos = d.contact.pos[i].copy()
        else:
            for k, name in enumerate(FLOOR_CONTACTS):
                if name in names:
                    normal[k] += f6[0]
    return {
        "q": q,
        "qd": qd,
        "slip": slip,
        "tilt": tilt_from_quat(d.qpos[a + 3 : a + 7]),
        "lambda_h": lam,
        "in_contact": pos is not None,
        "contact_pos": np.full(3, np.nan) if pos is None else pos,
        "wheel_normal": np.array(normal),
    }


def assert_same(out: Measurement, ref: dict[str, object]) -> None:
    """Bit-for-bit equality of every field."""
    assert np.array_equal(out.q, ref["q"])
    assert np.array_equal(out.qd, ref["qd"])
    assert out.slip == ref["slip"]
    assert out.tilt == ref["tilt"]
    assert out.lambda_h == ref["lambda_h"]
    assert out.in_contact is ref["in_contact"]
    assert np.array_equal(out.contact_pos, ref["contact_pos"], equal_nan=True)
    assert np.array_equal(out.wheel_normal, ref["wheel_normal"])


def assert_flat_same(plant: Plant, out: Measurement) -> None:
    """``Plant.measure_flat`` (the loop's) holds the very numbers of ``Plant.measure``."""
    mb = plant.measure_flat(np.full(MEASUREMENT_SIZE, 7.0))
    flat = {
        "q": mb[MF_Q : MF_Q + 7], "qd": mb[MF_QD : MF_QD + 7], "slip": mb[MF_SLIP], "tilt": mb[MF_TILT],
        "lambda_h": mb[MF_LAM], "in_contact": bool(mb[MF_INC]), "contact_pos": mb[MF_CP : MF_CP + 3],
        "wheel_normal": mb[MF_WN : MF_WN + 6],
    }  # fmt: skip
    assert mb[MF_INC] in (0.0, 1.0)
    assert_same(out, flat)


def _press(plant: Plant, q0: np.ndarray, tau2: float, steps: int, hold_wheels: bool) -> None:
    plant.set_state(q0, np.zeros(7))
    m = Measurement.of(TWO_LINK)
    for _ in range(steps):
        plant.measure(m)
        tw = 2000.0 * (q0[3:5] - m.q[3:5]) - 200.0 * m.qd[3:5] if hold_wheels else np.zeros(2)
        plant.apply(np.array([*tw, 200.0 * (q0[5] - m.q[5]) - 20.0 * m.qd[5], tau2]))
        plant.step()


def _states(plant: Plant, wall: bool):
    """Yield after putting the plant in each test state; the label says which."""
    q0 = np.zeros(7)
    if wall:
        q0[5], q0[6] = 0.5 * math.pi, -math.radians(45)
        _press(plant, q0, 5.0, 300, hold_wheels=True)
        yield "wall, tip pressing"
    else:
        q0[6] = -math.radians(30)
        _press(plant, q0, -3.0, 300, hold_wheels=False)
        yield "surface, tip pressing"
        q0[6] = THETA2_UP
        _press(plant, q0, 0.0, 100, hold_wheels=False)
        yield "surface, tip free"
    plant.set_state(np.array([0, 0, 0, 0, 0, 0, THETA2_UP]), np.zeros(7), height_m=3.0)
    assert plant.data.ncon == 0
    yield "airborne"
    # a tilted platform, spinning: exercises heading, tilt, yaw rate and slip with a non-level quaternion
    d, lay = plant.data, plant.layout
    plant.set_state(np.array([0.3, -0.2, 2.0, 0.1, 0.2, 0.3, -0.4]), np.array([0.5, -0.3, 1.1, 2, 3, 4, 5]))
    quat = np.zeros(4)
    mujoco.mju_mulQuat(quat, d.qpos[lay.root_qpos + 3 : lay.root_qpos + 7].copy(), np.array([0.999, 0.03, -0.02, 0]))
    d.qpos[lay.root_qpos + 3 : lay.root_qpos + 7] = quat / np.linalg.norm(quat)
    d.qvel[lay.root_qvel : lay.root_qvel + 6] = (0.4, -0.7, 0.05, 0.2, -0.1, 0.9)
    mujoco.mj_forward(plant.model, d)
    yield "tilted, spinning"
    for q, qd in random_robot_states(3, 6):
        plant.set_state(q, qd)
        yield "random level state"


@pytest.mark.parametrize("scene", [SURFACE, WALL], ids=["surface", "wall"])
@pytest.mark.parametrize("cone", ["elliptic", "pyramidal"])
def test_measure_equals_the_reference_bit_for_bit(scene, cone):
    if cone == "elliptic":
        plant = Plant.from_mjcf(scene)
        assert plant.model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    else:
        spec = build_spec(scene)
        spec.option.cone = mujoco.mjtCone.mjCONE_PYRAMIDAL
        m = compile_spec(spec, scene)
        plant = Plant(m, mjcf_parts(seed_description(), m), variation=InertialVariation(), source=scene)
    out = Measurement.of(TWO_LINK)
    seen = set()
    for label in _states(plant, wall=scene == WALL):
        plant.measure(out)
        assert_same(out, reference_measure(plant))
        assert_flat_same(plant, out)
        seen.add((label, out.in_contact, plant.data.ncon > 0))
        # and once more after a step (contacts of the step just taken)
        plant.step()
        plant.measure(out)
        assert_same(out, reference_measure(plant))
        assert_flat_same(plant, out)
    in_contact = {c for _, c, _ in seen}
    assert in_contact == {True, False}, seen
    assert any(not has_contacts for *_, has_contacts in seen)
    if scene == SURFACE:
        pressed = Measurement.of(TWO_LINK)
        _press(plant, np.array([0, 0, 0, 0, 0, 0, -math.radians(30)]), -3.0, 300, hold_wheels=False)
        plant.measure(pressed)
        assert pressed.lambda_h > 5.0 and np.all(pressed.wheel_normal[:2] > 0.0)


def test_measure_overwrites_a_reused_measurement():
    plant = Plant.from_mjcf(SURFACE)
    out = Measurement.of(TWO_LINK)
    _press(plant, np.array([0, 0, 0, 0, 0, 0, -math.radians(30)]), -3.0, 300, hold_wheels=False)
    plant.measure(out)
    assert out.in_contact and out.lambda_h > 5.0 and np.isfinite(out.contact_pos).all()
    plant.set_state(np.zeros(7), np.zeros(7), height_m=3.0)
    plant.measure(out)
    assert not out.in_contact
    assert out.lambda_h == 0.0
    assert np.isnan(out.contact_pos).all()
    assert np.array_equal(out.wheel_normal, np.zeros(6))
    assert isinstance(out.lambda_h, float) and isinstance(out.slip, float) and isinstance(out.tilt, float)


@pytest.mark.parametrize("name", ["payload", "world"])
def test_body_scale_on_the_payload_or_the_world_is_an_error(name):
    """Both bodies are skipped by the scaling (the payload's mass is its own, the world has none): a scale given
    for them is refused, naming the key and the bodies that can be scaled."""
    with pytest.raises(InvalidParameterError, match=rf"body_scales\['{name}'\] = 2\.0: .*valid body names: ") as info:
        Plant.from_mjcf(SURFACE, variation=InertialVariation(body_scales={name: 2.0}))
    valid = str(info.value).split("valid body names: ")[1].split(", ")
    assert "ballast" in valid and "link2" in valid
    assert "payload" not in valid and "world" not in valid


def test_unknown_body_scale_lists_the_scalable_bodies():
    with pytest.raises(UnknownNameError, match="unknown body 'ballas'") as info:
        Plant.from_mjcf(SURFACE, variation=InertialVariation(body_scales={"ballas": 2.0}))
    valid = str(info.value).split("valid body names: ")[1].split(", ")
    assert "ballast" in valid and "payload" not in valid and "world" not in valid


def test_body_scales_scale_the_named_body():
    base = Plant.from_mjcf(SURFACE)
    scaled = Plant.from_mjcf(SURFACE, variation=InertialVariation(body_scales={"link2": 2.0}))
    for b in range(base.model.nbody):
        f = 2.0 if base.model.body(b).name == "link2" else 1.0
        assert scaled.model.body_mass[b] == base.model.body_mass[b] * f


def test_an_unsized_measurement_takes_the_plants_sizes_and_a_wrong_one_is_refused():
    plant = Plant.from_mjcf(SURFACE)
    out = plant.measure(Measurement())
    assert out.q.shape == (TWO_LINK.nq,) and out.wheel_normal.shape == (TWO_LINK.n_floor,)
    with pytest.raises(InvalidParameterError, match="measurement"):
        plant.measure(Measurement.zeros(TWO_LINK.nq + 1, TWO_LINK.n_floor))
