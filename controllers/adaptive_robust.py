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

``inertia_metric`` (an option, off in the seed's law) measures r in the nominal
model's metric: ``||r||_M = sqrt(r^T M^_L r)`` in place of ``||r||`` in (38) and (40),
and the robust term ``-M^_L r sum_i c_i Psi_i^2 / (||r||_M Psi_i + delta_i)``. With
``V = r^T M_L r / 2 + ...`` the proof of Theorem 3.3 goes through with the bound read
in the dual norm, ``||mu||_{M^_L^-1} <= c^T Psi_r``: ``r^T mu <= ||r||_M ||mu||_{M^-1}``,
and the robust term gives ``-||r||_M^2 sum_i c_i Psi_i^2 / (||r||_M Psi_i + delta_i) <=
-||r||_M c^T Psi_r + sum_i c_i delta_i``. The printed term applies one gain to every
coordinate; on an arm whose M_L spans orders of magnitude (TIAGo: 67 kg on x, 1e-4
kg m^2 on the wrist roll) a gain that covers the platform's ``mu`` drives the
wrist's discrete loop unstable at the plant's timestep; through M^_L each
coordinate gets the gain its inertia can take.

Its default therefore depends on the robot: off on an arm of two joints (the seed's robot, where the law is
the printed one and its runs keep their numbers), on for an arm of more. Measured on TIAGo (``tiago_table``,
gains ``K_p = { scale_by_inertia = 10 }``): off, the wrist's joints drift (tail RMS 0.23 and 0.29 rad on
arm_5 and arm_6) and the run aborts at 13.5 s, the tip's contact lost; on, it completes, every coordinate's
tail RMS at most 0.0044 m or rad (its force error, 23 N RMS, is the printed force loop's, as for
``model_based`` and ``robust`` there). A new robot's arm, given only inertia-scaled gains, spans its M_L's
orders of magnitude as TIAGo's does, so on is the default that works there; ``inertia_metric = false`` in a
scenario still gives the printed law.

Compiled; its plain NumPy reference is ``tests/reference_laws.py``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba

