"""A plain baseline: PD on zeta with the nominal model's gravity compensation, force set-point fed forward.

    L^T u_a = G_L - K_pd e - K_dd e'
    u_b     = lambda_hd - K_f e_lambda

It shows what the seed's machinery (the model feed-forward, the robust and
adaptive terms) adds over textbook PD.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controllers.base import ControlInput, Controller, ForceGains, MotionGains, _vec


@dataclass(frozen=True)
class PDGains:
    """K_pd: stiffness (N/m for y, N m/rad for theta, theta1), > 0; K_dd: damping (N s/m, N m s/rad), >= 0."""

    K_pd: tuple[float, float, float] = (20.0, 20.0, 20.0)
    K_dd: tuple[float, float, float] = (20.0, 20.0, 20.0)

    def __post_init__(self) -> None:
        object.__setattr__(self, "K_pd", _vec("K_pd", self.K_pd, 3, strict=True))
        object.__setattr__(self, "K_dd", _vec("K_dd", self.K_dd, 3))


class PD(Controller):
    name = "pd"

    def __init__(self, motion: MotionGains | None = None, force: ForceGains | None = None, pd: PDGains | None = None):
        super().__init__(motion or MotionGains(), force or ForceGains())
        self.pd = pd or PDGains()
        self._Kpd = np.array(self.pd.K_pd)
        self._Kdd = np.array(self.pd.K_dd)

    def law(self, inp: ControlInput, dt: float) -> tuple[np.ndarray, float]:
        LTua = inp.red.GL - self._Kpd * self.e - self._Kdd * self.ed
        return LTua, self.force_feedback(inp, LTua)
