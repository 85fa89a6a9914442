"""Robust control, seed eqs. (33)-(34) with notes E2 and E4.

    Psi_r = [||zeta_r''||, ||zeta_r'||, ||zeta'|| ||zeta_r'||, 1, 1]          (E2)
    Phi_r = C_r^T Psi_r
    L^T u_a = -K_p r - K_i int(r) - r Phi_r^2 / (||r|| Phi_r + delta)          (33)
    u_b = c_1 chi/(chi + delta) Z* L^{+T} zeta_d'' + lambda_hd - K_f e_lambda,
    chi = c_1 ||Z* L^{+T}||                                                     (34), E4

with ``C_r`` the known bounds of Assumption 3.2 and ``Z*`` from the nominal model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from controllers.base import N_ESTIMATES, ControlInput, Controller, ForceGains, MotionGains, Vanishing, _vec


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


class Robust(Controller):
    name = "robust"

    def __init__(
        self, motion: MotionGains | None = None, force: ForceGains | None = None, params: RobustParams | None = None
    ):
        super().__init__(motion or MotionGains(), force or ForceGains())
        self.params = params or RobustParams()
        self._C = np.array(self.params.bounds)
        self.psi = np.zeros(N_ESTIMATES)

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
