"""The seed's Section II: reduced dynamics of the nominal model under both constraints.

Coordinates (seed eqs. (6), (14); notes E8, E10):

    xi   = [y, theta, theta_1, theta_2]      (4,)   v = S(theta) xi'       (eq. (6), constraints.py)
    zeta = [y, theta, theta_1]               (3,)   xi' = L(q) zeta'       (eq. (14))

theta_2 is the dependent coordinate (q_a^2, k = 1): the holonomic constraint
``h(q) = 0`` (eq. (8)) with ``J^1 = J_h S`` (1, 4) (eqs. (9)-(13)) gives
``L = [I_3; -J^1_{1:3} / J^1_4]`` (4, 3), so ``J^1 L = 0`` (eq. (15)).

With the unconstrained nominal dynamics ``M v' + C(q, v) v + G = B tau`` and
``W = S L`` (7, 3), ``v' = W zeta'' + W' zeta'``, pre-multiplying by ``S^T``
gives eq. (16):

    M^1 L zeta'' + C^1 zeta' + G^1 + d^1 = u + J^1T lambda_h,
    M^1 = S^T M S (4, 4),   C^1 = S^T (M W' + C W) (4, 3),   G^1 = S^T G (4,),
    u = B^1 tau,  B^1 = S^T B (4, 4),  d^1 = S^T d,

and with ``L^T`` eq. (17): ``M_L zeta'' + C_L zeta' + G_L + d_L = L^T u`` with
``M_L = L^T M^1 L``, ``C_L = L^T C^1``, ``G_L = L^T G^1``. Because Pinocchio's
``C`` makes ``M' - 2C`` skew, ``M_L' - 2 C_L = (W'^T M W - W^T M W') +
W^T (M' - 2C) W`` is skew too (Property 2.3). The multiplier (eq. (18)) is
``lambda_h = Z (C^1 zeta' + G^1 + d^1 - u)`` with
``Z = (J^1 M^1^-1 J^1T)^-1 J^1 M^1^-1`` (1, 4).

The dense algebra runs in two numba kernels (no per-step allocation); the
tests hold a plain NumPy reference it must match.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np
import pinocchio as pin

from mobman_mj.blas import EXACT, dot
from mobman_mj.constraints import DriveGeometry, PlaneSurface
from mobman_mj.errors import ConstraintViolationError, InvalidParameterError, SingularConfigurationError
from mobman_mj.nominal import NominalModel

NV = 7  # Pinocchio velocity dimension
NXI = 4  # xi = [y, theta, theta_1, theta_2]
NZ = 3  # zeta = [y, theta, theta_1]
ZETA = ("y", "theta", "theta1")
ZETA_UNITS = ("m", "rad", "rad")

# --- one flat workspace; Reduced's arrays are views into it (few kernel arguments) -----------

_FIELDS = (
    ("S", (NV, NXI)), ("Sd", (NV, NXI)), ("Jh", (NV,)), ("dJh", (NV,)), ("J1", (NXI,)), ("J1d", (NXI,)),
    ("L", (NXI, NZ)), ("Ld", (NXI, NZ)), ("Lpt", (NXI, NZ)), ("W", (NV, NZ)), ("Wd", (NV, NZ)),
    ("v", (NV,)), ("xid", (NXI,)), ("M", (NV, NV)), ("M1", (NXI, NXI)), ("M1inv", (NXI, NXI)),
    ("C1", (NXI, NZ)), ("G1", (NXI,)), ("h1", (NXI,)), ("ML", (NZ, NZ)), ("CL", (NZ, NZ)), ("GL", (NZ,)),
    ("B1", (NXI, NXI)), ("B1inv", (NXI, NXI)), ("Z", (NXI,)), ("zetad", (NZ,)),
)  # fmt: skip


def offsets(fields) -> tuple[dict[str, int], int]:
    """Offsets of a flat layout from its field table ``((name, shape or length), ...)``, and its total size."""
    out, size = {}, 0
    for name, shape in fields:
        out[name] = size
        size += int(np.prod(shape, dtype=int))
    return out, size


_OFFSET, WORKSPACE_SIZE = offsets(_FIELDS)
O_S = _OFFSET["S"]
O_Sd = _OFFSET["Sd"]
O_Jh = _OFFSET["Jh"]
O_dJh = _OFFSET["dJh"]
O_J1 = _OFFSET["J1"]
O_J1d = _OFFSET["J1d"]
O_L = _OFFSET["L"]
O_Ld = _OFFSET["Ld"]
O_Lpt = _OFFSET["Lpt"]
O_W = _OFFSET["W"]
O_Wd = _OFFSET["Wd"]
O_v = _OFFSET["v"]
O_xid = _OFFSET["xid"]
O_M = _OFFSET["M"]
O_M1 = _OFFSET["M1"]
O_M1inv = _OFFSET["M1inv"]
O_C1 = _OFFSET["C1"]
O_G1 = _OFFSET["G1"]
O_h1 = _OFFSET["h1"]
O_ML = _OFFSET["ML"]
O_CL = _OFFSET["CL"]
O_GL = _OFFSET["GL"]
O_B1 = _OFFSET["B1"]
O_B1inv = _OFFSET["B1inv"]
O_Z = _OFFSET["Z"]
O_zetad = _OFFSET["zetad"]


# --- kernels -----------------------------------------------------------------------------


@numba.njit(cache=True)
def _selection(theta, l, r, S):
    """S(theta) (7, 4) of eq. (6) in Pinocchio's velocity coordinates."""
    sec = 1.0 / math.cos(theta)
    S[:] = 0.0
    S[1, 0] = sec
    S[2, 1] = 1.0
    S[3, 0] = sec / r
    S[3, 1] = l / r
    S[4, 0] = sec / r
    S[4, 1] = -l / r
    S[5, 2] = 1.0
    S[6, 3] = 1.0


