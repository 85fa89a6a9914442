"""The seed's Section II for an arm of n joints: reduced dynamics of the nominal model under both constraints.

Coordinates (seed eqs. (6), (14); notes E8, E10; sizes from ``dims.Dims``, n arm joints):

    xi   = [eta_1, theta, q_a1 .. q_an]      (2 + n,)   v = S(theta) xi'       (eq. (6))
    zeta = xi without q_a^2                  (1 + n,)   xi' = L(q) zeta'       (eq. (14))

``eta_1`` is y for a platform facing +y at theta = 0 (the seed's, x' = -tan(theta) y'), x for one facing +x
(y' = tan(theta) x'). The dependent coordinate q_a^2 (k = 1) is one arm joint (``Dims.dependent``; the seed's
theta_2): the holonomic constraint ``h(q) = 0`` (eq. (8)) with ``J^1 = J_h S`` (1, 2 + n) (eqs. (9)-(13))
gives L with the identity on zeta's rows and ``L[dep, :] = -J^1_zeta / J^1_dep``, so ``J^1 L = 0`` (eq. (15)).

With the unconstrained nominal dynamics ``M v' + C(q, v) v + G = B tau`` (Pinocchio's, v of size nv) and
``W = S L`` (nv, nz), ``v' = W zeta'' + W' zeta'``, pre-multiplying by ``S^T`` gives eq. (16):

    M^1 L zeta'' + C^1 zeta' + G^1 + d^1 = u + J^1T lambda_h,
    M^1 = S^T M S (nxi, nxi),   C^1 = S^T (M W' + C W) (nxi, nz),   G^1 = S^T G (nxi,),
    u = B^1 tau,  B^1 = S^T B (nxi, ntau),  d^1 = S^T d,

and with ``L^T`` eq. (17): ``M_L zeta'' + C_L zeta' + G_L + d_L = L^T u`` with
``M_L = L^T M^1 L``, ``C_L = L^T C^1``, ``G_L = L^T G^1``. Because Pinocchio's
``C`` makes ``M' - 2C`` skew, ``M_L' - 2 C_L = (W'^T M W - W^T M W') +
W^T (M' - 2C) W`` is skew too (Property 2.3). The multiplier (eq. (18)) is
``lambda_h = Z (C^1 zeta' + G^1 + d^1 - u)`` with
``Z = (J^1 M^1^-1 J^1T)^-1 J^1 M^1^-1`` (1, nxi).

The dense algebra runs in two numba kernels on one flat workspace (no per-step allocation of outputs); its
layout comes from one field table (``reduced_fields``), sized by the robot; kernels find a field through
the offsets array ``Reduced.o`` indexed by ``R[name]``. The tests hold a plain NumPy reference the kernels
must match. The second kernel has a sparse form for robots of many joints (``_phase2_sparse``: the
products by S's and L's exact zeros left out, the same bits as the dense ``_phase2_dense``;
tests/test_reduction_sparse.py). The seed's 2-link robot is ``dims.TWO_LINK`` (nv = 7, nxi = 4, nz = 3).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np
import pinocchio as pin

from mobman_mj.constraints import DriveGeometry, PlaneSurface
from mobman_mj.dims import Dims, mjcf_dims
from mobman_mj.errors import ConstraintViolationError, InvalidParameterError, ModelFileError, SingularConfigurationError
from mobman_mj.fixed_order import dot, spd_inverse
from mobman_mj.layout import offsets

# --- one flat workspace; Reduced's arrays are views into it ------------------------------------


def reduced_fields(dims: Dims, nv: int) -> tuple[tuple[str, tuple[int, ...]], ...]:
    """The workspace's field table for a robot of ``dims`` whose nominal model has ``nv`` velocities."""
    nxi, nz, ntau = dims.nxi, dims.nz, dims.ntau
    return (
        ("S", (nv, nxi)), ("Sd", (nv, nxi)), ("Jh", (nv,)), ("dJh", (nv,)), ("J1", (nxi,)), ("J1d", (nxi,)),
        ("L", (nxi, nz)), ("Ld", (nxi, nz)), ("Lpt", (nxi, nz)), ("W", (nv, nz)), ("Wd", (nv, nz)),
        ("v", (nv,)), ("xid", (nxi,)), ("M", (nv, nv)), ("M1", (nxi, nxi)), ("M1inv", (nxi, nxi)),
        ("C1", (nxi, nz)), ("G1", (nxi,)), ("h1", (nxi,)), ("ML", (nz, nz)), ("CL", (nz, nz)), ("GL", (nz,)),
        ("B1", (nxi, ntau)), ("B1inv", (ntau, nxi)), ("Z", (nxi,)), ("zetad", (nz,)), ("wheel_rates", (2,)),
    )  # fmt: skip


#: a robot of one arm joint: the field names and the fixed-size offsets below are the same for every robot
_ANY = Dims(arm=("a1",), dependent=0)
#: the workspace's field names, in the table's order; ``R[name]`` indexes ``Reduced.o``
REDUCED_NAMES = tuple(name for name, _ in reduced_fields(_ANY, 6))
R = {name: i for i, name in enumerate(REDUCED_NAMES)}
(R_S, R_Sd, R_Jh, R_dJh, R_J1, R_J1d, R_L, R_Ld, R_Lpt, R_W, R_Wd, R_v, R_xid, R_M, R_M1, R_M1inv, R_C1, R_G1,
 R_h1, R_ML, R_CL, R_GL, R_B1, R_B1inv, R_Z, R_zetad, R_wheel_rates) = (R[n] for n in REDUCED_NAMES)  # fmt: skip


def index_fields(dims: Dims) -> tuple[tuple[str, int], ...]:
    """The kernels' integer table ``Reduction.ix``: the workspace's offsets (``o``, indexed by ``R``), then the
    robot's maps: n_arm, the dependent coordinate's index in xi (``dep``), Pinocchio's velocity index of
    [forward (v_bx or v_by), wheel_R, wheel_L, arm ...] (``vidx``), xi's index of each zeta coordinate (``xz``),
    and each joint's (wheels, arm) Pinocchio configuration address and size (``qadr``, ``qnq``: 2 for an
    unbounded joint stored as cos, sin)."""
    n = dims.n_arm
    return (("o", len(REDUCED_NAMES)), ("n_arm", 1), ("dep", 1), ("vidx", 3 + n), ("xz", 1 + n), ("qadr", 2 + n),
            ("qnq", 2 + n))  # fmt: skip


