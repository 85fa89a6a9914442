"""The reduced constrained dynamics (mobman_mj/reduction.py, seed Section II, eqs. (6)-(18)).

What is checked:

* the numba fast path (``Reduction.evaluate``) against a plain NumPy reference written
  here from the docstring math (numpy.linalg and Pinocchio's own functions), to 1e-12;
* the structural identities A S = 0, L^T J^1T = 0, Z J^1T = 1, B^1 (B^1)^-1 = I and
  Properties 2.2 (M_L symmetric positive definite) and 2.3 (M_L' - 2 C_L skew), the
  latter with M_L' by central differences along exact trajectories on both manifolds;
* the rates L', J^1' and the drift W' zeta' against central differences, and the
  acceleration-level constraint n . (J_tip v' + J_tip' v) = 0 (Pinocchio's own
  classical acceleration, which does not use J_tip');
* note E8: with exact rolling, S^T M S folds the wheels' spin inertia into the
  platform terms the seed prints;
* note E5: the force bias at rest on the horizontal surface is m_2 g / 2;
* eqs. (17) and (18) against the MuJoCo plant (zeta'' and lambda_h at the same state);
* the guards of the reduction.

Trajectories on both manifolds are built exactly: zeta(t) is prescribed in closed form,
x(t) is the integral of the nonholonomic constraint x' = -tan(theta) y' (Gauss-Legendre
quadrature, accurate to rounding), the wheel angles the integral of the rolling rates,
and theta_2(t) solves h(q(t)) = 0 (Reduction.solve_dependent): ``trajectories.Trajectory``, shared with
test_reduction_n.py.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin
import pytest
from trajectories import Trajectory

from mobman_mj import resources
from mobman_mj.constraints import DriveGeometry, PlaneSurface
from mobman_mj.coordinates import JOINTS
from mobman_mj.dims import TWO_LINK
from mobman_mj.errors import ConstraintViolationError, SingularConfigurationError
from mobman_mj.nominal import NominalModel
from mobman_mj.plant import Measurement, Plant
from mobman_mj.reduction import (
    Guards,
    Reduction,
    drift_acceleration,
    force_bias,
    manifold_rates,
    predicted_lambda,
    predicted_zeta_ddot,
    torque,
)
from mobman_mj.reduction_checks import seed_scene

MODELS = resources.models_dir()
SCENE_FILES = {"surface": MODELS / "scene_surface.xml", "wall": MODELS / "scene_wall.xml"}
N_RANDOM = 24  # random states per scene (the brief asks for 20 or more)


# --- scenes ----------------------------------------------------------------------------------


@dataclass
class Scene:
    name: str
    path: Path
    plant: Plant
    nominal: NominalModel
    red: Reduction


@cache
def _scene(name: str) -> Scene:
    path = SCENE_FILES[name]
    plant, red = seed_scene(path)
    return Scene(name, path, plant, red.nominal, red)


@pytest.fixture(params=sorted(SCENE_FILES), ids=sorted(SCENE_FILES))
def sc(request) -> Scene:
    return _scene(request.param)


def random_state(sc: Scene, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A random state on both manifolds: q (7,) with theta_2 solved, and zeta' (3,)."""
    red = sc.red
    q = np.zeros(7)
    q[1] = rng.uniform(-1.2, 1.2)
    q[3:5] = rng.uniform(-math.pi, math.pi, 2)
    if sc.name == "surface":
        q[0] = rng.uniform(-1.2, 1.2)
        q[2] = rng.uniform(-1.2, 1.2)
        q[5] = rng.uniform(-math.pi, math.pi)
        q[6] = rng.uniform(-0.8, -0.2)  # Newton's start; the branch with the tip in front
    else:
        q[2] = rng.uniform(-0.3, 0.3)
        q[5] = 0.5 * math.pi + rng.uniform(-0.3, 0.3)
        q[6] = -0.25 * math.pi + rng.uniform(-0.15, 0.15)
        # h is x + (terms without x) - c: put the platform where the tip reaches the wall at this
        # theta_2, move it a little, and let solve_dependent find the theta_2 that touches
        h, _ = red.constraint(q)
        q[0] = -h / red.surface.normal[0] + rng.uniform(-0.03, 0.03)
    q[6] = red.solve_dependent(q)
    zd = rng.uniform(-1.0, 1.0, 3) * np.array([0.6, 0.5, 0.8])
    return q, zd


def rel(a, b) -> float:
    """max |a - b| / max |b|."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    scale = float(np.max(np.abs(b)))
    assert scale > 0.0
    return float(np.max(np.abs(a - b))) / scale


# --- the NumPy reference ------------------------------------------------------------------------


def pin_config(q: np.ndarray) -> np.ndarray:
    """Pinocchio's configuration (8,) of nominal coordinates q (7,) (planar root: cos, sin)."""
    return np.concatenate([q[:2], [math.cos(q[2]), math.sin(q[2])], q[3:]])