@numba.njit(cache=True)
def _spd_inverse(A, out):
    """Inverse of a small symmetric positive definite matrix by Cholesky (no LAPACK needed)."""
    n = A.shape[0]
    Lc = np.zeros((n, n))
    for j in range(n):
        d = A[j, j]
        for k in range(j):
            d -= Lc[j, k] * Lc[j, k]
        if not d > 0.0:
            return False
        Lc[j, j] = math.sqrt(d)
        for i in range(j + 1, n):
            acc = A[i, j]
            for k in range(j):
                acc -= Lc[i, k] * Lc[j, k]
            Lc[i, j] = acc / Lc[j, j]
    # inverse of the lower factor, then A^-1 = Lc^-T Lc^-1
    Li = np.zeros((n, n))
    for i in range(n):
        Li[i, i] = 1.0 / Lc[i, i]
        for j in range(i):
            acc = 0.0
            for k in range(j, i):
                acc -= Lc[i, k] * Li[k, j]
            Li[i, j] = acc / Lc[i, i]
    for i in range(n):
        for j in range(n):
            acc = 0.0
            for k in range(max(i, j), n):
                acc += Li[k, i] * Li[k, j]
            out[i, j] = acc
    return True


@numba.njit(cache=True)
def _prepare(q, zetad, qp, w):
    """Pinocchio's configuration qp (8,) from nominal q (7,) (the planar root's angle as cos, sin), and
    the workspace's zeta' (3,)."""
    qp[0] = q[0]
    qp[1] = q[1]
    qp[2] = math.cos(q[2])
    qp[3] = math.sin(q[2])
    for i in range(4):
        qp[4 + i] = q[3 + i]
    for i in range(NZ):
        w[O_zetad + i] = zetad[i]


@numba.njit(cache=True)
def _phase1(theta, l, r, n, c, tip, Jtip, w):
    """S, J_h = n^T J_tip, J^1 = J_h S, L (eq. (14)), and v = S L zeta' on both manifolds.

    Returns (h, J^1_4): the constraint h = n . tip - c (m) at the tip position ``tip`` (3,), as NumPy's
    ``n @ tip - c`` (BLAS dot, ``mobman_mj.blas``), and the lever dh/dtheta_2 (m/rad)."""
    S = w[O_S : O_S + NV * NXI].reshape(NV, NXI)
    Jh = w[O_Jh : O_Jh + NV]
    J1 = w[O_J1 : O_J1 + NXI]
    L = w[O_L : O_L + NXI * NZ].reshape(NXI, NZ)
    xid = w[O_xid : O_xid + NXI]
    v = w[O_v : O_v + NV]
    zetad = w[O_zetad : O_zetad + NZ]
    _selection(theta, l, r, S)
    for j in range(NV):
        Jh[j] = n[0] * Jtip[0, j] + n[1] * Jtip[1, j] + n[2] * Jtip[2, j]
    for i in range(NXI):
        acc = 0.0
        for j in range(NV):
            acc += Jh[j] * S[j, i]
        J1[i] = acc
    L[:] = 0.0
    for i in range(NZ):
        L[i, i] = 1.0
        L[3, i] = -J1[i] / J1[3]
    for i in range(NXI):
        acc = 0.0
        for j in range(NZ):
            acc += L[i, j] * zetad[j]
        xid[i] = acc
    for i in range(NV):
        acc = 0.0
        for j in range(NXI):
            acc += S[i, j] * xid[j]
        v[i] = acc
    return dot(n, tip) - c, J1[3]