#: where the fixed-size part of ``index_fields`` ends; the maps after it are sized by n_arm (see ``index_maps``)
_IX = offsets(index_fields(_ANY))[0]
IX_NARM, IX_DEP, IX_VIDX = _IX["n_arm"], _IX["dep"], _IX["vidx"]


@numba.njit(cache=True, inline="always")
def index_maps(ix):
    """The robot's maps from the integer table ``ix`` (``index_fields``, in its order): dep, vidx, xz, qadr, qnq."""
    n = ix[IX_NARM]
    a = IX_VIDX
    vidx = ix[a : a + 3 + n]
    a += 3 + n
    xz = ix[a : a + 1 + n]
    a += 1 + n
    qadr = ix[a : a + 2 + n]
    a += 2 + n
    return ix[IX_DEP], vidx, xz, qadr, ix[a : a + 2 + n]


@numba.njit(cache=True, inline="always")
def field_vec(w, o, k, n):
    """Field ``k`` (an ``R`` index) of workspace ``w`` with offsets ``o`` as a vector of ``n``."""
    return w[o[k] : o[k] + n]


@numba.njit(cache=True, inline="always")
def field_mat(w, o, k, rows, cols):
    """Field ``k`` of workspace ``w`` with offsets ``o`` as a (rows, cols) matrix."""
    return w[o[k] : o[k] + rows * cols].reshape(rows, cols)


# --- kernels -----------------------------------------------------------------------------
# vidx: Pinocchio velocity indices [forward (v_bx or v_by), wheel_R, wheel_L, arm_1 .. arm_n] (3 + n,)
# xz: xi's index of each zeta coordinate (nz,); dep: the dependent coordinate's index in xi


@numba.njit(cache=True)
def _selection(theta, l, r, vidx, S):
    """S(theta) (nv, nxi) of eq. (6) in Pinocchio's velocity coordinates."""
    sec = 1.0 / math.cos(theta)
    S[:] = 0.0
    S[vidx[0], 0] = sec
    S[2, 1] = 1.0
    S[vidx[1], 0] = sec / r
    S[vidx[1], 1] = l / r
    S[vidx[2], 0] = sec / r
    S[vidx[2], 1] = -l / r
    for i in range(vidx.shape[0] - 3):
        S[vidx[3 + i], 2 + i] = 1.0


@numba.njit(cache=True)
def to_pinocchio(q, qadr, qnq, qp):
    """Pinocchio's configuration ``qp`` from nominal ``q`` (5 + n,): the planar root's angle as (cos, sin), then
    each joint (wheels, arm) at its address ``qadr``, as (cos, sin) where ``qnq`` is 2 (an unbounded joint)."""
    qp[0] = q[0]
    qp[1] = q[1]
    qp[2] = math.cos(q[2])
    qp[3] = math.sin(q[2])
    for i in range(qadr.shape[0]):
        a = qadr[i]
        if qnq[i] == 1:
            qp[a] = q[3 + i]
        else:
            qp[a] = math.cos(q[3 + i])
            qp[a + 1] = math.sin(q[3 + i])


@numba.njit(cache=True, inline="always")
def prepare(q, zetad, ix, qp, w):
    """The first step of ``Reduction.evaluate``: Pinocchio's configuration ``qp`` from ``q`` (``to_pinocchio``),
    and zeta' (nz,) into the workspace ``w``; ``ix`` the reduction's integer table. For a caller's kernel that
    runs it inside its own call (the loop's ``loop.reference_input_prepare``), then ``Reduction.evaluate_prepared``;
    the arrays are ``Reduction.prepare_buffers()``."""
    _dep, _vidx, _xz, qadr, qnq = index_maps(ix)
    to_pinocchio(q, qadr, qnq, qp)
    zw = w[ix[R_zetad] : ix[R_zetad] + zetad.shape[0]]
    for i in range(zetad.shape[0]):
        zw[i] = zetad[i]


@numba.njit(cache=True)
def _prepare(q, zetad, ix, qp, w):
    """``prepare`` in a call of its own (``Reduction.evaluate``)."""
    prepare(q, zetad, ix, qp, w)


@numba.njit(cache=True)
def _phase1(theta, l, r, n, c, tip, Jtip, w, ix):
    """S, J_h = n^T J_tip, J^1 = J_h S, L (eq. (14)), v = S L zeta' on both manifolds and the wheels' rates in it.

    Returns (h, J^1_dep): the constraint h = n . tip - c (m) at the tip position ``tip`` (3,), as NumPy's
    ``n . tip - c`` (``fixed_order.dot``), and the lever dh/dq_dep (m/rad)."""
    o = ix
    dep, vidx, xz, _qadr, _qnq = index_maps(ix)
    nv = Jtip.shape[1]
    nxi = vidx.shape[0] - 1
    nz = xz.shape[0]
    S = field_mat(w, o, R_S, nv, nxi)
    Jh = field_vec(w, o, R_Jh, nv)
    J1 = field_vec(w, o, R_J1, nxi)
    L = field_mat(w, o, R_L, nxi, nz)
    xid = field_vec(w, o, R_xid, nxi)
    v = field_vec(w, o, R_v, nv)
    zetad = field_vec(w, o, R_zetad, nz)
    _selection(theta, l, r, vidx, S)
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
            acc += L[i, j] * zetad[j]
        xid[i] = acc
    for i in range(nv):
        acc = 0.0
        for j in range(nxi):
            acc += S[i, j] * xid[j]
        v[i] = acc
    wr = field_vec(w, o, R_wheel_rates, 2)
    wr[0] = v[vidx[1]]
    wr[1] = v[vidx[2]]
    return dot(n, tip) - c, J1[dep]


