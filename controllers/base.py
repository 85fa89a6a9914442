"""The public interface of a control law, and the compiled machinery the built-in laws share.

A law sees, at each control step, a ``ControlInput``: the time ``t`` and the step ``dt`` (s) to the next
control step; the measured ``zeta`` (3,) = [y (m), theta (rad), theta1 (rad)], ``zeta_dot`` (3,) (m/s, rad/s)
and ``lambda_h`` (N); the reference ``zeta_ref``, ``zeta_ref_dot``, ``zeta_ref_ddot`` (3,) and ``lambda_ref``
(N); and ``red``, the nominal model's reduced dynamics at the measured state (``mobman_mj.reduction.Reduced``:
``ML``, ``CL`` (3, 3), ``GL`` (3,), ``L`` (4, 3), ``Lpt`` = L^{+T} (4, 3), ``J1`` (4,), ``Z`` (4,), ``h1`` =
C^1 zeta' + G^1 (4,), ``B1inv`` (4, 4), ...).

It returns the two parts of the seed's input split (21), ``u = u_a - J^1T u_b``: the motion part
``L^T u_a`` (3,) (N, N m, N m) and the force part ``u_b`` (N). ``Controller.compute`` turns them into the
joint torques ``tau = (B^1)^-1 u`` (4,) (N m) [wheel_R, wheel_L, theta1, theta2], with
``u_a = L^{+T} (L^T u_a)``. Since ``L^T J^1T = 0`` and ``Z J^1T = 1``, the motion (22) and force (23) loops
decouple.

Common signals (seed Section III), computed by ``compute`` before ``law`` is called and kept as attributes:
``e = zeta - zeta_ref``, ``e_dot``, ``zeta_r_dot = zeta_ref_dot - K_zeta e``,
``zeta_r_ddot = zeta_ref_ddot - K_zeta e_dot``, ``r = zeta_dot - zeta_r_dot``; ``int_r``, ``int_e_lambda``
(explicit Euler at the control step, after ``law``). What a law reports for the recording is ``diag``
(``Diagnostics``: r, e, e_lambda, L^T u_a, u_b, the bound estimates c_hat and the boundary layer delta).

Writing a law (a user's law need not be compiled)::

    @dataclass(frozen=True)
    class MyGains(MotionForceGains):
        K_d: tuple[float, float, float] = gain(5.0, length=3, unit="1/s", minimum=0.0, doc="damping")

    class MyLaw(Controller):
        name = "my_law"
        summary = "one line for `mobman list`"
        Gains = MyGains

        def law(self, inp):
            LTua = inp.red.GL - np.array(self.gains.K_p) * self.r
            return LTua, self.force_feedback(inp, LTua)

The built-in laws compile their arithmetic with numba (``CompiledLaw``): ``compute`` runs the kernel on one
flat state; the plain NumPy references they must match bit for bit live in ``tests/reference_laws.py``.
Controllers know nothing of MuJoCo.
"""

from __future__ import annotations

import dataclasses
import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import ClassVar

import numba
import numpy as np

from mobman_mj.blas import dot, matvec, vecmat
from mobman_mj.controllers.gains import Gains, MotionForceGains
from mobman_mj.dims import TWO_LINK
from mobman_mj.errors import InvalidParameterError
from mobman_mj.reduction import O_CL, O_GL, O_J1, O_ML, O_Z, O_B1inv, O_h1, O_Lpt, Reduced, offsets

NZ = TWO_LINK.nz  # the 2-link robot's zeta

N_ESTIMATES = 5  # c_1 .. c_5 of Assumption 3.2
N_TAU = 4  # actuated joints: wheel_R, wheel_L, theta1, theta2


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
    """What a law sees at one control step (the arrays are reused between steps: copy what you keep).

    t, dt (s); zeta, zeta_dot (3,) measured; lambda_h (N) measured; zeta_ref, zeta_ref_dot, zeta_ref_ddot (3,)
    and lambda_ref (N) desired; red: the nominal reduced dynamics at the measured state.
    """

    t: float = 0.0
    dt: float = 0.0
    zeta: np.ndarray = field(default_factory=lambda: np.zeros(NZ))
    zeta_dot: np.ndarray = field(default_factory=lambda: np.zeros(NZ))
    lambda_h: float = 0.0
    zeta_ref: np.ndarray = field(default_factory=lambda: np.zeros(NZ))
    zeta_ref_dot: np.ndarray = field(default_factory=lambda: np.zeros(NZ))
    zeta_ref_ddot: np.ndarray = field(default_factory=lambda: np.zeros(NZ))
    lambda_ref: float = 0.0
    red: Reduced | None = None


