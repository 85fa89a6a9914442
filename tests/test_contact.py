"""The contact helper (contact.py) against MuJoCo, the robot file's contact parameters, and the static
contact force of the tip on the horizontal surface and on the wall."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from helpers import SCENES, SURFACE, WALL

from mobman_mj.contact import CASTER, STIFF, TIP, ContactParams
from mobman_mj.dims import TWO_LINK
from mobman_mj.plant import CASTER_GEOMS, TIP_GEOM, WHEEL_GEOMS, Measurement, Plant

# --- the helper against a free sphere on a plane ------------------------------------------------


def _sphere_penetration(params: ContactParams, mass_kg: float, condim: int, cone: str = "elliptic") -> float:
    """Settle a free sphere (radius 0.1 m) on a plane; its penetration (m)."""
    sr = " ".join(repr(x) for x in params.solref)
    si = " ".join(repr(x) for x in params.solimp)
    xml = f"""
    <mujoco>
      <option timestep="0.001" integrator="implicitfast" cone="{cone}"/>
      <worldbody>
        <geom name="floor" type="plane" size="0 0 1" condim="{condim}"/>
        <body name="ball" pos="0 0 0.1">
          <freejoint/>
          <geom name="ball" type="sphere" size="0.1" mass="{mass_kg!r}" condim="{condim}" priority="1"
                solref="{sr}" solimp="{si}"/>
        </body>
      </worldbody>
    </mujoco>"""
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    for _ in range(1500):
        mujoco.mj_step(m, d)
    mujoco.mj_forward(m, d)
    assert d.ncon == 1
    assert abs(d.qvel[2]) < 1e-6  # settled
    return -float(d.contact.dist[0])


@pytest.mark.parametrize(
    "params",
    [STIFF, CASTER, ContactParams(0.02, 1.0, 0.9), ContactParams(0.01, 0.7, 0.95)],
    ids=["stiff", "caster", "soft", "underdamped"],
)
@pytest.mark.parametrize("mass_kg", [1.0, 5.0])
@pytest.mark.parametrize("condim", [1, 3])
def test_sphere_penetrates_by_weight_over_static_stiffness(params, mass_kg, condim):
    g = 9.81
    predicted = mass_kg * g / params.static_stiffness(mass_kg)
    assert _sphere_penetration(params, mass_kg, condim) == pytest.approx(predicted, rel=0.02)


def test_sphere_penetration_with_pyramidal_cones():
    assert _sphere_penetration(STIFF, 2.0, 3, "pyramidal") == pytest.approx(
        2.0 * 9.81 / STIFF.static_stiffness(2.0), rel=0.02
    )


@pytest.mark.parametrize("stiffness", [1e4, 2e5, 3e6])
@pytest.mark.parametrize("zeta", [0.5, 1.0])
def test_from_stiffness_inverts_static_stiffness(stiffness, zeta):
    p = ContactParams.from_stiffness(stiffness_n_per_m=stiffness, damping_ratio=zeta, effective_mass_kg=2.0)
    assert p.static_stiffness(2.0) == pytest.approx(stiffness, rel=1e-12)
    assert p.damping_ratio == zeta and p.impedance == 0.99


def test_from_stiffness_gives_that_stiffness_in_mujoco():
    p = ContactParams.from_stiffness(stiffness_n_per_m=5e4, damping_ratio=1.0, effective_mass_kg=3.0)
    assert _sphere_penetration(p, 3.0, 3) == pytest.approx(3.0 * 9.81 / 5e4, rel=0.02)


# --- the robot file and the helper agree ----------------------------------------------------------


@pytest.mark.parametrize("scene", sorted(SCENES))
def test_file_contact_parameters_are_the_helpers(scene):
    """wheels: STIFF; the four casters: CASTER (softer, robot.xml says why); the tip: TIP (contact.py says why)."""
    m = mujoco.MjModel.from_xml_path(str(SCENES[scene]))
    expected = {**{n: STIFF for n in WHEEL_GEOMS}, **{n: CASTER for n in CASTER_GEOMS}, TIP_GEOM: TIP}
    assert len(expected) == 7
    for name, params in expected.items():
        g = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, name)
        assert g >= 0, name
        assert tuple(m.geom_solref[g]) == params.solref, name
        assert tuple(m.geom_solimp[g]) == params.solimp, name


def test_plant_keeps_the_files_contact_parameters():
    raw = mujoco.MjModel.from_xml_path(str(SURFACE))
    plant = Plant.from_mjcf(SURFACE)
    for name in (*WHEEL_GEOMS, *CASTER_GEOMS, TIP_GEOM):
        g_raw = mujoco.mj_name2id(raw, mujoco.mjtObj.mjOBJ_GEOM, name)
        g = mujoco.mj_name2id(plant.model, mujoco.mjtObj.mjOBJ_GEOM, name)
        assert np.array_equal(plant.model.geom_solref[g], raw.geom_solref[g_raw]), name
        assert np.array_equal(plant.model.geom_solimp[g], raw.geom_solimp[g_raw]), name


def test_contacts_use_the_robots_parameters_not_the_floors():
    """Priorities: in each wheel, caster and tip contact the robot geom's solref/solimp win."""
    plant = Plant.from_mjcf(SURFACE)
    q0 = np.zeros(7)
    q0[6] = -math.radians(30)  # the tip touching the surface
    plant.set_state(q0, np.zeros(7), height_m=plant.rest_height - 1e-6)
    m, d = plant.model, plant.data
    by_geom = {}
    for i in range(d.ncon):
        names = [m.geom(int(g)).name for g in d.contact.geom[i]]
        robot = next(n for n in names if n in (*WHEEL_GEOMS, *CASTER_GEOMS, TIP_GEOM))
        by_geom[robot] = (tuple(d.contact.solref[i]), tuple(d.contact.solimp[i]))
    assert set(by_geom) == {*WHEEL_GEOMS, *CASTER_GEOMS, TIP_GEOM}
    for name, (solref, solimp) in by_geom.items():
        params = CASTER if name in CASTER_GEOMS else TIP if name == TIP_GEOM else STIFF
        assert solref == params.solref and solimp == params.solimp, name