@numba.njit(cache=True)
def _phase2_dense(theta, l, r, n, M_upper, C, G, dJtip, w, ix):
    """Everything of eqs. (16)-(18) given Pinocchio's M (upper triangle), C, G and J_tip', every product formed:
    the plain reference ``_phase2_sparse`` must match bit for bit, and its fallback."""
    o = ix
    dep, vidx, xz, _qadr, _qnq = index_maps(ix)
    nv = M_upper.shape[0]
    nxi = vidx.shape[0] - 1
    nz = xz.shape[0]
    ntau = nxi
    S = field_mat(w, o, R_S, nv, nxi)
    Sd = field_mat(w, o, R_Sd, nv, nxi)
    Jh = field_vec(w, o, R_Jh, nv)
    dJh = field_vec(w, o, R_dJh, nv)
    J1 = field_vec(w, o, R_J1, nxi)
    J1d = field_vec(w, o, R_J1d, nxi)
    L = field_mat(w, o, R_L, nxi, nz)
    Ld = field_mat(w, o, R_Ld, nxi, nz)
    Lpt = field_mat(w, o, R_Lpt, nxi, nz)
    W = field_mat(w, o, R_W, nv, nz)
    Wd = field_mat(w, o, R_Wd, nv, nz)
    xid = field_vec(w, o, R_xid, nxi)
    M = field_mat(w, o, R_M, nv, nv)
    M1 = field_mat(w, o, R_M1, nxi, nxi)
    M1inv = field_mat(w, o, R_M1inv, nxi, nxi)
    C1 = field_mat(w, o, R_C1, nxi, nz)
    G1 = field_vec(w, o, R_G1, nxi)
    h1 = field_vec(w, o, R_h1, nxi)
    ML = field_mat(w, o, R_ML, nz, nz)
    CL = field_mat(w, o, R_CL, nz, nz)
    GL = field_vec(w, o, R_GL, nz)
    B1 = field_mat(w, o, R_B1, nxi, ntau)
    B1inv = field_mat(w, o, R_B1inv, ntau, nxi)
    Z = field_vec(w, o, R_Z, nxi)
    zetad = field_vec(w, o, R_zetad, nz)
    thetad = xid[1]
    # symmetric M from Pinocchio's upper triangle
    for i in range(nv):
        for j in range(nv):
            M[i, j] = M_upper[i, j] if j >= i else M_upper[j, i]
    # S' = dS/dtheta theta'
    c = math.cos(theta)
    dsec = math.sin(theta) / (c * c) * thetad
    Sd[:] = 0.0
    Sd[vidx[0], 0] = dsec
    Sd[vidx[1], 0] = dsec / r
    Sd[vidx[2], 0] = dsec / r
    # J^1' = J_h' S + J_h S'
    for j in range(nv):
        dJh[j] = n[0] * dJtip[0, j] + n[1] * dJtip[1, j] + n[2] * dJtip[2, j]
    for i in range(nxi):
        acc = 0.0
        for j in range(nv):
            acc += dJh[j] * S[j, i] + Jh[j] * Sd[j, i]
        J1d[i] = acc
    # L' = 0 but for the dependent row l' with l = -J^1_zeta / J^1_dep
    Ld[:] = 0.0
    a4, da4 = J1[dep], J1d[dep]
    for i in range(nz):
        Ld[dep, i] = -(J1d[xz[i]] * a4 - J1[xz[i]] * da4) / (a4 * a4)
    # W = S L, W' = S' L + S L'
    for i in range(nv):
        for j in range(nz):
            acc_w = 0.0
            acc_wd = 0.0
            for k in range(nxi):
                acc_w += S[i, k] * L[k, j]
                acc_wd += Sd[i, k] * L[k, j] + S[i, k] * Ld[k, j]
            W[i, j] = acc_w
            Wd[i, j] = acc_wd
    # M^1 = S^T M S, G^1 = S^T G
    MS = np.empty((nv, nxi))
    for i in range(nv):
        for j in range(nxi):
            acc = 0.0
            for k in range(nv):
                acc += M[i, k] * S[k, j]
            MS[i, j] = acc
    for i in range(nxi):
        for j in range(nxi):
            acc = 0.0
            for k in range(nv):
                acc += S[k, i] * MS[k, j]
            M1[i, j] = acc
        acc = 0.0
        for k in range(nv):
            acc += S[k, i] * G[k]
        G1[i] = acc
    # C^1 = S^T (M W' + C W)
    T = np.empty((nv, nz))
    for i in range(nv):
        for j in range(nz):
            acc = 0.0
            for k in range(nv):
                acc += M[i, k] * Wd[k, j] + C[i, k] * W[k, j]
            T[i, j] = acc
    for i in range(nxi):
        for j in range(nz):
            acc = 0.0
            for k in range(nv):
                acc += S[k, i] * T[k, j]
            C1[i, j] = acc
    # M_L, C_L, G_L (eq. (17))
    for i in range(nz):
        for j in range(nz):
            am = 0.0
            ac = 0.0
            for k in range(nxi):
                mlj = 0.0
                for m in range(nxi):
                    mlj += M1[k, m] * L[m, j]
                am += L[k, i] * mlj
                ac += L[k, i] * C1[k, j]
            ML[i, j] = am
            CL[i, j] = ac
        acc = 0.0
        for k in range(nxi):
            acc += L[k, i] * G1[k]
        GL[i] = acc
    # h^1 = C^1 zeta' + G^1
    for i in range(nxi):
        acc = G1[i]
        for j in range(nz):
            acc += C1[i, j] * zetad[j]
        h1[i] = acc
    # B^1 = S^T B, B selects the actuated velocities (wheel_R, wheel_L, arm): the wheels' block
    # [[sec/r, sec/r], [l/r, -l/r]] and the identity on the arm, inverted in closed form
    for i in range(nxi):
        for j in range(ntau):
            B1[i, j] = S[vidx[1 + j], i]
    B1inv[:] = 0.0
    B1inv[0, 0] = 0.5 / B1[0, 0]
    B1inv[1, 0] = 0.5 / B1[0, 0]
    B1inv[0, 1] = 0.5 / B1[1, 0]
    B1inv[1, 1] = -0.5 / B1[1, 0]
    for i in range(2, ntau):
        B1inv[i, i] = 1.0
    # Z = (J^1 M^1^-1 J^1T)^-1 J^1 M^1^-1  (eq. (18)); M^1 is symmetric positive definite
    if not spd_inverse(M1, M1inv):
        M1inv[:] = np.nan
    den = 0.0
    for i in range(nxi):
        acc = 0.0
        for j in range(nxi):
            acc += J1[j] * M1inv[j, i]
        Z[i] = acc
        den += acc * J1[i]
    for i in range(nxi):
        Z[i] /= den
    # L^{+T} = L (L^T L)^-1 (nxi, nz), with L^T L = I + l l^T, l = L's dependent row (Sherman-Morrison)
    ll = 0.0
    for i in range(nz):
        ll += L[dep, i] * L[dep, i]
    LtLinv = np.empty((nz, nz))
    for i in range(nz):
        for j in range(nz):
            LtLinv[i, j] = (1.0 if i == j else 0.0) - L[dep, i] * L[dep, j] / (1.0 + ll)
    for i in range(nxi):
        for j in range(nz):
            acc = 0.0
            for k in range(nz):
                acc += L[i, k] * LtLinv[k, j]
            Lpt[i, j] = acc


