"""A plain baseline: PD on zeta with the nominal model's gravity compensation, force set-point fed forward.

    L^T u_a = G_L - K_pd e - K_dd e'       (nz,) (N, N m)
    u_b     = lambda_ref - K_f e_lambda    (N)

It shows what the seed's machinery (the model feed-forward, the robust and adaptive terms) adds over
textbook PD. Compiled; its plain NumPy reference is ``tests/reference_laws.py``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba

from mobman_mj.controllers.base import (
    SF_E,
    SF_ED,
    SF_REP_LTUA,
    SF_TMP_XI,
    CompiledLaw,
    ControlInput,
    k_finish,
    k_force_feedback,
    k_signals,
)
from mobman_mj.controllers.gains import MotionForceGains, gain
from mobman_mj.reduction import R_GL, field_vec


@dataclass(frozen=True)
class PDGains(MotionForceGains):
    K_pd: float | tuple[float, ...] = gain(
        20.0, per_coordinate=True, unit="N/m, N m/rad", minimum=0.0, strict=True, doc="stiffness on e",
        inertia_unit="1/s^2",
    )  # fmt: skip
    K_dd: float | tuple[float, ...] = gain(
        20.0, per_coordinate=True, unit="N s/m, N m s/rad", minimum=0.0, doc="damping on e'", inertia_unit="1/s"
    )


class PD(CompiledLaw):
    name = "pd"
    summary = "baseline: PD on zeta with nominal gravity compensation, force set-point fed forward"
    Gains = PDGains
    param_names = ("K_pd", "K_dd")

    def kernel_step(self, inp: ControlInput) -> None:
        red = inp.red
        _step(inp.dt, inp.lambda_h, inp.lambda_ref, inp.zeta, inp.zeta_dot, inp.zeta_ref, inp.zeta_ref_dot,
              inp.zeta_ref_ddot, red.w, red.o, self._p, self._s, self._ix)  # fmt: skip


PF_KPD, PF_KDD = PD.param_index("K_pd"), PD.param_index("K_dd")


@numba.njit(cache=True)
def _step(dt, lam, lamd, zeta, zetad, zd, zd1, zd2, redw, ro, p, s, ix):
    nz = zeta.shape[0]
    k_signals(zeta, zetad, zd, zd1, zd2, redw, ro, p, s, ix)
    LTua = field_vec(s, ix, SF_REP_LTUA, nz)
    gl = field_vec(redw, ro, R_GL, nz)
    okp, okd, oe, oed = ix[PF_KPD], ix[PF_KDD], ix[SF_E], ix[SF_ED]
    for i in range(nz):
        LTua[i] = gl[i] - p[okp + i] * s[oe + i] - p[okd + i] * s[oed + i]
    ub = k_force_feedback(lam, lamd, redw, ro, p, s, ix, LTua, field_vec(s, ix, SF_TMP_XI, nz + 1))
    k_finish(dt, lam, lamd, redw, ro, s, ix, ub, nz)
