"""Plain NumPy references of the compiled built-in laws, written against the public ``Controller`` interface.

Each ``Ref<Law>`` implements ``law`` with NumPy as the seed prints it (with the notes' readings), for a robot of
any ``dims`` (an arm of n joints: zeta, r, L^T u_a (nz,) = (1 + n,); tau (ntau,) = (2 + n,)); the compiled law of
the same gains and robot must give the same torques, report and estimates bit for bit (test_controllers.py,
on the seed's 2-link robot and on a 7-joint one), as MuJoCo's rollout test keeps its Python reference. They
double as examples of NumPy-only laws.

Their products are written here as plain Python loops (``mv``, ``vm``, ``dot``), independently of the package's
``mobman_mj.fixed_order``: each sum starts at 0.0 and adds its terms in index order, in IEEE double arithmetic
without fused multiply-adds, which is the order the compiled kernels promise (NumPy's ``@`` would go to a BLAS
whose kernel, and so its last bits, depend on the CPU).
"""

from __future__ import annotations

import math

import numpy as np

from mobman_mj import controllers
from mobman_mj.controllers.base import ControlInput, Controller, Vanishing
from mobman_mj.dims import Dims
from mobman_mj.reduction import Reduced


def dot(a: np.ndarray, b: np.ndarray) -> float:
    """a . b, summed from 0.0 in index order."""
    acc = 0.0
    for i in range(len(a)):
        acc += float(a[i]) * float(b[i])
    return acc


def mv(A: np.ndarray, x: np.ndarray) -> np.ndarray:
    """A x (m,) for A (m, n), each row summed from 0.0 in index order."""
    return np.array([dot(A[i], x) for i in range(A.shape[0])])


def vm(z: np.ndarray, A: np.ndarray) -> np.ndarray:
    """z^T A (n,) for A (m, n), each column summed from 0.0 in index order."""
    return np.array([dot(z, A[:, j]) for j in range(A.shape[1])])


def psi_r(zr2: np.ndarray, zr1: np.ndarray, zetad: np.ndarray, out: np.ndarray) -> np.ndarray:
    """Psi_r (5,) of note E2 from zeta_r'', zeta_r', zeta' (nz,)."""
    n1 = math.sqrt(dot(zr1, zr1))
    out[0] = math.sqrt(dot(zr2, zr2))
    out[1] = n1
    out[2] = math.sqrt(dot(zetad, zetad)) * n1
    out[3] = 1.0
    out[4] = 1.0
    return out


def force_feedforward(inp: ControlInput, c1: float, delta: float) -> float:
    """E4: c_1 chi / (chi + delta) Z L^{+T} zeta_ref'' with chi = c_1 ||Z L^{+T}|| (N)."""
    red = inp.red
    zl = vm(red.Z, red.Lpt)  # (nz,)
    chi = c1 * math.sqrt(dot(zl, zl))
    return c1 * chi / (chi + delta) * dot(zl, inp.zeta_ref_ddot)


class RefModelBased(Controller):
    """(24)-(26) with E1."""

    name = "ref_model_based"
    Gains = controllers.ModelBased.Gains

    def law(self, inp):
        red = inp.red
        self.Phi_m = mv(red.ML, self.zeta_r_ddot) + mv(red.CL, self.zeta_r_dot) + red.GL
        LTua = self.Phi_m + self.feedback()
        ub = self.force_feedback(inp, LTua)
        if not self.gains.compensate_bias:
            ub += dot(red.Z, mv(red.Lpt, mv(red.ML, inp.zeta_ref_ddot)))  # chi_m zeta_ref''   (25)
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
        Phi = dot(self._C, self.psi)
        nr = math.sqrt(dot(self.r, self.r))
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
        # the robust term's direction and r's norm: Euclidean (the seed's) or in the nominal M_L's metric
        Mr = mv(inp.red.ML, self.r) if self.gains.inertia_metric else self.r
        nr = math.sqrt(dot(self.r, Mr))
        np.divide(psi * psi, nr * psi + delta, out=self._w)  # w_i = Psi_i^2 / (||r|| Psi_i + delta_i)
        c = self.c_hat
        LTua = self.feedback() - Mr * dot(c, self._w)
        if self.gains.feedforward:
            red = inp.red
            LTua += mv(red.ML, self.zeta_r_ddot) + mv(red.CL, self.zeta_r_dot) + red.GL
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


