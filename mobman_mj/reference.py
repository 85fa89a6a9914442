"""Desired motion zeta_d(t) with its first two derivatives, and the desired force lambda_hd(t).

Each coordinate of zeta = [y, theta, theta_1] follows

    zeta_d,i(t) = offset_i + rate_i t + sin_amp_i sin(omega_i t) + cos_amp_i cos(omega_i t)

(m or rad; rate in m/s or rad/s; omega in rad/s). The seed's Section IV is
``y_d = 1.5 sin t``, ``theta_d = sin t``, ``theta_1d = pi/4 (1 - cos t)``,
``lambda_hd = 10 N``: ``SEED``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from mobman_mj.errors import InvalidParameterError
from mobman_mj.validation import finite_tuple


@numba.njit(cache=True)
def _evaluate(t, off, rate, a, b, w, zd, zd1, zd2):
    """``Reference.evaluate``'s arithmetic per coordinate, in NumPy's order (same bits)."""
    for i in range(3):
        wt = w[i] * t
        s = math.sin(wt)
        c = math.cos(wt)
        zd[i] = off[i] + rate[i] * t + a[i] * s + b[i] * c
        zd1[i] = rate[i] + w[i] * (a[i] * c - b[i] * s)
        zd2[i] = -w[i] * w[i] * (a[i] * s + b[i] * c)


#: the flat parameters of ``Reference.flat`` (FLAT_SIZE floats): offset, rate, sin_amp, cos_amp, omega (3 each),
#: then lambda_hd_n, lambda_step_n, lambda_step_time_s
FLAT_SIZE = 18


@numba.njit(cache=True, inline="always")
def evaluate_flat(t, p, zd, zd1, zd2):
    """``Reference.evaluate`` on its flat parameters ``p`` (``Reference.flat``): the same numbers."""
    _evaluate(t, p[0:3], p[3:6], p[6:9], p[9:12], p[12:15], zd, zd1, zd2)
    return p[15] + (p[16] if t >= p[17] else 0.0)


@dataclass(frozen=True)
class Reference:
    """zeta_d(t) and lambda_hd(t); fields are per coordinate (y, theta, theta1).

    offset: (m, rad, rad); rate: (m/s, rad/s, rad/s); sin_amp, cos_amp: (m, rad, rad);
    omega: angular frequency (rad/s); lambda_hd_n: desired normal force (N), > 0;
    lambda_step_n, lambda_step_time_s: a step added to lambda_hd at that time (N, s; the stepped set-point
    stays > 0; time inf: no step).
    """

    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rate: tuple[float, float, float] = (0.0, 0.0, 0.0)
    sin_amp: tuple[float, float, float] = (0.0, 0.0, 0.0)
    cos_amp: tuple[float, float, float] = (0.0, 0.0, 0.0)
    omega: tuple[float, float, float] = (1.0, 1.0, 1.0)
    lambda_hd_n: float = 10.0
    lambda_step_n: float = 0.0
    lambda_step_time_s: float = math.inf

    def __post_init__(self) -> None:
        for name in ("offset", "rate", "sin_amp", "cos_amp", "omega"):
            object.__setattr__(self, name, finite_tuple(name, getattr(self, name), 3, "y, theta, theta1"))
        if not (math.isfinite(self.lambda_hd_n) and self.lambda_hd_n > 0):
            raise InvalidParameterError(
                "lambda_hd_n", self.lambda_hd_n, "must be a positive force in N (the surface can only push)"
            )
        if not (math.isfinite(self.lambda_step_n) and self.lambda_hd_n + self.lambda_step_n > 0):
            raise InvalidParameterError(
                "lambda_step_n", self.lambda_step_n,
                f"must be finite and leave the set-point lambda_hd_n + lambda_step_n > 0 N (lambda_hd_n = "
                f"{self.lambda_hd_n:g}): the surface can only push",
            )  # fmt: skip
        if not self.lambda_step_time_s >= 0:  # inf: no step
            raise InvalidParameterError("lambda_step_time_s", self.lambda_step_time_s, "must be >= 0 s (or inf)")
        arrays = tuple(np.array(getattr(self, n)) for n in ("offset", "rate", "sin_amp", "cos_amp", "omega"))
        object.__setattr__(self, "_arrays", arrays)
        flat = np.array([*np.concatenate(arrays), self.lambda_hd_n, self.lambda_step_n, self.lambda_step_time_s])
        flat.setflags(write=False)
        object.__setattr__(self, "flat", flat)

    def evaluate(self, t: float, zd: np.ndarray, zd1: np.ndarray, zd2: np.ndarray) -> float:
        """Fill zeta_d (3,), zeta_d' (3,), zeta_d'' (3,) at time ``t`` (s); return lambda_hd (N)."""
        off, rate, a, b, w = self._arrays
        _evaluate(float(t), off, rate, a, b, w, zd, zd1, zd2)
        return self.lambda_hd_n + (self.lambda_step_n if t >= self.lambda_step_time_s else 0.0)


#: The seed's Section IV reference.
SEED = Reference(offset=(0.0, 0.0, math.pi / 4), sin_amp=(1.5, 1.0, 0.0), cos_amp=(0.0, 0.0, -math.pi / 4))