# --- static contact force of the tip -------------------------------------------------------------

G = 9.81  # m/s^2
M2, L2C, L2 = 1.0, 0.3, 0.6  # link 2: kg, m (centre of mass), m (tip)


def _settle_pressing(path, q0: np.ndarray, tau2: float, *, hold_wheels: bool, duration_s: float = 1.5):
    """Hold the arm's joint 1 (PD), apply ``tau2`` on joint 2, optionally hold the wheels (PD); settle.
    Returns (mean normal force over the last 0.2 s, its spread, final Measurement, plant)."""
    plant = Plant.from_mjcf(path)
    assert -plant.model.opt.gravity[2] == G
    plant.set_state(q0, np.zeros(7))
    m = Measurement.of(TWO_LINK)
    n = round(duration_s / plant.timestep)
    tail = []
    for k in range(n):
        plant.measure(m)
        tw = 2000.0 * (q0[3:5] - m.q[3:5]) - 200.0 * m.qd[3:5] if hold_wheels else np.zeros(2)
        tau1 = 200.0 * (q0[5] - m.q[5]) - 20.0 * m.qd[5]
        plant.apply(np.array([*tw, tau1, tau2]))
        plant.step()
        if k >= n - 200:
            plant.measure(m)
            assert m.in_contact
            tail.append(m.lambda_h)
    plant.measure(m)
    return float(np.mean(tail)), float(np.ptp(tail)), m, plant


def test_static_force_on_the_horizontal_surface():
    """Surface z = 1.73, theta2 = -30 deg: the normal force is vertical, so with its lever 0.6 cos(theta2)
    about joint 2, tau2 and gravity's torque on joint 2 balance it:
    lambda = (|tau2| + m2 g l2c cos theta2) / (0.6 cos theta2)."""
    th2, tau2 = -math.radians(30), -3.0
    q0 = np.zeros(7)
    q0[6] = th2
    predicted = (abs(tau2) + M2 * G * L2C * math.cos(th2)) / (L2 * math.cos(th2))
    lam, spread, m, _ = _settle_pressing(SURFACE, q0, tau2, hold_wheels=False)
    # the wheels were free: the platform stayed where it was (the frictionless tip pushes vertically only)
    assert np.max(np.abs(m.q[:3])) < 1e-5 and np.max(np.abs(m.q[5:] - q0[5:])) < 1e-4
    assert m.contact_pos[2] == pytest.approx(1.73, abs=1e-5)
    assert spread < 1e-3 * lam
    assert lam == pytest.approx(predicted, rel=0.02)


def test_static_force_on_the_wall():
    """Wall x = -0.444 (normal +x), theta = 0, theta1 = pi/2, theta2 = -45 deg: link 2 points along -x and
    the tip sits at x = -0.6 cos(theta2) beside joint 2, so dx_tip/dtheta2 = 0.6 sin(theta2) < 0.
    Virtual work on joint 2 with the wall's force lambda e_x: 0 = tau2 + lambda 0.6 sin(theta2) - G2, with
    gravity's generalized force G2 = m2 g l2c cos(theta2) (it lowers the tip, away from the wall), so
    lambda = (tau2 - m2 g l2c cos theta2) / (0.6 |sin theta2|).
    The horizontal push would yaw the platform about its axle (the wheels roll oppositely), so the
    wheels are held by a stiff PD."""
    th2, tau2 = -math.radians(45), 5.0
    q0 = np.zeros(7)
    q0[5], q0[6] = 0.5 * math.pi, th2
    predicted = (tau2 - M2 * G * L2C * math.cos(th2)) / (L2 * abs(math.sin(th2)))
    lam, spread, m, _ = _settle_pressing(WALL, q0, tau2, hold_wheels=True)
    assert abs(m.q[2]) < 5e-3 and abs(m.q[6] - th2) < 1e-2  # the hold kept the pose
    assert m.contact_pos[0] == pytest.approx(-0.444, abs=1e-5)
    assert spread < 0.01 * lam
    assert lam == pytest.approx(predicted, rel=0.02)


def test_tip_penetration_is_the_helpers_static_stiffness():
    """The tip's contact (contact.TIP, softer than the wheels' so that its drift J'v is absorbed) sinks by
    lambda / K with K = TIP.static_stiffness(1 / A), A MuJoCo's inverse effective mass of the contact: about
    8 um under the 10.7 N of the static test."""
    th2, tau2 = -math.radians(30), -3.0
    q0 = np.zeros(7)
    q0[6] = th2
    lam, _, _, plant = _settle_pressing(SURFACE, q0, tau2, hold_wheels=False)
    d = plant.data
    (i,) = [i for i in range(d.ncon) if plant.tip_geom in d.contact.geom[i]]
    A = d.efc_diagA[d.contact.efc_address[i]]
    predicted = lam / TIP.static_stiffness(1.0 / A)
    assert -d.contact.dist[i] == pytest.approx(predicted, rel=1e-4)
    assert 5e-6 < predicted < 1e-5