_MAX_FLOAT = float(np.finfo(np.float64).max)


@numba.njit(cache=True, inline="always")
def _finite_vec(a):
    """Whether every entry of the vector ``a`` is finite (no early exit, so that the loop vectorizes)."""
    ok = True
    for i in range(a.shape[0]):
        ok &= abs(a[i]) <= _MAX_FLOAT  # False for NaN and +-inf
    return ok


@numba.njit(cache=True, inline="always")
def _finite_mat(a):
    """Whether every entry of the matrix ``a`` (any layout) is finite."""
    ok = True
    for i in range(a.shape[0]):
        for j in range(a.shape[1]):
            ok &= abs(a[i, j]) <= _MAX_FLOAT
    return ok


@numba.njit(cache=True, inline="always")
def _columns_support(A, B, idx, cnt):
    """For each column j of A and B (rows, cols): the rows k where A[k, j] or B[k, j] is not 0.0, ascending, into
    idx[j, :cnt[j]] (A's alone: B = A)."""
    for j in range(A.shape[1]):
        c = 0
        for k in range(A.shape[0]):
            if A[k, j] != 0.0 or B[k, j] != 0.0:
                idx[j, c] = k
                c += 1
        cnt[j] = c


@numba.njit(cache=True)
def _phase2_sparse(theta, l, r, n, M_upper, C, G, dJtip, w, ix):
    """``_phase2_dense``'s outputs, the same bits, with the terms that S's and L's exact zeros make zero left out.

    Each sum adds the dense kernel's terms in the same index order, from 0.0, and leaves out only terms of which
    every product has an exact 0.0 factor (an entry of S or S' of eq. (6), of L or L' of eq. (14), or a row of
    W and W' that S leaves zero). Such a term is +-0.0 where the other factors are finite, and adding +-0.0 to a
    sum that started at +0.0 never changes it (in round to nearest x + y is -0.0 only if x and y both are, so
    such a sum is never -0.0 and x + (+-0.0) = x). S has 3 + 3 + n non-zeros of nv (2 + n) and L 2 nz of nxi nz:
    on TIAGo (nv 15) most of the dense products are by zeros. M_L = L^T (M^1 L) forms M^1 L once, where the
    dense kernel forms it again for each row of M_L (the same sums).

    Returns False, its outputs then unusable, where a factor it may have left out is not finite (a non-finite
    entry times 0.0 is NaN): M, C, G, the workspace or a scratch product holds a NaN or an infinity."""
    o = ix
    dep, vidx, xz, _qadr, _qnq = index_maps(ix)
    nv = M_upper.shape[0]
    nxi = vidx.shape[0] - 1
    nz = xz.shape[0]
    ntau = nxi
    S = field_mat(w, o, R_S, nv, nxi)
    Sd = field_mat(w, o, R_Sd, nv, nxi)
    Jh = field_vec(w, o, R_Jh, nv)
    dJh = field_vec(w, o, R_dJh, nv)
    J1 = field_vec(w, o, R_J1, nxi)
    J1d = field_vec(w, o, R_J1d, nxi)
    L = field_mat(w, o, R_L, nxi, nz)
    Ld = field_mat(w, o, R_Ld, nxi, nz)
    Lpt = field_mat(w, o, R_Lpt, nxi, nz)
    W = field_mat(w, o, R_W, nv, nz)
    Wd = field_mat(w, o, R_Wd, nv, nz)
    xid = field_vec(w, o, R_xid, nxi)
    M = field_mat(w, o, R_M, nv, nv)
    M1 = field_mat(w, o, R_M1, nxi, nxi)
    M1inv = field_mat(w, o, R_M1inv, nxi, nxi)
    C1 = field_mat(w, o, R_C1, nxi, nz)
    G1 = field_vec(w, o, R_G1, nxi)
    h1 = field_vec(w, o, R_h1, nxi)
    ML = field_mat(w, o, R_ML, nz, nz)
    CL = field_mat(w, o, R_CL, nz, nz)
    GL = field_vec(w, o, R_GL, nz)
    B1 = field_mat(w, o, R_B1, nxi, ntau)
    B1inv = field_mat(w, o, R_B1inv, ntau, nxi)
    Z = field_vec(w, o, R_Z, nxi)
    zetad = field_vec(w, o, R_zetad, nz)
    thetad = xid[1]
    for i in range(nv):
        for j in range(nv):
            M[i, j] = M_upper[i, j] if j >= i else M_upper[j, i]
    c = math.cos(theta)
    dsec = math.sin(theta) / (c * c) * thetad
    Sd[:] = 0.0
    Sd[vidx[0], 0] = dsec
    Sd[vidx[1], 0] = dsec / r
    Sd[vidx[2], 0] = dsec / r
    for j in range(nv):
        dJh[j] = n[0] * dJtip[0, j] + n[1] * dJtip[1, j] + n[2] * dJtip[2, j]
    # where S, S' and L are not zero: sc_k[j, :sc_n[j]] the rows of column j of S or S', sr_k[i, :sr_n[i]] the
    # columns of row i of S or S', lc_k / lr_k those of L or L'
    sc_k, sc_n = np.empty((nxi, nv), dtype=np.int64), np.empty(nxi, dtype=np.int64)
    _columns_support(S, Sd, sc_k, sc_n)
    sr_k, sr_n = np.empty((nv, nxi), dtype=np.int64), np.empty(nv, dtype=np.int64)
    _columns_support(S.T, Sd.T, sr_k, sr_n)
    # J^1' = J_h' S + J_h S'
    for i in range(nxi):
        acc = 0.0
        for a in range(sc_n[i]):
            j = sc_k[i, a]
            acc += dJh[j] * S[j, i] + Jh[j] * Sd[j, i]
        J1d[i] = acc
    Ld[:] = 0.0
    a4, da4 = J1[dep], J1d[dep]
    for i in range(nz):
        Ld[dep, i] = -(J1d[xz[i]] * a4 - J1[xz[i]] * da4) / (a4 * a4)
    lc_k, lc_n = np.empty((nz, nxi), dtype=np.int64), np.empty(nz, dtype=np.int64)
    _columns_support(L, L, lc_k, lc_n)
    lr_k, lr_n = np.empty((nxi, nz), dtype=np.int64), np.empty(nxi, dtype=np.int64)
    _columns_support(L.T, L.T, lr_k, lr_n)
    # W = S L, W' = S' L + S L'
    for i in range(nv):
        for j in range(nz):
            acc_w = 0.0
            acc_wd = 0.0
            for a in range(sr_n[i]):
                k = sr_k[i, a]
                acc_w += S[i, k] * L[k, j]
                acc_wd += Sd[i, k] * L[k, j] + S[i, k] * Ld[k, j]
            W[i, j] = acc_w
            Wd[i, j] = acc_wd
    # M^1 = S^T M S, G^1 = S^T G
    MS = np.empty((nv, nxi))
    for i in range(nv):
        for j in range(nxi):
            acc = 0.0
            for a in range(sc_n[j]):
                k = sc_k[j, a]
                acc += M[i, k] * S[k, j]
            MS[i, j] = acc
    for i in range(nxi):
        for j in range(nxi):
            acc = 0.0
            for a in range(sc_n[i]):
                k = sc_k[i, a]
                acc += S[k, i] * MS[k, j]
            M1[i, j] = acc
        acc = 0.0
        for a in range(sc_n[i]):
            k = sc_k[i, a]
            acc += S[k, i] * G[k]
        G1[i] = acc
    # C^1 = S^T (M W' + C W); a row of W and W' is zero where that row of S and S' is
    # (each T[i, j] sums over k in order from 0.0, as the dense kernel's acc; the j loop inside runs the nz sums
    # side by side)
    T = np.zeros((nv, nz))
    for i in range(nv):
        for k in range(nv):
            if sr_n[k] > 0:
                m_ik, c_ik = M[i, k], C[i, k]
                for j in range(nz):
                    T[i, j] += m_ik * Wd[k, j] + c_ik * W[k, j]
    for i in range(nxi):
        for j in range(nz):
            acc = 0.0
            for a in range(sc_n[i]):
                k = sc_k[i, a]
                acc += S[k, i] * T[k, j]
            C1[i, j] = acc
    # M_L, C_L, G_L (eq. (17)), M^1 L formed once
    M1L = np.empty((nxi, nz))
    for k in range(nxi):
        for j in range(nz):
            mlj = 0.0
            for a in range(lc_n[j]):
                m = lc_k[j, a]
                mlj += M1[k, m] * L[m, j]
            M1L[k, j] = mlj
    for i in range(nz):
        for j in range(nz):
            am = 0.0
            ac = 0.0
            for a in range(lc_n[i]):
                k = lc_k[i, a]
                am += L[k, i] * M1L[k, j]
                ac += L[k, i] * C1[k, j]
            ML[i, j] = am
            CL[i, j] = ac
        acc = 0.0
        for a in range(lc_n[i]):
            k = lc_k[i, a]
            acc += L[k, i] * G1[k]
        GL[i] = acc
    # h^1 = C^1 zeta' + G^1
    for i in range(nxi):
        acc = G1[i]
        for j in range(nz):
            acc += C1[i, j] * zetad[j]
        h1[i] = acc
    # B^1 = S^T B and its closed-form inverse (as _phase2_dense)
    for i in range(nxi):
        for j in range(ntau):
            B1[i, j] = S[vidx[1 + j], i]
    B1inv[:] = 0.0
    B1inv[0, 0] = 0.5 / B1[0, 0]
    B1inv[1, 0] = 0.5 / B1[0, 0]
    B1inv[0, 1] = 0.5 / B1[1, 0]
    B1inv[1, 1] = -0.5 / B1[1, 0]
    for i in range(2, ntau):
        B1inv[i, i] = 1.0
    # Z (eq. (18)), as _phase2_dense
    if not spd_inverse(M1, M1inv):
        M1inv[:] = np.nan
    den = 0.0
    for i in range(nxi):
        acc = 0.0
        for j in range(nxi):
            acc += J1[j] * M1inv[j, i]
        Z[i] = acc
        den += acc * J1[i]
    for i in range(nxi):
        Z[i] /= den
    # L^{+T} = L (L^T L)^-1 (Sherman-Morrison, as _phase2_dense)
    ll = 0.0
    for i in range(nz):
        ll += L[dep, i] * L[dep, i]
    LtLinv = np.empty((nz, nz))
    for i in range(nz):
        for j in range(nz):
            LtLinv[i, j] = (1.0 if i == j else 0.0) - L[dep, i] * L[dep, j] / (1.0 + ll)
    for i in range(nxi):
        for j in range(nz):
            acc = 0.0
            for a in range(lr_n[i]):
                k = lr_k[i, a]
                acc += L[i, k] * LtLinv[k, j]
            Lpt[i, j] = acc
    # every factor a left-out term had is finite, or the dense kernel redoes it all
    return (_finite_vec(w) and _finite_mat(C) and _finite_vec(G) and _finite_mat(MS) and _finite_mat(T)
            and _finite_mat(M1L) and _finite_mat(LtLinv))  # fmt: skip


