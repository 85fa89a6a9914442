"""The seed's Section II for n arm joints: the reduction of the 2-link robot (n = 2) and of TIAGo (n = 7).

One identity per test, on both robots (parameterised over ``ROBOTS``, so a new robot is one entry):

* the compiled reduction against a plain NumPy reference written here from the math: S from its definition
  (A S = 0 and P S = I: the constraint and the world rates), not from the kernel's closed form;
* eq. (15) ``J^1 L = 0``, eq. (18)'s ``Z J^1T = 1``, ``B^1 (B^1)^-1 = I``;
* Property 2.2 (M_L symmetric positive definite) and Property 2.3 (M_L' - 2 C_L skew), M_L' by central
  differences along exact trajectories on both manifolds;
* L' and M_L' against central differences of L and M_L along those trajectories.

Trajectories are exact: zeta(t) in closed form, the other planar coordinate the integral of the nonholonomic
constraint (x' = -tan(theta) y' facing +y, y' = tan(theta) x' facing +x; Gauss-Legendre quadrature), the wheels
the integral of the rolling rates, the dependent coordinate solving h(q(t)) = 0 (``trajectories.Trajectory``, shared
with test_reduction.py; each file keeps its own NumPy reference).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache

import numpy as np
import pinocchio as pin
import pytest
from trajectories import Trajectory

from mobman_mj import resources
from mobman_mj.constraints import DriveGeometry, PlaneSurface
from mobman_mj.coordinates import JOINTS
from mobman_mj.dims import TWO_LINK, Dims
from mobman_mj.nominal import NominalModel
from mobman_mj.plant import Plant
from mobman_mj.reduction import Reduction

N_RANDOM = 20


@dataclass
class Robot:
    name: str
    red: Reduction
    dims: Dims
    arm_start: np.ndarray  # (n,) a configuration whose neighbourhood keeps the tip on the surface
    arm_spread: float  # rad: random states lie within this of arm_start (the independent joints)


def _two_link() -> Robot:
    scene = resources.scene_file("scene_surface.xml")
    plant = Plant.from_mjcf(scene)
    red = Reduction(NominalModel.from_mjcf(scene), DriveGeometry.from_model(plant.model),
                    PlaneSurface.from_model(plant.model), dims=TWO_LINK, joints=JOINTS)  # fmt: skip
    return Robot("two_link", red, red.dims, np.array([0.0, -0.5]), 1.0)


def _tiago() -> Robot:
    from mobman_mj.robots import get
    from mobman_mj.robots.setup import build_robot

    s = build_robot(get("tiago"))
    return Robot("tiago", s.reduction, s.dims, np.array(get("tiago").press_configuration), 0.25)


ROBOTS = {"two_link": _two_link, "tiago": _tiago}


@cache
def _robot(name: str) -> Robot:
    return ROBOTS[name]()


@pytest.fixture(params=sorted(ROBOTS), ids=sorted(ROBOTS))
def robot(request) -> Robot:
    return _robot(request.param)


def random_state(rb: Robot, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """q (5 + n,) on both manifolds (the dependent coordinate solved) and zeta' (1 + n,)."""
    d = rb.dims
    q = np.zeros(d.nq)
    q[0:2] = rng.uniform(-1.0, 1.0, 2)
    q[2] = rng.uniform(-1.0, 1.0)
    q[3:5] = rng.uniform(-math.pi, math.pi, 2)
    q[5:] = rb.arm_start + rng.uniform(-rb.arm_spread, rb.arm_spread, d.n_arm)
    q[5 + d.dependent] = rb.arm_start[d.dependent]  # Newton's start
    q[5 + d.dependent] = rb.red.solve_dependent(q)
    return q, rng.uniform(-0.5, 0.5, d.nz)


# --- the NumPy reference -------------------------------------------------------------------------


