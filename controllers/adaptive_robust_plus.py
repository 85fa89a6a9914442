"""The project's answer to the seed: the adaptive robust law (38)-(41) with other defaults.

Floors on delta and omega (note E12), the nominal force-bias compensation and an integral of e_lambda
(note E5), stiffer motion gains, the nominal model's feed-forward Phi^ of (26) in the motion law (so the
adapted bounds cover only the model's error, not all of mu), and Gamma = 25.

Why these numbers (paper scenario, 30 % error, measured; issue 4 notes): without Phi^ the bound c^T Psi_r
falls below ||mu|| (77 N against 52 N) wherever |theta| nears 1 rad, since M_L[0, 0] grows as sec^2(theta),
and e_y peaks there. With Phi^, the tail RMS of e_y over Gamma = 2.5, 10, 25, 50 is 0.025, 0.011, 0.006,
0.004 m; at Gamma = 50 the exact-model run aborts in the start-up from E7's state (tip contact lost > 50 ms),
at 25 it completes (tip bounces in the first 0.25 s, as at 2.5). At 25, c_1 ends near 11, about the model
error's bound 0.3 max lambda(M_L) = 13. K_zeta = 5, or K_p = 100 on y, aborts in that start-up (wheel lift,
tip contact lost), so K_zeta and K_p stay at 2 and 20. A nominal model 30 % heavier than the plant
(scale 1.3) aborts in the start-up at every Gamma tried.
"""

from __future__ import annotations

from dataclasses import dataclass

from mobman_mj.controllers.adaptive_robust import AdaptiveRobust, AdaptiveRobustGains
from mobman_mj.controllers.base import N_ESTIMATES
from mobman_mj.controllers.gains import gain


@dataclass(frozen=True)
class AdaptiveRobustPlusGains(AdaptiveRobustGains):
    K_zeta: float | tuple[float, ...] = gain(2.0, per_coordinate=True, unit="1/s", minimum=0.0, strict=True,
                                             inertia_unit="1/(kg s), 1/(kg m^2 s)",
                                             doc="zeta_r' = zeta_ref' - K_zeta e")  # fmt: skip
    K_p: float | tuple[float, ...] = gain(20.0, per_coordinate=True, unit="N s/m, N m s/rad", minimum=0.0,
                                          strict=True, inertia_unit="1/s", doc="on r = e' + K_zeta e")  # fmt: skip
    K_f: float = gain(0.5, unit="1", minimum=0.0, doc="u_b per N of force error e_lambda")
    K_fi: float = gain(20.0, unit="1/s", minimum=0.0, doc="on the integral of e_lambda (note E5)")
    compensate_bias: bool = gain(True, unit="", doc="add the nominal -Z (C^1 zeta' + G^1 - u_a) to u_b (E5)")
    gamma: tuple[float, ...] = gain(25.0, length=N_ESTIMATES, unit="1", minimum=0.0, strict=True,
                                    doc="adaptation gains Gamma")  # fmt: skip
    delta_floor: float = gain(0.05, unit="N, N m", minimum=0.0, doc="lower bound of delta (note E12)")
    omega_floor: float = gain(0.01, unit="1/s", minimum=0.0, doc="lower bound of the leakage (note E12)")
    feedforward: bool = gain(True, unit="", doc="add the nominal Phi^ of (26) to L^T u_a")


class AdaptiveRobustPlus(AdaptiveRobust):
    name = "adaptive_robust_plus"
    summary = "adaptive robust with nominal feed-forward, delta/omega floors, force-bias compensation"
    Gains = AdaptiveRobustPlusGains
