"""Model-based control, seed eqs. (24)-(26) with the sign of note E1.

    L^T u_a = Phi_m - K_p r - K_i int(r),   Phi_m = M_L zeta_r'' + C_L zeta_r' + G_L     (24), (26)
    u_b     = chi_m zeta_d'' + lambda_hd - K_f e_lambda,   chi_m = Z L^{+T} M_L          (25), (26)

All model terms come from the nominal model's reduced dynamics (``Reduced``).
"""

from __future__ import annotations

import numpy as np

from controllers.base import ControlInput, Controller, ForceGains, MotionGains


class ModelBased(Controller):
    name = "model_based"

    def __init__(self, motion: MotionGains | None = None, force: ForceGains | None = None):
        super().__init__(motion or MotionGains(), force or ForceGains())
        self.Phi_m = np.zeros(3)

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