#: the nominal model's velocities from which ``_phase2`` takes the sparse kernel: below, its scans of S and L, its
#: scratch and its finiteness checks cost more than the zeros save (measured: the 2-link robot, nv 7, 1.4 us dense
#: and 1.9 us sparse; TIAGo, nv 15, 6.1 us dense and 4.5 us sparse, the fastest of 25 batches each)
SPARSE_FROM_NV = 10


@numba.njit(cache=True)
def _phase2(theta, l, r, n, M_upper, C, G, dJtip, w, ix):
    """Everything of eqs. (16)-(18) given Pinocchio's M (upper triangle), C, G and J_tip': ``_phase2_sparse`` from
    ``SPARSE_FROM_NV`` velocities on, ``_phase2_dense`` below and where the sparse kernel met a non-finite factor
    (the same bits either way)."""
    if M_upper.shape[0] < SPARSE_FROM_NV or not _phase2_sparse(theta, l, r, n, M_upper, C, G, dJtip, w, ix):
        _phase2_dense(theta, l, r, n, M_upper, C, G, dJtip, w, ix)


# --- the container and the evaluator ------------------------------------------------------


class Reduced:
    """The reduced dynamics at one state; arrays are overwritten by each ``Reduction.evaluate``.

    Shapes (nv: the nominal model's velocities; nxi = 2 + n, nz = 1 + n, ntau = 2 + n of ``dims``):
    S, Sd (nv, nxi); Jh, dJh (nv,) (n^T J_tip and its rate); J1, J1d (nxi,) (the k = 1 row of J^1 and its
    rate); L, Ld, Lpt (nxi, nz) (L, L', L^{+T}); W, Wd (nv, nz); v (nv,) (Pinocchio velocity on both
    manifolds); xid (nxi,); M (nv, nv); M1, M1inv (nxi, nxi); C1 (nxi, nz); G1, h1 (nxi,)
    (h1 = C^1 zeta' + G^1); ML, CL (nz, nz); GL (nz,); B1 (nxi, ntau); B1inv (ntau, nxi); Z (nxi,) (the
    k = 1 row of Z); zetad (nz,); wheel_rates (2,): phi_R', phi_L' in v (rad/s), the wheels' rates the rolling
    constraint (6) gives zeta' (a measured rate apart from them is slip). h: constraint value (m); lever:
    J^1_dep = dh/dq_dep (m/rad).
    All arrays are views into one flat workspace ``w``; ``o[R[name]]`` is the offset of field ``name``.
    """

    S: np.ndarray
    Sd: np.ndarray
    Jh: np.ndarray
    dJh: np.ndarray
    J1: np.ndarray
    J1d: np.ndarray
    L: np.ndarray
    Ld: np.ndarray
    Lpt: np.ndarray
    W: np.ndarray
    Wd: np.ndarray
    v: np.ndarray
    xid: np.ndarray
    M: np.ndarray
    M1: np.ndarray
    M1inv: np.ndarray
    C1: np.ndarray
    G1: np.ndarray
    h1: np.ndarray
    ML: np.ndarray
    CL: np.ndarray
    GL: np.ndarray
    B1: np.ndarray
    B1inv: np.ndarray
    Z: np.ndarray
    zetad: np.ndarray
    wheel_rates: np.ndarray

    def __init__(self, dims: Dims, nv: int) -> None:
        self.dims = dims
        self.nv = nv
        fields = reduced_fields(dims, nv)
        off, size = offsets(fields)
        self.w = np.zeros(size)
        self.o = np.array([off[name] for name in REDUCED_NAMES], dtype=np.int64)
        for name, shape in fields:
            setattr(self, name, self.w[off[name] : off[name] + int(np.prod(shape))].reshape(shape))
        self.h = 0.0
        self.lever = 0.0


