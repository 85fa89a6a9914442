"""Exact trajectories on both manifolds, shared by the reduction's tests (``test_reduction.py``: the 2-link robot;
``test_reduction_n.py``: n joints).

zeta(t) (nz,) is prescribed in closed form, ``zeta0 + amp sin(omega t + phase) + rate t``; the planar coordinate
not in zeta is the integral of the nonholonomic constraint (x' = -tan(theta) y' for a platform facing +y,
y' = tan(theta) x' facing +x), the wheel angles the integrals of the rolling rates (40-point Gauss-Legendre
quadrature, accurate to rounding), and the dependent coordinate solves h(q(t)) = 0
(``Reduction.solve_dependent``). Sizes and the coordinates' places come from the reduction's ``dims``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mobman_mj.reduction import Reduction

_GL_X, _GL_W = np.polynomial.legendre.leggauss(40)


def integral(f, t: float) -> np.ndarray:
    """int_0^t f(s) ds by 40-point Gauss-Legendre (f vectorised, smooth on [0, t])."""
    s = 0.5 * t * (_GL_X + 1.0)
    return 0.5 * t * (f(s) @ _GL_W)


@dataclass
class Trajectory:
    """zeta(t) = zeta0 + amp sin(omega t + phase) + rate t (nz each; m, rad), and the q(t) (5 + n,) that realises
    it on the reduction's robot. ``q0``: the state at t = 0 (the planar coordinate not in zeta and the wheels are
    integrated from it; its dependent coordinate is Newton's first guess)."""

    red: Reduction
    q0: np.ndarray
    zeta0: np.ndarray
    amp: np.ndarray
    omega: np.ndarray
    phase: np.ndarray
    rate: np.ndarray = field(default=None)  # (None: zeros)

    def __post_init__(self) -> None:
        if self.rate is None:
            self.rate = np.zeros(self.red.dims.nz)

    def zeta(self, t):
        t = np.asarray(t, dtype=float)[..., None]
        return self.zeta0 + self.amp * np.sin(self.omega * t + self.phase) + self.rate * t

    def zetad(self, t):
        t = np.asarray(t, dtype=float)[..., None]
        return self.amp * self.omega * np.cos(self.omega * t + self.phase) + self.rate

    def _platform_rates(self, s: np.ndarray) -> np.ndarray:
        """(the other planar coordinate's rate, phi_R', phi_L') (3, len(s)) from the constraints."""
        z, zd = self.zeta(s), self.zetad(s)
        g = self.red.geometry
        l, r = g.half_axle_m, g.wheel_radius_m
        fwd = zd[:, 0] / np.cos(z[:, 1])  # the forward speed
        other = -np.tan(z[:, 1]) * zd[:, 0] if self.red.dims.along == "y" else np.tan(z[:, 1]) * zd[:, 0]
        return np.stack([other, (fwd + l * zd[:, 1]) / r, (fwd - l * zd[:, 1]) / r])

    def q(self, t: float) -> np.ndarray:
        d = self.red.dims
        other = 0 if d.along == "y" else 1
        q = self.q0.copy()
        q[[other, 3, 4]] += integral(self._platform_rates, t)
        q[d.zeta_q] = self.zeta(t)
        q[5 + d.dependent] = self.red.solve_dependent(q)
        return q

    def state(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(q (5 + n,), zeta' (nz,)) at t."""
        return self.q(t), self.zetad(t)