def world_rate_rows(theta: float) -> tuple[np.ndarray, np.ndarray]:
    """P (4, 7) with xi' = P v, and dP/dtheta: y' = sin(theta) v_bx + cos(theta) v_by, the rest pass."""
    P = np.zeros((4, 7))
    dP = np.zeros((4, 7))
    P[0, 0], P[0, 1] = math.sin(theta), math.cos(theta)
    dP[0, 0], dP[0, 1] = math.cos(theta), -math.sin(theta)
    P[1, 2] = P[2, 5] = P[3, 6] = 1.0
    return P, dP


def reference(sc: Scene, q: np.ndarray, zd: np.ndarray) -> dict[str, np.ndarray]:
    """The reduction at (q, zeta') in plain NumPy, from the docstrings of reduction.py / constraints.py.

    S is defined implicitly, not by its closed form: A S = 0 (the constraint) and P S = I
    (S maps xi' to the velocity whose world rates are xi'), so S = [A; P]^-1 [0; I].
    S' = dS/dtheta theta' = -[A; P]^-1 [0; dP/dtheta] S theta'.
    """
    model = sc.nominal.model
    data = model.createData()
    fid = sc.nominal.tip_frame
    n = np.asarray(sc.red.surface.normal, dtype=float)
    theta = float(q[2])
    qp = pin_config(q)

    A = sc.red.geometry.A()
    P, dP = world_rate_rows(theta)
    K = np.vstack([A, P])
    S = np.linalg.solve(K, np.vstack([np.zeros((3, 4)), np.eye(4)]))
    dS_dtheta = -np.linalg.solve(K, np.vstack([np.zeros((3, 7)), dP]) @ S)

    Jtip = pin.computeFrameJacobian(model, data, qp, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
    Jh = n @ Jtip
    J1 = Jh @ S
    L = np.vstack([np.eye(3), -J1[:3][None, :] / J1[3]])
    xid = L @ zd
    Sd = dS_dtheta * xid[1]
    v = S @ xid
    pin.computeJointJacobiansTimeVariation(model, data, qp, v)
    dJtip = pin.getFrameJacobianTimeVariation(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
    dJh = n @ dJtip
    J1d = dJh @ S + Jh @ Sd
    Ld = np.zeros((4, 3))
    Ld[3] = -(J1d[:3] * J1[3] - J1[:3] * J1d[3]) / J1[3] ** 2
    W = S @ L
    Wd = Sd @ L + S @ Ld

    M = pin.crba(model, data, qp)
    M = np.triu(M) + np.triu(M, 1).T
    C = pin.computeCoriolisMatrix(model, data, qp, v).copy()
    G = pin.computeGeneralizedGravity(model, data, qp).copy()
    B = np.vstack([np.zeros((3, 4)), np.eye(4)])  # torques act on (phi_R, phi_L, theta_1, theta_2)

    M1 = S.T @ M @ S
    C1 = S.T @ (M @ Wd + C @ W)
    G1 = S.T @ G
    M1inv = np.linalg.inv(M1)
    Z = np.linalg.solve(J1[None, :] @ M1inv @ J1[:, None], J1[None, :] @ M1inv)[0]
    B1 = S.T @ B
    return {
        "S": S, "Sd": Sd, "Jh": Jh, "dJh": dJh, "J1": J1, "J1d": J1d, "L": L, "Ld": Ld,
        "Lpt": np.linalg.pinv(L.T), "W": W, "Wd": Wd, "v": v, "xid": xid, "M": M, "M1": M1,
        "M1inv": M1inv, "C1": C1, "G1": G1, "h1": C1 @ zd + G1, "ML": L.T @ M1 @ L, "CL": L.T @ C1,
        "GL": L.T @ G1, "B1": B1, "B1inv": np.linalg.inv(B1), "Z": Z,
    }  # fmt: skip


# --- exact trajectories on both manifolds -----------------------------------------------------


def trajectories(sc: Scene, *, accelerating: bool = True) -> list[Trajectory]:
    """Two smooth trajectories on both manifolds; with accelerating=False, zeta'' = 0 (zeta linear in t)."""
    rng = np.random.default_rng(7 if sc.name == "surface" else 8)
    out = []
    for _ in range(2):
        q0, _zd = random_state(sc, rng)
        zeta0 = q0[[1, 2, 5]].copy()
        if accelerating:
            amp = np.array([0.3, 0.25, 0.4]) * rng.uniform(0.5, 1.0, 3)
            omega = rng.uniform(0.8, 2.0, 3)
            phase = rng.uniform(0, 2 * math.pi, 3)
            rate = np.zeros(3)
            zeta0 -= amp * np.sin(phase)  # zeta(0) = the random state's
        else:
            amp = omega = phase = np.zeros(3)
            rate = np.array([0.4, 0.3, 0.5]) * rng.uniform(-1.0, 1.0, 3)
        if sc.name == "wall":
            amp = amp * 0.3  # stay where the tip reaches the wall
            rate = rate * 0.3
        out.append(Trajectory(sc.red, q0, zeta0, amp, omega, phase, rate))
    return out


FD_STEP = 1e-4  # s; central differences: truncation ~ h^2 |f'''| / 6, rounding ~ eps |f| / h
FD_TIMES = (0.2, 0.45, 0.7)


def central_difference(fn, t: float, h: float = FD_STEP):
    return (fn(t + h) - fn(t - h)) / (2.0 * h)


# --- the fast path against the reference ------------------------------------------------------

FIELDS = (
    "S", "Sd", "Jh", "dJh", "J1", "J1d", "L", "Ld", "Lpt", "W", "Wd", "v", "xid", "M", "M1", "M1inv",
    "C1", "G1", "h1", "ML", "CL", "GL", "B1", "B1inv", "Z",
)  # fmt: skip


def test_fast_path_matches_numpy_reference(sc):
    rng = np.random.default_rng(2024 if sc.name == "surface" else 2025)
    worst = dict.fromkeys(FIELDS, 0.0)
    for _ in range(N_RANDOM):
        q, zd = random_state(sc, rng)
        out = sc.red.evaluate(q, zd)
        ref = reference(sc, q, zd)
        for f in FIELDS:
            b = ref[f]
            a = getattr(out, f)
            assert a.shape == b.shape, f
            # relative to the field's size; fields that vanish by structure (on the horizontal surface
            # J^1', L', G_L are 0) are compared on a floor of 1e-3, so that rounding noise there passes
            scale = max(float(np.max(np.abs(b))), 1e-3)
            worst[f] = max(worst[f], float(np.max(np.abs(a - b))) / scale)
        assert abs(out.h) < 1e-12
        assert out.lever == pytest.approx(ref["J1"][3], rel=1e-12)
    bad = {f: e for f, e in worst.items() if not e <= 1e-12}
    assert not bad, f"fields beyond 1e-12 relative: {bad}"


def test_predictions_solve_eq16(sc):
    """predicted_lambda (eq. (18)) and predicted_zeta_ddot (eq. (17)) solve eq. (16) as one square system.

    M^1 L zeta'' - J^1T lambda_h = u - h^1 (+ d^1 on the left) is 4 equations in (zeta'' (3), lambda_h):
    solved directly, with neither Z nor M_L.
    """
    rng = np.random.default_rng(31)
    for _ in range(N_RANDOM):
        q, zd = random_state(sc, rng)
        o = sc.red.evaluate(q, zd)
        ref = reference(sc, q, zd)
        u = rng.normal(0.0, 5.0, 4)
        d1 = rng.normal(0.0, 1.0, 4)
        K = np.hstack([ref["M1"] @ ref["L"], -ref["J1"][:, None]])
        for dist in (None, d1):
            rhs = u - ref["h1"] - (0.0 if dist is None else dist)
            sol = np.linalg.solve(K, rhs)
            assert predicted_lambda(o, u, dist) == pytest.approx(sol[3], rel=1e-11, abs=1e-11)
            assert rel(predicted_zeta_ddot(o, u, dist), sol[:3]) <= 1e-11
        tau = torque(o, u)
        assert rel(o.B1 @ tau, u) <= 1e-13


# --- structure and properties ----------------------------------------------------------------


def test_structural_identities(sc):
    """A S = 0 (1e-14), L^T J^1T = 0, Z J^1T = 1, B^1 B^1inv = I (1e-12), M_L symmetric positive definite."""
    A = sc.red.geometry.A()
    rng = np.random.default_rng(11)
    for _ in range(N_RANDOM):
        q, zd = random_state(sc, rng)
        o = sc.red.evaluate(q, zd)
        assert np.max(np.abs(A @ o.S)) <= 1e-14
        assert np.max(np.abs(o.L.T @ o.J1)) <= 1e-12 * np.max(np.abs(o.J1))
        assert abs(float(o.Z @ o.J1) - 1.0) <= 1e-12
        assert np.max(np.abs(o.B1 @ o.B1inv - np.eye(4))) <= 1e-12
        # Property 2.2
        assert np.max(np.abs(o.ML - o.ML.T)) <= 1e-12 * np.max(np.abs(o.ML))
        eig = np.linalg.eigvalsh(o.ML)
        assert eig[0] > 1e-3 * eig[-1] > 0.0, eig
        # and L^{+T} is a right inverse of L^T: L^T L^{+T} = I
        assert np.max(np.abs(o.L.T @ o.Lpt - np.eye(3))) <= 1e-12


def test_wheel_rates_are_the_rolling_rates(sc):
    """Reduced.wheel_rates is the rolling wheels' (phi_R', phi_L') of constraints.py: with xi' = L zeta',
    r phi_R' = y' / cos(theta) + l theta' and r phi_L' = y' / cos(theta) - l theta' (1e-12)."""
    g = sc.red.geometry
    l, r = g.half_axle_m, g.wheel_radius_m
    rng = np.random.default_rng(12)
    for _ in range(N_RANDOM):
        q, zd = random_state(sc, rng)
        o = sc.red.evaluate(q, zd)
        y_dot, theta_dot = o.xid[0], o.xid[1]
        forward = y_dot / math.cos(q[2])
        expected = np.array([forward + l * theta_dot, forward - l * theta_dot]) / r
        np.testing.assert_allclose(o.wheel_rates, expected, rtol=1e-12, atol=1e-12)


def test_skew_symmetry_property_2_3(sc):
    """M_L' - 2 C_L is skew: M_L' (central differences along exact trajectories) = C_L + C_L^T."""
    worst = 0.0
    for traj in trajectories(sc):

        def ML(t, traj=traj):
            return sc.red.evaluate(*traj.state(t)).ML.copy()

        for t in FD_TIMES:
            dML = central_difference(ML, t)
            CL = sc.red.evaluate(*traj.state(t)).CL.copy()
            N = dML - 2.0 * CL
            scale = max(np.max(np.abs(dML)), np.max(np.abs(2.0 * CL)))
            assert scale > 1e-2  # the trajectory moves enough for the check to mean something
            worst = max(worst, float(np.max(np.abs(N + N.T))) / scale)
    print(f"\n[{sc.name}] skew residual max|N + N^T| / scale = {worst:.2e}")
    assert worst <= 1e-6


def test_rates_against_finite_differences(sc):
    """L' (red.Ld) and J^1' (red.J1d) against central differences of L and J^1 along exact trajectories."""
    for traj in trajectories(sc):

        def L(t, traj=traj):
            return sc.red.evaluate(*traj.state(t)).L.copy()

        def J1(t, traj=traj):
            return sc.red.evaluate(*traj.state(t)).J1.copy()

        for t in FD_TIMES:
            o = sc.red.evaluate(*traj.state(t))
            Ld, J1d = o.Ld.copy(), o.J1d.copy()
            fd_L, fd_J1 = central_difference(L, t), central_difference(J1, t)
            # on the horizontal surface L' and J^1' vanish (J^1 = [0 0 0 0.6 cos(theta_2)], theta_2 constant):
            # compare on the scale of L and J^1 (order 1)
            assert np.max(np.abs(Ld - fd_L)) <= 1e-7 * max(1.0, np.max(np.abs(fd_L)))
            assert np.max(np.abs(J1d - fd_J1)) <= 1e-7 * max(1.0, np.max(np.abs(fd_J1)))
            if sc.name == "wall":  # the wall couples the platform and both arm joints: the rates are not trivial
                assert np.max(np.abs(fd_L)) > 1e-2 and np.max(np.abs(fd_J1)) > 1e-2


def test_drift_and_acceleration_level_constraint(sc):
    """W' zeta' = d/dt (W zeta') at zeta'' = 0, and the implied tip acceleration keeps n . a_tip = 0."""
    model, fid = sc.nominal.model, sc.nominal.tip_frame
    data = model.createData()
    n = np.asarray(sc.red.surface.normal)
    rng = np.random.default_rng(5)
    for traj in trajectories(sc, accelerating=False):

        def v(t, traj=traj):
            return sc.red.evaluate(*traj.state(t)).v.copy()

        for t in FD_TIMES:
            fd = central_difference(v, t)
            q, zd = traj.state(t)
            o = sc.red.evaluate(q, zd)  # after the differences: evaluate overwrites its arrays
            drift = drift_acceleration(o).copy()
            assert rel(drift, fd) <= 1e-7
            # the acceleration level: Pinocchio's classical tip acceleration (it does not use J_tip')
            for a in (drift, o.W @ rng.normal(0.0, 1.0, 3) + drift):
                pin.forwardKinematics(model, data, pin_config(q), o.v, a)
                acc = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED).linear
                scale = max(1.0, float(np.linalg.norm(acc)))
                assert abs(float(n @ acc)) <= 1e-12 * scale
                # and the tip's velocity is tangent to the surface
                pin.forwardKinematics(model, data, pin_config(q), o.v)
                vel = pin.getFrameVelocity(model, data, fid, pin.LOCAL_WORLD_ALIGNED).linear
                assert abs(float(n @ vel)) <= 1e-12 * max(1.0, float(np.linalg.norm(vel)))


# --- note E8: the wheels' spin inertia folded into the platform terms --------------------------


def test_wheel_inertia_folds_into_platform_terms(sc):
    """S^T M S with exact rolling reproduces the seed's folded wheel terms (note E8).

    A wheel's spin phi' adds (1/2) I_w phi'^2 to the kinetic energy. Rolling gives
    phi_R,L' = (s +- l theta') / r with the forward speed s = y' / cos(theta), so the two
    wheels add (1/2) [(2 I_w / r^2) s^2 + (2 I_w l^2 / r^2) theta'^2]. With the seed's
    q_v = [x, y, theta] this is M_v += diag(2 I_w / r^2, 2 I_w / r^2, 2 I_w l^2 / r^2)
    (s^2 = x'^2 + y'^2), and with eta = (y, theta), H = [[-tan theta, 0], [1, 0], [0, 1]]:
    H^T diag(a, a, b) H = diag(a (1 + tan^2 theta), b) = diag(2 I_w / (r^2 cos^2 theta), 2 I_w l^2 / r^2).
    So changing the wheels' axial inertia by dI_w changes M^1[0, 0] by 2 dI_w / (r^2 cos^2 theta),
    M^1[1, 1] by 2 dI_w l^2 / r^2, and nothing else.
    """
    dI = 0.37
    nominal2 = NominalModel.from_mjcf(sc.path)
    model2 = nominal2.model
    for wheel in ("wheel_R", "wheel_L"):
        jid = model2.getJointId(wheel)
        axis = _joint_axis(model2, jid)  # the spin axis in the joint's frame, where the inertia is expressed
        I = model2.inertias[jid]
        model2.inertias[jid] = pin.Inertia(I.mass, I.lever.copy(), I.inertia + dI * np.outer(axis, axis))
    nominal2.data = model2.createData()
    red2 = Reduction(nominal2, sc.red.geometry, sc.red.surface, dims=TWO_LINK, joints=JOINTS)
    l, r = sc.red.geometry.half_axle_m, sc.red.geometry.wheel_radius_m
    assert (l, r) == (1.0, 1.0)
    rng = np.random.default_rng(3)
    for _ in range(N_RANDOM):
        q, zd = random_state(sc, rng)
        M1 = sc.red.evaluate(q, zd).M1.copy()
        M1b = red2.evaluate(q, zd).M1.copy()
        expected = np.zeros((4, 4))
        expected[0, 0] = 2.0 * dI / (r**2 * math.cos(q[2]) ** 2)
        expected[1, 1] = 2.0 * dI * l**2 / r**2
        assert np.max(np.abs((M1b - M1) - expected)) <= 1e-12 * np.max(np.abs(M1))


def _joint_axis(model: pin.Model, jid: int) -> np.ndarray:
    """The unit rotation axis (3,) of a revolute joint in its own frame, from its motion subspace."""
    q = pin.neutral(model)
    data = model.createData()
    pin.forwardKinematics(model, data, q)
    v = np.zeros(model.nv)
    v[model.joints[jid].idx_v] = 1.0
    pin.forwardKinematics(model, data, q, v)
    w = data.v[jid].angular  # the joint's own spatial velocity (its frame), minus the parent's (zero here)
    return w / np.linalg.norm(w)


# --- note E5: the force bias at rest ---------------------------------------------------------


def test_force_bias_at_rest_is_half_the_arm_weight():
    """On the horizontal surface at rest, force_bias = m2 g l2c cos(theta2) / (0.6 cos(theta2)) = m2 g / 2."""
    sc = _scene("surface")
    m2, g, l2c, reach = 1.0, 9.81, 0.3, 0.6  # link 2: mass, gravity, centre of mass, tip distance (robot.xml)
    assert np.allclose(sc.nominal.model.gravity.linear, [0.0, 0.0, -g])
    expected = m2 * g * l2c / reach
    assert expected == pytest.approx(m2 * g / 2, rel=1e-15)
    rng = np.random.default_rng(9)
    for _ in range(N_RANDOM):
        q, _ = random_state(sc, rng)
        o = sc.red.evaluate(q, np.zeros(3))
        # the hand calculation, step by step: J^1 = [0 0 0 0.6 cos(theta2)], G^1[3] = m2 g l2c cos(theta2)
        assert np.max(np.abs(o.J1[:3])) <= 1e-15
        assert o.J1[3] == pytest.approx(reach * math.cos(q[6]), rel=1e-12)
        assert o.G1[3] == pytest.approx(m2 * g * l2c * math.cos(q[6]), rel=1e-12)
        assert force_bias(o) == pytest.approx(expected, rel=1e-12)


# --- against the MuJoCo plant ----------------------------------------------------------------

# MuJoCo's contacts are soft, and its reference acceleration for a contact row omits J' qvel.
# At steady contact the row obeys J qacc = aref - R f with aref = -b (J qvel) - k r, while the
# tip's true normal acceleration is J qacc + J' qvel = 0; so the penetration settles near
# r = (n . J_tip' v - R lambda) / k, with R = (1 - d)/d A_nn (d = 0.99; on the wall
# R = 2.7e-3 m/s^2 per newton, an effective mass of 3.7 kg). When the tip's normal drift
# n . J_tip' v approaches R lambda, r turns positive: MuJoCo drops the contact although the
# rigid model (and the reduction) says lambda > 0, and the tip chatters (in three wall runs the
# first loss came at n . J'v / (R lambda) = 0.7 to 1.4). On the horizontal surface
# n . J_tip' v = 0 on the manifold; on the wall it is the centripetal part of the tip's motion
# (yaw and theta_1 rates). The runs below therefore press with 10 N / 20 N, keep those rates
# modest, and assert that they stay in that regime (drift ratio < 1), so that the comparison
# measures the reduction, not the contact model. The same omission in the wheels' friction
# rows (aref = -b v) gives a lateral slip of about (lateral J'v) / b = s theta' / 404 s^-1
# (0.4 mm/s on the surface run), which is what bounds the zeta'' agreement (about 1e-3): halving
# the wheel contacts' time constant halves the slip and cuts the zeta'' error threefold.
MJ_CASES = {
    # scene: (q0 (theta2 solved), zeta'(0), lambda_d (N), settle (s), duration (s))
    "surface": (np.array([0.0, 0.4, 0.3, 0.0, 0.0, 0.1, -0.5]), np.array([0.4, 0.3, 0.6]), 10.0, 0.2, 0.6),
    "wall": (
        np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.5 * math.pi, -0.25 * math.pi]), np.array([0.2, 0.0, 0.0]), 20.0, 0.2, 0.6
    ),
}  # fmt: skip
SINE_AMP = 2.0  # N m
SINE_HZ = 2.0
LAMBDA_TOL = 5e-3  # 0.5 %
ZDD_TOL = 1e-2  # 1 %