@numba.njit(cache=True)
def _phase2(theta, l, r, n, M_upper, C, G, dJtip, w):
    """Everything of eqs. (16)-(18) given Pinocchio's M (upper triangle), C, G and J_tip'."""
    S = w[O_S : O_S + NV * NXI].reshape(NV, NXI)
    Sd = w[O_Sd : O_Sd + NV * NXI].reshape(NV, NXI)
    Jh = w[O_Jh : O_Jh + NV]
    dJh = w[O_dJh : O_dJh + NV]
    J1 = w[O_J1 : O_J1 + NXI]
    J1d = w[O_J1d : O_J1d + NXI]
    L = w[O_L : O_L + NXI * NZ].reshape(NXI, NZ)
    Ld = w[O_Ld : O_Ld + NXI * NZ].reshape(NXI, NZ)
    Lpt = w[O_Lpt : O_Lpt + NXI * NZ].reshape(NXI, NZ)
    W = w[O_W : O_W + NV * NZ].reshape(NV, NZ)
    Wd = w[O_Wd : O_Wd + NV * NZ].reshape(NV, NZ)
    xid = w[O_xid : O_xid + NXI]
    M = w[O_M : O_M + NV * NV].reshape(NV, NV)
    M1 = w[O_M1 : O_M1 + NXI * NXI].reshape(NXI, NXI)
    M1inv = w[O_M1inv : O_M1inv + NXI * NXI].reshape(NXI, NXI)
    C1 = w[O_C1 : O_C1 + NXI * NZ].reshape(NXI, NZ)
    G1 = w[O_G1 : O_G1 + NXI]
    h1 = w[O_h1 : O_h1 + NXI]
    ML = w[O_ML : O_ML + NZ * NZ].reshape(NZ, NZ)
    CL = w[O_CL : O_CL + NZ * NZ].reshape(NZ, NZ)
    GL = w[O_GL : O_GL + NZ]
    B1 = w[O_B1 : O_B1 + NXI * NXI].reshape(NXI, NXI)
    B1inv = w[O_B1inv : O_B1inv + NXI * NXI].reshape(NXI, NXI)
    Z = w[O_Z : O_Z + NXI]
    zetad = w[O_zetad : O_zetad + NZ]
    thetad = xid[1]
    # symmetric M from Pinocchio's upper triangle
    for i in range(NV):
        for j in range(NV):
            M[i, j] = M_upper[i, j] if j >= i else M_upper[j, i]
    # S' = dS/dtheta theta'
    c = math.cos(theta)
    dsec = math.sin(theta) / (c * c) * thetad
    Sd[:] = 0.0
    Sd[1, 0] = dsec
    Sd[3, 0] = dsec / r
    Sd[4, 0] = dsec / r
    # J^1' = J_h' S + J_h S'
    for j in range(NV):
        dJh[j] = n[0] * dJtip[0, j] + n[1] * dJtip[1, j] + n[2] * dJtip[2, j]
    for i in range(NXI):
        acc = 0.0
        for j in range(NV):
            acc += dJh[j] * S[j, i] + Jh[j] * Sd[j, i]
        J1d[i] = acc
    # L' = [0; l'] with l = -J^1_{1:3} / J^1_4
    Ld[:] = 0.0
    a4, da4 = J1[3], J1d[3]
    for i in range(NZ):
        Ld[3, i] = -(J1d[i] * a4 - J1[i] * da4) / (a4 * a4)
    # W = S L, W' = S' L + S L'
    for i in range(NV):
        for j in range(NZ):
            acc_w = 0.0
            acc_wd = 0.0
            for k in range(NXI):
                acc_w += S[i, k] * L[k, j]
                acc_wd += Sd[i, k] * L[k, j] + S[i, k] * Ld[k, j]
            W[i, j] = acc_w
            Wd[i, j] = acc_wd
    # M^1 = S^T M S, G^1 = S^T G
    MS = np.empty((NV, NXI))
    for i in range(NV):
        for j in range(NXI):
            acc = 0.0
            for k in range(NV):
                acc += M[i, k] * S[k, j]
            MS[i, j] = acc
    for i in range(NXI):
        for j in range(NXI):
            acc = 0.0
            for k in range(NV):
                acc += S[k, i] * MS[k, j]
            M1[i, j] = acc
        acc = 0.0
        for k in range(NV):
            acc += S[k, i] * G[k]
        G1[i] = acc
    # C^1 = S^T (M W' + C W)
    T = np.empty((NV, NZ))
    for i in range(NV):
        for j in range(NZ):
            acc = 0.0
            for k in range(NV):
                acc += M[i, k] * Wd[k, j] + C[i, k] * W[k, j]
            T[i, j] = acc
    for i in range(NXI):
        for j in range(NZ):
            acc = 0.0
            for k in range(NV):
                acc += S[k, i] * T[k, j]
            C1[i, j] = acc
    # M_L, C_L, G_L (eq. (17))
    for i in range(NZ):
        for j in range(NZ):
            am = 0.0
            ac = 0.0
            for k in range(NXI):
                am += L[k, i] * (M1[k, 0] * L[0, j] + M1[k, 1] * L[1, j] + M1[k, 2] * L[2, j] + M1[k, 3] * L[3, j])
                ac += L[k, i] * C1[k, j]
            ML[i, j] = am
            CL[i, j] = ac
        acc = 0.0
        for k in range(NXI):
            acc += L[k, i] * G1[k]
        GL[i] = acc
    # h^1 = C^1 zeta' + G^1
    for i in range(NXI):
        acc = G1[i]
        for j in range(NZ):
            acc += C1[i, j] * zetad[j]
        h1[i] = acc
    # B^1 = S^T B, B selects (phi_R, phi_L, theta_1, theta_2) = velocity rows 3..6:
    # [[sec/r, sec/r, 0, 0], [l/r, -l/r, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]], inverted in closed form
    for i in range(NXI):
        for j in range(NXI):
            B1[i, j] = S[3 + j, i]
    B1inv[:] = 0.0
    B1inv[0, 0] = 0.5 / B1[0, 0]
    B1inv[1, 0] = 0.5 / B1[0, 0]
    B1inv[0, 1] = 0.5 / B1[1, 0]
    B1inv[1, 1] = -0.5 / B1[1, 0]
    B1inv[2, 2] = 1.0
    B1inv[3, 3] = 1.0
    # Z = (J^1 M^1^-1 J^1T)^-1 J^1 M^1^-1  (eq. (18)); M^1 is symmetric positive definite
    if not _spd_inverse(M1, M1inv):
        M1inv[:] = np.nan
    den = 0.0
    for i in range(NXI):
        acc = 0.0
        for j in range(NXI):
            acc += J1[j] * M1inv[j, i]
        Z[i] = acc
        den += acc * J1[i]
    for i in range(NXI):
        Z[i] /= den
    # L^{+T} = L (L^T L)^-1 (4, 3), with L^T L = I + l l^T (Sherman-Morrison)
    ll = L[3, 0] * L[3, 0] + L[3, 1] * L[3, 1] + L[3, 2] * L[3, 2]
    LtLinv = np.empty((NZ, NZ))
    for i in range(NZ):
        for j in range(NZ):
            LtLinv[i, j] = (1.0 if i == j else 0.0) - L[3, i] * L[3, j] / (1.0 + ll)
    for i in range(NXI):
        for j in range(NZ):
            acc = 0.0
            for k in range(NZ):
                acc += L[i, k] * LtLinv[k, j]
            Lpt[i, j] = acc


