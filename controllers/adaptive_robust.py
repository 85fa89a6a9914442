"""Adaptive robust control, seed eqs. (38)-(41) with notes E2-E4 and E12.

    L^T u_a = [Phi^] - K_p r - K_i int(r) - sum_i r c_i Psi_i^2 / (||r|| Psi_i + delta_i)      (38)
    c_i' = -omega_i c_i + gamma_i Psi_i^2 ||r||^2 / (||r|| Psi_i + delta_i)             (40), E3
    u_b = c_1 chi/(chi + delta_1) Z^ L^{+T} zeta_ref'' + lambda_ref - K_f e_lambda,
    chi = c_1 ||Z^ L^{+T}||                                                              (39), (41), E4

The adaptation is integrated at the control step, implicit in the leakage and
explicit in the drive: ``c_{k+1} = (c_k + dt g_k) / (1 + dt omega_k)``, which
keeps ``c >= 0`` and is stable for any ``dt`` (the torque at step k uses c_k).
Seed: ``delta_i = omega_i = 1/(1+t)^2``, ``C_r(0) = 1``, ``Gamma = 2.5``.

``[Phi^]`` is an option (``feedforward``, off in the seed's law): the
nominal model's ``Phi^ = M^_L zeta_r'' + C^_L zeta_r' + G^_L`` of (26). The proof of
Theorem 3.3 then holds with ``mu`` replaced by ``mu - Phi^``, so the bounds ``c_i`` have
to cover only the model's error instead of the whole of ``mu``. Without it the
bound ``c^T Psi_r`` must exceed ``||mu||``, whose y entry grows with
``M_L[0, 0] ~ sec^2(theta)`` (12 kg at theta = 0, 42 kg at |theta| = 1 rad), while
``Psi_r`` does not depend on theta; where it falls short, r leaves the boundary
layer and only ``K_p r`` is left to hold it.

Compiled; its plain NumPy reference is ``tests/reference_laws.py``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba

from mobman_mj.blas import dot
from mobman_mj.controllers.base import (
    N_ESTIMATES,
    P_COMP,
    S_CHAT,
    S_PHI,
    S_PSI,
    S_R,
    S_REP_C,
    S_REP_DELTA,
    S_REP_LTUA,
    S_TMP,
    S_W,
    CompiledLaw,
    ControlInput,
    Vanishing,
    k_feedback,
    k_finish,
    k_force_feedback,
    k_force_feedforward,
    k_phi_m,
    k_psi_r,
    k_signals,
)
from mobman_mj.controllers.gains import MotionForceGains, gain


@dataclass(frozen=True)
class AdaptiveRobustGains(MotionForceGains):
    c0: tuple[float, ...] = gain(1.0, length=N_ESTIMATES, unit="units of each bound", minimum=0.0,
                                 doc="initial estimates C_r(0) (seed: ones)")  # fmt: skip
    gamma: tuple[float, ...] = gain(2.5, length=N_ESTIMATES, unit="1", minimum=0.0, strict=True,
                                    doc="adaptation gains Gamma (seed: 2.5)")  # fmt: skip
    delta_scale: float = gain(1.0, unit="N, N m", minimum=0.0, strict=True,
                              doc="boundary layer at t = 0: delta_scale / (1 + t)^2")  # fmt: skip
    delta_floor: float = gain(0.0, unit="N, N m", minimum=0.0, doc="lower bound of delta (note E12; seed: 0)")
    omega_scale: float = gain(1.0, unit="1/s", minimum=0.0, strict=True,
                              doc="leakage at t = 0: omega_scale / (1 + t)^2")  # fmt: skip
    omega_floor: float = gain(0.0, unit="1/s", minimum=0.0, doc="lower bound of the leakage (note E12; seed: 0)")
    feedforward: bool = gain(False, unit="", doc="add the nominal Phi^ of (26) to L^T u_a (seed: false)")


class AdaptiveRobust(CompiledLaw):
    name = "adaptive_robust"
    summary = "seed (38)-(41): adapted bounds c_i, leakage omega(t) (E2-E4)"
    Gains = AdaptiveRobustGains
    param_fields = (("gamma", N_ESTIMATES), ("feedforward", 1))

    def __init__(self, gains=None, **overrides):
        super().__init__(gains, **overrides)
        g = self.gains
        self.delta = Vanishing(scale=g.delta_scale, floor=g.delta_floor)
        self.omega = Vanishing(scale=g.omega_scale, floor=g.omega_floor)
        s = self._s
        self.c_hat = s[S_CHAT : S_CHAT + N_ESTIMATES]
        self.c_hat[:] = g.c0
        self.psi = s[S_PSI : S_PSI + N_ESTIMATES]
        self.Phi_m = s[S_PHI : S_PHI + 3]

    def reset(self) -> None:
        super().reset()
        self.c_hat[:] = self.gains.c0

    def kernel_step(self, inp: ControlInput) -> None:
        t = inp.t
        _step(inp.dt, inp.lambda_h, inp.lambda_ref, inp.zeta, inp.zeta_dot, inp.zeta_ref, inp.zeta_ref_dot,
              inp.zeta_ref_ddot, inp.red.w, self._p, self._s, self.delta(t), self.omega(t))  # fmt: skip


_PO = AdaptiveRobust.param_offsets()
P_GAMMA, P_FF = _PO["gamma"], _PO["feedforward"]


@numba.njit(cache=True)
def _step(dt, lam, lamd, zeta, zetad, zd, zd1, zd2, redw, p, s, delta, omega):
    k_signals(zeta, zetad, zd, zd1, zd2, p, s)
    k_psi_r(s, zetad)
    psi = s[S_PSI : S_PSI + N_ESTIMATES]
    w = s[S_W : S_W + N_ESTIMATES]
    r = s[S_R : S_R + 3]
    nr = math.sqrt(dot(r, r))
    # w_i = Psi_i^2 / (||r|| Psi_i + delta_i)
    for i in range(N_ESTIMATES):
        w[i] = psi[i] * psi[i] / (nr * psi[i] + delta)
    c = s[S_CHAT : S_CHAT + N_ESTIMATES]
    cw = dot(c, w)
    LTua = s[S_REP_LTUA : S_REP_LTUA + 3]
    for i in range(3):
        LTua[i] = k_feedback(p, s, i) - r[i] * cw
    if p[P_FF] != 0.0:
        phi = s[S_PHI : S_PHI + 3]
        k_phi_m(redw, s, phi)
        for i in range(3):
            LTua[i] += phi[i]
    ub = k_force_feedback(lam, lamd, redw, p, s, LTua, s[S_TMP : S_TMP + 4])
    if p[P_COMP] == 0.0:
        ub += k_force_feedforward(redw, zd2, c[0], delta, s[S_TMP + 4 : S_TMP + 7])
    for i in range(N_ESTIMATES):
        s[S_REP_C + i] = c[i]
    s[S_REP_DELTA] = delta
    # (40) with E3, integrated over dt (see module docstring)
    nr2 = nr * nr
    den = 1.0 + dt * omega
    for i in range(N_ESTIMATES):
        c[i] = (c[i] + dt * p[P_GAMMA + i] * w[i] * nr2) / den
    k_finish(dt, lam, lamd, redw, s, ub)
