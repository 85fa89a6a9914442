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

from mobman_mj.blas import dot
from mobman_mj.controllers.base import (
    N_ESTIMATES,
    P_COMP,
    S_PSI,
    S_R,
    S_REP_C,
    S_REP_DELTA,
    S_REP_LTUA,
    S_TMP,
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
    param_fields = (("bounds", N_ESTIMATES),)

    def __init__(self, gains=None, **overrides):
        super().__init__(gains, **overrides)
        self.delta = Vanishing(scale=self.gains.delta_scale, floor=self.gains.delta_floor)
        self.psi = self._s[S_PSI : S_PSI + N_ESTIMATES]

    def kernel_step(self, inp: ControlInput) -> None:
        _step(inp.dt, inp.lambda_h, inp.lambda_ref, inp.zeta, inp.zeta_dot, inp.zeta_ref, inp.zeta_ref_dot,
              inp.zeta_ref_ddot, inp.red.w, self._p, self._s, self.delta(inp.t))  # fmt: skip


P_BOUNDS = Robust.param_offsets()["bounds"]


@numba.njit(cache=True)
def _step(dt, lam, lamd, zeta, zetad, zd, zd1, zd2, redw, p, s, delta):
    k_signals(zeta, zetad, zd, zd1, zd2, p, s)
    k_psi_r(s, zetad)
    C = p[P_BOUNDS : P_BOUNDS + N_ESTIMATES]
    Phi = dot(C, s[S_PSI : S_PSI + N_ESTIMATES])
    r = s[S_R : S_R + 3]
    nr = math.sqrt(dot(r, r))
    k = Phi * Phi / (nr * Phi + delta)
    LTua = s[S_REP_LTUA : S_REP_LTUA + 3]
    for i in range(3):
        LTua[i] = k_feedback(p, s, i) - r[i] * k
    ub = k_force_feedback(lam, lamd, redw, p, s, LTua, s[S_TMP : S_TMP + 4])
    if p[P_COMP] == 0.0:
        ub += k_force_feedforward(redw, zd2, C[0], delta, s[S_TMP + 4 : S_TMP + 7])
    for i in range(N_ESTIMATES):
        s[S_REP_C + i] = C[i]
    s[S_REP_DELTA] = delta
    k_finish(dt, lam, lamd, redw, s, ub)