from mobman_mj.controllers.base import (
    N_ESTIMATES,
    PF_COMP,
    SF_CHAT,
    SF_PHI,
    SF_PSI,
    SF_R,
    SF_REP_C,
    SF_REP_DELTA,
    SF_REP_LTUA,
    SF_TMP_XI,
    SF_TMP_Z,
    SF_TMP_Z2,
    SF_W,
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
from mobman_mj.fixed_order import dot, matvec
from mobman_mj.reduction import R_ML, field_mat, field_vec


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
    inertia_metric: bool | None = gain(
        "false on an arm of 2 joints, true on more", unit="", robot_default=lambda dims: dims.n_arm > 2,
        doc="measure r in the nominal M_L's metric (see the module docstring: why it is on for arms of more than "
        "two joints; seed: false)",
    )  # fmt: skip


class AdaptiveRobust(CompiledLaw):
    name = "adaptive_robust"
    summary = "seed (38)-(41): adapted bounds c_i, leakage omega(t) (E2-E4)"
    Gains = AdaptiveRobustGains
    param_names = ("gamma", "feedforward", "inertia_metric")

    def __init__(self, gains=None, **overrides):
        super().__init__(gains, **overrides)
        g = self.gains
        self.delta = Vanishing(scale=g.delta_scale, floor=g.delta_floor)
        self.omega = Vanishing(scale=g.omega_scale, floor=g.omega_floor)
        self.c_hat = self._field("c", N_ESTIMATES)
        self.c_hat[:] = g.c0
        self.psi = self._field("psi", N_ESTIMATES)
        self.Phi_m = self._field("phi", self.dims.nz)

    def reset(self) -> None:
        super().reset()
        self.c_hat[:] = self.gains.c0

    def kernel_step(self, inp: ControlInput) -> None:
        t, red = inp.t, inp.red
        _step(inp.dt, inp.lambda_h, inp.lambda_ref, inp.zeta, inp.zeta_dot, inp.zeta_ref, inp.zeta_ref_dot,
              inp.zeta_ref_ddot, red.w, red.o, self._p, self._s, self._ix, self.delta(t), self.omega(t))  # fmt: skip


PF_GAMMA, PF_FF = AdaptiveRobust.param_index("gamma"), AdaptiveRobust.param_index("feedforward")
PF_METRIC = AdaptiveRobust.param_index("inertia_metric")


@numba.njit(cache=True)
def _step(dt, lam, lamd, zeta, zetad, zd, zd1, zd2, redw, ro, p, s, ix, delta, omega):
    nz = zeta.shape[0]
    k_signals(zeta, zetad, zd, zd1, zd2, redw, ro, p, s, ix)
    k_psi_r(s, ix, zetad)
    psi = field_vec(s, ix, SF_PSI, N_ESTIMATES)
    w = field_vec(s, ix, SF_W, N_ESTIMATES)
    r = field_vec(s, ix, SF_R, nz)
    Mr, nr = k_robust_direction(redw, ro, p, s, ix, r)
    # w_i = Psi_i^2 / (||r|| Psi_i + delta_i)
    for i in range(N_ESTIMATES):
        w[i] = psi[i] * psi[i] / (nr * psi[i] + delta)
    k_robust_and_adapt(dt, lam, lamd, zd2, redw, ro, p, s, ix, w, Mr, nr, delta, omega)


@numba.njit(cache=True)
def k_robust_direction(redw, ro, p, s, ix, r):
    """The robust term's direction and the norm of r it is weighted by: (M^_L r, ||r||_M = sqrt(r^T M^_L r)) with
    ``inertia_metric`` (see the module docstring), else (r, ||r||). r (nz,); the direction (nz,) is a view."""
    nz = r.shape[0]
    if p[ix[PF_METRIC]] != 0.0:
        Mr = field_vec(s, ix, SF_TMP_Z2, nz)
        matvec(field_mat(redw, ro, R_ML, nz, nz), r, Mr)
        return Mr, math.sqrt(dot(r, Mr))
    return r, math.sqrt(dot(r, r))


@numba.njit(cache=True)
def k_robust_and_adapt(dt, lam, lam_ref, zeta_ref_acc, redw, ro, p, s, ix, w, Mr, nr, delta, omega):
    """(38)-(41) from the weights on, shared by every law of this family: L^T u_a = feedback - Mr (c^T w)
    (+ Phi_m with ``feedforward``), u_b from the force loop (+ the c_1 feed-forward unless compensated), the
    reports, c's update (40) with E3 over dt, and ``k_finish``.

    w (5,): the weights Psi_i^2 / (||r|| Psi_i + delta_i); Mr (nz,): the robust term's direction (r, or M^_L r
    with ``inertia_metric``); nr: ||r|| in that metric; lam, lam_ref: the sensed force and its set-point (N);
    zeta_ref_acc (nz,): the acceleration of the reference the signals were formed on; delta, omega: (41)'s."""
    nz = Mr.shape[0]
    c = field_vec(s, ix, SF_CHAT, N_ESTIMATES)
    cw = dot(c, w)
    LTua = field_vec(s, ix, SF_REP_LTUA, nz)
    for i in range(nz):
        LTua[i] = k_feedback(p, s, ix, i) - Mr[i] * cw
    if p[ix[PF_FF]] != 0.0:
        phi = field_vec(s, ix, SF_PHI, nz)
        k_phi_m(redw, ro, s, ix, phi)
        for i in range(nz):
            LTua[i] += phi[i]
    ub = k_force_feedback(lam, lam_ref, redw, ro, p, s, ix, LTua, field_vec(s, ix, SF_TMP_XI, nz + 1))
    if p[ix[PF_COMP]] == 0.0:
        ub += k_force_feedforward(redw, ro, zeta_ref_acc, c[0], delta, field_vec(s, ix, SF_TMP_Z, nz))
    rc = field_vec(s, ix, SF_REP_C, N_ESTIMATES)
    for i in range(N_ESTIMATES):
        rc[i] = c[i]
    s[ix[SF_REP_DELTA]] = delta
    # (40) with E3, integrated over dt (see module docstring)
    nr2 = nr * nr
    den = 1.0 + dt * omega
    og = ix[PF_GAMMA]
    for i in range(N_ESTIMATES):
        c[i] = (c[i] + dt * p[og + i] * w[i] * nr2) / den
    k_finish(dt, lam, lam_ref, redw, ro, s, ix, ub, nz)
