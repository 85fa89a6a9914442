"""A plain baseline: PD on zeta with the nominal model's gravity compensation, force set-point fed forward.

    L^T u_a = G_L - K_pd e - K_dd e'
    u_b     = lambda_hd - K_f e_lambda

It shows what the seed's machinery (the model feed-forward, the robust and
adaptive terms) adds over textbook PD. ``law`` is the plain NumPy form; ``_kernel`` the compiled
one ``compute`` runs (the same arithmetic).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from mobman_mj.controllers.base import (
    D_LTUA,
    P_LAW,
    S_E,
    S_ED,
    S_TMP,
    ControlInput,
    Controller,
    ForceGains,
    MotionGains,
    _vec,
    k_finish,
    k_force_feedback,
    k_signals,
)
from mobman_mj.reduction import _O_GL


@dataclass(frozen=True)
class PDGains:
    """K_pd: stiffness (N/m for y, N m/rad for theta, theta1), > 0; K_dd: damping (N s/m, N m s/rad), >= 0."""

    K_pd: tuple[float, float, float] = (20.0, 20.0, 20.0)
    K_dd: tuple[float, float, float] = (20.0, 20.0, 20.0)

    def __post_init__(self) -> None:
        object.__setattr__(self, "K_pd", _vec("K_pd", self.K_pd, 3, strict=True))
        object.__setattr__(self, "K_dd", _vec("K_dd", self.K_dd, 3))


@numba.njit(cache=True)
def _step(dt, lam, lamd, zeta, zetad, zd, zd1, zd2, redw, p, s):
    k_signals(zeta, zetad, zd, zd1, zd2, p, s)
    LTua = s[D_LTUA : D_LTUA + 3]
    for i in range(3):
        LTua[i] = redw[_O_GL + i] - p[P_LAW + i] * s[S_E + i] - p[P_LAW + 3 + i] * s[S_ED + i]
    ub = k_force_feedback(lam, lamd, redw, p, s, LTua, s[S_TMP : S_TMP + 4])
    k_finish(dt, lam, lamd, redw, s, ub)


class PD(Controller):
    name = "pd"
    _has_kernel = True

    def __init__(self, motion: MotionGains | None = None, force: ForceGains | None = None, pd: PDGains | None = None):
        super().__init__(motion or MotionGains(), force or ForceGains())
        self.pd = pd or PDGains()
        self._Kpd = np.array(self.pd.K_pd)
        self._Kdd = np.array(self.pd.K_dd)
        self._p[P_LAW : P_LAW + 3] = self._Kpd
        self._p[P_LAW + 3 : P_LAW + 6] = self._Kdd

    def law(self, inp: ControlInput, dt: float) -> tuple[np.ndarray, float]:
        LTua = inp.red.GL - self._Kpd * self.e - self._Kdd * self.ed
        return LTua, self.force_feedback(inp, LTua)

    def _kernel(self, inp: ControlInput, dt: float) -> None:
        _step(dt, inp.lambda_h, inp.lambda_hd, inp.zeta, inp.zetad, inp.zeta_d, inp.zeta_d1, inp.zeta_d2,
              inp.red.w, self._p, self._s)  # fmt: skip
