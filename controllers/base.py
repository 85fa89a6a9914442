"""The public interface of a control law, and the compiled machinery the built-in laws share.

A law is built for one robot (``mobman_mj.dims.Dims``: an arm of n joints, nz = 1 + n, nxi = ntau = 2 + n; the
seed's 2-link robot ``TWO_LINK`` by default). It sees, at each control step, a ``ControlInput``: the time ``t``
and the step ``dt`` (s) to the next control step; the measured ``zeta`` (nz,) = [eta_1 (m), theta (rad), the
arm's independent joints (rad)] (the seed's [y, theta, theta1]), ``zeta_dot`` (nz,) (m/s, rad/s) and
``lambda_h`` (N); the reference ``zeta_ref``, ``zeta_ref_dot``, ``zeta_ref_ddot`` (nz,) and ``lambda_ref``
(N); and ``red``, the nominal model's reduced dynamics at the measured state (``mobman_mj.reduction.Reduced``:
``ML``, ``CL`` (nz, nz), ``GL`` (nz,), ``L`` (nxi, nz), ``Lpt`` = L^{+T} (nxi, nz), ``J1`` (nxi,), ``Z`` (nxi,),
``h1`` = C^1 zeta' + G^1 (nxi,), ``B1inv`` (ntau, nxi), ...).

It returns the two parts of the seed's input split (21), ``u = u_a - J^1T u_b``: the motion part
``L^T u_a`` (nz,) (N, N m) and the force part ``u_b`` (N). ``Controller.compute`` turns them into the joint
torques ``tau = (B^1)^-1 u`` (ntau,) (N m) [wheel_R, wheel_L, arm joints], with ``u_a = L^{+T} (L^T u_a)``.
Since ``L^T J^1T = 0`` and ``Z J^1T = 1``, the motion (22) and force (23) loops decouple.

Common signals (seed Section III), computed by ``compute`` before ``law`` is called and kept as attributes
(nz,): ``e = zeta - zeta_ref``, ``e_dot``, ``zeta_r_dot = zeta_ref_dot - K_zeta e``,
``zeta_r_ddot = zeta_ref_ddot - K_zeta e_dot``, ``r = zeta_dot - zeta_r_dot``; ``int_r``, ``int_e_lambda``
(explicit Euler at the control step, after ``law``). What a law reports for the recording is ``diag``
(``Diagnostics``: r, e, e_lambda, L^T u_a, u_b, the bound estimates c_hat and the boundary layer delta), views
into the flat ``report_block`` laid out as ``report_layout`` (name -> (offset, length)).

Writing a law (a user's law need not be compiled; a per-coordinate gain is a number or a list of nz)::

    @dataclass(frozen=True)
    class MyGains(MotionForceGains):
        K_d: float | tuple[float, ...] = gain(5.0, per_coordinate=True, unit="1/s", minimum=0.0, doc="damping")

    class MyLaw(Controller):
        name = "my_law"
        summary = "one line for `mobman list`"
        Gains = MyGains

        def law(self, inp):
            LTua = inp.red.GL - np.array(self.gains.K_p) * self.r
            return LTua, self.force_feedback(inp, LTua)

The built-in laws compile their arithmetic with numba (``CompiledLaw``): ``compute`` runs the kernel on one
flat state, laid out by ``state_fields(dims)``; kernels find its fields through an offsets table indexed by
the ``SF_*``/``PF_*`` constants (generated from the field names) and the reduction's through ``Reduced.o``.
The plain NumPy references they must match bit for bit live in ``tests/reference_laws.py``.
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

from mobman_mj.controllers.gains import Gains, MotionForceGains
from mobman_mj.dims import TWO_LINK, Dims
from mobman_mj.errors import InvalidParameterError, LawOutputError
from mobman_mj.fixed_order import dot, matvec, vecmat
from mobman_mj.layout import offsets
from mobman_mj.reduction import (
    R_CL,
    R_GL,
    R_J1,
    R_ML,
    R_Z,
    R_B1inv,
    R_h1,
    R_Lpt,
    Reduced,
    field_mat,
    field_vec,
)

N_ESTIMATES = 5  # c_1 .. c_5 of Assumption 3.2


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

    t, dt (s); zeta, zeta_dot (nz,) measured (m, rad; m/s, rad/s); lambda_h (N) measured; zeta_ref,
    zeta_ref_dot, zeta_ref_ddot (nz,) and lambda_ref (N) desired; red: the nominal reduced dynamics at the
    measured state. q, q_dot (nq = 5 + n,): every nominal coordinate and its rate as measured, [x, y, theta,
    phi_R, phi_L, arm ...] (m, rad; m/s, rad/s; ``dims.Dims.coordinates``): what zeta leaves out, the wheels'
    rates among them (with the wheels rolling, ``red.wheel_rates``; apart, they slip). The default arrays are
    the seed's robot's (nz = 3, nq = 7); ``ControlInput.zeros(dims)`` sizes them for another.
    """

    t: float = 0.0
    dt: float = 0.0
    zeta: np.ndarray = field(default_factory=lambda: np.zeros(TWO_LINK.nz))
    zeta_dot: np.ndarray = field(default_factory=lambda: np.zeros(TWO_LINK.nz))
    lambda_h: float = 0.0
    zeta_ref: np.ndarray = field(default_factory=lambda: np.zeros(TWO_LINK.nz))
    zeta_ref_dot: np.ndarray = field(default_factory=lambda: np.zeros(TWO_LINK.nz))
    zeta_ref_ddot: np.ndarray = field(default_factory=lambda: np.zeros(TWO_LINK.nz))
    lambda_ref: float = 0.0
    red: Reduced | None = None
    q: np.ndarray = field(default_factory=lambda: np.zeros(TWO_LINK.nq))
    q_dot: np.ndarray = field(default_factory=lambda: np.zeros(TWO_LINK.nq))

    @classmethod
    def zeros(cls, dims: Dims) -> ControlInput:
        """An input for a robot of ``dims``: every array ((nz,), q and q_dot (nq,)) zero, no reduction yet."""
        nz, nq = dims.nz, dims.nq
        return cls(zeta=np.zeros(nz), zeta_dot=np.zeros(nz), zeta_ref=np.zeros(nz), zeta_ref_dot=np.zeros(nz),
                   zeta_ref_ddot=np.zeros(nz), q=np.zeros(nq), q_dot=np.zeros(nq))  # fmt: skip