def quintic_basis(s: float) -> tuple[float, ...]:
    """The quintic Hermite basis (H0, H0', H0'', H1, H1', H1'', H2, H2', H2'') at s (derivatives in s)."""
    s2 = s * s
    s3 = s2 * s
    s4 = s3 * s
    s5 = s4 * s
    return (1.0 - 10.0 * s3 + 15.0 * s4 - 6.0 * s5, -30.0 * s2 + 60.0 * s3 - 30.0 * s4,
            -60.0 * s + 180.0 * s2 - 120.0 * s3,
            s - 6.0 * s3 + 8.0 * s4 - 3.0 * s5, 1.0 - 18.0 * s2 + 32.0 * s3 - 15.0 * s4,
            -36.0 * s + 96.0 * s2 - 60.0 * s3,
            0.5 * s2 - 1.5 * s3 + 1.5 * s4 - 0.5 * s5, s - 4.5 * s2 + 6.0 * s3 - 2.5 * s4,
            1.0 - 9.0 * s + 18.0 * s2 - 10.0 * s3)  # fmt: skip


class RefAdaptiveRobustSoft(RefAdaptiveRobust):
    """adaptive_robust_soft.py's law: the soft start (the internal reference zeta_s = zeta_ref + o(t) and the
    force set-point ramp), the rates' low-pass, the per-estimate boundary layers of bounded gain."""

    name = "ref_adaptive_robust_soft"
    Gains = controllers.AdaptiveRobustSoft.Gains

    def __init__(self, gains=None, **overrides):
        super().__init__(gains, **overrides)
        self._start = None
        self.zf = None
        self.lambda_f = None
        self.theta_hat = self.gains.inertia_scale_0
        self.slip_f = None

    def reset(self):
        super().reset()
        self._start = None  # (p0, v0, a0, lambda(t0), t0), taken at the first step
        self.zf = None
        self.lambda_f = None  # the filtered clipped force
        self.theta_hat = self.gains.inertia_scale_0  # the adapted scale of Phi^
        self.slip_f = None  # the wheels' filtered slip rates (rad/s)

    def signals(self, inp):
        g, nz = self.gains, self.dims.nz
        if self._start is None:
            self._start = (inp.zeta - inp.zeta_ref, inp.zeta_dot - inp.zeta_ref_dot, -inp.zeta_ref_ddot,
                           max(inp.lambda_h, g.startup_force_fraction * inp.lambda_ref), inp.t)  # fmt: skip
            self.zf = inp.zeta_dot.copy()
        if g.velocity_filter_s > 0.0:
            a = inp.dt / (g.velocity_filter_s + inp.dt)
            self.zf = self.zf + a * (inp.zeta_dot - self.zf)
        else:
            self.zf = inp.zeta_dot.copy()
        p0, v0, a0, lam0, t0 = self._start
        T = g.startup_s
        sg = (inp.t - t0) / T if T > 0.0 else 1.0
        zs, zs1, zs2 = inp.zeta_ref.copy(), inp.zeta_ref_dot.copy(), inp.zeta_ref_ddot.copy()
        self.lambda_s = inp.lambda_ref
        if sg < 1.0:
            h0, h0d, h0dd, h1, h1d, h1dd, h2, h2d, h2dd = quintic_basis(sg)
            for i in range(nz):
                zs[i] += h0 * p0[i] + T * h1 * v0[i] + T * T * h2 * a0[i]
                zs1[i] += h0d * p0[i] / T + h1d * v0[i] + T * h2d * a0[i]
                zs2[i] += h0dd * p0[i] / (T * T) + h1dd * v0[i] / T + h2dd * a0[i]
            s3 = sg * sg * sg
            self.lambda_s = lam0 + (inp.lambda_ref - lam0) * (s3 * (10.0 - 15.0 * sg + 6.0 * sg * sg))
        self.zeta_s_ddot = zs2
        Kz = self._Kz
        for i in range(nz):
            self.e[i] = inp.zeta[i] - zs[i]
            self.e_dot[i] = self.zf[i] - zs1[i]
            self.zeta_r_dot[i] = zs1[i] - Kz[i] * self.e[i]
            self.zeta_r_ddot[i] = zs2[i] - Kz[i] * self.e_dot[i]
            self.r[i] = self.zf[i] - self.zeta_r_dot[i]

    def law(self, inp):
        g = self.gains
        delta, omega = self.delta(inp.t), self.omega(inp.t)
        psi = psi_r(self.zeta_r_ddot, self.zeta_r_dot, self.zf, self.psi)
        Mr = mv(inp.red.ML, self.r) if g.inertia_metric else self.r
        nr = math.sqrt(dot(self.r, Mr))
        c = self.c_hat
        for i in range(5):
            pp = psi[i] * psi[i]
            self._w[i] = pp / (nr * psi[i] + max(delta, 5 * c[i] * pp / g.robust_gain_max))
        LTua = self.feedback() - Mr * dot(c, self._w)
        th = self.theta_hat
        rphi = 0.0
        if g.feedforward:
            red = inp.red
            phi = mv(red.ML, self.zeta_r_ddot) + mv(red.CL, self.zeta_r_dot) + red.GL
            LTua += th * phi
            rphi = dot(self.r, phi)
        if g.inertia_adapt_gain > 0.0:  # theta^' = -gain r^T Phi^, projected onto its range
            lo, hi = g.inertia_scale_range
            self.theta_hat = min(max(th - inp.dt * g.inertia_adapt_gain * rphi, lo), hi)
        # the force loop against the ramped set-point (force_feedback with lambda_ref -> lambda_s)
        self.lambda_c = inp.lambda_h  # the sensed force, its error clipped to +-force_error_max x the set-point
        emax = g.force_error_max * self.lambda_s
        if emax > 0.0:
            if inp.lambda_h - self.lambda_s > emax:
                self.lambda_c = self.lambda_s + emax
            elif inp.lambda_h - self.lambda_s < -emax:
                self.lambda_c = self.lambda_s - emax
        if self.lambda_f is None or g.force_filter_s <= 0.0:  # the force's low-pass, from the first step's force
            self.lambda_f = self.lambda_c
        else:
            self.lambda_f = self.lambda_f + inp.dt / (g.force_filter_s + inp.dt) * (self.lambda_c - self.lambda_f)
        self.lambda_c = self.lambda_f
        e_l = self.lambda_c - self.lambda_s
        ub = self.lambda_s - g.K_f * e_l - g.K_fi * self.int_e_lambda
        if g.compensate_bias:
            red = inp.red
            ub -= dot(red.Z, red.h1 - mv(red.Lpt, LTua))
        else:
            zl = vm(inp.red.Z, inp.red.Lpt)
            chi = float(c[0]) * math.sqrt(dot(zl, zl))
            ub += float(c[0]) * chi / (chi + delta) * dot(zl, self.zeta_s_ddot)
        self.diag.c_hat[:] = c
        self.diag.delta = delta
        c += inp.dt * self._gamma * self._w * (nr * nr)  # (40) with E3
        c /= 1.0 + inp.dt * omega
        return LTua, ub

    def compute(self, inp):
        """As ``Controller.compute``, with e_lambda reported and integrated against the ramped set-point."""
        self.signals(inp)
        LTua, ub = self._checked(self.law(inp))
        red = inp.red
        self.u[:] = mv(red.Lpt, LTua)  # (21)
        self.u -= red.J1 * ub
        self.tau[:] = mv(red.B1inv, self.u)
        d = self.diag
        d.r[:] = self.r
        d.e[:] = self.e
        d.e_lambda = self.lambda_c - self.lambda_s
        d.LTua[:] = LTua
        d.u_b = ub
        self.int_r += inp.dt * self.r
        self.int_e_lambda += inp.dt * d.e_lambda
        # anti-windup: K_fi int(e_lambda) within +-force_integral_max x the set-point
        imax, kfi = self.gains.force_integral_max * self.lambda_s, self.gains.K_fi
        if imax > 0.0 and kfi > 0.0:
            if kfi * self.int_e_lambda > imax:
                self.int_e_lambda = imax / kfi
            elif kfi * self.int_e_lambda < -imax:
                self.int_e_lambda = -imax / kfi
        # traction control: the wheels' slip rates (measured less rolling), low-passed, beyond the deadband
        g = self.gains
        slip = inp.q_dot[3:5] - inp.red.wheel_rates
        if self.slip_f is None:
            self.slip_f = slip.copy()
        else:
            a = inp.dt / (g.traction_filter_s + inp.dt) if g.traction_filter_s > 0.0 else 1.0
            self.slip_f = self.slip_f + a * (slip - self.slip_f)
        if g.traction_gain > 0.0:
            for i in range(2):
                excess = abs(self.slip_f[i]) - g.traction_deadband
                if excess > 0.0:
                    self.tau[i] -= g.traction_gain * math.copysign(excess, self.slip_f[i])
        return self.tau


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
    "adaptive_robust_soft": RefAdaptiveRobustSoft,
    "pd": RefPD,
}


