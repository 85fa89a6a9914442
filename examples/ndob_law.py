"""A user's law, written only against mobman-mj's public interface: computed torque on the reduced dynamics
with Chen's nonlinear disturbance observer (NDOB), and the seed's force law.

Reduced dynamics (seed (16)-(17); zeta (nz,), nz = 1 + n for an arm of n joints, the law built for the robot's
``dims``) with an unknown lumped disturbance ``d`` (nz,) (model error, base force, payload):

    M_L zeta'' + C_L zeta' + G_L + d = L^T u

Computed torque (the nominal M_L, C_L, G_L; ``d_hat`` from the observer):

    L^T u_a = M_L (zeta_ref'' - K_vel e' - K_pos e) + C_L zeta' + G_L + d_hat

NDOB (W.-H. Chen, D. J. Ballance, P. J. Gawthrop, J. O'Reilly, "A nonlinear disturbance observer for robotic
manipulators", IEEE Trans. Ind. Electron. 47(4), 2000), written for ``d`` on the left-hand side: with
``p(zeta') = c zeta'`` and ``Lo = c M_L^-1`` (c (nz,) in N s/m, N m s/rad; Lo (nz, nz) in 1/s),

    z' = -Lo z + Lo (C_L zeta' + G_L - L^T u - p(zeta')),     -d_hat = z + p(zeta')

so that ``d_hat' = Lo (d - d_hat)`` whatever ``d``'s cause. Defaults (measured on the paper scenario, from
E7's state with its 1.5 m/s start-up error): K_pos = 4, K_vel = 4 (critically damped at 2 rad/s), c = 100.
Stiffer (K_pos = 9, K_vel = 6) or a faster observer (c = 200) drives the tip more than 1 cm into the surface
in the first 0.25 s and the run aborts; c = 20 or 50 completes with a larger tail error. ``L^T u`` is the
motion part applied over the last control step; z is integrated at the control step (explicit Euler).

Force: the seed's model-based law (25), ``u_b = Z L^{+T} M_L zeta_ref'' + lambda_ref - K_f e_lambda``.

Run it (the scenario file beside this one names it as ``ndob_law.py:NDOBComputedTorque``)::

    mobman compare ndob.toml --no-record
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from mobman_mj import Controller, Gains, dot, gain, matvec, spd_inverse


@dataclass(frozen=True)
class NDOBGains(Gains):
    """Per-coordinate gains: a number (every zeta coordinate) or a list of nz."""

    K_pos: float | tuple[float, ...] = gain(
        4.0, per_coordinate=True, unit="1/s^2", minimum=0.0, strict=True, doc="stiffness: e'' + K_vel e' + K_pos e = 0"
    )
    K_vel: float | tuple[float, ...] = gain(
        4.0, per_coordinate=True, unit="1/s", minimum=0.0, doc="damping of the error"
    )
    observer: float | tuple[float, ...] = gain(
        100.0, per_coordinate=True, unit="N s/m, N m s/rad", minimum=0.0, strict=True,
        doc="c of p(zeta') = c zeta' (rate c/M_L)",
    )  # fmt: skip
    K_f: float = gain(0.5, unit="1", minimum=0.0, doc="u_b per N of force error (the seed's)")
    K_fi: float = gain(0.0, unit="1/s", minimum=0.0, doc="on the integral of the force error")
    compensate_bias: bool = gain(False, unit="", doc="the nominal force-bias compensation instead of (25)'s")


class NDOBComputedTorque(Controller):
    name = "ndob_computed_torque"
    summary = "computed torque on the reduced dynamics + Chen's nonlinear disturbance observer, seed force law"
    Gains = NDOBGains
    reports: ClassVar[dict[str, int | str]] = {"d_hat": "nz"}  # the disturbance estimate (N, N m), rows, recording

    def __init__(self, gains: NDOBGains | None = None, **overrides):
        super().__init__(gains, **overrides)  # overrides may hold dims=, the robot (default: the seed's 2-link)
        g, nz = self.gains, self.dims.nz  # the gains sized for the robot: tuples of nz
        self._Kpos, self._Kvel, self._c = np.array(g.K_pos), np.array(g.K_vel), np.array(g.observer)
        self.z = np.zeros(nz)  # the observer's state (N, N m)
        self.d_hat = np.zeros(nz)  # the disturbance estimate (N, N m)
        self._LTua_applied = np.zeros(nz)

    @staticmethod
    def _mv(A: np.ndarray, x: np.ndarray) -> np.ndarray:
        """A x (rows of A,), summed in a fixed order."""
        y = np.empty(A.shape[0])
        matvec(A, np.ascontiguousarray(x), y)
        return y

    def reset(self) -> None:
        super().reset()
        self.z[:] = 0.0
        self.d_hat[:] = 0.0
        self._LTua_applied[:] = 0.0

    def law(self, inp):
        # the products and the inverse in a fixed order (mobman_mj.fixed_order), not NumPy's @ and linalg: those go
        # to a BLAS whose kernel, and so whose last bits, depend on the CPU
        red, nz = inp.red, self.dims.nz
        p = self._c * inp.zeta_dot
        ML_inv = np.empty((nz, nz))
        if not spd_inverse(red.ML, ML_inv):
            raise ArithmeticError("the nominal M_L is not positive definite")
        Lo = self._c[:, None] * ML_inv  # c M_L^-1 (nz, nz), 1/s
        h = self._mv(red.CL, inp.zeta_dot) + red.GL
        self.z += inp.dt * self._mv(Lo, h - self._LTua_applied - p - self.z)
        self.d_hat[:] = -(self.z + p)
        self.report("d_hat")[:] = self.d_hat
        v = inp.zeta_ref_ddot - self._Kvel * self.e_dot - self._Kpos * self.e
        LTua = self._mv(red.ML, v) + h + self.d_hat
        self._LTua_applied[:] = LTua
        ub = self.force_feedback(inp, LTua)
        if not self.gains.compensate_bias:
            ub += dot(red.Z, self._mv(red.Lpt, self._mv(red.ML, inp.zeta_ref_ddot)))  # (25)
        return LTua, ub