# --- the flat state of a law: one field table sized by the robot, every offset derived from it -------------
def state_fields(dims: Dims) -> tuple[tuple[str, int], ...]:
    """The flat state's field table (name, length) for a robot of ``dims`` (nz, nxi, ntau of ``dims.Dims``)."""
    nz, nxi, ntau = dims.nz, dims.nxi, dims.ntau
    return (
        # the report block first (Diagnostics views it; the loop copies it into the row)
        ("rep_r", nz), ("rep_e", nz), ("rep_LTua", nz), ("rep_c_hat", N_ESTIMATES), ("rep_e_lambda", 1),
        ("rep_u_b", 1), ("rep_delta", 1),
        # the signals of Section III, the integrators, the input split (u = B^1 tau (nxi,)), scratch
        ("e", nz), ("e_dot", nz), ("zeta_r_dot", nz), ("zeta_r_ddot", nz), ("r", nz), ("int_r", nz),
        ("int_e_lambda", 1), ("u", nxi), ("tau", ntau), ("psi", N_ESTIMATES), ("w", N_ESTIMATES),
        ("c", N_ESTIMATES), ("phi", nz), ("tmp_xi", nxi), ("tmp_z", nz), ("tmp_z2", nz),
    )  # fmt: skip


#: the state's field names, in the table's order; a kernel finds field ``name`` at offset ``ix[SF[name]]``
STATE_NAMES = tuple(name for name, _ in state_fields(TWO_LINK))
SF = {name: i for i, name in enumerate(STATE_NAMES)}
# (each constant bound to its field by name: a field added or moved in the table cannot shift them)
(SF_REP_R, SF_REP_E, SF_REP_LTUA, SF_REP_C, SF_REP_EL, SF_REP_UB, SF_REP_DELTA, SF_E, SF_ED, SF_ZR1, SF_ZR2, SF_R,
 SF_INT_R, SF_INT_EL, SF_U, SF_TAU, SF_PSI, SF_W, SF_CHAT, SF_PHI, SF_TMP_XI, SF_TMP_Z, SF_TMP_Z2) = (
    SF[n] for n in ("rep_r", "rep_e", "rep_LTua", "rep_c_hat", "rep_e_lambda", "rep_u_b", "rep_delta", "e", "e_dot",
                    "zeta_r_dot", "zeta_r_ddot", "r", "int_r", "int_e_lambda", "u", "tau", "psi", "w", "c", "phi",
                    "tmp_xi", "tmp_z", "tmp_z2"))  # fmt: skip

