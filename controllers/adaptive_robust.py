"""Adaptive robust control, seed eqs. (38)-(41) with notes E2-E4 and E12.

    L^T u_a = [Phi^] - K_p r - K_i int(r) - sum_i r c_i Psi_i^2 / (||r|| Psi_i + delta_i)      (38)
    c_i' = -omega_i c_i + gamma_i Psi_i^2 ||r||^2 / (||r|| Psi_i + delta_i)             (40), E3
    u_b = c_1 chi/(chi + delta_1) Z^ L^{+T} zeta_d'' + lambda_hd - K_f e_lambda,
    chi = c_1 ||Z^ L^{+T}||                                                              (39), (41), E4

The adaptation is integrated at the control step, implicit in the leakage and
explicit in the drive: ``c_{k+1} = (c_k + dt g_k) / (1 + dt omega_k)``, which
keeps ``c >= 0`` and is stable for any ``dt`` (the torque at step k uses c_k).
Seed: ``delta_i = omega_i = 1/(1+t)^2``, ``C_r(0) = 1``, ``Gamma = 2.5``.

``[Phi^]`` is an option (``AdaptiveParams.feedforward``, off in the seed's law): the
nominal model's ``Phi^ = M^_L zeta_r'' + C^_L zeta_r' + G^_L`` of (26). The proof of
Theorem 3.3 then holds with ``mu`` replaced by ``mu - Phi^``, so the bounds ``c_i`` have
to cover only the model's error instead of the whole of ``mu``. Without it the
bound ``c^T Psi_r`` must exceed ``||mu||``, whose y entry grows with
``M_L[0, 0] ~ sec^2(theta)`` (12 kg at theta = 0, 42 kg at |theta| = 1 rad), while
``Psi_r`` does not depend on theta; where it falls short, r leaves the boundary
layer and only ``K_p r`` is left to hold it.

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
    S_CHAT,
    S_PHI,
    S_PSI,
    S_R,
    S_TMP,
    S_W,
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
    k_phi_m,
    k_psi_r,
    k_signals,
)
from mobman_mj.controllers.robust import force_feedforward, psi_r
from mobman_mj.errors import InvalidParameterError


@dataclass(frozen=True)
class AdaptiveParams:
    """c0: initial estimates C_r(0) (5,), >= 0; gamma: adaptation gains Gamma (5,), > 0;
    delta: boundary layers delta_i(t); omega: leakage omega_i(t) (1/s). Seed: ones, 2.5, 1/(1+t)^2.
    feedforward: add the nominal model's Phi^ = M^_L zeta_r'' + C^_L zeta_r' + G^_L to L^T u_a, so
        that the adaptive bounds cover only the model's error (see the module docstring); off in the seed."""

    c0: tuple[float, ...] = (1.0,) * N_ESTIMATES
    gamma: tuple[float, ...] = (2.5,) * N_ESTIMATES
    delta: Vanishing = field(default_factory=Vanishing)
    omega: Vanishing = field(default_factory=Vanishing)
    feedforward: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "c0", _vec("c0", self.c0, N_ESTIMATES))
        object.__setattr__(self, "gamma", _vec("gamma", self.gamma, N_ESTIMATES, strict=True))
        if not isinstance(self.feedforward, bool):
            raise InvalidParameterError("feedforward", self.feedforward, "must be true or false")


P_FF = P_LAW + N_ESTIMATES  # feedforward flag, after gamma (5,)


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
    LTua = s[D_LTUA : D_LTUA + 3]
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
        s[D_C + i] = c[i]
    s[D_DELTA] = delta
    # (40) with E3, integrated over dt (see module docstring)
    nr2 = nr * nr
    den = 1.0 + dt * omega
    for i in range(N_ESTIMATES):
        c[i] = (c[i] + dt * p[P_LAW + i] * w[i] * nr2) / den
    k_finish(dt, lam, lamd, redw, s, ub)


class AdaptiveRobust(Controller):
    name = "adaptive_robust"
    _has_kernel = True

    def __init__(
        self, motion: MotionGains | None = None, force: ForceGains | None = None, params: AdaptiveParams | None = None
    ):
        super().__init__(motion or MotionGains(), force or ForceGains())
        self.params = params or AdaptiveParams()
        self._gamma = np.array(self.params.gamma)
        self._p[P_LAW : P_LAW + N_ESTIMATES] = self._gamma
        self._p[P_FF] = 1.0 if self.params.feedforward else 0.0
        s = self._s
        self.c_hat = s[S_CHAT : S_CHAT + N_ESTIMATES]
        self.c_hat[:] = self.params.c0
        self.psi = s[S_PSI : S_PSI + N_ESTIMATES]
        self._w = s[S_W : S_W + N_ESTIMATES]
        self.Phi_m = s[S_PHI : S_PHI + 3]

    def reset(self) -> None:
        super().reset()
        self.c_hat[:] = self.params.c0

    def law(self, inp: ControlInput, dt: float) -> tuple[np.ndarray, float]:
        delta = self.params.delta(inp.t)
        omega = self.params.omega(inp.t)
        psi = psi_r(self.zr2, self.zr1, inp.zetad, self.psi)
        nr = math.sqrt(float(self.r @ self.r))
        # w_i = Psi_i^2 / (||r|| Psi_i + delta_i)
        np.divide(psi * psi, nr * psi + delta, out=self._w)
        c = self.c_hat
        LTua = self.feedback() - self.r * float(c @ self._w)
        if self.params.feedforward:
            red = inp.red
            self.Phi_m[:] = red.ML @ self.zr2 + red.CL @ self.zr1 + red.GL
            LTua += self.Phi_m
        ub = self.force_feedback(inp, LTua)
        if not self.force.compensate_bias:
            ub += force_feedforward(inp, float(c[0]), delta)
        self.diag.c_hat[:] = c
        self.diag.delta = delta
        # (40) with E3, integrated over dt (see module docstring)
        c += dt * self._gamma * self._w * (nr * nr)
        c /= 1.0 + dt * omega
        return LTua, ub

    def _kernel(self, inp: ControlInput, dt: float) -> None:
        t = inp.t
        _step(dt, inp.lambda_h, inp.lambda_hd, inp.zeta, inp.zetad, inp.zeta_d, inp.zeta_d1, inp.zeta_d2,
              inp.red.w, self._p, self._s, self.params.delta(t), self.params.omega(t))  # fmt: skip
