"""Robust control, seed eqs. (33)-(34) with notes E2 and E4.

    Psi_r = [||zeta_r''||, ||zeta_r'||, ||zeta'|| ||zeta_r'||, 1, 1]          (E2)
    Phi_r = C_r^T Psi_r
    L^T u_a = -K_p r - K_i int(r) - r Phi_r^2 / (||r|| Phi_r + delta)          (33)
    u_b = c_1 chi/(chi + delta) Z* L^{+T} zeta_d'' + lambda_hd - K_f e_lambda,
    chi = c_1 ||Z* L^{+T}||                                                     (34), E4

with ``C_r`` the known bounds of Assumption 3.2 and ``Z*`` from the nominal model.
``law`` is the plain NumPy form; ``_kernel`` the compiled one ``compute`` runs (the same arithmetic).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numba
import numpy as np

from mobman_mj.blas import dot
from mobman_mj.controllers.base import (
    D_C,
    D_DELTA,
    D_LTUA,
    N_ESTIMATES,
    P_COMP,
    P_LAW,
    S_PSI,
    S_R,
    S_TMP,
    ControlInput,
    Controller,
    ForceGains,
    MotionGains,
    Vanishing,
    _vec,
    k_feedback,
    k_finish,
    k_force_feedback,
    k_force_feedforward,
    k_psi_r,
    k_signals,
)


def psi_r(zr2: np.ndarray, zr1: np.ndarray, zetad: np.ndarray, out: np.ndarray) -> np.ndarray:
    """Psi_r (5,) of note E2."""
    n1 = math.sqrt(float(zr1 @ zr1))
    out[0] = math.sqrt(float(zr2 @ zr2))
    out[1] = n1
    out[2] = math.sqrt(float(zetad @ zetad)) * n1
    out[3] = 1.0
    out[4] = 1.0
    return out


def force_feedforward(inp: ControlInput, c1: float, delta: float) -> float:
    """E4: c_1 chi / (chi + delta) Z L^{+T} zeta_d'' with chi = c_1 ||Z L^{+T}|| (N)."""
    red = inp.red
    zl = red.Z @ red.Lpt  # (3,)
    chi = c1 * math.sqrt(float(zl @ zl))
    return c1 * chi / (chi + delta) * float(zl @ inp.zeta_d2)


@dataclass(frozen=True)
class RobustParams:
    """bounds: C_r = [c_1 .. c_5] of Assumption 3.2 (units of each bound), > 0 (c_5 >= 0); seed all ones.
    delta: the boundary layer delta(t) (Assumption 3.3), N or N m."""

    bounds: tuple[float, ...] = (1.0,) * N_ESTIMATES
    delta: Vanishing = field(default_factory=Vanishing)

    def __post_init__(self) -> None:
        object.__setattr__(self, "bounds", _vec("bounds", self.bounds, N_ESTIMATES))


@numba.njit(cache=True)
def _step(dt, lam, lamd, zeta, zetad, zd, zd1, zd2, redw, p, s, delta):
    k_signals(zeta, zetad, zd, zd1, zd2, p, s)
    k_psi_r(s, zetad)
    C = p[P_LAW : P_LAW + N_ESTIMATES]
    Phi = dot(C, s[S_PSI : S_PSI + N_ESTIMATES])
    r = s[S_R : S_R + 3]
    nr = math.sqrt(dot(r, r))
    k = Phi * Phi / (nr * Phi + delta)
    LTua = s[D_LTUA : D_LTUA + 3]
    for i in range(3):
        LTua[i] = k_feedback(p, s, i) - r[i] * k
    ub = k_force_feedback(lam, lamd, redw, p, s, LTua, s[S_TMP : S_TMP + 4])
    if p[P_COMP] == 0.0:
        ub += k_force_feedforward(redw, zd2, C[0], delta, s[S_TMP + 4 : S_TMP + 7])
    for i in range(N_ESTIMATES):
        s[D_C + i] = C[i]
    s[D_DELTA] = delta
    k_finish(dt, lam, lamd, redw, s, ub)


class Robust(Controller):
    name = "robust"
    _has_kernel = True

    def __init__(
        self, motion: MotionGains | None = None, force: ForceGains | None = None, params: RobustParams | None = None
    ):
        super().__init__(motion or MotionGains(), force or ForceGains())
        self.params = params or RobustParams()
        self._C = np.array(self.params.bounds)
        self._p[P_LAW : P_LAW + N_ESTIMATES] = self._C
        self.psi = self._s[S_PSI : S_PSI + N_ESTIMATES]

    def law(self, inp: ControlInput, dt: float) -> tuple[np.ndarray, float]:
        delta = self.params.delta(inp.t)
        psi_r(self.zr2, self.zr1, inp.zetad, self.psi)
        Phi = float(self._C @ self.psi)
        nr = math.sqrt(float(self.r @ self.r))
        LTua = self.feedback() - self.r * (Phi * Phi / (nr * Phi + delta))
        ub = self.force_feedback(inp, LTua)
        if not self.force.compensate_bias:
            ub += force_feedforward(inp, self._C[0], delta)
        self.diag.c_hat[:] = self._C
        self.diag.delta = delta
        return LTua, ub

    def _kernel(self, inp: ControlInput, dt: float) -> None:
        _step(dt, inp.lambda_h, inp.lambda_hd, inp.zeta, inp.zetad, inp.zeta_d, inp.zeta_d1, inp.zeta_d2,
              inp.red.w, self._p, self._s, self.params.delta(inp.t))  # fmt: skip