#: the report block's fields (the first of the state), by the name ``report_layout`` gives each
REPORT_NAMES = {"rep_r": "r", "rep_e": "e", "rep_LTua": "LTua", "rep_c_hat": "c_hat", "rep_e_lambda": "e_lambda",
                "rep_u_b": "u_b", "rep_delta": "delta"}  # fmt: skip


def report_layout(dims: Dims) -> dict[str, tuple[int, int]]:
    """The report block's layout for a robot of ``dims``: name -> (offset, length) for r, e, LTua (nz each),
    c_hat (5), e_lambda, u_b, delta (1 each); the block is the first ``sum of lengths`` entries of the state."""
    fields = state_fields(dims)
    off = offsets(fields)[0]
    return {REPORT_NAMES[name]: (off[name], n) for name, n in fields if name in REPORT_NAMES}


#: the parameters every compiled law packs first into its parameter vector, by name (a law appends its own:
#: ``CompiledLaw.param_names``); their lengths come from the gains' declarations (``Gains.size``)
COMMON_PARAM_NAMES = ("K_zeta", "K_p", "K_i", "K_f", "K_fi", "compensate_bias")
#: a kernel finds parameter ``name`` at offset ``ix[PF[name]]``: after the state's offsets, in the parameters'
#: order (``CompiledLaw.param_index`` for a law's own)
PF = {name: len(STATE_NAMES) + i for i, name in enumerate(COMMON_PARAM_NAMES)}
PF_KZ, PF_KP, PF_KI, PF_KF, PF_KFI, PF_COMP = (
    PF[n] for n in ("K_zeta", "K_p", "K_i", "K_f", "K_fi", "compensate_bias")
)


class Diagnostics:
    """What a law reports at each step (views into one flat array ``w``, laid out as ``report_layout(dims)``):
    r (nz,) (m/s, rad/s); e (nz,) (m, rad); LTua (nz,) (N, N m); c_hat (5,) the bound estimates (or the fixed
    bounds; NaN for laws without); e_lambda (N); u_b (N); delta the boundary layer (N, N m; NaN without)."""

    def __init__(self, w: np.ndarray | None = None, *, dims: Dims = TWO_LINK):
        lay = report_layout(dims)
        if w is None:
            w = np.zeros(sum(n for _, n in lay.values()))
        self.w = w
        self.layout = lay
        self.r, self.e, self.LTua, self.c_hat = (w[o : o + n] for o, n in (lay[k] for k in ("r", "e", "LTua", "c_hat")))
        self._el, self._ub, self._delta = lay["e_lambda"][0], lay["u_b"][0], lay["delta"][0]
        self.c_hat[:] = np.nan
        w[self._delta] = np.nan

    e_lambda = property(lambda self: float(self.w[self._el]), lambda self, v: self.w.__setitem__(self._el, v))
    u_b = property(lambda self: float(self.w[self._ub]), lambda self, v: self.w.__setitem__(self._ub, v))
    delta = property(lambda self: float(self.w[self._delta]), lambda self, v: self.w.__setitem__(self._delta, v))