# --- the flat state of a law: one field table, every offset derived from it -------------------------------
STATE_FIELDS: tuple[tuple[str, int], ...] = (
    # the report block first (Diagnostics views it; the loop copies it into the row)
    ("rep_r", NZ), ("rep_e", NZ), ("rep_LTua", NZ), ("rep_c_hat", N_ESTIMATES), ("rep_e_lambda", 1),
    ("rep_u_b", 1), ("rep_delta", 1),
    # the signals of Section III, the integrators, the input split, scratch
    ("e", NZ), ("e_dot", NZ), ("zeta_r_dot", NZ), ("zeta_r_ddot", NZ), ("r", NZ), ("int_r", NZ),
    ("int_e_lambda", 1), ("u", N_TAU), ("tau", N_TAU), ("psi", N_ESTIMATES), ("w", N_ESTIMATES),
    ("c", N_ESTIMATES), ("phi", NZ), ("tmp", 8),
)  # fmt: skip
_S, STATE_SIZE = offsets(STATE_FIELDS)
REPORT_SIZE = _S["e"]  # the report block's length
S_REP_R, S_REP_E, S_REP_LTUA, S_REP_C, S_REP_EL, S_REP_UB, S_REP_DELTA = (
    _S[n] for n in ("rep_r", "rep_e", "rep_LTua", "rep_c_hat", "rep_e_lambda", "rep_u_b", "rep_delta")
)
S_E, S_ED, S_ZR1, S_ZR2, S_R, S_INT_R, S_INT_EL = (
    _S[n] for n in ("e", "e_dot", "zeta_r_dot", "zeta_r_ddot", "r", "int_r", "int_e_lambda")
)
S_U, S_TAU, S_PSI, S_W, S_CHAT, S_PHI, S_TMP = (_S[n] for n in ("u", "tau", "psi", "w", "c", "phi", "tmp"))

#: the gains every compiled law packs first into its parameter vector (a law appends its own: ``param_fields``)
COMMON_PARAMS: tuple[tuple[str, int], ...] = (
    ("K_zeta", NZ), ("K_p", NZ), ("K_i", NZ), ("K_f", 1), ("K_fi", 1), ("compensate_bias", 1),
)  # fmt: skip
_P, _ = offsets(COMMON_PARAMS)
P_KZ, P_KP, P_KI, P_KF, P_KFI, P_COMP = (_P[n] for n, _ in COMMON_PARAMS)


class Diagnostics:
    """What a law reports at each step (views into one flat array ``w``, the layout of ``STATE_FIELDS``'s
    report block): r (3,); e (3,); LTua (3,) (N, N m, N m); c_hat (5,) the bound estimates (or the fixed
    bounds; NaN for laws without); e_lambda (N); u_b (N); delta the boundary layer (NaN without)."""

    def __init__(self, w: np.ndarray | None = None):
        if w is None:
            w = np.zeros(REPORT_SIZE)
        self.w = w
        self.r = w[S_REP_R : S_REP_R + NZ]
        self.e = w[S_REP_E : S_REP_E + NZ]
        self.LTua = w[S_REP_LTUA : S_REP_LTUA + NZ]
        self.c_hat = w[S_REP_C : S_REP_C + N_ESTIMATES]
        self.c_hat[:] = np.nan
        w[S_REP_DELTA] = np.nan

    e_lambda = property(lambda self: float(self.w[S_REP_EL]), lambda self, v: self.w.__setitem__(S_REP_EL, v))
    u_b = property(lambda self: float(self.w[S_REP_UB]), lambda self, v: self.w.__setitem__(S_REP_UB, v))
    delta = property(lambda self: float(self.w[S_REP_DELTA]), lambda self, v: self.w.__setitem__(S_REP_DELTA, v))


