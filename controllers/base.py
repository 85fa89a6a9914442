"""The interface every control law implements, and the pieces the seed's laws share.

A controller sees, at each control step, the time, the measured zeta (3,),
zeta' (3,) and lambda_h (N), the reference, and the nominal model's reduced
dynamics (``mobman_mj.reduction.Reduced``) at the measured state. It returns
the motion part ``L^T u_a`` (3,) and the force part ``u_b`` (N) of the seed's
input split (21), ``u = u_a - J^1T u_b``; ``torque`` turns them into joint
torques with ``u_a = L^{+T} (L^T u_a)`` and ``tau = (B^1)^-1 u``.

Common signals (seed Section III): ``e = zeta - zeta_d``,
``zeta_r' = zeta_d' - K_zeta e``, ``zeta_r'' = zeta_d'' - K_zeta e'``,
``r = e' + K_zeta e = zeta' - zeta_r'``, ``e_lambda = lambda_h - lambda_hd``.
Controllers know nothing of MuJoCo.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numba
import numpy as np

from mobman_mj.blas import dot, matvec, vecmat
from mobman_mj.errors import InvalidParameterError
from mobman_mj.reduction import _O_CL, _O_GL, _O_J1, _O_ML, _O_Z, Reduced, _O_B1inv, _O_h1, _O_Lpt

N_ESTIMATES = 5  # c_1 .. c_5 of Assumption 3.2


def _vec(name: str, value, n: int, *, minimum: float = 0.0, strict: bool = False) -> tuple[float, ...]:
    try:
        t = tuple(float(x) for x in value) if not isinstance(value, (int, float)) else (float(value),) * n
    except TypeError as exc:
        raise InvalidParameterError(name, value, f"must be a number or {n} numbers") from exc
    if len(t) != n:
        raise InvalidParameterError(name, value, f"must have {n} entries")
    for x in t:
        if not math.isfinite(x) or x < minimum or (strict and x == minimum):
            cmp = ">" if strict else ">="
            raise InvalidParameterError(name, value, f"every entry must be finite and {cmp} {minimum}")
    return t


@dataclass(frozen=True)
class MotionGains:
    """Gains of the motion loop, per coordinate (y, theta, theta1).

    K_zeta: (1/s), > 0; K_p: on r (N s/m for y, N m s/rad for theta, theta1), > 0;
    K_i: on the integral of r (N/m, N m/rad), >= 0. Seed: all ones, K_i = 0.
    """

    K_zeta: tuple[float, float, float] = (1.0, 1.0, 1.0)
    K_p: tuple[float, float, float] = (1.0, 1.0, 1.0)
    K_i: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        object.__setattr__(self, "K_zeta", _vec("K_zeta", self.K_zeta, 3, strict=True))
        object.__setattr__(self, "K_p", _vec("K_p", self.K_p, 3, strict=True))
        object.__setattr__(self, "K_i", _vec("K_i", self.K_i, 3))


@dataclass(frozen=True)
class ForceGains:
    """Gains of the force loop.

    K_f: on e_lambda (1: N of u_b per N of error), >= 0; seed 0.5.
    K_fi: on the integral of e_lambda (1/s), >= 0; 0 in the seed's laws (note E5 variant).
    compensate_bias: add the nominal model's prediction -Z (C^1 zeta' + G^1 - u_a) to u_b in
        place of the printed feed-forward (note E5 variant); off in the seed's laws.
    """

    K_f: float = 0.5
    K_fi: float = 0.0
    compensate_bias: bool = False

    def __post_init__(self) -> None:
        for name in ("K_f", "K_fi"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise InvalidParameterError(name, v, "must be a finite number >= 0")
        if not isinstance(self.compensate_bias, bool):
            raise InvalidParameterError("compensate_bias", self.compensate_bias, "must be true or false")


@dataclass(frozen=True)
class Vanishing:
    """A time-varying positive function ``value(t) = max(scale / (1 + t)^2, floor)`` (Assumption 3.3).

    scale: value at t = 0, > 0; floor: lower bound, >= 0 (0 in the seed, note E12).
    """

    scale: float = 1.0
    floor: float = 0.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.scale) and self.scale > 0):
            raise InvalidParameterError("scale", self.scale, "must be positive")
        if not (math.isfinite(self.floor) and self.floor >= 0):
            raise InvalidParameterError("floor", self.floor, "must be >= 0")

    def __call__(self, t: float) -> float:
        return max(self.scale / (1.0 + t) ** 2, self.floor)


@dataclass
class ControlInput:
    """What a controller sees at one control step (arrays are reused between steps)."""

    t: float = 0.0
    zeta: np.ndarray = field(default_factory=lambda: np.zeros(3))
    zetad: np.ndarray = field(default_factory=lambda: np.zeros(3))
    lambda_h: float = 0.0
    zeta_d: np.ndarray = field(default_factory=lambda: np.zeros(3))
    zeta_d1: np.ndarray = field(default_factory=lambda: np.zeros(3))
    zeta_d2: np.ndarray = field(default_factory=lambda: np.zeros(3))
    lambda_hd: float = 0.0
    red: Reduced | None = None


# --- the flat state every law keeps (the compiled kernels take one array) --------------------

#: offsets into ``Controller._s``: the diagnostics block first (``Diagnostics`` views it), then the signals
D_R, D_E, D_LTUA, D_C, D_EL, D_UB, D_DELTA = 0, 3, 6, 9, 14, 15, 16
S_E, S_ED, S_ZR1, S_ZR2, S_R, S_INT_R, S_INT_EL, S_U, S_TAU = 17, 20, 23, 26, 29, 32, 35, 36, 40
S_PSI, S_W, S_CHAT, S_PHI, S_TMP = 44, 49, 54, 59, 62  # S_TMP: 8 entries of scratch
STATE_SIZE = 70
#: offsets into ``Controller._p``: the common gains, then each law's own from P_LAW
P_KZ, P_KP, P_KI, P_KF, P_KFI, P_COMP, P_LAW = 0, 3, 6, 9, 10, 11, 12


class Diagnostics:
    """What a controller reports at each step (filled in place; views into the controller's state).

    r (3,); e (3,); e_lambda (N); LTua (3,) (N, N m, N m); u_b (N); c_hat (5,) (the
    adaptive estimates, or the fixed bounds); delta (the boundary layer delta_1 now).
    """

    def __init__(self, w: np.ndarray | None = None):
        if w is None:
            w = np.zeros(D_DELTA + 1)
            w[D_C : D_C + N_ESTIMATES] = np.nan
            w[D_DELTA] = np.nan
        self.w = w
        self.r = w[D_R : D_R + 3]
        self.e = w[D_E : D_E + 3]
        self.LTua = w[D_LTUA : D_LTUA + 3]
        self.c_hat = w[D_C : D_C + N_ESTIMATES]

    @property
    def e_lambda(self) -> float:
        return float(self.w[D_EL])

    @e_lambda.setter
    def e_lambda(self, v: float) -> None:
        self.w[D_EL] = v

    @property
    def u_b(self) -> float:
        return float(self.w[D_UB])

    @u_b.setter
    def u_b(self, v: float) -> None:
        self.w[D_UB] = v

    @property
    def delta(self) -> float:
        return float(self.w[D_DELTA])

    @delta.setter
    def delta(self, v: float) -> None:
        self.w[D_DELTA] = v


@numba.njit(cache=True, inline="always")
def k_signals(zeta, zetad, zd, zd1, zd2, p, s):
    """e, e', zeta_r', zeta_r'', r of Section III into the state ``s`` (as ``Controller.signals``)."""
    for i in range(3):
        e = zeta[i] - zd[i]
        ed = zetad[i] - zd1[i]
        zr1 = zd1[i] - p[P_KZ + i] * e
        s[S_E + i] = e
        s[S_ED + i] = ed
        s[S_ZR1 + i] = zr1
        s[S_ZR2 + i] = zd2[i] - p[P_KZ + i] * ed
        s[S_R + i] = zetad[i] - zr1


@numba.njit(cache=True, inline="always")
def k_feedback(p, s, i):
    """Entry i of -K_p r - K_i int(r) (as ``Controller.feedback``)."""
    return -p[P_KP + i] * s[S_R + i] - p[P_KI + i] * s[S_INT_R + i]


@numba.njit(cache=True, inline="always")
def k_force_feedback(lam, lamd, redw, p, s, LTua, tmp4):
    """As ``Controller.force_feedback`` (LTua (3,) given; tmp4 (4,) scratch)."""
    e_l = lam - lamd
    ub = lamd - p[P_KF] * e_l - p[P_KFI] * s[S_INT_EL]
    if p[P_COMP] != 0.0:
        Lpt = redw[_O_Lpt : _O_Lpt + 12].reshape(4, 3)
        matvec(Lpt, LTua, tmp4)
        for i in range(4):
            tmp4[i] = redw[_O_h1 + i] - tmp4[i]
        ub -= dot(redw[_O_Z : _O_Z + 4], tmp4)
    return ub


@numba.njit(cache=True, inline="always")
def k_force_feedforward(redw, zd2, c1, delta, tmp3):
    """As ``controllers.robust.force_feedforward`` (E4) (tmp3 (3,) scratch)."""
    vecmat(redw[_O_Z : _O_Z + 4], redw[_O_Lpt : _O_Lpt + 12].reshape(4, 3), tmp3)
    chi = c1 * math.sqrt(dot(tmp3, tmp3))
    return c1 * chi / (chi + delta) * dot(tmp3, zd2)


@numba.njit(cache=True, inline="always")
def k_psi_r(s, zetad):
    """Psi_r (5,) of note E2 into the state (as ``controllers.robust.psi_r``)."""
    zr1 = s[S_ZR1 : S_ZR1 + 3]
    zr2 = s[S_ZR2 : S_ZR2 + 3]
    n1 = math.sqrt(dot(zr1, zr1))
    s[S_PSI] = math.sqrt(dot(zr2, zr2))
    s[S_PSI + 1] = n1
    s[S_PSI + 2] = math.sqrt(dot(zetad, zetad)) * n1
    s[S_PSI + 3] = 1.0
    s[S_PSI + 4] = 1.0


@numba.njit(cache=True, inline="always")
def k_phi_m(redw, s, out):
    """Phi_m = M_L zeta_r'' + C_L zeta_r' + G_L (3,) of (26) into ``out`` (as the model-based law)."""
    a = s[S_TMP : S_TMP + 3]
    b = s[S_TMP + 3 : S_TMP + 6]
    matvec(redw[_O_ML : _O_ML + 9].reshape(3, 3), s[S_ZR2 : S_ZR2 + 3], a)
    matvec(redw[_O_CL : _O_CL + 9].reshape(3, 3), s[S_ZR1 : S_ZR1 + 3], b)
    for i in range(3):
        out[i] = a[i] + b[i] + redw[_O_GL + i]


@numba.njit(cache=True, inline="always")
def k_finish(dt, lam, lamd, redw, s, ub):
    """The common tail of ``Controller.compute``: u, tau, the diagnostics, the integrators."""
    LTua = s[D_LTUA : D_LTUA + 3]
    u = s[S_U : S_U + 4]
    matvec(redw[_O_Lpt : _O_Lpt + 12].reshape(4, 3), LTua, u)
    for i in range(4):
        u[i] = u[i] - redw[_O_J1 + i] * ub
    matvec(redw[_O_B1inv : _O_B1inv + 16].reshape(4, 4), u, s[S_TAU : S_TAU + 4])
    el = lam - lamd
    for i in range(3):
        s[D_R + i] = s[S_R + i]
        s[D_E + i] = s[S_E + i]
    s[D_EL] = el
    s[D_UB] = ub
    for i in range(3):
        s[S_INT_R + i] += dt * s[S_R + i]
    s[S_INT_EL] += dt * el


class Controller(ABC):
    """A motion/force control law. Subclasses implement ``law``; ``compute`` wraps the common signals.

    The shipped laws also compile their arithmetic (``_kernel``, numba, on the flat state ``_s``
    and gains ``_p``); ``compute`` runs that, and ``compute_reference`` the plain NumPy form
    (``signals``, ``law``, the torque) that it must match bit for bit (tests/test_controllers.py).
    A subclass without a kernel runs the NumPy form.
    """

    name: str = ""

    def __init__(self, motion: MotionGains, force: ForceGains):
        self.motion = motion
        self.force = force
        self._s = np.zeros(STATE_SIZE)
        self._p = np.zeros(P_LAW + 16)
        self._p[P_KZ : P_KZ + 3] = motion.K_zeta
        self._p[P_KP : P_KP + 3] = motion.K_p
        self._p[P_KI : P_KI + 3] = motion.K_i
        self._p[P_KF], self._p[P_KFI] = force.K_f, force.K_fi
        self._p[P_COMP] = 1.0 if force.compensate_bias else 0.0
        self._Kz = np.array(motion.K_zeta)
        self._Kp = np.array(motion.K_p)
        self._Ki = np.array(motion.K_i)
        s = self._s
        s[D_C : D_C + N_ESTIMATES] = np.nan
        s[D_DELTA] = np.nan
        self.diag = Diagnostics(s[: D_DELTA + 1])
        # signals, reused (views into the flat state)
        self.e = s[S_E : S_E + 3]
        self.ed = s[S_ED : S_ED + 3]
        self.zr1 = s[S_ZR1 : S_ZR1 + 3]
        self.zr2 = s[S_ZR2 : S_ZR2 + 3]
        self.r = s[S_R : S_R + 3]
        self.int_r = s[S_INT_R : S_INT_R + 3]
        self.u = s[S_U : S_U + 4]
        self.tau = s[S_TAU : S_TAU + 4]

    @property
    def int_e_lambda(self) -> float:
        return float(self._s[S_INT_EL])

    @int_e_lambda.setter
    def int_e_lambda(self, v: float) -> None:
        self._s[S_INT_EL] = v

    def reset(self) -> None:
        """Forget the integrators and estimates (called at the start of a run)."""
        self.int_r[:] = 0.0
        self.int_e_lambda = 0.0

    def signals(self, inp: ControlInput) -> None:
        """e, e', zeta_r', zeta_r'', r of Section III."""
        np.subtract(inp.zeta, inp.zeta_d, out=self.e)
        np.subtract(inp.zetad, inp.zeta_d1, out=self.ed)
        np.subtract(inp.zeta_d1, self._Kz * self.e, out=self.zr1)
        np.subtract(inp.zeta_d2, self._Kz * self.ed, out=self.zr2)
        np.subtract(inp.zetad, self.zr1, out=self.r)

    def feedback(self) -> np.ndarray:
        """-K_p r - K_i int(r), the common part of (24), (33), (38)."""
        return -self._Kp * self.r - self._Ki * self.int_r

    def force_feedback(self, inp: ControlInput, LTua: np.ndarray) -> float:
        """lambda_hd - K_f e_lambda - K_fi int(e_lambda) [- Z (C^1 zeta' + G^1 - u_a) if compensating] (N)."""
        e_l = inp.lambda_h - inp.lambda_hd
        ub = inp.lambda_hd - self.force.K_f * e_l - self.force.K_fi * self.int_e_lambda
        if self.force.compensate_bias:
            red = inp.red
            ua = red.Lpt @ LTua
            ub -= float(red.Z @ (red.h1 - ua))
        return ub

    @abstractmethod
    def law(self, inp: ControlInput, dt: float) -> tuple[np.ndarray, float]:
        """Return ``(L^T u_a (3,), u_b)``; may update estimates (advance them by ``dt``)."""

    def _kernel(self, inp: ControlInput, dt: float) -> None:
        """The compiled law: fill ``self._s`` (tau, diagnostics, estimates) for this step; None: no kernel."""
        raise NotImplementedError

    _has_kernel = False

    def compute(self, inp: ControlInput, dt: float) -> np.ndarray:
        """Joint torques tau (4,) (N m) for this step; ``dt`` (s) is the time to the next control step."""
        if self._has_kernel:
            self._kernel(inp, dt)
            return self.tau
        return self.compute_reference(inp, dt)

    def compute_reference(self, inp: ControlInput, dt: float) -> np.ndarray:
        """``compute`` in plain NumPy (``signals``, ``law``, eq. (21)); the kernels must match it."""
        self.signals(inp)
        LTua, ub = self.law(inp, dt)
        red = inp.red
        # u = u_a - J^1T u_b with u_a = L^{+T} (L^T u_a)   (eq. (21))
        np.subtract(red.Lpt @ LTua, red.J1 * ub, out=self.u)
        np.dot(red.B1inv, self.u, out=self.tau)
        d = self.diag
        d.r[:] = self.r
        d.e[:] = self.e
        d.e_lambda = inp.lambda_h - inp.lambda_hd
        d.LTua[:] = LTua
        d.u_b = ub
        # integrators (explicit Euler at the control step)
        self.int_r += dt * self.r
        self.int_e_lambda += dt * d.e_lambda
        return self.tau