class Controller(ABC):
    """A motion/force control law (see the module docstring). Subclasses set ``name``, ``summary`` and
    ``Gains`` (a ``Gains`` dataclass) and implement ``law``; a law may override ``reset`` (call super).

    ``Controller(gains=None, *, dims=TWO_LINK, **overrides)`` builds the law for a robot of ``dims``
    (``mobman_mj.dims.Dims``): its state, its per-coordinate gains (``self.gains``: sized, each a tuple of nz)
    and its reports are sized by that robot."""

    #: the law's name: registry key, ``[gains.<name>]`` table, output folder
    name: ClassVar[str] = ""
    #: one line for ``mobman list``
    summary: ClassVar[str] = ""
    #: the law's gains, declared once
    Gains: ClassVar[type[Gains]] = MotionForceGains
    #: whether the law copes with a non-finite measurement (a sensor fault's NaN); if not, such a run aborts
    handles_nonfinite: ClassVar[bool] = False
    #: internal signals the law reports each step for the recording and the rows, by name and length, a number
    #: or ``"nz"`` (one entry per zeta coordinate), e.g. ``{"d_hat": "nz"}``; the law writes them into
    #: ``self.report(name)`` (they land in the rows' ``reports`` column and the recording's
    #: ``plots/reports/<name>``). An instance's ``reports`` has the lengths for its robot.
    reports: ClassVar[dict[str, int | str]] = {}

    def __init__(self, gains: Gains | None = None, *, dims: Dims = TWO_LINK, **overrides):
        """``gains``: an instance of ``Gains`` (default: its defaults); ``dims``: the robot the law is built for;
        ``overrides``: gains by key on top. A per-coordinate gain's list must have ``dims.nz`` entries."""
        if not isinstance(dims, Dims):
            raise InvalidParameterError("dims", dims, "must be a mobman_mj.dims.Dims")
        g = self.Gains() if gains is None else gains
        if not isinstance(g, self.Gains):
            raise InvalidParameterError("gains", g, f"must be a {self.Gains.__name__}")
        if overrides:
            unknown = sorted(set(overrides) - set(self.Gains.keys()))
            if unknown:
                raise InvalidParameterError(unknown[0], overrides[unknown[0]], f"unknown gain of {self.name}")
            g = dataclasses.replace(g, **overrides)
        self.gains = g.for_robot(dims)
        self.dims = dims
        nz, nxi, ntau = dims.nz, dims.nxi, dims.ntau
        fields = state_fields(dims)
        self._state_at, size = offsets(fields)
        self._iel = self._state_at["int_e_lambda"]
        self._s = np.zeros(size)
        s = self._s
        #: what the law reports each step, by name: (offset, length) in ``report_block``
        self.report_layout = report_layout(dims)
        #: the flat report block (r, e, LTua, c_hat, e_lambda, u_b, delta; ``report_layout``), the state's first
        self.report_block = s[: sum(n for _, n in self.report_layout.values())]
        self.diag = Diagnostics(self.report_block, dims=dims)
        # the signals of Section III (views into the flat state)
        self.e = self._field("e", nz)
        self.e_dot = self._field("e_dot", nz)
        self.zeta_r_dot = self._field("zeta_r_dot", nz)
        self.zeta_r_ddot = self._field("zeta_r_ddot", nz)
        self.r = self._field("r", nz)
        self.int_r = self._field("int_r", nz)
        self.u = self._field("u", nxi)
        self.tau = self._field("tau", ntau)
        self._Kz = np.array(self.gains.K_zeta) if hasattr(self.gains, "K_zeta") else np.ones(nz)
        self.reports = {k: nz if n == "nz" else n for k, n in type(self).reports.items()}
        bad = [k for k, n in self.reports.items() if isinstance(n, bool) or not (isinstance(n, int) and n >= 1)]
        if bad:
            raise InvalidParameterError(f"reports.{bad[0]}", self.reports[bad[0]], 'must be a length >= 1 or "nz"')
        self._report_at, n = offsets(tuple(self.reports.items()))
        self.report_values = np.full(n, np.nan)  # the declared reports, flat (NaN until written)

    def _field(self, name: str, n: int) -> np.ndarray:
        o = self._state_at[name]
        return self._s[o : o + n]

    def report(self, name: str) -> np.ndarray:
        """The view of the declared report ``name`` (its length from ``reports``) to write this step's values in."""
        o = self._report_at[name]
        return self.report_values[o : o + self.reports[name]]

    @property
    def int_e_lambda(self) -> float:
        return float(self._s[self._iel])

    @int_e_lambda.setter
    def int_e_lambda(self, v: float) -> None:
        self._s[self._iel] = v

    def reset(self) -> None:
        """Forget the integrators and estimates (called at the start of a run)."""
        self.int_r[:] = 0.0
        self.int_e_lambda = 0.0

    def signals(self, inp: ControlInput) -> None:
        """e, e', zeta_r', zeta_r'', r (nz,) of Section III into the attributes."""
        np.subtract(inp.zeta, inp.zeta_ref, out=self.e)
        np.subtract(inp.zeta_dot, inp.zeta_ref_dot, out=self.e_dot)
        np.subtract(inp.zeta_ref_dot, self._Kz * self.e, out=self.zeta_r_dot)
        np.subtract(inp.zeta_ref_ddot, self._Kz * self.e_dot, out=self.zeta_r_ddot)
        np.subtract(inp.zeta_dot, self.zeta_r_dot, out=self.r)

    def feedback(self) -> np.ndarray:
        """-K_p r - K_i int(r) (nz,) (N, N m), the common part of (24), (33), (38)."""
        g = self.gains
        return -np.array(g.K_p) * self.r - np.array(g.K_i) * self.int_r

    def force_feedback(self, inp: ControlInput, LTua: np.ndarray) -> float:
        """lambda_ref - K_f e_lambda - K_fi int(e_lambda) [- Z (C^1 zeta' + G^1 - u_a) if compensating] (N);
        ``LTua`` (nz,)."""
        g = self.gains
        e_l = inp.lambda_h - inp.lambda_ref
        ub = inp.lambda_ref - g.K_f * e_l - g.K_fi * self.int_e_lambda
        if g.compensate_bias:
            red = inp.red
            ua = np.empty(red.Lpt.shape[0])
            matvec(red.Lpt, np.ascontiguousarray(LTua, dtype=float), ua)
            ub -= dot(red.Z, red.h1 - ua)
        return ub

    @abstractmethod
    def law(self, inp: ControlInput) -> tuple[np.ndarray, float]:
        """Return ``(L^T u_a (nz,), u_b)`` for this step; may update estimates (advance them by ``inp.dt``).
        The signals (``self.e``, ``self.r``, ...) are already computed."""

    def _checked(self, out: object) -> tuple[np.ndarray, float]:
        """``law``'s output checked (a few type and shape tests, this path only: the compiled laws have their
        own ``compute``): a pair of ``L^T u_a`` (nz,) real numbers and a real number ``u_b``, else
        ``LawOutputError`` naming what came back. Non-finite values pass (the loop's guards judge them)."""
        nz = self.dims.nz
        need = f"must return (L^T u_a, u_b): {nz} real numbers (an array of shape ({nz},)) and one real number"
        if not (isinstance(out, (tuple, list)) and len(out) == 2):
            raise LawOutputError(self.name, out, need)
        LTua, ub = out
        a = LTua if isinstance(LTua, np.ndarray) else np.asarray(LTua)
        if a.shape != (nz,) or a.dtype.kind not in "fi":
            got = f"shape {a.shape}" if a.shape != (nz,) else f"{a.dtype} entries"
            raise LawOutputError(self.name, LTua, f"L^T u_a has {got}; {need}")
        if isinstance(ub, np.ndarray) and ub.shape == () and ub.dtype.kind in "fi":
            ub = ub[()]
        if isinstance(ub, (bool, np.bool_)) or not isinstance(ub, (int, float, np.integer, np.floating)):
            raise LawOutputError(self.name, ub, f"u_b is a {type(ub).__name__}; {need}")
        return a, float(ub)

    def compute(self, inp: ControlInput) -> np.ndarray:
        """Joint torques tau (ntau,) (N m) for this step: the signals, ``law`` (its output checked), eq. (21),
        the report, the integrators."""
        self.signals(inp)
        LTua, ub = self._checked(self.law(inp))
        red = inp.red
        # u = u_a - J^1T u_b with u_a = L^{+T} (L^T u_a)   (eq. (21)); the products in a fixed order (fixed_order)
        matvec(red.Lpt, np.ascontiguousarray(LTua, dtype=float), self.u)
        self.u -= red.J1 * ub
        matvec(red.B1inv, self.u, self.tau)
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
    """A built-in law whose step is one numba kernel on the flat state ``_s``, parameters ``_p`` and offsets
    table ``_ix``.

    ``_ix`` (int64) holds the state's offsets (``state_fields``, indexed by the ``SF_*`` constants), then the
    parameters' (indexed by ``PF_*`` and ``param_index(name)``): ``COMMON_PARAM_NAMES``, then the law's own
    ``param_names``, each packed from the gain of the same name (``pack_params`` for derived ones; its length
    ``param_length``). ``kernel_step(inp)`` runs the kernel with ``inp.red.w`` and the reduction's offsets
    ``inp.red.o``. Each compiled law has a plain NumPy reference in ``tests/reference_laws.py`` that it must
    match bit for bit."""

    param_names: ClassVar[tuple[str, ...]] = ()

    def __init__(self, gains: Gains | None = None, *, dims: Dims = TWO_LINK, **overrides):
        super().__init__(gains, dims=dims, **overrides)
        fields = self.param_fields(dims)
        layout, size = offsets(fields)
        self._p = np.zeros(size)
        for name, n in fields:
            self._p[layout[name] : layout[name] + n] = self.pack_params(name)
        self._ix = np.array([self._state_at[n] for n in STATE_NAMES] + [layout[n] for n, _ in fields], dtype=np.int64)

    @classmethod
    def param_fields(cls, dims: Dims) -> tuple[tuple[str, int], ...]:
        """The parameter vector's field table (name, length) for a robot of ``dims``."""
        return tuple((n, cls.param_length(n, dims)) for n in COMMON_PARAM_NAMES + cls.param_names)

    @classmethod
    def param_length(cls, name: str, dims: Dims) -> int:
        """How many numbers parameter ``name`` packs into (the gain's: ``Gains.size``); override for derived ones."""
        return cls.Gains.size(name, dims)

    @classmethod
    def param_index(cls, name: str) -> int:
        """The index in ``_ix`` of parameter ``name``'s offset (a constant for the kernels)."""
        return len(STATE_NAMES) + (COMMON_PARAM_NAMES + cls.param_names).index(name)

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
# s: the law's flat state, p: its parameters, ix: its offsets table (``CompiledLaw._ix``; state fields by SF_*,
# parameters by PF_*); redw, ro: the reduction's workspace and offsets (``Reduced.w``, ``Reduced.o``, by R_*).
# Sizes come from the arrays: nz from zeta (or another (nz,) argument), nxi = nz + 1 (k = 1 holonomic
# constraint), ntau = nxi (the two wheels and the arm's n joints drive the 2 + n coordinates of xi).


