"""Control laws, one per file, and a registry by name.

``make(name)`` builds a law with its default gains (the seed's for the seed's
laws); ``CONTROLLERS`` lists the names with one line each.
"""

from __future__ import annotations

from collections.abc import Callable

from mobman_mj.controllers.adaptive_robust import AdaptiveParams, AdaptiveRobust
from mobman_mj.controllers.base import Controller, ForceGains, MotionGains, Vanishing
from mobman_mj.controllers.model_based import ModelBased
from mobman_mj.controllers.pd import PD, PDGains
from mobman_mj.controllers.robust import Robust, RobustParams
from mobman_mj.errors import UnknownNameError

PLUS_MOTION = MotionGains(K_zeta=(2.0, 2.0, 2.0), K_p=(20.0, 20.0, 20.0), K_i=(0.0, 0.0, 0.0))
PLUS_FORCE = ForceGains(K_f=0.5, K_fi=20.0, compensate_bias=True)
PLUS_ADAPT = AdaptiveParams(
    gamma=(25.0,) * 5, delta=Vanishing(scale=1.0, floor=0.05), omega=Vanishing(scale=1.0, floor=0.01), feedforward=True
)


def adaptive_robust_plus(
    motion: MotionGains | None = None, force: ForceGains | None = None, params: AdaptiveParams | None = None
) -> AdaptiveRobust:
    """The project's answer to the seed: the adaptive robust law with floors on delta and omega
    (note E12), the nominal force-bias compensation and an integral of e_lambda (note E5),
    stiffer motion gains, the nominal model's feed-forward Phi^ of (26) in the motion law (so
    the adapted bounds cover only the model's error, not all of mu), and Gamma = 25.

    Why these numbers (paper scenario, 30 % error, measured; issue 4 notes): without Phi^ the
    bound c^T Psi_r falls below ||mu|| (77 N against 52 N) wherever |theta| nears 1 rad, since
    M_L[0, 0] grows as sec^2(theta), and e_y peaks there. With Phi^, the tail RMS of e_y over
    Gamma = 2.5, 10, 25, 50 is 0.025, 0.011, 0.006, 0.004 m; at Gamma = 50 the exact-model run
    aborts in the start-up from E7's state (tip contact lost > 50 ms), at 25 it completes (tip
    bounces in the first 0.25 s, as at 2.5). At 25, c_1 ends near 11, about the model error's
    bound 0.3 max lambda(M_L) = 13. K_zeta = 5, or K_p = 100 on y, aborts in that start-up
    (wheel lift, tip contact lost), so K_zeta and K_p stay at 2 and 20. A nominal model 30 %
    heavier than the plant (scale 1.3) aborts in the start-up at every Gamma tried."""
    c = AdaptiveRobust(motion or PLUS_MOTION, force or PLUS_FORCE, params or PLUS_ADAPT)
    c.name = "adaptive_robust_plus"
    return c


CONTROLLERS: dict[str, tuple[Callable[..., Controller], str]] = {
    "model_based": (ModelBased, "seed (24)-(26): nominal-model feed-forward, PI on r, force feedback (E1 sign)"),
    "robust": (Robust, "seed (33)-(34): known bounds C_r, boundary layer delta(t) (E2, E4)"),
    "adaptive_robust": (AdaptiveRobust, "seed (38)-(41): adapted bounds c_i, leakage omega(t) (E2-E4)"),
    "adaptive_robust_plus": (
        adaptive_robust_plus,
        "adaptive robust with nominal feed-forward, delta/omega floors, force-bias compensation",
    ),
    "pd": (PD, "baseline: PD on zeta with nominal gravity compensation, force set-point fed forward"),
}


def make(name: str, **kwargs) -> Controller:
    """Build controller ``name`` with keyword arguments for its constructor (gains dataclasses)."""
    if name not in CONTROLLERS:
        raise UnknownNameError("controller", name, CONTROLLERS)
    return CONTROLLERS[name][0](**kwargs)


__all__ = [
    "CONTROLLERS",
    "PD",
    "AdaptiveParams",
    "AdaptiveRobust",
    "Controller",
    "ForceGains",
    "ModelBased",
    "MotionGains",
    "PDGains",
    "Robust",
    "RobustParams",
    "Vanishing",
    "adaptive_robust_plus",
    "make",
]