def balanced_torque(red: Reduction, q: np.ndarray, lambda_d: float, zdd: np.ndarray) -> np.ndarray:
    """tau (4,) that gives zeta'' = zdd and lambda_h = lambda_d at rest at q (eq. (16) solved for u)."""
    o = red.evaluate(q, np.zeros(3))
    u = o.M1 @ o.L @ zdd + o.h1 - o.J1 * lambda_d
    return o.B1inv @ u


def tip_contact(plant: Plant) -> tuple[float, int, float]:
    """(normal force (N), number of tip-surface contacts, efc_R of the first) at the current mj_forward."""
    m, d = plant.model, plant.data
    f6 = np.zeros(6)
    lam, k, R = 0.0, 0, math.nan
    pair = {plant.tip_geom, plant.surface_geom}
    for i in range(d.ncon):
        c = d.contact[i]
        if {int(c.geom[0]), int(c.geom[1])} == pair:
            mujoco.mj_contactForce(m, d, i, f6)
            lam += f6[0]
            if k == 0:
                R = float(d.efc_R[c.efc_address])
            k += 1
    return lam, k, R


def mujoco_comparison(sc: Scene, tau_fn, case) -> dict[str, np.ndarray]:
    """Open-loop run on the plant; at each step after the transient, eqs. (17)/(18) vs MuJoCo at the same state."""
    q0, zd0, _lam_d, settle, duration = case
    plant, red = sc.plant, sc.red
    m, d = plant.model, plant.data
    q0 = q0.copy()
    q0[6] = red.solve_dependent(q0)
    mujoco.mj_resetData(m, d)
    plant.set_state(q0, manifold_rates(red, q0, zd0))
    meas = Measurement.of(TWO_LINK)
    quat_adr = plant.layout.root_qpos + 3
    rot_adr = plant.layout.root_qvel + 3
    theta1_dof = int(plant.layout.hinge_qvel[2])
    rows = []
    for _ in range(round(duration / m.opt.timestep)):
        tau = tau_fn(d.time)
        plant.apply(tau)
        if d.time >= settle - 1e-9:
            mujoco.mj_forward(m, d)  # forces and qacc of this state with this ctrl
            lam, ncontact, R = tip_contact(plant)
            plant.measure(meas)
            o = red.evaluate(meas.q, meas.qd[[1, 2, 5]])
            u = o.B1 @ tau
            lam_pred = predicted_lambda(o, u)
            zdd_pred = predicted_zeta_ddot(o, u)
            # the same without the velocity terms: how much the comparison would notice a wrong C^1
            lam_noc = float(o.Z @ (o.G1 - u))
            zdd_noc = np.linalg.solve(o.ML, o.L.T @ u - o.GL)
            w, x, y, z = d.qpos[quat_adr : quat_adr + 4]
            r3 = np.array([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)])
            zdd_mj = np.array([d.qacc[1], r3 @ d.qacc[rot_adr : rot_adr + 3], d.qacc[theta1_dof]])
            nz = np.linalg.norm(zdd_mj)
            rows.append(
                (
                    abs(lam_pred - lam) / lam if lam > 0 else math.inf,
                    np.linalg.norm(zdd_pred - zdd_mj) / nz,
                    abs(lam_noc - lam) / lam if lam > 0 else math.inf,
                    np.linalg.norm(zdd_noc - zdd_mj) / nz,
                    ncontact,
                    lam,
                    abs(float(o.dJh @ o.v)) / (R * lam) if lam > 0 else math.inf,
                    abs(meas.slip),
                )
            )
        plant.step()
    a = np.array(rows)
    keys = ("lam_err", "zdd_err", "lam_err_noc", "zdd_err_noc", "ncontact", "lam", "drift_ratio", "slip")
    return {k: a[:, i] for i, k in enumerate(keys)}