# --- the container and the evaluator ------------------------------------------------------


class Reduced:
    """The reduced dynamics at one state; arrays are overwritten by each ``Reduction.evaluate``.

    Shapes: S, Sd (7, 4); Jh, dJh (7,) (n^T J_tip and its rate); J1, J1d (4,) (the
    k = 1 row of J^1 and its rate); L, Ld, Lpt (4, 3) (L, L', L^{+T}); W, Wd (7, 3);
    v (7,) (Pinocchio velocity on both manifolds); xid (4,); M (7, 7); M1, M1inv (4, 4);
    C1 (4, 3); G1, h1 (4,) (h1 = C^1 zeta' + G^1); ML, CL (3, 3); GL (3,);
    B1, B1inv (4, 4); Z (4,) (the k = 1 row of Z); zetad (3,).
    h: constraint value (m); lever: J^1_4 = dh/dtheta_2 (m/rad).
    All arrays are views into one flat workspace ``w``.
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

    def __init__(self) -> None:
        self.w = np.zeros(WORKSPACE_SIZE)
        for name, shape in _FIELDS:
            o = _OFFSET[name]
            setattr(self, name, self.w[o : o + int(np.prod(shape))].reshape(shape))
        self.h = 0.0
        self.lever = 0.0


@dataclass(frozen=True)
class Guards:
    """Where the reduction refuses to evaluate.

    theta_max_rad: |theta| beyond this is too close to the tan(theta) singularity of
        H at pi/2 (note E10); 1.3 rad keeps 1/cos(theta) below 3.8.
    min_lever_m: |dh/dtheta_2| below this (m/rad) means the constraint cannot be solved
        for theta_2 (J^1 loses rank in that entry).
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