@dataclass(frozen=True)
class Guards:
    """Where the reduction refuses to evaluate.

    theta_max_rad: |theta| beyond this is too close to the tan(theta) singularity of
        H at pi/2 (note E10); 1.3 rad keeps 1/cos(theta) below 3.8.
    min_lever_m: |dh/dq_dep| below this (m/rad) means the constraint cannot be solved
        for the dependent coordinate (J^1 loses rank in that entry).
    manifold_tol_m: |h(q)| beyond this (m) is off the constraint manifold.
    """

    theta_max_rad: float = 1.3
    min_lever_m: float = 0.05
    manifold_tol_m: float = 0.01

    def __post_init__(self) -> None:
        if not 0 < self.theta_max_rad < math.pi / 2:
            raise InvalidParameterError("theta_max_rad", self.theta_max_rad, "must lie in (0, pi/2)")
        if not self.min_lever_m > 0:
            raise InvalidParameterError("min_lever_m", self.min_lever_m, "must be positive")
        if not self.manifold_tol_m > 0:
            raise InvalidParameterError("manifold_tol_m", self.manifold_tol_m, "must be positive")


def _joint_maps(model: pin.Model, joints: tuple[str, ...], dims: Dims) -> tuple[np.ndarray, ...]:
    """(qadr, qnq, vidx) of ``to_pinocchio`` and the kernels for ``joints`` = (wheel_R, wheel_L, arm ...)."""
    if len(joints) != dims.ntau:
        raise InvalidParameterError("joints", joints, f"must name the 2 wheels and the {dims.n_arm} arm joints")
    if model.joints[1].shortname() != "JointModelPlanar" or model.joints[1].idx_v != 0:
        raise ModelFileError(f"nominal model {model.name!r}: its first joint must be the planar root")
    qadr, qnq, vel = [], [], []
    for name in joints:
        if not model.existJointName(name):
            raise InvalidParameterError("joints", name, f"is not a joint of the nominal model {model.name!r}")
        j = model.joints[model.getJointId(name)]
        if j.nv != 1 or j.nq not in (1, 2):
            raise ModelFileError(f"nominal model {model.name!r}: joint {name!r} is not a one-velocity joint")
        qadr.append(j.idx_q)
        qnq.append(j.nq)
        vel.append(j.idx_v)
    if model.nv != 3 + len(joints):
        raise ModelFileError(f"nominal model {model.name!r}: nv = {model.nv}, but 3 + {len(joints)} joints named")
    forward = 0 if dims.along == "x" else 1  # the planar velocity's entry along the platform's heading
    return (np.array(qadr, dtype=np.int64), np.array(qnq, dtype=np.int64), np.array([forward, *vel], dtype=np.int64))