def test_predictions_match_mujoco(sc):
    """eq. (18) lambda_h and eq. (17) zeta'' against MuJoCo at the same state and ctrl, tip on the surface."""
    case = MJ_CASES[sc.name]
    q0, _zd0, lam_d, _, _ = case
    q0 = q0.copy()
    q0[6] = sc.red.solve_dependent(q0)
    base = balanced_torque(sc.red, q0, lam_d, np.array([0.1, 0.05, 0.1]))
    w = 2.0 * math.pi * SINE_HZ
    profiles = {"constant": lambda t: base.copy()}
    for j, joint in enumerate(("wheel_R", "wheel_L", "theta1", "theta2")):
        e = np.eye(4)[j] * SINE_AMP
        profiles[f"sine on {joint}"] = lambda t, e=e: base + e * math.sin(w * t)
    runs = {name: mujoco_comparison(sc, fn, case) for name, fn in profiles.items()}
    print()
    for name, r in runs.items():
        print(
            f"[{sc.name}] {name:16s} lambda_h err median {np.median(r['lam_err']):.2e} max {r['lam_err'].max():.2e}"
            f" | zeta'' err median {np.median(r['zdd_err']):.2e} max {r['zdd_err'].max():.2e}"
            f" | lambda {r['lam'].min():.2f}..{r['lam'].max():.2f} N, drift ratio {r['drift_ratio'].max():.2f},"
            f" slip {r['slip'].max():.1e} m/s"
        )
    pooled = {k: np.concatenate([r[k] for r in runs.values()]) for k in next(iter(runs.values()))}
    print(
        f"[{sc.name}] all: lambda_h err median {np.median(pooled['lam_err']):.2e} max {pooled['lam_err'].max():.2e}"
        f"; zeta'' err median {np.median(pooled['zdd_err']):.2e} max {pooled['zdd_err'].max():.2e}"
        f"; without velocity terms: {np.median(pooled['lam_err_noc']):.2e}, {np.median(pooled['zdd_err_noc']):.2e}"
    )
    # the regime in which the comparison means something: one tip contact, pressing, in MuJoCo's
    # valid range (see the comment on MJ_CASES)
    assert np.all(pooled["ncontact"] == 1), "the tip lost or doubled its contact"
    assert pooled["lam"].min() > 1.0
    assert pooled["drift_ratio"].max() < 1.0
    assert len(pooled["lam_err"]) >= 1500
    # the targets
    assert np.median(pooled["lam_err"]) <= LAMBDA_TOL and pooled["lam_err"].max() <= LAMBDA_TOL
    assert np.median(pooled["zdd_err"]) <= ZDD_TOL and pooled["zdd_err"].max() <= ZDD_TOL
    # and the runs are dynamic enough to catch wrong velocity terms: dropping C^1 is visibly worse
    assert np.median(pooled["lam_err_noc"]) >= 10.0 * np.median(pooled["lam_err"])
    assert np.median(pooled["zdd_err_noc"]) >= 10.0 * np.median(pooled["zdd_err"])


