"""Model-based control, seed eqs. (24)-(26) with the sign of note E1.

    L^T u_a = Phi_m - K_p r - K_i int(r),   Phi_m = M_L zeta_r'' + C_L zeta_r' + G_L     (24), (26)
    u_b     = chi_m zeta_d'' + lambda_hd - K_f e_lambda,   chi_m = Z L^{+T} M_L          (25), (26)

All model terms come from the nominal model's reduced dynamics (``Reduced``).
``law`` is the plain NumPy form; ``_kernel`` the compiled one ``compute`` runs (the same arithmetic).
"""

from __future__ import annotations

import numba
import numpy as np

from mobman_mj.blas import dot, matvec
from mobman_mj.controllers.base import (
    D_LTUA,
    P_COMP,
    S_PHI,
    S_TMP,
    ControlInput,
    Controller,
    ForceGains,
    MotionGains,
    k_feedback,
    k_finish,
    k_force_feedback,
    k_phi_m,
    k_signals,
)
from mobman_mj.reduction import _O_ML, _O_Z, _O_Lpt


@numba.njit(cache=True)
def _step(dt, lam, lamd, zeta, zetad, zd, zd1, zd2, redw, p, s):
    k_signals(zeta, zetad, zd, zd1, zd2, p, s)
    phi = s[S_PHI : S_PHI + 3]
    k_phi_m(redw, s, phi)
    LTua = s[D_LTUA : D_LTUA + 3]
    for i in range(3):
        LTua[i] = phi[i] + k_feedback(p, s, i)
    tmp4 = s[S_TMP : S_TMP + 4]
    ub = k_force_feedback(lam, lamd, redw, p, s, LTua, tmp4)
    if p[P_COMP] == 0.0:
        # chi_m zeta_d'' = Z L^{+T} M_L zeta_d''   (25)
        a = s[S_TMP + 4 : S_TMP + 7]
        matvec(redw[_O_ML : _O_ML + 9].reshape(3, 3), zd2, a)
        matvec(redw[_O_Lpt : _O_Lpt + 12].reshape(4, 3), a, tmp4)
        ub += dot(redw[_O_Z : _O_Z + 4], tmp4)
    k_finish(dt, lam, lamd, redw, s, ub)


class ModelBased(Controller):
    name = "model_based"
    _has_kernel = True

    def __init__(self, motion: MotionGains | None = None, force: ForceGains | None = None):
        super().__init__(motion or MotionGains(), force or ForceGains())
        self.Phi_m = self._s[S_PHI : S_PHI + 3]

    def law(self, inp: ControlInput, dt: float) -> tuple[np.ndarray, float]:
        red = inp.red
        # Phi_m = C_m Psi_m = M_L zeta_r'' + C_L zeta_r' + G_L   (26), E1: +Phi_m cancels mu
        self.Phi_m[:] = red.ML @ self.zr2 + red.CL @ self.zr1 + red.GL
        LTua = self.Phi_m + self.feedback()
        ub = self.force_feedback(inp, LTua)
        if not self.force.compensate_bias:
            # chi_m zeta_d'' = Z L^{+T} M_L zeta_d''   (25)
            ub += float(red.Z @ (red.Lpt @ (red.ML @ inp.zeta_d2)))
        return LTua, ub

    def _kernel(self, inp: ControlInput, dt: float) -> None:
        _step(dt, inp.lambda_h, inp.lambda_hd, inp.zeta, inp.zetad, inp.zeta_d, inp.zeta_d1, inp.zeta_d2,
              inp.red.w, self._p, self._s)  # fmt: skip
