"""Model-based control, seed eqs. (24)-(26) with the sign of note E1.

    L^T u_a = Phi_m - K_p r - K_i int(r),   Phi_m = M_L zeta_r'' + C_L zeta_r' + G_L     (24), (26)
    u_b     = chi_m zeta_ref'' + lambda_ref - K_f e_lambda,   chi_m = Z L^{+T} M_L       (25), (26)

All model terms come from the nominal model's reduced dynamics (``Reduced``), for a robot of any ``dims``
(Phi_m, L^T u_a (nz,); u_b (N)). Compiled; its plain NumPy reference is ``tests/reference_laws.py``.
"""

from __future__ import annotations

import numba

from mobman_mj.controllers.base import (
    PF_COMP,
    SF_PHI,
    SF_REP_LTUA,
    SF_TMP_XI,
    SF_TMP_Z,
    CompiledLaw,
    ControlInput,
    k_feedback,
    k_finish,
    k_force_feedback,
    k_phi_m,
    k_signals,
)
from mobman_mj.fixed_order import dot, matvec
from mobman_mj.reduction import R_ML, R_Z, R_Lpt, field_mat, field_vec


@numba.njit(cache=True)
def _step(dt, lam, lamd, zeta, zetad, zd, zd1, zd2, redw, ro, p, s, ix):
    nz = zeta.shape[0]
    nxi = nz + 1
    k_signals(zeta, zetad, zd, zd1, zd2, redw, ro, p, s, ix)
    phi = field_vec(s, ix, SF_PHI, nz)
    k_phi_m(redw, ro, s, ix, phi)
    LTua = field_vec(s, ix, SF_REP_LTUA, nz)
    for i in range(nz):
        LTua[i] = phi[i] + k_feedback(p, s, ix, i)
    tmpx = field_vec(s, ix, SF_TMP_XI, nxi)
    ub = k_force_feedback(lam, lamd, redw, ro, p, s, ix, LTua, tmpx)
    if p[ix[PF_COMP]] == 0.0:
        # chi_m zeta_ref'' = Z L^{+T} M_L zeta_ref''   (25)
        a = field_vec(s, ix, SF_TMP_Z, nz)
        matvec(field_mat(redw, ro, R_ML, nz, nz), zd2, a)
        matvec(field_mat(redw, ro, R_Lpt, nxi, nz), a, tmpx)
        ub += dot(field_vec(redw, ro, R_Z, nxi), tmpx)
    k_finish(dt, lam, lamd, redw, ro, s, ix, ub, nz)


class ModelBased(CompiledLaw):
    name = "model_based"
    summary = "seed (24)-(26): nominal-model feed-forward, PI on r, force feedback (E1 sign)"

    def __init__(self, gains=None, **overrides):
        super().__init__(gains, **overrides)
        self.Phi_m = self._field("phi", self.dims.nz)

    def kernel_step(self, inp: ControlInput) -> None:
        red = inp.red
        _step(inp.dt, inp.lambda_h, inp.lambda_ref, inp.zeta, inp.zeta_dot, inp.zeta_ref, inp.zeta_ref_dot,
              inp.zeta_ref_ddot, red.w, red.o, self._p, self._s, self._ix)  # fmt: skip