# --- guards ---------------------------------------------------------------------------------


def _surface_state() -> tuple[Scene, np.ndarray]:
    sc = _scene("surface")
    q = np.array([0.1, 0.2, 0.0, 0.0, 0.0, 0.3, -0.5])
    q[6] = sc.red.solve_dependent(q)
    return sc, q


def test_guard_theta_near_the_h_singularity():
    sc, q = _surface_state()
    limit = sc.red.guards.theta_max_rad
    for sign in (1.0, -1.0):
        q_ok = q.copy()
        q_ok[2] = sign * (limit - 1e-9)
        sc.red.evaluate(q_ok, np.zeros(3))  # just below: fine
        q_bad = q.copy()
        q_bad[2] = sign * (limit + 1e-9)
        with pytest.raises(SingularConfigurationError) as exc:
            sc.red.evaluate(q_bad, np.zeros(3))
        assert exc.value.quantity == "theta"
        assert exc.value.value == q_bad[2]
        assert str(exc.value).startswith(f"theta = {q_bad[2]:.6g}")
    q_nan = q.copy()
    q_nan[2] = math.nan
    with pytest.raises(SingularConfigurationError, match="theta"):
        sc.red.evaluate(q_nan, np.zeros(3))


def test_guard_lever_on_the_wall():
    """On the wall with theta_2 = 0 the tip moves along the wall when theta_2 turns: dh/dtheta_2 = 0."""
    sc = _scene("wall")
    q = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.5 * math.pi, 0.0])
    h, lever = sc.red.constraint(q)
    assert abs(lever) < 1e-12
    q[0] -= h  # on the manifold, with theta_2 = 0
    assert abs(sc.red.constraint(q)[0]) < 1e-12
    with pytest.raises(SingularConfigurationError) as exc:
        sc.red.evaluate(q, np.zeros(3))
    assert exc.value.quantity.startswith("dh/dtheta2")
    assert "dh/dtheta2" in str(exc.value)
    # a larger theta_2 where the lever just exceeds the limit is accepted
    q2 = q.copy()
    q2[6] = -0.1
    q2[0] -= sc.red.constraint(q2)[0]
    assert abs(sc.red.constraint(q2)[1]) > sc.red.guards.min_lever_m
    sc.red.evaluate(q2, np.zeros(3))