@numba.njit(cache=True, inline="always")
def k_signals(zeta, zetad, zd, zd1, zd2, redw, ro, p, s, ix):
    """e, e', zeta_r', zeta_r'', r (nz,) of Section III into the state ``s`` (as ``Controller.signals``), after
    checking that the input, the law's state and the reduction are sized for the same robot."""
    nz = zeta.shape[0]
    if (ix[SF_REP_E] - ix[SF_REP_R] != nz or ro[R_CL] - ro[R_ML] != nz * nz or zetad.shape[0] != nz
            or zd.shape[0] != nz or zd1.shape[0] != nz or zd2.shape[0] != nz):  # fmt: skip
        raise ValueError("the control input, the law and the reduction are sized for different robots")
    kz, oe, oed, ozr1, ozr2, orr = ix[PF_KZ], ix[SF_E], ix[SF_ED], ix[SF_ZR1], ix[SF_ZR2], ix[SF_R]
    for i in range(nz):
        e = zeta[i] - zd[i]
        ed = zetad[i] - zd1[i]
        zr1 = zd1[i] - p[kz + i] * e
        s[oe + i] = e
        s[oed + i] = ed
        s[ozr1 + i] = zr1
        s[ozr2 + i] = zd2[i] - p[kz + i] * ed
        s[orr + i] = zetad[i] - zr1


