"""Cross-engine agreement at nominal parameters (Pinocchio's nominal model against MuJoCo), Pinocchio's
Coriolis matrix and drift, and the nominal model's error knobs (scale, per-body scales, payload).

MuJoCo's plant has a free joint, Pinocchio's nominal model a planar root; with the platform level on
the ground MuJoCo's ``qvel = T v_pin`` (``coordinates.pin_velocity_map``), so ``M_pin = T^T M_mj T``
and ``b_pin = T^T (b_mj + M_mj T' v_pin)``, where ``T' v_pin = R (omega e_z x v_b)`` is the part of
the world-frame linear acceleration ``R (v_b' + omega e_z x v_b)`` that does not come from ``v_b'``.
"""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin
import pytest
from helpers import SCENES, SURFACE, random_robot_states, rel_err

from mobman_mj import nominal as nom
from mobman_mj.coordinates import MjLayout, coords_to_mj, coords_to_pin, pin_velocity_map
from mobman_mj.nominal import NominalModel
from mobman_mj.plant import Plant
from mobman_mj.variation import InertialVariation, Payload

N_STATES = 24
SEED = 7
STATES = random_robot_states(SEED, N_STATES)
TOL = 1e-9


class MjSide:
    """MuJoCo's model and data of a scene, set from nominal coordinates with the platform level on the ground."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData | None = None):
        self.model = model
        self.data = data if data is not None else mujoco.MjData(model)
        self.layout = MjLayout.from_model(model)
        self.height = float(model.body_pos[self.layout.root_body][2])
        self.tip = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "tip")
        assert self.tip >= 0

    @classmethod
    def raw(cls, path: Path) -> MjSide:
        """The file's own model, compiled by MuJoCo (no payload body, the file's contact parameters)."""
        return cls(mujoco.MjModel.from_xml_path(str(path)))

    @classmethod
    def plant(cls, path: Path, variation: InertialVariation | None = None) -> MjSide:
        """The model as ``Plant.from_mjcf`` builds it (with its payload body)."""
        p = Plant.from_mjcf(path, variation=variation)
        return cls(p.model, p.data)

    def set_state(self, q: np.ndarray, qd: np.ndarray) -> None:
        coords_to_mj(self.layout, q, qd, self.data.qpos, self.data.qvel, height_m=self.height)
        mujoco.mj_forward(self.model, self.data)

    def mass_matrix_pin(self, q: np.ndarray) -> np.ndarray:
        """``T^T M_mj T`` (7, 7) at the current state (heading q[2])."""
        M = np.zeros((self.model.nv, self.model.nv))
        mujoco.mj_fullM(self.model, self.data, M)
        T = pin_velocity_map(q[2])
        return T.T @ M @ T

    def bias_pin(self, q: np.ndarray, v_pin: np.ndarray) -> np.ndarray:
        """``T^T (qfrc_bias + M_mj T' v)`` (7,) at the current state."""
        M = np.zeros((self.model.nv, self.model.nv))
        mujoco.mj_fullM(self.model, self.data, M)
        T = pin_velocity_map(q[2])
        return T.T @ (self.data.qfrc_bias + M @ tdot_v(q[2], v_pin, self.model.nv))

    def tip_jacobian_pin(self, q: np.ndarray) -> np.ndarray:
        jac = np.zeros((3, self.model.nv))
        mujoco.mj_jacSite(self.model, self.data, jac, None, self.tip)
        return jac @ pin_velocity_map(q[2])


def tdot_v(theta: float, v_pin: np.ndarray, nv: int) -> np.ndarray:
    """``T'(theta) v_pin`` (nv,): ``R(theta) (omega e_z x v_b)`` in MuJoCo's world linear velocity rows."""
    c, s = math.cos(theta), math.sin(theta)
    vbx, vby, om = v_pin[0], v_pin[1], v_pin[2]
    ax, ay = -om * vby, om * vbx  # omega e_z x v_b
    out = np.zeros(nv)
    out[0], out[1] = c * ax - s * ay, s * ax + c * ay
    return out


@pytest.fixture(scope="module")
def nominals() -> dict[str, NominalModel]:
    return {name: NominalModel.from_mjcf(path) for name, path in SCENES.items()}


@pytest.fixture(scope="module", params=[(s, k) for s in sorted(SCENES) for k in ("plant", "raw")], ids=str)
def engines(request, nominals) -> tuple[NominalModel, MjSide]:
    """(nominal model, MuJoCo side) for each scene, MuJoCo's model as the plant builds it and as the file is."""
    scene, kind = request.param
    path = SCENES[scene]
    mj = MjSide.plant(path) if kind == "plant" else MjSide.raw(path)
    return nominals[scene], mj


# --- cross-engine agreement at nominal parameters -------------------------------------------


def test_mass_matrix_agrees(engines):
    nm, mj = engines
    for q, qd in STATES:
        mj.set_state(q, qd)
        q_pin, _ = coords_to_pin(q, qd)
        M_pin = nom.mass_matrix(nm.model, nm.data, q_pin)
        assert rel_err(M_pin, mj.mass_matrix_pin(q)) <= TOL


def test_bias_agrees(engines):
    nm, mj = engines
    for q, qd in STATES:
        mj.set_state(q, qd)
        q_pin, v_pin = coords_to_pin(q, qd)
        b_pin = nom.bias(nm.model, nm.data, q_pin, v_pin)
        assert rel_err(b_pin, mj.bias_pin(q, v_pin)) <= TOL


def test_bias_without_the_frame_term_disagrees(engines):
    """The T' v term matters: leaving it out gives a clear discrepancy (so the test above can fail)."""
    nm, mj = engines
    q, qd = STATES[0]
    mj.set_state(q, qd)
    q_pin, v_pin = coords_to_pin(q, qd)
    T = pin_velocity_map(q[2])
    wrong = T.T @ mj.data.qfrc_bias
    assert rel_err(wrong, nom.bias(nm.model, nm.data, q_pin, v_pin)) > 1e-3


def test_gravity_agrees(engines):
    nm, mj = engines
    for q, qd in STATES:
        mj.set_state(q, np.zeros(7))
        q_pin, _ = coords_to_pin(q, qd)
        g_mj = pin_velocity_map(q[2]).T @ mj.data.qfrc_bias
        assert rel_err(nom.gravity(nm.model, nm.data, q_pin), g_mj) <= TOL


def test_tip_position_agrees(engines):
    nm, mj = engines
    for q, qd in STATES:
        mj.set_state(q, qd)
        q_pin, _ = coords_to_pin(q, qd)
        x_pin = nom.frame_position(nm.model, nm.data, q_pin, nm.tip_frame)
        assert np.max(np.abs(x_pin - mj.data.site_xpos[mj.tip])) <= 1e-12


def test_tip_jacobian_agrees(engines):
    nm, mj = engines
    for q, qd in STATES:
        mj.set_state(q, qd)
        q_pin, _ = coords_to_pin(q, qd)
        J_pin = nom.frame_jacobian(nm.model, nm.data, q_pin, nm.tip_frame)
        assert J_pin.shape == (3, 7)
        assert rel_err(J_pin, mj.tip_jacobian_pin(q)) <= TOL


def test_comparison_detects_a_small_model_error():
    """A 1 % mass error in the nominal model shows as a ~1e-2 discrepancy, far above the tolerance."""
    wrong = NominalModel.from_mjcf(SURFACE, variation=InertialVariation(scale=0.99))
    mj = MjSide.plant(SURFACE)
    q, qd = STATES[1]
    mj.set_state(q, qd)
    q_pin, _ = coords_to_pin(q, qd)
    err = rel_err(nom.mass_matrix(wrong.model, wrong.data, q_pin), mj.mass_matrix_pin(q))
    assert 5e-3 < err < 2e-2


# --- Pinocchio's Coriolis matrix and the tip's drift --------------------------------------------

H = 1e-5  # s, central differences along q(t +- h) = integrate(q, +- h v)


@pytest.fixture(scope="module")
def nominal(nominals) -> NominalModel:
    return nominals["surface"]


def test_coriolis_matrix_makes_mdot_minus_2c_skew(nominal):
    model, data = nominal.model, nominal.data
    for q, qd in STATES:
        q_pin, v_pin = coords_to_pin(q, qd)
        M_plus = nom.mass_matrix(model, data, pin.integrate(model, q_pin, H * v_pin))
        M_minus = nom.mass_matrix(model, data, pin.integrate(model, q_pin, -H * v_pin))
        M_dot = (M_plus - M_minus) / (2 * H)
        N = M_dot - 2.0 * nom.coriolis_matrix(model, data, q_pin, v_pin)
        assert np.max(np.abs(M_dot)) > 1e-3  # a nontrivial M'
        assert np.max(np.abs(N + N.T)) <= 1e-7 * np.max(np.abs(M_dot))


def test_coriolis_times_v_is_bias_minus_gravity(nominal):
    model, data = nominal.model, nominal.data
    for q, qd in STATES:
        q_pin, v_pin = coords_to_pin(q, qd)
        Cv = nom.coriolis_matrix(model, data, q_pin, v_pin) @ v_pin
        ref = nom.bias(model, data, q_pin, v_pin) - nom.gravity(model, data, q_pin)
        assert rel_err(Cv, ref) <= 1e-10


def test_tip_drift_is_the_derivative_of_j_v(nominal):
    model, data, tip = nominal.model, nominal.data, nominal.tip_frame
    for q, qd in STATES:
        q_pin, v_pin = coords_to_pin(q, qd)
        Jv_plus = nom.frame_jacobian(model, data, pin.integrate(model, q_pin, H * v_pin), tip) @ v_pin
        Jv_minus = nom.frame_jacobian(model, data, pin.integrate(model, q_pin, -H * v_pin), tip) @ v_pin
        fd = (Jv_plus - Jv_minus) / (2 * H)
        assert rel_err(nom.frame_drift(model, data, q_pin, v_pin, tip), fd) <= 1e-7


# --- the model-error knob -------------------------------------------------------------------


def _same_structure(a: pin.Model, b: pin.Model) -> None:
    """Joint placements, joint types, frames and centre-of-mass lever arms identical (bit for bit)."""
    assert a.njoints == b.njoints and a.nframes == b.nframes
    for j in range(a.njoints):
        assert a.names[j] == b.names[j]
        assert a.joints[j].shortname() == b.joints[j].shortname()
        assert a.parents[j] == b.parents[j]
        assert np.array_equal(a.jointPlacements[j].homogeneous, b.jointPlacements[j].homogeneous)
    for fa, fb in zip(a.frames, b.frames, strict=True):
        assert (fa.name, fa.type, fa.parentJoint) == (fb.name, fb.type, fb.parentJoint)
        assert np.array_equal(fa.placement.homogeneous, fb.placement.homogeneous)
    assert np.array_equal(a.gravity.vector, b.gravity.vector)


def test_scale_multiplies_every_joint_inertia_and_nothing_else():
    base = NominalModel.from_mjcf(SURFACE).model
    scaled = NominalModel.from_mjcf(SURFACE, variation=InertialVariation(scale=0.7)).model
    _same_structure(base, scaled)
    n_massive = 0
    for j in range(1, base.njoints):
        I0, I1 = base.inertias[j], scaled.inertias[j]
        assert np.array_equal(I0.lever, I1.lever)
        assert abs(I1.mass - 0.7 * I0.mass) <= 1e-15 * 0.7 * I0.mass
        assert np.max(np.abs(I1.inertia - 0.7 * I0.inertia)) <= 1e-15 * 0.7 * np.max(np.abs(I0.inertia))
        n_massive += I0.mass > 0
    assert n_massive == base.njoints - 1  # every joint carries mass, so each comparison above is nontrivial


@pytest.mark.parametrize(
    "variation",
    [
        InertialVariation(body_scales={"ballast": 2.0}),
        InertialVariation(body_scales={"link2": 1.5, "wheel_L": 0.5}),
        InertialVariation(scale=0.7, body_scales={"ballast": 2.0, "link1": 1.3}),
    ],
    ids=["ballast", "link2+wheel_L", "scale+ballast+link1"],
)
def test_body_scales_agree_with_the_plant_scaled_alike(variation):
    nm = NominalModel.from_mjcf(SURFACE, variation=variation)
    mj = MjSide.plant(SURFACE, variation=variation)
    base = MjSide.plant(SURFACE)
    for q, qd in STATES:
        mj.set_state(q, qd)
        base.set_state(q, qd)
        q_pin, v_pin = coords_to_pin(q, qd)
        M_mj = mj.mass_matrix_pin(q)
        assert rel_err(nom.mass_matrix(nm.model, nm.data, q_pin), M_mj) <= TOL
        assert rel_err(nom.bias(nm.model, nm.data, q_pin, v_pin), mj.bias_pin(q, v_pin)) <= TOL
        assert rel_err(M_mj, base.mass_matrix_pin(q)) > 1e-3  # the variation is visible


def test_body_scale_changes_only_that_bodys_joint():
    """The ballast rides on the platform (root joint): only the root joint's inertia changes."""
    base = NominalModel.from_mjcf(SURFACE).model
    varied = NominalModel.from_mjcf(SURFACE, variation=InertialVariation(body_scales={"ballast": 2.0})).model
    _same_structure(base, varied)
    root = base.getJointId("root")
    for j in range(1, base.njoints):
        I0, I1 = base.inertias[j], varied.inertias[j]
        if j == root:
            # platform 1 kg + ballast 5 kg -> platform 1 kg + ballast 10 kg
            assert I1.mass == pytest.approx(I0.mass + 5.0, rel=1e-15)
        else:
            assert I0 == I1
    link2 = NominalModel.from_mjcf(SURFACE, variation=InertialVariation(body_scales={"link2": 1.5})).model
    j2 = base.getJointId("theta2")
    for j in range(1, base.njoints):
        if j == j2:
            assert link2.inertias[j].mass == pytest.approx(1.5 * base.inertias[j].mass, rel=1e-15)
            assert np.allclose(link2.inertias[j].inertia, 1.5 * base.inertias[j].inertia, rtol=1e-15, atol=0)
            assert np.allclose(link2.inertias[j].lever, base.inertias[j].lever, rtol=1e-15, atol=1e-16)
        else:
            assert link2.inertias[j] == base.inertias[j]


def test_payload_agrees_with_the_plant_payload():
    variation = InertialVariation(payload=Payload(mass_kg=0.5))
    nm = NominalModel.from_mjcf(SURFACE, variation=variation)
    mj = MjSide.plant(SURFACE, variation=variation)
    # the same payload set during a run on a plant built without one
    p = Plant.from_mjcf(SURFACE)
    p.set_payload_mass(0.5)
    mj_runtime = MjSide(p.model, p.data)
    base = NominalModel.from_mjcf(SURFACE)
    for q, qd in STATES:
        q_pin, v_pin = coords_to_pin(q, qd)
        M_nom = nom.mass_matrix(nm.model, nm.data, q_pin)
        b_nom = nom.bias(nm.model, nm.data, q_pin, v_pin)
        for side in (mj, mj_runtime):
            side.set_state(q, qd)
            assert rel_err(M_nom, side.mass_matrix_pin(q)) <= TOL
            assert rel_err(b_nom, side.bias_pin(q, v_pin)) <= TOL
        assert rel_err(M_nom, nom.mass_matrix(base.model, base.data, q_pin)) > 1e-3  # the payload is visible