def test_guard_lever_on_the_surface():
    """Horizontal surface, theta_2 near -pi/2: the link hangs down, dh/dtheta_2 = 0.6 cos(theta_2) -> 0."""
    sc = _scene("surface")
    q = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -0.5 * math.pi + 0.02])
    # far below the surface (h = -0.3 m): only without the manifold check does the lever guard speak
    with pytest.raises(ConstraintViolationError):
        sc.red.evaluate(q, np.zeros(3))
    with pytest.raises(SingularConfigurationError, match="dh/dtheta2"):
        sc.red.evaluate(q, np.zeros(3), check_manifold=False)
    # a surface placed where the hanging tip touches it: on the manifold, and singular
    sc2 = sc.red.surface
    h, _ = sc.red.constraint(q)
    low = PlaneSurface(sc2.normal, (0.0, 0.0, sc2.point_m[2] + h), sc2.tip_radius_m)
    red_low = Reduction(sc.nominal, sc.red.geometry, low, dims=TWO_LINK, joints=JOINTS)
    assert abs(red_low.constraint(q)[0]) < 1e-12
    with pytest.raises(SingularConfigurationError, match="dh/dtheta2"):
        red_low.evaluate(q, np.zeros(3))
    with pytest.raises(SingularConfigurationError, match="dh/dtheta2"):
        red_low.solve_dependent(q)