class Reduction:
    """Evaluates the reduced dynamics of a nominal model at a state.

    Usage: ``red = Reduction(nominal, geometry, surface); out = red.evaluate(q, zetad)``
    with nominal coordinates ``q`` (7,) and ``zeta'`` (3,) (m/s, rad/s, rad/s).
    """

    def __init__(
        self,
        nominal: NominalModel,
        geometry: DriveGeometry,
        surface: PlaneSurface,
        *,
        guards: Guards | None = None,
    ):
        self.nominal = nominal
        self.geometry = geometry
        self.surface = surface
        self.guards = guards or Guards()
        self.out = Reduced()
        self._n = np.asarray(surface.normal, dtype=float)
        self._c = surface.offset
        self._q_pin = np.zeros(8)
        self._l = geometry.half_axle_m
        self._r = geometry.wheel_radius_m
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

    def evaluate(self, q: np.ndarray, zetad: np.ndarray, *, check_manifold: bool = True) -> Reduced:
        """The reduced dynamics at nominal coordinates ``q`` (7,) and ``zeta'`` (3,).

        ``q``'s theta_2 is used as given (it should satisfy h(q) = 0); the
        velocity is taken on both manifolds, ``v = S L zeta'`` (the measured
        theta_2' and any slip are not used). Raises ``SingularConfigurationError``
        near the singularities and ``ConstraintViolationError`` off the manifold.
        """
        g = self.guards
        theta = float(q[2])
        if not abs(theta) <= g.theta_max_rad:  # also catches NaN
            raise SingularConfigurationError(
                "theta", theta, g.theta_max_rad, "too close to the tan(theta) singularity of H at +-pi/2 (note E10)"
            )
        if self.nominal.data is not self._data:
            self._bind()
        model, data, fid, qp = self._model, self._data, self._fid, self._q_pin
        o = self.out
        w = o.w
        _prepare(q, zetad, qp, w)
        pin.computeJointJacobians(model, data, qp)
        # (getFrameJacobian also places the frame: data.oMf[fid], the tip position h is taken from)
        Jtip = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        h, lever = _phase1(theta, self._l, self._r, self._n, self._c, self._tip_pos, Jtip, w)
        if not EXACT:  # the kernel's dot agrees with NumPy's only to rounding then
            h = float(self._n @ self._tip_pos) - self._c
        o.h = h
        if check_manifold and not abs(h) <= g.manifold_tol_m:
            raise ConstraintViolationError("h(q), the tip's distance from the surface (m)", h, g.manifold_tol_m)
        o.lever = lever
        if not abs(lever) >= g.min_lever_m:
            raise SingularConfigurationError(
                "dh/dtheta2 (m/rad)", lever, g.min_lever_m, "the constraint cannot be solved for theta2"
            )
        v = o.v
        pin.crba(model, data, qp)
        C = pin.computeCoriolisMatrix(model, data, qp, v)
        G = pin.computeGeneralizedGravity(model, data, qp)
        pin.computeJointJacobiansTimeVariation(model, data, qp, v)
        dJtip = pin.getFrameJacobianTimeVariation(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        _phase2(theta, self._l, self._r, self._n, self._M, C, G, dJtip, w)
        return o

    @property
    def tip_position(self) -> np.ndarray:
        """The tip frame's world position (3,) (m) at the last ``evaluate``, a copy."""
        return np.array(self._tip_pos)

    # --- position level ------------------------------------------------------------

    def constraint(self, q: np.ndarray) -> tuple[float, float]:
        """``(h(q), dh/dtheta_2)`` at nominal coordinates ``q`` (7,) (m, m/rad)."""
        model, data, fid = self.nominal.model, self.nominal.data, self.nominal.tip_frame
        qp = self._q_pin
        qp[0], qp[1] = q[0], q[1]
        qp[2], qp[3] = math.cos(q[2]), math.sin(q[2])
        qp[4:] = q[3:]
        J = pin.computeFrameJacobian(model, data, qp, fid, pin.LOCAL_WORLD_ALIGNED)
        h = float(self._n @ data.oMf[fid].translation) - self._c
        return h, float(self._n @ J[:3, 6])

    def solve_theta2(self, q: np.ndarray, *, tol: float = 1e-13, max_iter: int = 50) -> float:
        """theta_2 with h(q) = 0, the other coordinates of ``q`` (7,) fixed; Newton from ``q[6]``."""
        q = np.array(q, dtype=float)
        for _ in range(max_iter):
            h, dh = self.constraint(q)
            if abs(dh) < self.guards.min_lever_m:
                raise SingularConfigurationError(
                    "dh/dtheta2 (m/rad)", dh, self.guards.min_lever_m, "the constraint cannot be solved for theta2"
                )
            step = h / dh
            q[6] -= step
            if abs(step) < tol:
                return float(q[6])
        raise ConstraintViolationError("h(q) after Newton's iterations for theta2 (m)", self.constraint(q)[0], tol)


# --- predictions from a Reduced --------------------------------------------------------------


def predicted_lambda(red: Reduced, u: np.ndarray, d1: np.ndarray | None = None) -> float:
    """Eq. (18): lambda_h = Z (C^1 zeta' + G^1 + d^1 - u) (N), for u = B^1 tau (4,)."""
    rhs = red.h1 - u if d1 is None else red.h1 + d1 - u
    return float(red.Z @ rhs)


def predicted_zeta_ddot(red: Reduced, u: np.ndarray, d1: np.ndarray | None = None) -> np.ndarray:
    """Eq. (17) solved: zeta'' = M_L^-1 (L^T (u - d^1) - C_L zeta' - G_L) (3,)."""
    f = u if d1 is None else u - d1
    return np.linalg.solve(red.ML, red.L.T @ f - red.CL @ red.zetad - red.GL)


def drift_acceleration(red: Reduced) -> np.ndarray:
    """The Pinocchio acceleration v' (7,) that keeps both constraints when zeta'' = 0: W' zeta'."""
    return red.Wd @ red.zetad


def force_bias(red: Reduced) -> float:
    """The term of note E5, (J^1 J^1T)^-1 J^1 (C^1 zeta' + G^1) (N): the printed force laws' offset times (1 + K_f)."""
    return float(red.J1 @ red.h1) / float(red.J1 @ red.J1)


def torque(red: Reduced, u: np.ndarray) -> np.ndarray:
    """tau = (B^1)^-1 u (4,) (N m), in the joint order (wheel_R, wheel_L, theta1, theta2)."""
    return red.B1inv @ u


def manifold_rates(reduction: Reduction, q: np.ndarray, zetad: np.ndarray) -> np.ndarray:
    """Nominal rates q' (7,) on both manifolds for ``zeta'`` (3,) at ``q`` (7,): x' = -tan(theta) y', rolling
    wheels, theta_2' = the dependent rate of eq. (14)."""
    o = reduction.evaluate(q, zetad)
    qd = np.empty(7)
    qd[1], qd[2], qd[5], qd[6] = o.xid
    qd[0] = -math.tan(q[2]) * qd[1]
    qd[3], qd[4] = o.v[3], o.v[4]
    return qd