@numba.njit(cache=True, inline="always")
def k_feedback(p, s, ix, i):
    """Entry i of -K_p r - K_i int(r) (as ``Controller.feedback``)."""
    return -p[ix[PF_KP] + i] * s[ix[SF_R] + i] - p[ix[PF_KI] + i] * s[ix[SF_INT_R] + i]


@numba.njit(cache=True, inline="always")
def k_force_feedback(lam, lamd, redw, ro, p, s, ix, LTua, tmpx):
    """As ``Controller.force_feedback`` (LTua (nz,) given; tmpx (nxi,) scratch)."""
    nz, nxi = LTua.shape[0], tmpx.shape[0]
    e_l = lam - lamd
    ub = lamd - p[ix[PF_KF]] * e_l - p[ix[PF_KFI]] * s[ix[SF_INT_EL]]
    if p[ix[PF_COMP]] != 0.0:
        matvec(field_mat(redw, ro, R_Lpt, nxi, nz), LTua, tmpx)
        h1 = field_vec(redw, ro, R_h1, nxi)
        for i in range(nxi):
            tmpx[i] = h1[i] - tmpx[i]
        ub -= dot(field_vec(redw, ro, R_Z, nxi), tmpx)
    return ub


@numba.njit(cache=True, inline="always")
def k_force_feedforward(redw, ro, zd2, c1, delta, tmpz):
    """E4: c_1 chi / (chi + delta) Z L^{+T} zeta_ref'' with chi = c_1 ||Z L^{+T}|| (N) (tmpz (nz,) scratch)."""
    nz = zd2.shape[0]
    nxi = nz + 1
    vecmat(field_vec(redw, ro, R_Z, nxi), field_mat(redw, ro, R_Lpt, nxi, nz), tmpz)
    chi = c1 * math.sqrt(dot(tmpz, tmpz))
    return c1 * chi / (chi + delta) * dot(tmpz, zd2)