def constraint_rows(rb: Robot, theta: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A (3, nv): no lateral slip and rolling wheels; P (nxi, nv): xi' = P v; dP/dtheta."""
    red, d = rb.red, rb.dims
    nv = red.nominal.model.nv
    fwd, wr, wl, *arm = red.velocity_indices()
    lat = 1 - fwd  # the planar velocity's other entry
    l, r = red.geometry.half_axle_m, red.geometry.wheel_radius_m
    A = np.zeros((3, nv))
    A[0, lat] = 1.0
    A[1, fwd], A[1, 2], A[1, wr] = 1.0, l, -r
    A[2, fwd], A[2, 2], A[2, wl] = 1.0, -l, -r
    P, dP = np.zeros((d.nxi, nv)), np.zeros((d.nxi, nv))
    c, s = math.cos(theta), math.sin(theta)
    if d.along == "y":  # y' = sin(theta) v_bx + cos(theta) v_by
        P[0, 0], P[0, 1], dP[0, 0], dP[0, 1] = s, c, c, -s
    else:  # x' = cos(theta) v_bx - sin(theta) v_by
        P[0, 0], P[0, 1], dP[0, 0], dP[0, 1] = c, -s, -s, -c
    P[1, 2] = 1.0
    for i, k in enumerate(arm):
        P[2 + i, k] = 1.0
    return A, P, dP


def reference(rb: Robot, q: np.ndarray, zd: np.ndarray) -> dict[str, np.ndarray]:
    """The reduction at (q, zeta') in plain NumPy and Pinocchio (see the module docstring)."""
    red, d = rb.red, rb.dims
    model, fid = red.nominal.model, red.nominal.tip_frame
    data = model.createData()
    nv = model.nv
    n = np.asarray(red.surface.normal, dtype=float)
    A, P, dP = constraint_rows(rb, float(q[2]))
    K = np.vstack([A, P])
    S = np.linalg.solve(K, np.vstack([np.zeros((3, d.nxi)), np.eye(d.nxi)]))
    dS = -np.linalg.solve(K, np.vstack([np.zeros((3, nv)), dP]) @ S)
    qp = red.pinocchio_configuration(q)
    J1 = n @ pin.computeFrameJacobian(model, data, qp, fid, pin.LOCAL_WORLD_ALIGNED)[:3] @ S
    dep, zx = d.dependent_xi, d.zeta_xi
    L = np.zeros((d.nxi, d.nz))
    L[zx, np.arange(d.nz)] = 1.0
    L[dep] = -J1[zx] / J1[dep]
    xid = L @ zd
    v = S @ xid
    M = pin.crba(model, data, qp)
    M = np.triu(M) + np.triu(M, 1).T
    C = pin.computeCoriolisMatrix(model, data, qp, v).copy()
    G = pin.computeGeneralizedGravity(model, data, qp).copy()
    pin.computeJointJacobiansTimeVariation(model, data, qp, v)
    dJ = n @ pin.getFrameJacobianTimeVariation(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
    Jh = n @ pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
    J1d = dJ @ S + Jh @ (dS * xid[1])
    Ld = np.zeros_like(L)
    Ld[dep] = -(J1d[zx] * J1[dep] - J1[zx] * J1d[dep]) / J1[dep] ** 2
    W, Wd = S @ L, dS * xid[1] @ L + S @ Ld
    B = np.zeros((nv, d.ntau))
    B[red.velocity_indices()[1:], np.arange(d.ntau)] = 1.0
    M1 = S.T @ M @ S
    C1 = S.T @ (M @ Wd + C @ W)
    M1inv = np.linalg.inv(M1)
    Z = (J1 @ M1inv) / (J1 @ M1inv @ J1)
    return {
        "S": S, "J1": J1, "J1d": J1d, "L": L, "Ld": Ld, "Lpt": np.linalg.pinv(L.T), "v": v, "M1": M1,
        "C1": C1, "G1": S.T @ G, "ML": L.T @ M1 @ L, "CL": L.T @ C1, "GL": L.T @ S.T @ G, "B1": S.T @ B,
        "B1inv": np.linalg.inv(S.T @ B), "Z": Z,
    }  # fmt: skip


def test_the_compiled_reduction_matches_the_numpy_reference(robot):
    rng = np.random.default_rng(5)
    worst = {}
    for _ in range(N_RANDOM):
        q, zd = random_state(robot, rng)
        out, ref = robot.red.evaluate(q, zd), reference(robot, q, zd)
        for name, b in ref.items():
            a = getattr(out, name)
            assert a.shape == b.shape, name
            scale = max(float(np.max(np.abs(b))), 1e-3)
            worst[name] = max(worst.get(name, 0.0), float(np.max(np.abs(a - b))) / scale)
    bad = {k: e for k, e in worst.items() if not e <= 1e-10}
    assert not bad, f"fields beyond 1e-10 relative: {bad}"


def test_the_coriolis_pass_leaves_the_joint_jacobians_time_variation(robot):
    """Reduction.evaluate reads the tip's dJ after computeCoriolisMatrix and computeGeneralizedGravity, without
    computeJointJacobiansTimeVariation: that pass's data.J, data.dJ and data.ov are the ones the Coriolis pass left,
    bit for bit (the tip's J and dJ in the world-aligned frame), at random states on both manifolds."""
    red = robot.red
    model, fid, world = red.nominal.model, red.nominal.tip_frame, pin.LOCAL_WORLD_ALIGNED
    after_coriolis, own_pass = model.createData(), model.createData()
    rng = np.random.default_rng(11)
    for _ in range(N_RANDOM):
        q, zd = random_state(robot, rng)
        qp, v = red.pinocchio_configuration(q), red.evaluate(q, zd).v.copy()
        pin.crba(model, after_coriolis, qp)
        pin.computeCoriolisMatrix(model, after_coriolis, qp, v)
        pin.computeGeneralizedGravity(model, after_coriolis, qp)
        pin.computeJointJacobiansTimeVariation(model, own_pass, qp, v)
        for get in (pin.getFrameJacobianTimeVariation, pin.getFrameJacobian):
            a, b = get(model, after_coriolis, fid, world), get(model, own_pass, fid, world)
            assert np.array_equal(a, b), (get.__name__, np.max(np.abs(a - b)))


def test_J1_L_is_zero(robot):
    """Eq. (15): J^1 L = 0, so that xi' = L zeta' keeps the tip on the surface."""
    rng = np.random.default_rng(6)
    for _ in range(N_RANDOM):
        o = robot.red.evaluate(*random_state(robot, rng))
        assert np.max(np.abs(o.J1 @ o.L)) <= 1e-14 * max(1.0, float(np.max(np.abs(o.J1))))


def test_Z_J1T_is_one(robot):
    """Eq. (18): Z J^1T = 1, so that the force input u_b acts on lambda_h one to one."""
    rng = np.random.default_rng(7)
    for _ in range(N_RANDOM):
        o = robot.red.evaluate(*random_state(robot, rng))
        assert float(o.Z @ o.J1) == pytest.approx(1.0, abs=1e-12)


def test_B1_times_its_inverse_is_the_identity(robot):
    rng = np.random.default_rng(8)
    for _ in range(N_RANDOM):
        o = robot.red.evaluate(*random_state(robot, rng))
        assert np.max(np.abs(o.B1 @ o.B1inv - np.eye(robot.dims.nxi))) <= 1e-12


def test_property_2_2_M_L_is_symmetric_positive_definite(robot):
    rng = np.random.default_rng(9)
    for _ in range(N_RANDOM):
        o = robot.red.evaluate(*random_state(robot, rng))
        assert np.max(np.abs(o.ML - o.ML.T)) <= 1e-12 * float(np.max(np.abs(o.ML)))
        assert float(np.linalg.eigvalsh(o.ML).min()) > 0.0


# --- along exact trajectories -----------------------------------------------------------------------


def trajectories(rb: Robot) -> list[Trajectory]:
    rng = np.random.default_rng(13)
    out = []
    for _ in range(2):
        q0, _ = random_state(rb, rng)
        amp = rng.uniform(0.05, 0.2, rb.dims.nz)
        omega = rng.uniform(0.8, 2.0, rb.dims.nz)
        phase = rng.uniform(0, 2 * math.pi, rb.dims.nz)
        out.append(Trajectory(rb.red, q0, q0[rb.dims.zeta_q] - amp * np.sin(phase), amp, omega, phase))
    return out


FD_STEP = 1e-4  # s
FD_TIMES = (0.2, 0.5)


def _at(tr: Trajectory, t: float):
    return tr.red.evaluate(*tr.state(t))


def _copy(tr: Trajectory, t: float, field: str) -> np.ndarray:
    return getattr(_at(tr, t), field).copy()


def _fd(tr: Trajectory, t: float, field: str) -> np.ndarray:
    return (_copy(tr, t + FD_STEP, field) - _copy(tr, t - FD_STEP, field)) / (2 * FD_STEP)


def test_L_dot_matches_central_differences(robot):
    for tr in trajectories(robot):
        for t in FD_TIMES:
            Ld = _copy(tr, t, "Ld")
            fd = _fd(tr, t, "L")
            assert np.max(np.abs(Ld - fd)) <= 1e-6 * max(1.0, float(np.max(np.abs(fd))))


def test_property_2_3_M_L_dot_minus_2_C_L_is_skew(robot):
    """M_L' (central differences along the trajectory) - 2 C_L is skew-symmetric."""
    for tr in trajectories(robot):
        for t in FD_TIMES:
            N = _fd(tr, t, "ML") - 2.0 * _copy(tr, t, "CL")
            assert np.max(np.abs(N + N.T)) <= 1e-6 * max(1.0, float(np.max(np.abs(N))))
