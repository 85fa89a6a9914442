"""Plain NumPy references of the compiled built-in laws, written against the public ``Controller`` interface.

Each ``Ref<Law>`` implements ``law`` with NumPy as the seed prints it (with the notes' readings); the compiled
law of the same gains must give the same torques, report and estimates bit for bit (test_controllers.py),
as MuJoCo's rollout test keeps its Python reference. They double as examples of NumPy-only laws.
"""

from __future__ import annotations

import math

import numpy as np

from mobman_mj import controllers
from mobman_mj.controllers.base import ControlInput, Controller, Vanishing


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
    """E4: c_1 chi / (chi + delta) Z L^{+T} zeta_ref'' with chi = c_1 ||Z L^{+T}|| (N)."""
    red = inp.red
    zl = red.Z @ red.Lpt  # (3,)
    chi = c1 * math.sqrt(float(zl @ zl))
    return c1 * chi / (chi + delta) * float(zl @ inp.zeta_ref_ddot)


class RefModelBased(Controller):
    """(24)-(26) with E1."""

    name = "ref_model_based"
    Gains = controllers.ModelBased.Gains

    def law(self, inp):
        red = inp.red
        self.Phi_m = red.ML @ self.zeta_r_ddot + red.CL @ self.zeta_r_dot + red.GL
        LTua = self.Phi_m + self.feedback()
        ub = self.force_feedback(inp, LTua)
        if not self.gains.compensate_bias:
            ub += float(red.Z @ (red.Lpt @ (red.ML @ inp.zeta_ref_ddot)))  # chi_m zeta_ref''   (25)
        return LTua, ub


class RefRobust(Controller):
    """(33)-(34) with E2, E4."""

    name = "ref_robust"
    Gains = controllers.Robust.Gains

    def __init__(self, gains=None, **overrides):
        super().__init__(gains, **overrides)
        self.delta = Vanishing(scale=self.gains.delta_scale, floor=self.gains.delta_floor)
        self._C = np.array(self.gains.bounds)
        self.psi = np.zeros(5)

    def law(self, inp):
        delta = self.delta(inp.t)
        psi_r(self.zeta_r_ddot, self.zeta_r_dot, inp.zeta_dot, self.psi)
        Phi = float(self._C @ self.psi)
        nr = math.sqrt(float(self.r @ self.r))
        LTua = self.feedback() - self.r * (Phi * Phi / (nr * Phi + delta))
        ub = self.force_feedback(inp, LTua)
        if not self.gains.compensate_bias:
            ub += force_feedforward(inp, self._C[0], delta)
        self.diag.c_hat[:] = self._C
        self.diag.delta = delta
        return LTua, ub


class RefAdaptiveRobust(Controller):
    """(38)-(41) with E2-E4, the adaptation integrated as the module docstring of adaptive_robust.py says."""

    name = "ref_adaptive_robust"
    Gains = controllers.AdaptiveRobust.Gains

    def __init__(self, gains=None, **overrides):
        super().__init__(gains, **overrides)
        g = self.gains
        self.delta = Vanishing(scale=g.delta_scale, floor=g.delta_floor)
        self.omega = Vanishing(scale=g.omega_scale, floor=g.omega_floor)
        self.c_hat = np.array(g.c0)
        self._gamma = np.array(g.gamma)
        self.psi = np.zeros(5)
        self._w = np.zeros(5)

    def reset(self):
        super().reset()
        self.c_hat[:] = self.gains.c0

    def law(self, inp):
        delta, omega = self.delta(inp.t), self.omega(inp.t)
        psi = psi_r(self.zeta_r_ddot, self.zeta_r_dot, inp.zeta_dot, self.psi)
        nr = math.sqrt(float(self.r @ self.r))
        np.divide(psi * psi, nr * psi + delta, out=self._w)  # w_i = Psi_i^2 / (||r|| Psi_i + delta_i)
        c = self.c_hat
        LTua = self.feedback() - self.r * float(c @ self._w)
        if self.gains.feedforward:
            red = inp.red
            LTua += red.ML @ self.zeta_r_ddot + red.CL @ self.zeta_r_dot + red.GL
        ub = self.force_feedback(inp, LTua)
        if not self.gains.compensate_bias:
            ub += force_feedforward(inp, float(c[0]), delta)
        self.diag.c_hat[:] = c
        self.diag.delta = delta
        c += inp.dt * self._gamma * self._w * (nr * nr)  # (40) with E3
        c /= 1.0 + inp.dt * omega
        return LTua, ub


class RefAdaptiveRobustPlus(RefAdaptiveRobust):
    name = "ref_adaptive_robust_plus"
    Gains = controllers.AdaptiveRobustPlus.Gains


class RefPD(Controller):
    name = "ref_pd"
    Gains = controllers.PD.Gains

    def law(self, inp):
        LTua = inp.red.GL - np.array(self.gains.K_pd) * self.e - np.array(self.gains.K_dd) * self.e_dot
        return LTua, self.force_feedback(inp, LTua)


#: the reference of each compiled built-in law, by its name (a new compiled built-in adds its reference here;
#: tests/test_controllers.py fails for a compiled law without one)
REFERENCES: dict[str, type[Controller]] = {
    "model_based": RefModelBased,
    "robust": RefRobust,
    "adaptive_robust": RefAdaptiveRobust,
    "adaptive_robust_plus": RefAdaptiveRobustPlus,
    "pd": RefPD,
}