def test_guard_off_the_manifold():
    sc, q = _surface_state()
    tol = sc.red.guards.manifold_tol_m
    lever = sc.red.constraint(q)[1]
    for dh, raises in ((1.1 * tol, True), (-1.1 * tol, True), (0.9 * tol, False), (-0.9 * tol, False)):
        qq = q.copy()
        qq[6] += dh / lever  # h is nearly linear over this range
        h = sc.red.constraint(qq)[0]
        assert (abs(h) > tol) == raises
        if raises:
            with pytest.raises(ConstraintViolationError) as exc:
                sc.red.evaluate(qq, np.zeros(3))
            assert exc.value.value == pytest.approx(h, rel=1e-12)
            assert str(exc.value).startswith("h(q)")
        else:
            o = sc.red.evaluate(qq, np.zeros(3))
            assert o.h == pytest.approx(h, rel=1e-12)
    # a tighter guard moves the boundary
    strict = Reduction(
        sc.nominal, sc.red.geometry, sc.red.surface, guards=Guards(manifold_tol_m=1e-4), dims=TWO_LINK, joints=JOINTS
    )
    qq = q.copy()
    qq[6] += 2e-4 / lever
    with pytest.raises(ConstraintViolationError):
        strict.evaluate(qq, np.zeros(3))


