"""The seed's ideal world as a plant: the exact constrained reduced dynamics of the true robot, integrated.

For any robot of ``dims.Dims`` (the seed's 2-link robot, a described robot: TIAGo, a user's URDF), n arm joints.
The state is the nominal configuration ``q`` (5 + n,) = [x, y, theta, phi_R, phi_L, q_a1 .. q_an] and the
reduced velocity ``zeta'`` (1 + n,). Both constraints hold exactly: the wheels roll without slipping (eq. (6):
the platform moves along its heading only, ``x' = -tan(theta) y'`` facing +y, ``y' = tan(theta) x'`` facing +x,
the wheel rates from ``S``), and the tip stays on the surface (eq. (14): the dependent coordinate's rate is
``l(zeta) zeta'``, and after each step the dependent coordinate is solved back onto ``h(q) = 0`` by Newton's
iteration of ``Reduction.solve_dependent``). The contact is bilateral: it pulls as well as pushes, and is never
lost.

Dynamics, eq. (17) on the TRUE model (Pinocchio, with the scenario's ``[plant]`` variations: scale, body scales
(the 2-link robot), payload, payload steps)::

    M_L zeta'' + C_L zeta' + G_L + d_L = L^T u,      u = B^1 tau,   d_L = L^T S^T d

with ``d`` the base disturbance mapped as MuJoCo applies it (``xfrc_applied``: a world force F at the platform
body's centre of mass r, in the platform's frame), in Pinocchio's velocity coordinates (the planar root's
velocity [v_x, v_y, omega] in the platform's frame, first): ``d = -[(R^T F)_x, (R^T F)_y, (R r x F)_z, 0, ...]``.
The constraint force is eq. (18), ``lambda_h = Z (C^1 zeta' + G^1 + d^1 - u)``.

The plant needs the products of (16)-(17) with zeta', not the matrices C^1, C_L (``reduction.Reduction.evaluate``
forms those for the laws). With ``v = S L zeta'`` (both manifolds) and the drift acceleration
``a_d = W' zeta' = S' xi' + S L' zeta'`` (v' when zeta'' = 0; L' zeta' is zero but on the dependent row,
``-(J^1' xi') / J^1_dep``, and ``J^1' xi' = n^T (J_tip' v) + J_h S' xi'``)::

    C^1 zeta' + G^1 = S^T (M a_d + C(q, v) v + G) = S^T (M a_d + nle(q, v)),      C_L zeta' + G_L = L^T (that)

so one stage takes three Pinocchio calls on the true model (its own data, not the controller's nominal model):
``computeFrameJacobian`` (J_tip and the tip's placement at q, for L and v), then at (q, v) ``computeAllTerms`` (M by
CRBA, ``nle = C(q, v) v + G`` by RNEA at zero acceleration, the joints' accelerations at zero joint acceleration)
and ``getFrameClassicalAcceleration`` (``J_tip' v``: the tip's acceleration at zero joint acceleration); the algebra
runs in two compiled kernels (``_kinematics``: S, L, xi', v; ``_dynamics``: a_d, M^1 = S^T M S, M_L = L^T M^1 L,
zeta'' by Cholesky, lambda_h, q' and the next stage's state), every sum in a fixed order, on one flat workspace
whose layout comes from one field table (``plant_fields``). ``IdealPlant.rates`` gives this right-hand side at any
state; the tests hold it against the plain one of ``Reduction.evaluate`` (``reduction.predicted_zeta_ddot``,
``predicted_lambda``, ``manifold_rates``).

Integration: classical RK4 over the timestep ``dt`` of (q, zeta'), the torque and the disturbance held over the step
(as the MuJoCo loop holds them), ``q'`` from ``zeta'`` on both manifolds; the first stage reuses the kinematics of
the last step's end. What the controller sees is what it sees on MuJoCo: the state at the step's start and
``lambda_h`` from the previous step (MuJoCo's contact force is the one solved in the last step); a push
(``push_platform``, the faults ``impulse`` and ``step_force``) adds to the base force; ``lambda_sensed`` is
``lambda_h`` (an ideal force sensor; a described robot's wrist sensor is not modelled). There is no floor contact:
the floor contacts' normal forces are NaN (not modelled), tilt and slip are 0 exactly. After each step the MuJoCo
model of the same robot is posed at the nominal state (``_update_outputs``: qpos and qvel as
``coordinates.coords_to_mj`` writes them, the platform level at its rest height, then ``mj_kinematics``, the bodies'
and geoms' placements a viewer draws; no collision detection or dynamics, which the ideal world does not use); the
rows keep its ``qpos``, the recording draws its 3D scene from them.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any

import mujoco
import numba
import numpy as np
import pinocchio as pin

from mobman_mj import measurement
from mobman_mj.constraints import DriveGeometry, PlaneSurface
from mobman_mj.dims import Dims
from mobman_mj.errors import ConstraintViolationError, InvalidParameterError, SingularConfigurationError
from mobman_mj.layout import offsets
from mobman_mj.nominal import NominalModel
from mobman_mj.plant_interface import ENGINES
from mobman_mj.reduction import Guards, Reduction, index_maps, to_pinocchio
from mobman_mj.reduction import field_mat as _mat
from mobman_mj.reduction import field_vec as _vec
from mobman_mj.variation import InertialVariation

#: the ideal plant's own domain: wider than a controller's (reduction.Guards), so that a law's guard trips first
PLANT_GUARDS = Guards(theta_max_rad=1.55, min_lever_m=1e-3, manifold_tol_m=1.0)
_MIN_LEVER = PLANT_GUARDS.min_lever_m
_LWA = pin.LOCAL_WORLD_ALIGNED  # Pinocchio's frame: at the frame's origin, the world's axes
#: Newton's tolerance and iterations onto h(q) = 0 (m of the dependent coordinate's step; Reduction.solve_dependent's)
NEWTON_TOL, NEWTON_ITER = 1e-13, 50

# the measurement's fields, by the index of measurement.offset_table
_MQ, _MQD, _MWN, _MCP, _MTILT, _MSLIP, _MLAM, _MINC, _MLS = (
    measurement.M_Q, measurement.M_QD, measurement.M_WN, measurement.M_CP, measurement.M_TILT, measurement.M_SLIP,
    measurement.M_LAM, measurement.M_INC, measurement.M_LSENS,
)  # fmt: skip


def plant_fields(dims: Dims, nv: int, nq_pin: int) -> tuple[tuple[str, tuple[int, ...]], ...]:
    """The plant's workspace: its field table for a robot of ``dims`` whose true model has ``nv`` velocities and
    ``nq_pin`` configuration entries. The state (q, zeta') at the step's start, the RK4 stage's state and its
    rates, the held inputs, the constants, and one stage's terms (views of it are the plant's arrays)."""
    nq, nxi, nz, ntau = dims.nq, dims.nxi, dims.nz, dims.ntau
    return (
        ("q", (nq,)), ("zd", (nz,)),                  # the state: q (5 + n,), zeta' (1 + n,)
        ("q_dot", (nq,)), ("v_state", (nv,)), ("tip", (3,)),  # at the state: q' (both manifolds), v, the tip (m)
        ("qs", (nq,)), ("zs", (nz,)), ("kq", (4, nq)), ("kz", (4, nz)),  # RK4: a stage's state, the rates
        ("qp", (nq_pin,)),                            # Pinocchio's configuration of the stage's q
        ("tau", (ntau,)), ("force", (3,)), ("r_com", (2,)),  # held: torque (N m), base force (N), its point (m)
        ("geo", (2,)), ("normal", (3,)), ("offset", (1,)),  # half axle l, wheel radius r (m); the plane n.p = c
        ("theta_max", (1,)),                          # the plant's guard on |theta| (rad)
        ("S", (nv, nxi)), ("Jh", (nv,)), ("J1", (nxi,)), ("L", (nxi, nz)),  # a stage's terms, eqs. (6)-(14)
        ("xid", (nxi,)), ("v", (nv,)),
        ("sdx", (nv,)), ("M", (nv, nv)), ("ad", (nv,)), ("hv", (nv,)), ("MS", (nv, nxi)),  # _dynamics' terms
        ("M1", (nxi, nxi)), ("h1", (nxi,)), ("d", (nv,)), ("f", (nxi,)), ("M1L", (nxi, nz)), ("ML", (nz, nz)),
        ("rhs", (nz,)), ("cz", (nz, nz)), ("c1", (nxi, nxi)), ("y", (nxi,)), ("tmp", (nxi,)),
    )  # fmt: skip


#: the workspace's field names, in the table's order; ``W[name]`` indexes the offsets array ``fo``
_ANY = Dims(arm=("a1",), dependent=0)
PLANT_NAMES = tuple(name for name, _ in plant_fields(_ANY, 6, 7))
W = {name: i for i, name in enumerate(PLANT_NAMES)}
(W_Q, W_ZD, W_QDOT, W_VSTATE, W_TIP, W_QS, W_ZS, W_KQ, W_KZ, W_QP, W_TAU, W_FORCE, W_RCOM, W_GEO, W_NORMAL,
 W_OFFSET, W_THMAX, W_S, W_JH, W_J1, W_L, W_XID, W_V, W_SDX, W_M, W_AD, W_HV, W_MS, W_M1, W_H1, W_D, W_F, W_M1L,
 W_ML, W_RHS, W_CZ, W_C1, W_Y, W_TMP) = (W[n] for n in PLANT_NAMES)  # fmt: skip
#: the kernels' integer table ``ti``: the workspace's offsets (indexed by ``W``), then ``Reduction.ix`` from here on
NW = len(PLANT_NAMES)


@numba.njit(cache=True)
def _configure(w, ti, k):
    """The workspace's Pinocchio configuration ``qp`` (its entries by address, from the field's offset on) of its
    field ``k`` (W_Q, the state, or W_QS, a stage's)."""
    _dep, vidx, _xz, qadr, qnq = index_maps(ti[NW:])
    nq = vidx.shape[0] + 2
    to_pinocchio(_vec(w, ti, k, nq), qadr, qnq, w[ti[W_QP] :])


@numba.njit(cache=True, inline="always")
def _manifold_rates(xid, v, vidx, theta, qd):
    """q' (5 + n,) on both manifolds from xi' = L zeta' and v = S xi' (eqs. (6), (14)): xi's coordinates
    (eta_1, theta, the arm), the other planar coordinate from the heading (x' = -tan(theta) y' when eta_1 is y,
    y' = tan(theta) x' when it is x), the wheel rates from v."""
    nxi = vidx.shape[0] - 1
    qd[vidx[0]] = xid[0]  # vidx[0]: Pinocchio's forward velocity entry, 0 (v_x) or 1 (v_y), also eta_1's index in q
    qd[2] = xid[1]
    for i in range(nxi - 2):
        qd[5 + i] = xid[2 + i]
    if vidx[0] == 1:
        qd[0] = -math.tan(theta) * xid[0]
    else:
        qd[1] = math.tan(theta) * xid[0]
    qd[3], qd[4] = v[vidx[1]], v[vidx[2]]


@numba.njit(cache=True, inline="always")
def _pose_into(w, ti, pix, height, qpos, qvel):
    """MuJoCo's ``qpos``, ``qvel`` of the state (q and q' of the workspace) as ``coordinates.coords_to_mj`` writes
    them: the platform level at ``height`` (m), its quaternion a turn by theta about z; ``pix`` = [root_qpos,
    root_qvel, then the hinges' qpos addresses, then their qvel addresses] (``MjLayout``'s)."""
    nh = (pix.shape[0] - 2) // 2
    q = _vec(w, ti, W_Q, 3 + nh)
    qd = _vec(w, ti, W_QDOT, 3 + nh)
    a, b = pix[0], pix[1]
    th = q[2]
    qpos[a] = q[0]
    qpos[a + 1] = q[1]
    qpos[a + 2] = height
    qpos[a + 3] = math.cos(th / 2)
    qpos[a + 4] = 0.0
    qpos[a + 5] = 0.0
    qpos[a + 6] = math.sin(th / 2)
    qvel[b] = qd[0]
    qvel[b + 1] = qd[1]
    qvel[b + 2] = 0.0
    qvel[b + 3] = 0.0
    qvel[b + 4] = 0.0
    qvel[b + 5] = qd[2]
    for i in range(nh):
        qpos[pix[2 + i]] = q[3 + i]
        qvel[pix[2 + nh + i]] = qd[3 + i]


@numba.njit(cache=True, inline="always")
def _kinematics_body(w, ti, k, kz, Jtip):
    """At the workspace's state, q the field ``k`` and zeta' the field ``kz`` (W_Q, W_ZD or W_QS, W_ZS): S(theta)
    of eq. (6), J_h = n^T J_tip (``Jtip`` (6, nv), Pinocchio's LOCAL_WORLD_ALIGNED frame Jacobian), J^1 = J_h S,
    L of eq. (14) (the identity on zeta's rows, ``L[dep, :] = -J^1_zeta / J^1_dep``), xi' = L zeta' and v = S xi'.
    Returns the lever J^1_dep = dh/dq_dep (m/rad), NaN (nothing computed) where |theta| is beyond the guard."""
    dep, vidx, xz, _qadr, _qnq = index_maps(ti[NW:])
    nxi = vidx.shape[0] - 1
    nz = xz.shape[0]
    nv = Jtip.shape[1]
    nq = nxi + 3
    q = _vec(w, ti, k, nq)
    zd = _vec(w, ti, kz, nz)
    geo = _vec(w, ti, W_GEO, 2)
    n = _vec(w, ti, W_NORMAL, 3)
    S = _mat(w, ti, W_S, nv, nxi)
    Jh = _vec(w, ti, W_JH, nv)
    J1 = _vec(w, ti, W_J1, nxi)
    L = _mat(w, ti, W_L, nxi, nz)
    xid = _vec(w, ti, W_XID, nxi)
    v = _vec(w, ti, W_V, nv)
    theta = q[2]
    if not abs(theta) <= w[ti[W_THMAX]]:  # also catches NaN
        return math.nan
    ll, r = geo[0], geo[1]
    sec = 1.0 / math.cos(theta)
    S[:] = 0.0
    S[vidx[0], 0] = sec
    S[2, 1] = 1.0
    S[vidx[1], 0] = sec / r
    S[vidx[1], 1] = ll / r
    S[vidx[2], 0] = sec / r
    S[vidx[2], 1] = -ll / r
    for i in range(nxi - 2):
        S[vidx[3 + i], 2 + i] = 1.0
    for j in range(nv):
        Jh[j] = n[0] * Jtip[0, j] + n[1] * Jtip[1, j] + n[2] * Jtip[2, j]
    for i in range(nxi):
        acc = 0.0
        for j in range(nv):
            acc += Jh[j] * S[j, i]
        J1[i] = acc
    L[:] = 0.0
    for i in range(nz):
        L[xz[i], i] = 1.0
        L[dep, i] = -J1[xz[i]] / J1[dep]
    for i in range(nxi):
        acc = 0.0
        for j in range(nz):
            acc += L[i, j] * zd[j]
        xid[i] = acc
    for i in range(nv):
        acc = 0.0
        for j in range(nxi):
            acc += S[i, j] * xid[j]
        v[i] = acc
    return J1[dep]


@numba.njit(cache=True)
def _kinematics(w, ti, k, kz, Jtip):
    """``_kinematics_body`` at a stage's state (fields ``k``, ``kz``); returns the lever (m/rad) or NaN."""
    return _kinematics_body(w, ti, k, kz, Jtip)


@numba.njit(cache=True)
def _state_kinematics(w, ti, Jtip, tip, pix, height, qpos, qvel):
    """``_kinematics_body`` at the state (W_Q, W_ZD), then the state's outputs: q' on both manifolds, v and the tip
    position ``tip`` (3,) into their fields, and MuJoCo's ``qpos``, ``qvel`` (``_pose_into``). Returns the lever
    (m/rad) or NaN (nothing but the kinematics written)."""
    lever = _kinematics_body(w, ti, W_Q, W_ZD, Jtip)
    if not abs(lever) >= 0.0:
        return lever
    _dep, vidx, _xz, _qadr, _qnq = index_maps(ti[NW:])
    nxi = vidx.shape[0] - 1
    nv = Jtip.shape[1]
    v = _vec(w, ti, W_V, nv)
    _manifold_rates(_vec(w, ti, W_XID, nxi), v, vidx, w[ti[W_Q] + 2], _vec(w, ti, W_QDOT, nxi + 3))
    vs = _vec(w, ti, W_VSTATE, nv)
    for i in range(nv):
        vs[i] = v[i]
    t = _vec(w, ti, W_TIP, 3)
    for i in range(3):
        t[i] = tip[i]
    _pose_into(w, ti, pix, height, qpos, qvel)
    return lever


@numba.njit(cache=True, inline="always")
def _cholesky(A, c):
    """The lower Cholesky factor ``c`` of the symmetric positive definite ``A`` (m, m)."""
    m = A.shape[0]
    c[:] = 0.0
    for j in range(m):
        dsum = A[j, j]
        for k in range(j):
            dsum -= c[j, k] * c[j, k]
        c[j, j] = math.sqrt(dsum)
        for i in range(j + 1, m):
            acc = A[i, j]
            for k in range(j):
                acc -= c[i, k] * c[j, k]
            c[i, j] = acc / c[j, j]


@numba.njit(cache=True, inline="always")
def _cholesky_solve(c, b, x, y):
    """x = A^-1 b from A's lower Cholesky factor ``c`` (``y``: scratch of b's size)."""
    m = c.shape[0]
    for i in range(m):
        acc = b[i]
        for k in range(i):
            acc -= c[i, k] * y[k]
        y[i] = acc / c[i, i]
    for i in range(m - 1, -1, -1):
        acc = y[i]
        for k in range(i + 1, m):
            acc -= c[k, i] * x[k]
        x[i] = acc / c[i, i]


@numba.njit(cache=True, inline="always")
def _rk4_finish_body(w, ti, dt):
    """RK4's step in place: q = q0 + dt/6 (k1 + 2 k2 + 2 k3 + k4) for the stages' rates ``kq`` (4, nq), ``kz``
    (4, nz), and its Pinocchio configuration; returns whether the new state is finite."""
    _dep, vidx, xz, qadr, qnq = index_maps(ti[NW:])
    nq = vidx.shape[0] + 2
    nz = xz.shape[0]
    q = _vec(w, ti, W_Q, nq)
    z = _vec(w, ti, W_ZD, nz)
    kq = _mat(w, ti, W_KQ, 4, nq)
    kz = _mat(w, ti, W_KZ, 4, nz)
    c = dt / 6.0
    ok = True
    for i in range(nq):
        q[i] = q[i] + c * (kq[0, i] + 2.0 * kq[1, i] + 2.0 * kq[2, i] + kq[3, i])
        ok = ok and math.isfinite(q[i])
    for i in range(nz):
        z[i] = z[i] + c * (kz[0, i] + 2.0 * kz[1, i] + 2.0 * kz[2, i] + kz[3, i])
        ok = ok and math.isfinite(z[i])
    to_pinocchio(q, qadr, qnq, w[ti[W_QP] :])
    return ok


@numba.njit(cache=True)
def _dynamics(w, ti, k, stage, h_next, M_upper, nle, acc_tip, has_force, want_lambda):
    """One RK4 stage's rates at the workspace's state ``k`` (W_Q or W_QS) whose ``_kinematics`` ran, from the true
    model's M (``M_upper``, Pinocchio's upper triangle), ``nle`` = C(q, v) v + G (nv,) and the tip's acceleration at
    zero joint acceleration ``acc_tip`` (its first 3: J_tip' v, m/s^2, world axes):

    a_d = W' zeta' = S' xi' + S L' zeta' (the drift acceleration), h^1 = C^1 zeta' + G^1 = S^T (M a_d + nle),
    M^1 = S^T M S, M_L = L^T M^1 L; with u = B^1 tau and d^1 = S^T d of the held force (d = 0 unless
    ``has_force``), zeta'' = M_L^-1 (L^T (u - d^1) - L^T h^1) (eq. (17), Cholesky) into ``kz[stage]``, q' on both
    manifolds into ``kq[stage]``; where ``h_next`` > 0, the next stage's state q0 + h_next kq, zeta'0 + h_next kz
    into the stage fields and its Pinocchio configuration, or at ``stage`` 3 RK4's step of ``h_next`` = dt into the
    state (``_rk4_finish_body``). Returns lambda_h of eq. (18), Z (h^1 + d^1 - u) with
    Z = (J^1 M^1^-1 J^1T)^-1 J^1 M^1^-1, where ``want_lambda`` (else 0); after RK4's step, 0 if the new state is
    finite, else NaN. Every sum runs in a fixed order."""
    dep, vidx, xz, qadr, qnq = index_maps(ti[NW:])
    nxi = vidx.shape[0] - 1
    nz = xz.shape[0]
    ntau = nxi
    nv = nle.shape[0]
    nq = nxi + 3
    q = _vec(w, ti, k, nq)
    geo = _vec(w, ti, W_GEO, 2)
    n = _vec(w, ti, W_NORMAL, 3)
    S = _mat(w, ti, W_S, nv, nxi)
    Jh = _vec(w, ti, W_JH, nv)
    J1 = _vec(w, ti, W_J1, nxi)
    L = _mat(w, ti, W_L, nxi, nz)
    xid = _vec(w, ti, W_XID, nxi)
    v = _vec(w, ti, W_V, nv)
    tau = _vec(w, ti, W_TAU, ntau)
    force = _vec(w, ti, W_FORCE, 3)
    r_com = _vec(w, ti, W_RCOM, 2)
    r = geo[1]
    theta = q[2]
    # S' xi': S' = dS/dtheta theta' has only its first column, [sec' at forward, sec'/r at both wheels]
    c = math.cos(theta)
    dsec = math.sin(theta) / (c * c) * xid[1]
    sdx = _vec(w, ti, W_SDX, nv)
    sdx[:] = 0.0
    sdx[vidx[0]] = dsec * xid[0]
    sdx[vidx[1]] = dsec / r * xid[0]
    sdx[vidx[2]] = dsec / r * xid[0]
    # J^1' xi' = n^T J_tip' v + J_h S' xi', and (L' zeta')_dep = -(J^1' xi') / J^1_dep
    j1dx = n[0] * acc_tip[0] + n[1] * acc_tip[1] + n[2] * acc_tip[2]
    for j in range(nv):
        j1dx += Jh[j] * sdx[j]
    ldz = -j1dx / J1[dep]
    # M (symmetric from the upper triangle); hv = M a_d + nle with a_d = S' xi' + S[:, dep] (L' zeta')_dep
    M = _mat(w, ti, W_M, nv, nv)
    for i in range(nv):
        for j in range(nv):
            M[i, j] = M_upper[i, j] if j >= i else M_upper[j, i]
    ad = _vec(w, ti, W_AD, nv)
    for i in range(nv):
        ad[i] = sdx[i] + S[i, dep] * ldz
    hv = _vec(w, ti, W_HV, nv)
    for i in range(nv):
        acc = nle[i]
        for j in range(nv):
            acc += M[i, j] * ad[j]
        hv[i] = acc
    # M^1 = S^T M S, h^1 = S^T hv
    MS = _mat(w, ti, W_MS, nv, nxi)
    for i in range(nv):
        for j in range(nxi):
            acc = 0.0
            for m in range(nv):
                acc += M[i, m] * S[m, j]
            MS[i, j] = acc
    M1 = _mat(w, ti, W_M1, nxi, nxi)
    h1 = _vec(w, ti, W_H1, nxi)
    for i in range(nxi):
        for j in range(nxi):
            acc = 0.0
            for m in range(nv):
                acc += S[m, i] * MS[m, j]
            M1[i, j] = acc
        acc = 0.0
        for m in range(nv):
            acc += S[m, i] * hv[m]
        h1[i] = acc
    # d in Pinocchio's velocity coordinates: minus the generalised force of a world force at the centre of mass
    d = _vec(w, ti, W_D, nv)
    d[:] = 0.0
    if has_force:
        cs, sn = math.cos(theta), math.sin(theta)
        rx = cs * r_com[0] - sn * r_com[1]
        ry = sn * r_com[0] + cs * r_com[1]
        d[0] = -(cs * force[0] + sn * force[1])
        d[1] = -(-sn * force[0] + cs * force[1])
        d[2] = -(rx * force[1] - ry * force[0])
    # f = u - d^1 - h^1 with u = B^1 tau, B^1 = S^T B (B selects the actuated velocities vidx[1:]), d^1 = S^T d
    f = _vec(w, ti, W_F, nxi)
    for i in range(nxi):
        u = 0.0
        for j in range(ntau):
            u += S[vidx[1 + j], i] * tau[j]
        d1 = 0.0
        for m in range(nv):
            d1 += d[m] * S[m, i]
        f[i] = u - d1 - h1[i]
    # M_L = L^T M^1 L, rhs = L^T f; zeta'' = M_L^-1 rhs (M_L symmetric positive definite, Property 2.1)
    M1L = _mat(w, ti, W_M1L, nxi, nz)
    for i in range(nxi):
        for j in range(nz):
            acc = 0.0
            for m in range(nxi):
                acc += M1[i, m] * L[m, j]
            M1L[i, j] = acc
    ML = _mat(w, ti, W_ML, nz, nz)
    rhs = _vec(w, ti, W_RHS, nz)
    for i in range(nz):
        for j in range(nz):
            acc = 0.0
            for m in range(nxi):
                acc += L[m, i] * M1L[m, j]
            ML[i, j] = acc
        acc = 0.0
        for m in range(nxi):
            acc += L[m, i] * f[m]
        rhs[i] = acc
    cz = _mat(w, ti, W_CZ, nz, nz)
    _cholesky(ML, cz)
    zdd = _mat(w, ti, W_KZ, 4, nz)[stage]
    tmp = _vec(w, ti, W_TMP, nxi)
    _cholesky_solve(cz, rhs, zdd, tmp[:nz])
    qd = _mat(w, ti, W_KQ, 4, nq)[stage]
    _manifold_rates(xid, v, vidx, theta, qd)
    lam = 0.0
    if want_lambda:  # Z^T = M^1^-1 J^1T / (J^1 M^1^-1 J^1T); lambda_h = -Z f
        c1 = _mat(w, ti, W_C1, nxi, nxi)
        _cholesky(M1, c1)
        y = _vec(w, ti, W_Y, nxi)
        _cholesky_solve(c1, J1, y, tmp)
        den = 0.0
        for i in range(nxi):
            den += J1[i] * y[i]
        for i in range(nxi):
            lam -= y[i] / den * f[i]
    if h_next > 0.0 and stage == 3:  # RK4's step
        return 0.0 if _rk4_finish_body(w, ti, h_next) else math.nan
    if h_next > 0.0:
        q0 = _vec(w, ti, W_Q, nq)
        z0 = _vec(w, ti, W_ZD, nz)
        qs = _vec(w, ti, W_QS, nq)
        zs = _vec(w, ti, W_ZS, nz)
        for i in range(nq):
            qs[i] = q0[i] + h_next * qd[i]
        for i in range(nz):
            zs[i] = z0[i] + h_next * zdd[i]
        to_pinocchio(qs, qadr, qnq, w[ti[W_QP] :])
    return lam


@numba.njit(cache=True)
def _newton_step(w, ti, Jtip, tip, vdep, qdep, min_lever):
    """One Newton step of the state's dependent coordinate (index ``qdep`` in q, Pinocchio velocity ``vdep``)
    onto h(q) = n . tip - c = 0 (``Reduction.solve_dependent``'s): dh = n . J_tip[:3, vdep] at the tip position
    ``tip`` (3,), q_dep -= h / dh, and the new Pinocchio configuration. Returns the step (rad), NaN where
    |dh| < ``min_lever`` (the constraint cannot be solved for it; nothing changed)."""
    _dep, vidx, _xz, qadr, qnq = index_maps(ti[NW:])
    nq = vidx.shape[0] + 2
    n = _vec(w, ti, W_NORMAL, 3)
    h = 0.0
    for i in range(3):  # as fixed_order.dot
        h += n[i] * tip[i]
    h -= w[ti[W_OFFSET]]
    dh = 0.0
    for i in range(3):
        dh += n[i] * Jtip[i, vdep]
    if abs(dh) < min_lever:
        return math.nan
    step = h / dh
    q = _vec(w, ti, W_Q, nq)
    q[qdep] -= step
    to_pinocchio(q, qadr, qnq, w[ti[W_QP] :])
    return step


@numba.njit(cache=True)
def _actuate_kernel(tau, lo, hi, applied, force_world, force):
    """``applied`` = ``tau`` clipped to [lo, hi] (as ``np.clip``: NaN passes); ``force`` = ``force_world`` where it
    has 3 entries. Returns (whether a torque was clipped, whether a force is held)."""
    clipped = False
    for i in range(tau.shape[0]):
        v = tau[i]
        if v < lo[i]:
            v = lo[i]
        if v > hi[i]:
            v = hi[i]
        applied[i] = v
        clipped = clipped or v != tau[i]
    has_force = force_world.shape[0] == 3
    if has_force:
        for i in range(3):
            force[i] = force_world[i]
    return clipped, has_force


@numba.njit(cache=True)
def _measure_kernel(q, qd, tip, lam, mo, mb):
    """The ideal world's measurement into ``mb`` (offsets ``mo``, ``measurement.offset_table``): q, q', the tip
    position as the contact point, lambda_h as the truth and the sensed force, in contact; the floor contacts'
    normal forces NaN (not modelled), tilt and slip 0."""
    for i in range(q.shape[0]):
        mb[mo[_MQ] + i] = q[i]
        mb[mo[_MQD] + i] = qd[i]
    for k in range(mo[_MWN], mo[_MCP]):
        mb[k] = math.nan
    for i in range(3):
        mb[mo[_MCP] + i] = tip[i]
    mb[mo[_MTILT]] = 0.0
    mb[mo[_MSLIP]] = 0.0
    mb[mo[_MLAM]] = lam
    mb[mo[_MLS]] = lam
    mb[mo[_MINC]] = 1.0


def mjcf_payload_step(true_model: NominalModel, mass_kg: float) -> NominalModel:
    """The 2-link robot's true model with its payload (on link 2) of ``mass_kg`` (kg): rebuilt from its MJCF
    with the same variation but the payload's mass (its inertia a solid sphere)."""
    v = true_model.variation
    variation = InertialVariation(
        scale=v.scale, body_scales=v.body_scales, payload=dataclasses.replace(v.payload, mass_kg=mass_kg)
    )
    return NominalModel.from_mjcf(true_model.source, variation=variation)


class IdealPlant:
    """The ideal-constraint plant (see the module docstring); implements ``plant_interface.PlantInterface``.

    scene: the MuJoCo plant of the same robot (it provides ``model``, ``data`` (the model a viewer draws),
    ``tau_min``/``tau_max``, ``timestep``, ``nq``, ``qpos``, ``platform_body``, ``set_payload_mass``, and ``layout``,
    ``rest_height`` to pose it); true_model: the true robot's Pinocchio model (``model``, ``data``, ``tip_frame``:
    the ``[plant]`` variation's); geometry, surface: the drive and the constraint's plane; dims, joints: the robot's
    sizes and its actuated joints (wheel_R, wheel_L, the arm's) as the nominal reduction has them;
    payload_step: ``(true_model, mass_kg) -> true_model`` with the payload's new mass, for payload steps
    (``mjcf_payload_step``; ``runner.true_payload_step`` gives a scenario's), or None where the robot carries no
    payload.
    """

    engine = "ideal"

    def __init__(
        self,
        scene: Any,
        true_model: Any,
        *,
        geometry: DriveGeometry,
        surface: PlaneSurface,
        dims: Dims,
        joints: tuple[str, ...],
        payload_step: Callable[[Any, float], Any] | None = None,
    ):
        self.scene = scene
        self.model, self.data = scene.model, scene.data  # what a viewer draws
        self.tau_min, self.tau_max = scene.tau_min, scene.tau_max
        self.dims, self.joints = dims, tuple(joints)
        self._geometry, self._surface = geometry, surface
        self._payload_step = payload_step
        # one workspace for the plant's life (the loop holds views of it: tau_applied), sized by the true model
        nv, nq_pin = true_model.model.nv, true_model.model.nq
        fields = plant_fields(dims, nv, nq_pin)
        off, size = offsets(fields)
        self._fo = np.array([off[name] for name in PLANT_NAMES], dtype=np.int64)
        self._w = w = np.zeros(size)
        self._view = view = {name: w[off[name] : off[name] + int(np.prod(shape))].reshape(shape)
                             for name, shape in fields}  # fmt: skip
        self._q, self._zd, self._qd, self._v, self._tip = (view[k] for k in ("q", "zd", "q_dot", "v_state", "tip"))
        self._tau_applied, self._force, self._vw, self._qp = view["tau"], view["force"], view["v"], view["qp"]
        # the platform body's centre of mass in its frame (MuJoCo applies xfrc_applied there), m
        view["r_com"][:] = scene.model.body_ipos[scene.platform_body][:2]
        view["geo"][:] = (geometry.half_axle_m, geometry.wheel_radius_m)
        view["normal"][:] = surface.normal
        view["offset"][0] = surface.offset
        view["theta_max"][0] = PLANT_GUARDS.theta_max_rad
        lay = scene.layout
        self._pix = np.array([lay.root_qpos, lay.root_qvel, *lay.hinge_qpos, *lay.hinge_qvel], dtype=np.int64)
        self._mj_qpos, self._mj_qvel = scene.data.qpos, scene.data.qvel  # views (Plant.rewind keeps the buffers)
        self._opt = scene.model.opt
        self._set_true_model(true_model)
        self._mo = measurement.offset_table(dims)
        self._t = 0.0
        self._lam = 0.0
        self._has_force = False
        self._push = np.zeros(3)
        self._has_push = False

    def _set_true_model(self, true_model: Any) -> None:
        """Integrate ``true_model`` (the same robot's, as sized: a payload step changes inertias only) from now on:
        its reduction (for its maps and the plant's guards) and its Pinocchio data."""
        if (true_model.model.nv, true_model.model.nq) != (self._vw.shape[0], self._qp.shape[0]):
            raise InvalidParameterError("true_model", true_model.model.name, "is not sized as the plant's robot")
        self.true_model = true_model
        # the controller's reduction trips its guards (|theta| 1.3 rad, ...) before the plant's looser ones
        self.reduction = red = Reduction(true_model, self._geometry, self._surface, guards=PLANT_GUARDS,
                                         dims=self.dims, joints=self.joints)  # fmt: skip
        self._ti = np.concatenate([self._fo, red.ix])  # the kernels' integer table
        self._qdep, self._vdep = red.dependent_index, int(red.velocity_indices()[3 + self.dims.dependent])
        self._bind()
        self._fresh = False  # the first stage of the next step evaluates the kinematics anew

    def _bind(self) -> None:
        """The true model's Pinocchio objects the stages use, and views into its data (they do not move while that
        data lives): the tip frame's placement (its translation), M and nle."""
        tm = self.true_model
        self._pm, self._pd, self._fid = tm.model, tm.data, tm.tip_frame
        self._oMf_tip = tm.data.oMf[self._fid]  # a reference into data.oMf, kept alive with its view
        self._tip_pin = self._oMf_tip.translation
        self._M, self._nle = tm.data.M, tm.data.nle

    def _refuse(self, k: int, lever: float) -> None:
        """Raise what the plant's guards refuse at the workspace's state ``k`` (W_Q or W_QS) whose ``_kinematics``
        returned ``lever``: |theta| too close to the tan(theta) singularity, or a lever |dh/dq_dep| too small."""
        theta = float(self._w[self._ti[k] + 2])
        if not abs(theta) <= PLANT_GUARDS.theta_max_rad:  # Reduction.evaluate's guards, the plant's values
            why = "too close to the tan(theta) singularity of H at +-pi/2 (note E10)"
            raise SingularConfigurationError("theta", theta, PLANT_GUARDS.theta_max_rad, why)
        name = self.dims.dependent_name
        raise SingularConfigurationError(f"dh/d{name} (m/rad)", lever, PLANT_GUARDS.min_lever_m,
                                         f"the constraint cannot be solved for {name}")  # fmt: skip

    def _stage(self, k: int, kz: int, stage: int, h_next: float, kinematics: bool) -> float:
        """RK4 stage ``stage`` at the workspace's state (q in field ``k``, zeta' in ``kz``; its ``qp`` set): with
        ``kinematics``, J_tip and the tip's placement (``computeFrameJacobian``), then ``_kinematics`` (else they
        are the state's, from ``_update_outputs``); then M, nle and the tip's acceleration at zero joint
        acceleration at (qp, v) (``computeAllTerms``, ``getFrameClassicalAcceleration``), and ``_dynamics``: the
        stage's rates and (``h_next`` > 0) the next stage's state. Returns lambda_h at stage 0 (else 0); raises
        where the plant's guards refuse the state."""
        pm, pd, fid, qp, w, ti = self._pm, self._pd, self._fid, self._qp, self._w, self._ti
        if kinematics:
            J = pin.computeFrameJacobian(pm, pd, qp, fid, _LWA)
            lever = _kinematics(w, ti, k, kz, J)
            if not abs(lever) >= _MIN_LEVER:
                self._refuse(k, lever)
        pin.computeAllTerms(pm, pd, qp, self._vw)
        acc = pin.getFrameClassicalAcceleration(pm, pd, fid, _LWA).np
        return _dynamics(w, ti, k, stage, h_next, self._M, self._nle, acc, self._has_force, stage == 0)

    # --- the loop's interface --------------------------------------------------------------------------------
    @property
    def timestep(self) -> float:
        return self.scene.timestep

    @property
    def time(self) -> float:
        return self._t

    @property
    def nq(self) -> int:
        return self.scene.nq

    @property
    def qpos(self) -> np.ndarray:
        return self.scene.qpos

    @property
    def tau_applied(self) -> np.ndarray:
        return self._tau_applied

    def reset(self, q: np.ndarray, qd: np.ndarray) -> None:
        """Start at nominal ``q`` (5 + n,) with zeta' the rates ``qd`` (5 + n,) of zeta's coordinates (the other rates
        follow from the constraints); the dependent coordinate is solved onto the surface; ``lambda_h(0) = 0``
        (note E7)."""
        q = np.asarray(q, dtype=float)
        self._q[:] = q
        self._q[self._qdep] = self.reduction.solve_dependent(q)
        self._zd[:] = np.asarray(qd, dtype=float)[self.dims.zeta_q]
        self._t = 0.0
        self._lam = 0.0
        self._tau_applied[:] = 0.0
        self._has_force = self._has_push = False
        self._update_outputs()

    def measure_flat(self, mb: np.ndarray) -> np.ndarray:
        """The state at the step's start into ``mb`` (``measurement.layout(dims)``): q, q' on both manifolds,
        lambda_h of the last step, the tip position as the contact point; floor forces NaN (not modelled)."""
        _measure_kernel(self._q, self._qd, self._tip, self._lam, self._mo, mb)
        return mb

    def actuate(self, tau: np.ndarray, force_world: np.ndarray) -> bool:
        """Hold ``tau`` (ntau,) N m, clipped to the actuators' ranges (as MuJoCo's ctrlrange), and the platform
        force ``force_world`` (3,) N or none (0,) over the next step; returns whether a torque was clipped."""
        clipped, self._has_force = _actuate_kernel(tau, self.tau_min, self.tau_max, self._tau_applied, force_world,
                                                   self._force)  # fmt: skip
        if self._has_push:  # a push (push_platform) on top: one world force at the centre of mass
            if self._has_force:
                self._force += self._push
            else:
                self._force[:] = self._push
                self._has_force = True
        return clipped

    def push_platform(self, force_world: np.ndarray | None) -> None:
        """A world-frame force (3,) (N) on the platform's centre of mass from the next step on, on top of the
        disturbance (``actuate``'s force), as MuJoCo's plant applies it (``plant.TorquePlant.push_platform``); None
        removes it. The plant faults ``impulse`` and ``step_force`` push through it."""
        if force_world is None:
            self._has_push = False
            return
        f = np.asarray(force_world, dtype=float)
        if f.shape != (3,) or not np.isfinite(f).all():
            raise InvalidParameterError("force_world", force_world, "must be 3 finite numbers (N)")
        self._push[:] = f
        self._has_push = True

    def advance(self) -> bool:
        """One RK4 step of (q, zeta'); lambda_h of eq. (18) at the step's start for the next measurement.
        False if the state became non-finite or left the reduction's domain. Each stage as ``_stage`` (written out
        here: this runs every step)."""
        dt = self._opt.timestep  # the scene's (Plant.timestep), read through its MjOption
        if self.true_model.data is not self._pd:  # the true model's data was replaced (a rewind)
            self._bind()
        pm, pd, fid, qp, v, w, ti = self._pm, self._pd, self._fid, self._qp, self._vw, self._w, self._ti
        M, nle, hf = self._M, self._nle, self._has_force
        frame_jacobian, all_terms, acceleration = (pin.computeFrameJacobian, pin.computeAllTerms,
                                                   pin.getFrameClassicalAcceleration)  # fmt: skip
        try:
            if not self._fresh:  # else the workspace holds the state's kinematics from _update_outputs
                _configure(w, ti, W_Q)
                if not abs(_kinematics(w, ti, W_Q, W_ZD, frame_jacobian(pm, pd, qp, fid, _LWA))) >= _MIN_LEVER:
                    return False
            all_terms(pm, pd, qp, v)
            lam = _dynamics(w, ti, W_Q, 0, 0.5 * dt, M, nle, acceleration(pm, pd, fid, _LWA).np, hf, True)
            for stage, h in ((1, 0.5 * dt), (2, dt), (3, dt)):  # stage 3's h: RK4's step itself
                if not abs(_kinematics(w, ti, W_QS, W_ZS, frame_jacobian(pm, pd, qp, fid, _LWA))) >= _MIN_LEVER:
                    return False
                all_terms(pm, pd, qp, v)
                finite = _dynamics(w, ti, W_QS, stage, h, M, nle, acceleration(pm, pd, fid, _LWA).np, hf, False)
        except ArithmeticError:
            return False
        self._fresh = False
        self._lam = lam
        self._t += dt
        if finite != 0.0:  # NaN: the new state is not finite
            return False
        try:
            J = self._project()  # back onto h(q) = 0 (RK4 leaves O(dt^5))
            self._update_outputs(configured=True, J=J)
        except ArithmeticError:
            return False
        return True

    def _project(self) -> np.ndarray | None:
        """The state's dependent coordinate back onto h(q) = 0: ``Reduction.solve_dependent``'s Newton iteration
        (its tolerance, iterations and errors) from the workspace's configuration, in place. Returns J_tip at the
        result where the last step was exactly 0 (the configuration did not move since it was computed), else
        None."""
        pm, pd, fid, qp = self._pm, self._pd, self._fid, self._qp
        w, ti, tip = self._w, self._ti, self._tip_pin
        for _ in range(NEWTON_ITER):
            J = pin.computeFrameJacobian(pm, pd, qp, fid, _LWA)
            step = _newton_step(w, ti, J, tip, self._vdep, self._qdep, _MIN_LEVER)
            if step != step:
                name = self.dims.dependent_name
                raise SingularConfigurationError(f"dh/d{name} (m/rad)", float("nan"), _MIN_LEVER,
                                                 f"the constraint cannot be solved for {name}")  # fmt: skip
            if abs(step) < NEWTON_TOL:
                return J if step == 0.0 else None
        raise ConstraintViolationError(f"h(q) after Newton's iterations for {self.dims.dependent_name} (m)",
                                       self.reduction.constraint(self._q)[0], NEWTON_TOL)  # fmt: skip

    def rates(self, q: np.ndarray, zeta_dot: np.ndarray, tau: np.ndarray, force_world: np.ndarray | None = None,
              ) -> tuple[np.ndarray, np.ndarray, float]:  # fmt: skip
        """The right-hand side the plant integrates, at nominal ``q`` (5 + n,) (on the surface) and ``zeta_dot``
        (1 + n,) with the torque ``tau`` (ntau,) N m as given (not clipped) and the base force ``force_world`` (3,) N
        (world, at the platform's centre of mass) or none: new arrays (q' (5 + n,) on both manifolds, zeta''
        (1 + n,)) and lambda_h of eq. (18) (N). The plant's state is left as it was."""
        dims = self.dims
        for name, x, n in (("q", q, dims.nq), ("zeta_dot", zeta_dot, dims.nz), ("tau", tau, dims.ntau),
                           ("force_world", np.zeros(3) if force_world is None else force_world, 3)):  # fmt: skip
            if np.shape(x) != (n,):
                raise InvalidParameterError(name, x, f"must be {n} numbers")
        if self.true_model.data is not self._pd:
            self._bind()
        view, has_force, held = self._view, self._has_force, (self._tau_applied.copy(), self._force.copy())
        view["qs"][:] = q
        view["zs"][:] = zeta_dot
        self._fresh = False  # the kinematics below are not the state's
        try:
            view["tau"][:] = tau
            self._has_force = force_world is not None
            view["force"][:] = 0.0 if force_world is None else force_world
            _configure(self._w, self._ti, W_QS)
            lam = self._stage(W_QS, W_ZS, 0, 0.0, True)
        finally:
            self._has_force = has_force
            view["tau"][:], view["force"][:] = held
        return view["kq"][0].copy(), view["kz"][0].copy(), lam

    def set_payload_mass(self, mass_kg: float) -> None:
        """A payload step: the true model's payload (and the scene's) becomes ``mass_kg`` (kg) (a solid sphere)."""
        if not (math.isfinite(mass_kg) and mass_kg >= 0):
            raise InvalidParameterError("payload mass_kg", mass_kg, "must be a finite number >= 0")
        if self._payload_step is None:
            raise InvalidParameterError("payload mass_kg", mass_kg, "this ideal plant was built without a payload")
        self.scene.set_payload_mass(mass_kg)
        self._set_true_model(self._payload_step(self.true_model, mass_kg))

    def _update_outputs(self, *, configured: bool = False, J: np.ndarray | None = None) -> None:
        """The state's kinematics (q' on both manifolds and Pinocchio's v for the measurement and the energy, the
        tip position, and the next step's first RK4 stage), and the scene posed there: qpos, qvel as
        ``coordinates.coords_to_mj`` writes them, the platform level at its rest height, then ``mj_kinematics``;
        ``configured``: the workspace's Pinocchio configuration is already the state's; ``J``: J_tip there, computed
        last (else computed here)."""
        if self.true_model.data is not self._pd:
            self._bind()
            J = None
        if not configured:
            _configure(self._w, self._ti, W_Q)
            J = None
        if J is None:
            J = pin.computeFrameJacobian(self._pm, self._pd, self._qp, self._fid, _LWA)
        sc = self.scene
        lever = _state_kinematics(self._w, self._ti, J, self._tip_pin, self._pix, sc.rest_height, self._mj_qpos,
                                  self._mj_qvel)  # fmt: skip
        if not abs(lever) >= _MIN_LEVER:
            self._refuse(W_Q, lever)
        self._fresh = True  # the next step's first RK4 stage is at this state
        # the scene's bodies and geoms placed (Plant.pose would run a full mj_forward, collisions and dynamics
        # included, which nothing reads in the ideal world)
        mujoco.mj_kinematics(sc.model, sc.data)

    # --- checks ---------------------------------------------------------------------------------------------
    def energy(self) -> float:
        """Kinetic plus gravitational energy of the true model at the current state (J)."""
        tm = self.true_model
        qp = self.reduction.pinocchio_configuration(self._q)
        return float(pin.computeKineticEnergy(tm.model, tm.data, qp, self._v) + pin.computePotentialEnergy(
            tm.model, tm.data, qp))  # fmt: skip

    def kinetic_energy(self) -> float:
        """Kinetic energy of the true model at the current state (J)."""
        tm = self.true_model
        return float(pin.computeKineticEnergy(tm.model, tm.data, self.reduction.pinocchio_configuration(self._q),
                                              self._v))  # fmt: skip

    def velocity(self) -> np.ndarray:
        """Pinocchio's velocity v (nv,) of the true model at the current state, on both manifolds (a copy)."""
        return self._v.copy()

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """Copies of (q (5 + n,), zeta' (1 + n,))."""
        return self._q.copy(), self._zd.copy()


__all__ = ["ENGINES", "PLANT_GUARDS", "IdealPlant", "mjcf_payload_step"]