@numba.njit(cache=True, inline="always")
def k_psi_r(s, ix, zetad):
    """Psi_r (5,) of note E2 into the state."""
    nz = zetad.shape[0]
    zr1 = field_vec(s, ix, SF_ZR1, nz)
    zr2 = field_vec(s, ix, SF_ZR2, nz)
    o = ix[SF_PSI]
    n1 = math.sqrt(dot(zr1, zr1))
    s[o] = math.sqrt(dot(zr2, zr2))
    s[o + 1] = n1
    s[o + 2] = math.sqrt(dot(zetad, zetad)) * n1
    s[o + 3] = 1.0
    s[o + 4] = 1.0


@numba.njit(cache=True, inline="always")
def k_phi_m(redw, ro, s, ix, out):
    """Phi_m = M_L zeta_r'' + C_L zeta_r' + G_L (nz,) of (26) into ``out`` (nz,)."""
    nz = out.shape[0]
    a = field_vec(s, ix, SF_TMP_Z, nz)
    b = field_vec(s, ix, SF_TMP_Z2, nz)
    matvec(field_mat(redw, ro, R_ML, nz, nz), field_vec(s, ix, SF_ZR2, nz), a)
    matvec(field_mat(redw, ro, R_CL, nz, nz), field_vec(s, ix, SF_ZR1, nz), b)
    gl = field_vec(redw, ro, R_GL, nz)
    for i in range(nz):
        out[i] = a[i] + b[i] + gl[i]


@numba.njit(cache=True, inline="always")
def k_finish(dt, lam, lamd, redw, ro, s, ix, ub, nz):
    """The common tail of ``Controller.compute``: u (nxi,), tau (ntau,), the report, the integrators."""
    nxi = nz + 1
    LTua = field_vec(s, ix, SF_REP_LTUA, nz)
    u = field_vec(s, ix, SF_U, nxi)
    matvec(field_mat(redw, ro, R_Lpt, nxi, nz), LTua, u)
    j1 = field_vec(redw, ro, R_J1, nxi)
    for i in range(nxi):
        u[i] = u[i] - j1[i] * ub
    matvec(field_mat(redw, ro, R_B1inv, nxi, nxi), u, field_vec(s, ix, SF_TAU, nxi))
    el = lam - lamd
    orr, oe, orep_r, orep_e, oint = ix[SF_R], ix[SF_E], ix[SF_REP_R], ix[SF_REP_E], ix[SF_INT_R]
    for i in range(nz):
        s[orep_r + i] = s[orr + i]
        s[orep_e + i] = s[oe + i]
    s[ix[SF_REP_EL]] = el
    s[ix[SF_REP_UB]] = ub
    for i in range(nz):
        s[oint + i] += dt * s[orr + i]
    s[ix[SF_INT_EL]] += dt * el
