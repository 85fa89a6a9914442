"""Desired motion zeta_d(t) with its first two derivatives, and the desired force lambda_hd(t).

Each coordinate of zeta (the seed's robot: [y, theta, theta_1]; an arm of n joints: 1 + n, ``dims.Dims``) follows

    zeta_d,i(t) = offset_i + rate_i t + sin_amp_i sin(omega_i t) + cos_amp_i cos(omega_i t)

(m or rad; rate in m/s or rad/s; omega in rad/s); a scenario that leaves ``offset`` out gets the start
configuration's zeta (``scenario.start_zeta``). The seed's Section IV is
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
    for i in range(zd.shape[0]):
        wt = w[i] * t
        s = math.sin(wt)
        c = math.cos(wt)
        zd[i] = off[i] + rate[i] * t + a[i] * s + b[i] * c
        zd1[i] = rate[i] + w[i] * (a[i] * c - b[i] * s)
        zd2[i] = -w[i] * w[i] * (a[i] * s + b[i] * c)


#: the vectors of ``Reference.flat``, in order (nz each), then lambda_hd_n, lambda_step_n, lambda_step_time_s
VECTORS = ("offset", "rate", "sin_amp", "cos_amp", "omega")


def flat_size(nz: int) -> int:
    """Floats in ``Reference.flat`` for nz coordinates."""
    return len(VECTORS) * nz + 3


@numba.njit(cache=True, inline="always")
def evaluate_flat(t, p, zd, zd1, zd2):
    """``Reference.evaluate`` on its flat parameters ``p`` (``Reference.flat``, nz = zd's length): the same numbers."""
    n = zd.shape[0]
    _evaluate(t, p[0:n], p[n : 2 * n], p[2 * n : 3 * n], p[3 * n : 4 * n], p[4 * n : 5 * n], zd, zd1, zd2)
    return p[5 * n] + (p[5 * n + 1] if t >= p[5 * n + 2] else 0.0)


@dataclass(frozen=True)
class Reference:
    """zeta_d(t) and lambda_hd(t); the vector fields have one entry per coordinate of zeta (the seed's robot:
    y, theta, theta1; every vector the same length).

    offset: (m, rad, ...); rate: (m/s, rad/s, ...); sin_amp, cos_amp: (m, rad, ...);
    omega: angular frequency (rad/s); lambda_hd_n: desired normal force (N), > 0;
    lambda_step_n, lambda_step_time_s: a step added to lambda_hd at that time (N, s; the stepped set-point
    stays > 0; time inf: no step).
    """

    offset: tuple[float, ...] = (0.0, 0.0, 0.0)
    rate: tuple[float, ...] = (0.0, 0.0, 0.0)
    sin_amp: tuple[float, ...] = (0.0, 0.0, 0.0)
    cos_amp: tuple[float, ...] = (0.0, 0.0, 0.0)
    omega: tuple[float, ...] = (1.0, 1.0, 1.0)
    lambda_hd_n: float = 10.0
    lambda_step_n: float = 0.0
    lambda_step_time_s: float = math.inf

    def __post_init__(self) -> None:
        n = len(self.offset) if isinstance(self.offset, (list, tuple)) else 0
        if n < 1:
            raise InvalidParameterError("offset", self.offset, "must be a list of numbers, one per coordinate of zeta")
        for name in VECTORS:
            object.__setattr__(self, name, finite_tuple(name, getattr(self, name), n, "one per coordinate of zeta"))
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
        """Fill zeta_d (nz,), zeta_d' (nz,), zeta_d'' (nz,) at time ``t`` (s); return lambda_hd (N)."""
        off, rate, a, b, w = self._arrays
        _evaluate(float(t), off, rate, a, b, w, zd, zd1, zd2)
        return self.lambda_hd_n + (self.lambda_step_n if t >= self.lambda_step_time_s else 0.0)


#: The seed's Section IV reference.
SEED = Reference(offset=(0.0, 0.0, math.pi / 4), sin_amp=(1.5, 1.0, 0.0), cos_amp=(0.0, 0.0, -math.pi / 4))