# --- random reduced dynamics for a robot of any dims (the kernels must equal the references whatever the numbers)
#: a 7-joint arm (TIAGo's n), its fourth joint dependent, driving along x
SEVEN = Dims(arm=tuple(f"arm_{i}" for i in range(1, 8)), dependent=3, along="x")


def random_reduced(dims: Dims, rng: np.random.Generator, zetad: np.ndarray) -> Reduced:
    """A ``Reduced`` for ``dims`` of random numbers, consistent where the laws' identities need it: every field
    random, then J^1 (its dependent entry away from 0), L with the identity on zeta's rows and
    ``L[dep] = -J^1_zeta / J^1_dep`` (so ``J^1 L = 0``), ``Lpt = L (L^T L)^-1``, random SPD M^1 and its inverse,
    ``Z = (J^1 M^1^-1 J^1T)^-1 J^1 M^1^-1`` (so ``Z J^1T = 1``), ``M_L = L^T M^1 L``, ``C_L = L^T C^1``,
    ``G_L = L^T G^1``, ``h1 = C^1 zeta' + G^1``, B^1 invertible and its inverse; ``zetad`` (nz,)."""
    nz, nxi = dims.nz, dims.nxi
    red = Reduced(dims, dims.nq)  # a planar root, two wheels and the arm: nv = 5 + n
    red.w[:] = rng.uniform(-1.0, 1.0, red.w.size)
    dep, xz = dims.dependent_xi, dims.zeta_xi
    red.J1[dep] = rng.choice((-1.0, 1.0)) * rng.uniform(0.5, 1.5)
    L = np.zeros((nxi, nz))
    L[xz, np.arange(nz)] = 1.0
    L[dep, :] = -red.J1[xz] / red.J1[dep]
    red.L[:] = L
    red.Lpt[:] = L @ np.linalg.inv(L.T @ L)
    A = rng.uniform(-1.0, 1.0, (nxi, nxi))
    red.M1[:] = A @ A.T + nxi * np.eye(nxi)
    red.M1inv[:] = np.linalg.inv(red.M1)
    jm = red.J1 @ red.M1inv
    red.Z[:] = jm / float(jm @ red.J1)
    red.ML[:] = L.T @ red.M1 @ L
    red.CL[:] = L.T @ red.C1
    red.GL[:] = L.T @ red.G1
    red.zetad[:] = zetad
    red.h1[:] = red.C1 @ zetad + red.G1
    red.B1[:] = rng.uniform(-1.0, 1.0, (nxi, dims.ntau)) + 3.0 * np.eye(nxi)
    red.B1inv[:] = np.linalg.inv(red.B1)
    return red


def random_input(dims: Dims, rng: np.random.Generator, t: float = 0.7, *, slip: bool = False) -> ControlInput:
    """A control input for ``dims`` at time ``t``: random measurement and reference, a ``random_reduced``; the
    wheels' measured rates are the rolling ones (``Reduced.wheel_rates``), or with ``slip`` random."""
    nz = dims.nz
    inp = ControlInput.zeros(dims)
    inp.t, inp.dt = t, 1e-3
    for a in (inp.zeta, inp.zeta_dot, inp.zeta_ref, inp.zeta_ref_dot, inp.zeta_ref_ddot):
        a[:] = rng.uniform(-1.0, 1.0, nz)
    inp.q[:] = rng.uniform(-1.0, 1.0, dims.nq)
    inp.q_dot[:] = rng.uniform(-1.0, 1.0, dims.nq)
    inp.lambda_h = 9.0 + rng.uniform(-1.0, 1.0)
    inp.lambda_ref = 10.0 + rng.uniform(-1.0, 1.0)
    inp.red = random_reduced(dims, rng, inp.zeta_dot)
    if not slip:
        inp.q_dot[3:5] = inp.red.wheel_rates
    return inp
