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

import numpy as np

from mobman_mj.errors import InvalidParameterError
from mobman_mj.reduction import Reduced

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


@dataclass
class Diagnostics:
    """What a controller reports at each step (filled in place).

    r (3,); e (3,); e_lambda (N); LTua (3,) (N, N m, N m); u_b (N); c_hat (5,) (the
    adaptive estimates, or the fixed bounds); delta (the boundary layer delta_1 now).
    """

    r: np.ndarray = field(default_factory=lambda: np.zeros(3))
    e: np.ndarray = field(default_factory=lambda: np.zeros(3))
    e_lambda: float = 0.0
    LTua: np.ndarray = field(default_factory=lambda: np.zeros(3))
    u_b: float = 0.0
    c_hat: np.ndarray = field(default_factory=lambda: np.full(N_ESTIMATES, np.nan))
    delta: float = np.nan


class Controller(ABC):
    """A motion/force control law. Subclasses implement ``law``; ``compute`` wraps the common signals."""

    name: str = ""

    def __init__(self, motion: MotionGains, force: ForceGains):
        self.motion = motion
        self.force = force
        self._Kz = np.array(motion.K_zeta)
        self._Kp = np.array(motion.K_p)
        self._Ki = np.array(motion.K_i)
        self.diag = Diagnostics()
        # signals, reused
        self.e = np.zeros(3)
        self.ed = np.zeros(3)
        self.zr1 = np.zeros(3)
        self.zr2 = np.zeros(3)
        self.r = np.zeros(3)
        self.int_r = np.zeros(3)
        self.int_e_lambda = 0.0
        self.u = np.zeros(4)
        self.tau = np.zeros(4)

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

    def compute(self, inp: ControlInput, dt: float) -> np.ndarray:
        """Joint torques tau (4,) (N m) for this step; ``dt`` (s) is the time to the next control step."""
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
