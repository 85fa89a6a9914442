"""A plain baseline: PD on zeta with the nominal model's gravity compensation, force set-point fed forward.

    L^T u_a = G_L - K_pd e - K_dd e'
    u_b     = lambda_ref - K_f e_lambda

It shows what the seed's machinery (the model feed-forward, the robust and adaptive terms) adds over
textbook PD. Compiled; its plain NumPy reference is ``tests/reference_laws.py``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba

from mobman_mj.controllers.base import (
    S_E,
    S_ED,
    S_REP_LTUA,
    S_TMP,
    CompiledLaw,
    ControlInput,
    k_finish,
    k_force_feedback,
    k_signals,
)
from mobman_mj.controllers.gains import MotionForceGains, gain
from mobman_mj.reduction import O_GL


@dataclass(frozen=True)
class PDGains(MotionForceGains):
    K_pd: tuple[float, float, float] = gain(
        20.0, length=3, unit="N/m, N m/rad", minimum=0.0, strict=True, doc="stiffness on e"
    )
    K_dd: tuple[float, float, float] = gain(20.0, length=3, unit="N s/m, N m s/rad", minimum=0.0, doc="damping on e'")


class PD(CompiledLaw):
    name = "pd"
    summary = "baseline: PD on zeta with nominal gravity compensation, force set-point fed forward"
    Gains = PDGains
    param_fields = (("K_pd", 3), ("K_dd", 3))

    def kernel_step(self, inp: ControlInput) -> None:
        _step(inp.dt, inp.lambda_h, inp.lambda_ref, inp.zeta, inp.zeta_dot, inp.zeta_ref, inp.zeta_ref_dot,
              inp.zeta_ref_ddot, inp.red.w, self._p, self._s)  # fmt: skip


_PO = PD.param_offsets()
P_KPD, P_KDD = _PO["K_pd"], _PO["K_dd"]


@numba.njit(cache=True)
def _step(dt, lam, lamd, zeta, zetad, zd, zd1, zd2, redw, p, s):
    k_signals(zeta, zetad, zd, zd1, zd2, p, s)
    LTua = s[S_REP_LTUA : S_REP_LTUA + 3]
    for i in range(3):
        LTua[i] = redw[O_GL + i] - p[P_KPD + i] * s[S_E + i] - p[P_KDD + i] * s[S_ED + i]
    ub = k_force_feedback(lam, lamd, redw, p, s, LTua, s[S_TMP : S_TMP + 4])
    k_finish(dt, lam, lamd, redw, s, ub)
