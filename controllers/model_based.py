"""Model-based control, seed eqs. (24)-(26) with the sign of note E1.

    L^T u_a = Phi_m - K_p r - K_i int(r),   Phi_m = M_L zeta_r'' + C_L zeta_r' + G_L     (24), (26)
    u_b     = chi_m zeta_ref'' + lambda_ref - K_f e_lambda,   chi_m = Z L^{+T} M_L       (25), (26)

All model terms come from the nominal model's reduced dynamics (``Reduced``). Compiled; its plain NumPy
reference is ``tests/reference_laws.py``.
"""

from __future__ import annotations

import numba

from mobman_mj.blas import dot, matvec
from mobman_mj.controllers.base import (
    P_COMP,
    S_PHI,
    S_REP_LTUA,
    S_TMP,
    CompiledLaw,
    ControlInput,
    k_feedback,
    k_finish,
    k_force_feedback,
    k_phi_m,
    k_signals,
)
from mobman_mj.reduction import O_ML, O_Z, O_Lpt


@numba.njit(cache=True)
def _step(dt, lam, lamd, zeta, zetad, zd, zd1, zd2, redw, p, s):
    k_signals(zeta, zetad, zd, zd1, zd2, p, s)
    phi = s[S_PHI : S_PHI + 3]
    k_phi_m(redw, s, phi)
    LTua = s[S_REP_LTUA : S_REP_LTUA + 3]
    for i in range(3):
        LTua[i] = phi[i] + k_feedback(p, s, i)
    tmp4 = s[S_TMP : S_TMP + 4]
    ub = k_force_feedback(lam, lamd, redw, p, s, LTua, tmp4)
    if p[P_COMP] == 0.0:
        # chi_m zeta_ref'' = Z L^{+T} M_L zeta_ref''   (25)
        a = s[S_TMP + 4 : S_TMP + 7]
        matvec(redw[O_ML : O_ML + 9].reshape(3, 3), zd2, a)
        matvec(redw[O_Lpt : O_Lpt + 12].reshape(4, 3), a, tmp4)
        ub += dot(redw[O_Z : O_Z + 4], tmp4)
    k_finish(dt, lam, lamd, redw, s, ub)


class ModelBased(CompiledLaw):
    name = "model_based"
    summary = "seed (24)-(26): nominal-model feed-forward, PI on r, force feedback (E1 sign)"

    def __init__(self, gains=None, **overrides):
        super().__init__(gains, **overrides)
        self.Phi_m = self._s[S_PHI : S_PHI + 3]

    def kernel_step(self, inp: ControlInput) -> None:
        _step(inp.dt, inp.lambda_h, inp.lambda_ref, inp.zeta, inp.zeta_dot, inp.zeta_ref, inp.zeta_ref_dot,
              inp.zeta_ref_ddot, inp.red.w, self._p, self._s)  # fmt: skip
