"""Robust control, seed eqs. (33)-(34) with notes E2 and E4.

    Psi_r = [||zeta_r''||, ||zeta_r'||, ||zeta'|| ||zeta_r'||, 1, 1]          (E2)
    Phi_r = C_r^T Psi_r
    L^T u_a = -K_p r - K_i int(r) - r Phi_r^2 / (||r|| Phi_r + delta)          (33)
    u_b = c_1 chi/(chi + delta) Z* L^{+T} zeta_ref'' + lambda_ref - K_f e_lambda,
    chi = c_1 ||Z* L^{+T}||                                                     (34), E4

with ``C_r`` the known bounds of Assumption 3.2, ``delta(t) = max(delta_scale / (1 + t)^2, delta_floor)``
(Assumption 3.3, note E12) and ``Z*`` from the nominal model. Compiled; its plain NumPy reference is
``tests/reference_laws.py``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba

from mobman_mj.controllers.base import (
    N_ESTIMATES,
    PF_COMP,
    SF_PSI,
    SF_R,
    SF_REP_C,
    SF_REP_DELTA,
    SF_REP_LTUA,
    SF_TMP_XI,
    SF_TMP_Z,
    CompiledLaw,
    ControlInput,
    Vanishing,
    k_feedback,
    k_finish,
    k_force_feedback,
    k_force_feedforward,
    k_psi_r,
    k_signals,
)
from mobman_mj.controllers.gains import MotionForceGains, gain
from mobman_mj.fixed_order import dot
from mobman_mj.reduction import field_vec


@dataclass(frozen=True)
class RobustGains(MotionForceGains):
    bounds: tuple[float, ...] = gain(
        1.0, length=N_ESTIMATES, unit="units of each bound", minimum=0.0, doc="C_r = [c_1 .. c_5] (seed: ones)"
    )
    delta_scale: float = gain(
        1.0, unit="N, N m", minimum=0.0, strict=True, doc="boundary layer at t = 0: delta_scale / (1 + t)^2"
    )
    delta_floor: float = gain(0.0, unit="N, N m", minimum=0.0, doc="lower bound of delta (note E12; seed: 0)")


class Robust(CompiledLaw):
    name = "robust"
    summary = "seed (33)-(34): known bounds C_r, boundary layer delta(t) (E2, E4)"
    Gains = RobustGains
    param_names = ("bounds",)

    def __init__(self, gains=None, **overrides):
        super().__init__(gains, **overrides)
        self.delta = Vanishing(scale=self.gains.delta_scale, floor=self.gains.delta_floor)
        self.psi = self._field("psi", N_ESTIMATES)

    def kernel_step(self, inp: ControlInput) -> None:
        red = inp.red
        _step(inp.dt, inp.lambda_h, inp.lambda_ref, inp.zeta, inp.zeta_dot, inp.zeta_ref, inp.zeta_ref_dot,
              inp.zeta_ref_ddot, red.w, red.o, self._p, self._s, self._ix, self.delta(inp.t))  # fmt: skip


PF_BOUNDS = Robust.param_index("bounds")


@numba.njit(cache=True)
def _step(dt, lam, lamd, zeta, zetad, zd, zd1, zd2, redw, ro, p, s, ix, delta):
    nz = zeta.shape[0]
    k_signals(zeta, zetad, zd, zd1, zd2, redw, ro, p, s, ix)
    k_psi_r(s, ix, zetad)
    C = field_vec(p, ix, PF_BOUNDS, N_ESTIMATES)
    Phi = dot(C, field_vec(s, ix, SF_PSI, N_ESTIMATES))
    r = field_vec(s, ix, SF_R, nz)
    nr = math.sqrt(dot(r, r))
    k = Phi * Phi / (nr * Phi + delta)
    LTua = field_vec(s, ix, SF_REP_LTUA, nz)
    for i in range(nz):
        LTua[i] = k_feedback(p, s, ix, i) - r[i] * k
    ub = k_force_feedback(lam, lamd, redw, ro, p, s, ix, LTua, field_vec(s, ix, SF_TMP_XI, nz + 1))
    if p[ix[PF_COMP]] == 0.0:
        ub += k_force_feedforward(redw, ro, zd2, C[0], delta, field_vec(s, ix, SF_TMP_Z, nz))
    rc = field_vec(s, ix, SF_REP_C, N_ESTIMATES)
    for i in range(N_ESTIMATES):
        rc[i] = C[i]
    s[ix[SF_REP_DELTA]] = delta
    k_finish(dt, lam, lamd, redw, ro, s, ix, ub, nz)