def test_solve_dependent_without_solution():
    """The surface out of the tip's reach (above it, or a wall too far away): solve_dependent raises."""
    sc = _scene("surface")
    s = sc.red.surface
    high = PlaneSurface(s.normal, (0.0, 0.0, 3.0), s.tip_radius_m)  # joint 2 at 2.05 m, reach 0.62 m
    red_high = Reduction(sc.nominal, sc.red.geometry, high, dims=TWO_LINK, joints=JOINTS)
    q = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -0.5])
    with pytest.raises((SingularConfigurationError, ConstraintViolationError)):
        red_high.solve_dependent(q)
    wall = _scene("wall")
    q = np.array([2.0, 0.0, 0.0, 0.0, 0.0, 0.5 * math.pi, -0.25 * math.pi])  # platform 2.4 m from the wall
    with pytest.raises((SingularConfigurationError, ConstraintViolationError)):
        wall.red.solve_dependent(q)
    # a reachable one converges to h = 0
    q[0] = 0.0
    q[6] = wall.red.solve_dependent(q)
    assert abs(wall.red.constraint(q)[0]) < 1e-13


# --- the checks a user runs after editing a model ------------------------------------------------


def test_the_seed_scene_is_the_two_link_robot_on_that_scenes_surface(sc):
    """``seed_scene``: the seed's coordinates (TWO_LINK, the hinge joints in nominal order) and the scene's own
    surface and wheel geometry, read from its MuJoCo model."""
    assert (sc.red.dims, sc.red.joints) == (TWO_LINK, JOINTS)
    assert sc.red.surface == PlaneSurface.from_model(sc.plant.model)
    assert sc.red.geometry == DriveGeometry.from_model(sc.plant.model)


def test_reduction_checks_pass_on_the_shipped_scenes(sc):
    from mobman_mj.reduction_checks import reduction_checks

    rows = reduction_checks(sc.path)
    assert len(rows) == 6
    for name, value, limit, ok in rows:
        assert isinstance(name, str) and math.isfinite(value) and math.isfinite(limit)
        assert ok == (value <= limit)
        assert ok, f"{sc.name}: {name} = {value:.3g} > {limit:.3g}"