class Reduction:
    """Evaluates the reduced dynamics of a nominal model at a state.

    Usage: ``red = Reduction(nominal, geometry, surface); out = red.evaluate(q, zetad)`` with nominal
    coordinates ``q`` (5 + n,) and ``zeta'`` (1 + n,) (m/s, rad/s). ``nominal`` has Pinocchio's ``model``
    (planar root first), ``data`` and ``tip_frame``; ``dims`` the robot's sizes and ``joints`` the nominal model's
    joints (the wheels, then the arm's, as ``dims.arm``); either left out is read from the nominal model's
    ``description`` (a robot written in MJCF: ``dims.mjcf_dims``; a URDF robot's come from ``robots.setup``).
    """

    def __init__(
        self,
        nominal,
        geometry: DriveGeometry,
        surface: PlaneSurface,
        *,
        guards: Guards | None = None,
        dims: Dims | None = None,
        joints: tuple[str, ...] | None = None,
    ):
        desc = getattr(nominal, "description", None)
        if dims is None or joints is None:
            if desc is None or not desc.is_mjcf:
                raise InvalidParameterError("dims, joints", (dims, joints), "give the robot's sizes and joints (the "
                                            "nominal model of a robot written in MJCF has them)")  # fmt: skip
            dims = mjcf_dims(desc) if dims is None else dims
            joints = desc.actuated_joints if joints is None else joints
        self.nominal = nominal
        self.geometry = geometry
        self.surface = surface
        self.dims = dims
        self.joints = tuple(joints)
        self.guards = guards or Guards()
        self._qadr, self._qnq, self._vidx = _joint_maps(nominal.model, self.joints, dims)
        self._xz = dims.zeta_xi
        self._dep = dims.dependent_xi
        self._qdep = 5 + dims.dependent  # the dependent coordinate's index in q
        self._vdep = int(self._vidx[3 + dims.dependent])
        self.out = Reduced(dims, nominal.model.nv)
        maps = {"o": self.out.o, "n_arm": [dims.n_arm], "dep": [self._dep], "vidx": self._vidx, "xz": self._xz,
                "qadr": self._qadr, "qnq": self._qnq}  # fmt: skip
        self.ix = np.concatenate([np.asarray(maps[name], dtype=np.int64) for name, _ in index_fields(dims)])
        self._n = np.asarray(surface.normal, dtype=float)
        self._c = surface.offset
        self._q_pin = np.zeros(nominal.model.nq)
        self._l = geometry.half_axle_m
        self._r = geometry.wheel_radius_m
        # _phase2's choice made once, by the model's size: below SPARSE_FROM_NV velocities it is the dense kernel,
        # called directly (the same bits), so that a small robot's first run does not compile the sparse one
        self._phase2_kernel = _phase2 if nominal.model.nv >= SPARSE_FROM_NV else _phase2_dense
        self._data = None
        self._bind()

    def _bind(self) -> None:
        """Cache the nominal model's objects evaluate uses, and views into its Pinocchio data (they do not move
        while that data lives): the tip frame's placement (its translation) and the mass matrix."""
        nom = self.nominal
        self._data = nom.data
        self._model = nom.model
        self._fid = nom.tip_frame
        self._oMf_tip = nom.data.oMf[self._fid]  # a reference into data.oMf, kept alive with its view
        self._tip_pos = self._oMf_tip.translation
        self._M = nom.data.M

    @property
    def dependent_index(self) -> int:
        """The dependent coordinate's index in the nominal coordinates q."""
        return self._qdep

    def evaluate(self, q: np.ndarray, zetad: np.ndarray, *, check_manifold: bool = True) -> Reduced:
        """The reduced dynamics at nominal coordinates ``q`` (5 + n,) and ``zeta'`` (1 + n,).

        ``q``'s dependent coordinate is used as given (it should satisfy h(q) = 0); the velocity is taken on
        both manifolds, ``v = S L zeta'`` (the measured dependent rate and any slip are not used). Raises
        ``SingularConfigurationError`` near the singularities and ``ConstraintViolationError`` off the manifold.
        """
        theta = self._theta(q)
        _prepare(q, zetad, self.ix, self._q_pin, self.out.w)
        return self._evaluate_prepared(theta, check_manifold)

    def prepare_buffers(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(ix, qp, w)``: the integer table, Pinocchio's configuration (nq_pin,) and the workspace that the
        kernel ``prepare`` fills from (q, zeta'), for a caller that runs it inside its own compiled call and then
        ``evaluate_prepared``; the same arrays for this reduction's life."""
        return self.ix, self._q_pin, self.out.w

    def evaluate_prepared(self, q: np.ndarray, *, check_manifold: bool = True) -> Reduced:
        """``evaluate(q, zetad)`` where ``prepare`` has already run on ``q`` and that ``zetad`` (into
        ``prepare_buffers()``): the same guards, Pinocchio calls, kernels and bits, one compiled call fewer."""
        return self._evaluate_prepared(self._theta(q), check_manifold)

    def _theta(self, q: np.ndarray) -> float:
        """q's heading theta (rad), refused near the tan(theta) singularity (and NaN)."""
        g = self.guards
        theta = float(q[2])
        if not abs(theta) <= g.theta_max_rad:  # also catches NaN
            raise SingularConfigurationError(
                "theta", theta, g.theta_max_rad, "too close to the tan(theta) singularity of H at +-pi/2 (note E10)"
            )
        return theta

    def _evaluate_prepared(self, theta: float, check_manifold: bool) -> Reduced:
        """``evaluate`` after ``prepare``: the Pinocchio calls, both kernels and the guards between them."""
        g = self.guards
        if self.nominal.data is not self._data:
            self._bind()
        model, data, fid, qp = self._model, self._data, self._fid, self._q_pin
        o = self.out
        w, ix = o.w, self.ix
        pin.computeJointJacobians(model, data, qp)
        # (getFrameJacobian also places the frame: data.oMf[fid], the tip position h is taken from)
        Jtip = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        h, lever = _phase1(theta, self._l, self._r, self._n, self._c, self._tip_pos, Jtip, w, ix)
        o.h = h
        if check_manifold and not abs(h) <= g.manifold_tol_m:
            raise ConstraintViolationError("h(q), the tip's distance from the surface (m)", h, g.manifold_tol_m)
        o.lever = lever
        if not abs(lever) >= g.min_lever_m:
            raise SingularConfigurationError(
                f"dh/d{self.dims.dependent_name} (m/rad)", lever, g.min_lever_m,
                f"the constraint cannot be solved for {self.dims.dependent_name}",
            )  # fmt: skip
        v = o.v
        pin.crba(model, data, qp)
        # computeCoriolisMatrix's forward pass also fills data.J, data.dJ and data.ov as
        # computeJointJacobiansTimeVariation does (the same operations in the same order: Pinocchio's rnea.hxx and
        # jacobian.hxx), and the gravity's pass leaves them alone: the tip's dJ is read without a seventh call
        # (tests/test_reduction_n.py::test_the_coriolis_pass_leaves_the_joint_jacobians_time_variation)
        C = pin.computeCoriolisMatrix(model, data, qp, v)
        G = pin.computeGeneralizedGravity(model, data, qp)
        dJtip = pin.getFrameJacobianTimeVariation(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        self._phase2_kernel(theta, self._l, self._r, self._n, self._M, C, G, dJtip, w, ix)
        return o

    def inertia_diagonal(self, q: np.ndarray) -> np.ndarray:
        """The diagonal of the nominal ``M_L = L^T M^1 L`` (eq. (17)) at nominal coordinates ``q`` (5 + n,), a new
        array (nz,) (kg on a metre coordinate, kg m^2 on a radian one): what a gain written
        ``{ scale_by_inertia = k }`` scales (``controllers.gains``). M_L does not depend on the rates; this
        evaluates at rest and leaves the last ``evaluate``'s outputs overwritten."""
        ML = self.evaluate(np.asarray(q, dtype=float), np.zeros(self.dims.nz)).ML
        return np.array([ML[i, i] for i in range(self.dims.nz)])

    @property
    def tip_position(self) -> np.ndarray:
        """The tip frame's world position (3,) (m) at the last ``evaluate``, a copy."""
        return np.array(self._tip_pos)

    # --- position level ------------------------------------------------------------

    def pinocchio_configuration(self, q: np.ndarray) -> np.ndarray:
        """Pinocchio's configuration (nq_pin,) of nominal coordinates ``q`` (5 + n,), a new array."""
        qp = np.zeros(self._model.nq)
        to_pinocchio(np.asarray(q, dtype=float), self._qadr, self._qnq, qp)
        return qp

    def velocity_indices(self) -> np.ndarray:
        """Pinocchio's velocity index of [forward, wheel_R, wheel_L, arm ...] (3 + n,) int, a copy."""
        return self._vidx.copy()

    def constraint(self, q: np.ndarray) -> tuple[float, float]:
        """``(h(q), dh/dq_dep)`` at nominal coordinates ``q`` (5 + n,) (m, m/rad)."""
        model, data, fid = self.nominal.model, self.nominal.data, self.nominal.tip_frame
        qp = self._q_pin
        to_pinocchio(np.asarray(q, dtype=float), self._qadr, self._qnq, qp)
        J = pin.computeFrameJacobian(model, data, qp, fid, pin.LOCAL_WORLD_ALIGNED)
        h = dot(self._n, np.ascontiguousarray(data.oMf[fid].translation)) - self._c
        return h, dot(self._n, np.ascontiguousarray(J[:3, self._vdep]))

    def solve_dependent(self, q: np.ndarray, *, tol: float = 1e-13, max_iter: int = 50) -> float:
        """The dependent coordinate with h(q) = 0, the other coordinates of ``q`` (5 + n,) fixed; Newton from
        its value in ``q``."""
        q = np.array(q, dtype=float)
        k = self._qdep
        name = self.dims.dependent_name
        for _ in range(max_iter):
            h, dh = self.constraint(q)
            if abs(dh) < self.guards.min_lever_m:
                raise SingularConfigurationError(
                    f"dh/d{name} (m/rad)", dh, self.guards.min_lever_m, f"the constraint cannot be solved for {name}"
                )
            step = h / dh
            q[k] -= step
            if abs(step) < tol:
                return float(q[k])
        raise ConstraintViolationError(f"h(q) after Newton's iterations for {name} (m)", self.constraint(q)[0], tol)


# --- predictions from a Reduced --------------------------------------------------------------


def predicted_lambda(red: Reduced, u: np.ndarray, d1: np.ndarray | None = None) -> float:
    """Eq. (18): lambda_h = Z (C^1 zeta' + G^1 + d^1 - u) (N), for u = B^1 tau (nxi,)."""
    rhs = red.h1 - u if d1 is None else red.h1 + d1 - u
    return float(red.Z @ rhs)


def predicted_zeta_ddot(red: Reduced, u: np.ndarray, d1: np.ndarray | None = None) -> np.ndarray:
    """Eq. (17) solved: zeta'' = M_L^-1 (L^T (u - d^1) - C_L zeta' - G_L) (nz,)."""
    f = u if d1 is None else u - d1
    return np.linalg.solve(red.ML, red.L.T @ f - red.CL @ red.zetad - red.GL)


def drift_acceleration(red: Reduced) -> np.ndarray:
    """The Pinocchio acceleration v' (nv,) that keeps both constraints when zeta'' = 0: W' zeta'."""
    return red.Wd @ red.zetad


def force_bias(red: Reduced) -> float:
    """The term of note E5, (J^1 J^1T)^-1 J^1 (C^1 zeta' + G^1) (N): the printed force laws' offset times (1 + K_f)."""
    return float(red.J1 @ red.h1) / float(red.J1 @ red.J1)


def torque(red: Reduced, u: np.ndarray) -> np.ndarray:
    """tau = (B^1)^-1 u (ntau,) (N m), in the joint order (wheel_R, wheel_L, arm ...)."""
    return red.B1inv @ u


def manifold_rates(reduction: Reduction, q: np.ndarray, zetad: np.ndarray) -> np.ndarray:
    """Nominal rates q' (5 + n,) on both manifolds for ``zeta'`` (1 + n,) at ``q``: the other planar coordinate
    from the heading (x' = -tan(theta) y' facing +y, y' = tan(theta) x' facing +x), rolling wheels, the
    dependent rate of eq. (14)."""
    o = reduction.evaluate(q, zetad)
    dims = reduction.dims
    qd = np.empty(dims.nq)
    qd[dims.xi_q] = o.xid
    if dims.along == "y":
        qd[0] = -math.tan(q[2]) * qd[1]
    else:
        qd[1] = math.tan(q[2]) * qd[0]
    vidx = reduction.velocity_indices()
    qd[3], qd[4] = o.v[vidx[1]], o.v[vidx[2]]
    return qd