class Controller(ABC):
    """A motion/force control law (see the module docstring). Subclasses set ``name``, ``summary`` and
    ``Gains`` (a ``Gains`` dataclass) and implement ``law``; a law may override ``reset`` (call super)."""

    #: the law's name: registry key, ``[gains.<name>]`` table, output folder
    name: ClassVar[str] = ""
    #: one line for ``mobman list``
    summary: ClassVar[str] = ""
    #: the law's gains, declared once
    Gains: ClassVar[type[Gains]] = MotionForceGains
    #: whether the law copes with a non-finite measurement (a sensor fault's NaN); if not, such a run aborts
    handles_nonfinite: ClassVar[bool] = False
    #: internal signals the law reports each step for the recording and the rows, by name and length (e.g.
    #: ``{"d_hat": 3}``); the law writes them into ``self.report(name)`` (they land in the rows' ``reports``
    #: column and the recording's ``plots/reports/<name>``)
    reports: ClassVar[dict[str, int]] = {}

    def __init__(self, gains: Gains | None = None, **overrides):
        """``gains``: an instance of ``Gains`` (default: its defaults); ``overrides``: gains by key on top."""
        g = self.Gains() if gains is None else gains
        if not isinstance(g, self.Gains):
            raise InvalidParameterError("gains", g, f"must be a {self.Gains.__name__}")
        if overrides:
            unknown = sorted(set(overrides) - set(self.Gains.keys()))
            if unknown:
                raise InvalidParameterError(unknown[0], overrides[unknown[0]], f"unknown gain of {self.name}")
            g = dataclasses.replace(g, **overrides)
        self.gains = g
        self._s = np.zeros(STATE_SIZE)
        s = self._s
        self.diag = Diagnostics(s[:REPORT_SIZE])
        # the signals of Section III (views into the flat state)
        self.e = s[S_E : S_E + NZ]
        self.e_dot = s[S_ED : S_ED + NZ]
        self.zeta_r_dot = s[S_ZR1 : S_ZR1 + NZ]
        self.zeta_r_ddot = s[S_ZR2 : S_ZR2 + NZ]
        self.r = s[S_R : S_R + NZ]
        self.int_r = s[S_INT_R : S_INT_R + NZ]
        self.u = s[S_U : S_U + N_TAU]
        self.tau = s[S_TAU : S_TAU + N_TAU]
        self._Kz = np.array(g.K_zeta) if hasattr(g, "K_zeta") else np.ones(NZ)
        self._report_at, n = offsets(tuple(self.reports.items()))
        self.report_values = np.full(n, np.nan)  # the declared reports, flat (NaN until written)

    @property
    def report_layout(self) -> dict[str, tuple[int, int]]:
        """The report block's entries (``diag.w``): name -> (offset, length)."""
        return {"r": (S_REP_R, NZ), "e": (S_REP_E, NZ), "LTua": (S_REP_LTUA, NZ), "c_hat": (S_REP_C, N_ESTIMATES),
                "e_lambda": (S_REP_EL, 1), "u_b": (S_REP_UB, 1), "delta": (S_REP_DELTA, 1)}  # fmt: skip

    def report(self, name: str) -> np.ndarray:
        """The view of the declared report ``name`` (its length from ``reports``) to write this step's values in."""
        o = self._report_at[name]
        return self.report_values[o : o + self.reports[name]]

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
        """e, e', zeta_r', zeta_r'', r of Section III into the attributes."""
        np.subtract(inp.zeta, inp.zeta_ref, out=self.e)
        np.subtract(inp.zeta_dot, inp.zeta_ref_dot, out=self.e_dot)
        np.subtract(inp.zeta_ref_dot, self._Kz * self.e, out=self.zeta_r_dot)
        np.subtract(inp.zeta_ref_ddot, self._Kz * self.e_dot, out=self.zeta_r_ddot)
        np.subtract(inp.zeta_dot, self.zeta_r_dot, out=self.r)

    def feedback(self) -> np.ndarray:
        """-K_p r - K_i int(r) (3,), the common part of (24), (33), (38)."""
        g = self.gains
        return -np.array(g.K_p) * self.r - np.array(g.K_i) * self.int_r

    def force_feedback(self, inp: ControlInput, LTua: np.ndarray) -> float:
        """lambda_ref - K_f e_lambda - K_fi int(e_lambda) [- Z (C^1 zeta' + G^1 - u_a) if compensating] (N)."""
        g = self.gains
        e_l = inp.lambda_h - inp.lambda_ref
        ub = inp.lambda_ref - g.K_f * e_l - g.K_fi * self.int_e_lambda
        if g.compensate_bias:
            red = inp.red
            ua = red.Lpt @ LTua
            ub -= float(red.Z @ (red.h1 - ua))
        return ub

    @abstractmethod
    def law(self, inp: ControlInput) -> tuple[np.ndarray, float]:
        """Return ``(L^T u_a (3,), u_b)`` for this step; may update estimates (advance them by ``inp.dt``).
        The signals (``self.e``, ``self.r``, ...) are already computed."""

    def compute(self, inp: ControlInput) -> np.ndarray:
        """Joint torques tau (4,) (N m) for this step: the signals, ``law``, eq. (21), the report, the integrators."""
        self.signals(inp)
        LTua, ub = self.law(inp)
        red = inp.red
        # u = u_a - J^1T u_b with u_a = L^{+T} (L^T u_a)   (eq. (21))
        np.subtract(red.Lpt @ LTua, red.J1 * ub, out=self.u)
        np.dot(red.B1inv, self.u, out=self.tau)
        d = self.diag
        d.r[:] = self.r
        d.e[:] = self.e
        d.e_lambda = inp.lambda_h - inp.lambda_ref
        d.LTua[:] = LTua
        d.u_b = ub
        # integrators (explicit Euler at the control step)
        self.int_r += inp.dt * self.r
        self.int_e_lambda += inp.dt * d.e_lambda
        return self.tau


class CompiledLaw(Controller):
    """A built-in law whose step is one numba kernel on the flat state ``_s`` and parameters ``_p``.

    ``param_fields``: the law's own parameters after ``COMMON_PARAMS`` (name, length), packed from the gains of
    the same name (``pack_params`` for derived ones). ``kernel_step(inp)`` runs the kernel. Each compiled law has
    a plain NumPy reference in ``tests/reference_laws.py`` that it must match bit for bit."""

    param_fields: ClassVar[tuple[tuple[str, int], ...]] = ()

    def __init__(self, gains: Gains | None = None, **overrides):
        super().__init__(gains, **overrides)
        fields = COMMON_PARAMS + self.param_fields
        layout, size = offsets(fields)
        self._p = np.zeros(size)
        for name, n in fields:
            self._p[layout[name] : layout[name] + n] = self.pack_params(name)

    @classmethod
    def param_offsets(cls) -> dict[str, int]:
        """Offsets of the parameter vector: COMMON_PARAMS, then ``param_fields`` (for the kernels' constants)."""
        return offsets(COMMON_PARAMS + cls.param_fields)[0]

    def pack_params(self, name: str) -> float | tuple[float, ...]:
        """The value of parameter ``name`` from the gains (a bool as 1.0/0.0); override for derived ones."""
        v = getattr(self.gains, name)
        return (1.0 if v else 0.0) if isinstance(v, bool) else v

    def law(self, inp: ControlInput) -> tuple[np.ndarray, float]:  # pragma: no cover - compute runs the kernel
        raise NotImplementedError(f"{self.name} is compiled: compute runs its kernel")

    @abstractmethod
    def kernel_step(self, inp: ControlInput) -> None:
        """Run the compiled step: fill ``_s`` (tau, the report, the estimates, the integrators)."""

    def compute(self, inp: ControlInput) -> np.ndarray:
        self.kernel_step(inp)
        return self.tau


# --- compiled pieces the built-in laws share (each mirrors a method above) -----------------------------------
@numba.njit(cache=True, inline="always")
def k_signals(zeta, zetad, zd, zd1, zd2, p, s):
    """e, e', zeta_r', zeta_r'', r of Section III into the state ``s`` (as ``Controller.signals``)."""
    for i in range(NZ):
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
        Lpt = redw[O_Lpt : O_Lpt + 12].reshape(4, 3)
        matvec(Lpt, LTua, tmp4)
        for i in range(4):
            tmp4[i] = redw[O_h1 + i] - tmp4[i]
        ub -= dot(redw[O_Z : O_Z + 4], tmp4)
    return ub


@numba.njit(cache=True, inline="always")
def k_force_feedforward(redw, zd2, c1, delta, tmp3):
    """E4: c_1 chi / (chi + delta) Z L^{+T} zeta_ref'' with chi = c_1 ||Z L^{+T}|| (N) (tmp3 (3,) scratch)."""
    vecmat(redw[O_Z : O_Z + 4], redw[O_Lpt : O_Lpt + 12].reshape(4, 3), tmp3)
    chi = c1 * math.sqrt(dot(tmp3, tmp3))
    return c1 * chi / (chi + delta) * dot(tmp3, zd2)


@numba.njit(cache=True, inline="always")
def k_psi_r(s, zetad):
    """Psi_r (5,) of note E2 into the state."""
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
    """Phi_m = M_L zeta_r'' + C_L zeta_r' + G_L (3,) of (26) into ``out``."""
    a = s[S_TMP : S_TMP + 3]
    b = s[S_TMP + 3 : S_TMP + 6]
    matvec(redw[O_ML : O_ML + 9].reshape(3, 3), s[S_ZR2 : S_ZR2 + 3], a)
    matvec(redw[O_CL : O_CL + 9].reshape(3, 3), s[S_ZR1 : S_ZR1 + 3], b)
    for i in range(3):
        out[i] = a[i] + b[i] + redw[O_GL + i]


@numba.njit(cache=True, inline="always")
def k_finish(dt, lam, lamd, redw, s, ub):
    """The common tail of ``Controller.compute``: u, tau, the report, the integrators."""
    LTua = s[S_REP_LTUA : S_REP_LTUA + 3]
    u = s[S_U : S_U + 4]
    matvec(redw[O_Lpt : O_Lpt + 12].reshape(4, 3), LTua, u)
    for i in range(4):
        u[i] = u[i] - redw[O_J1 + i] * ub
    matvec(redw[O_B1inv : O_B1inv + 16].reshape(4, 4), u, s[S_TAU : S_TAU + 4])
    el = lam - lamd
    for i in range(3):
        s[S_REP_R + i] = s[S_R + i]
        s[S_REP_E + i] = s[S_E + i]
    s[S_REP_EL] = el
    s[S_REP_UB] = ub
    for i in range(3):
        s[S_INT_R + i] += dt * s[S_R + i]
    s[S_INT_EL] += dt * el
