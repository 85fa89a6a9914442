"""Control laws, one per file, and a registry by name.

``make(name)`` builds a law with its default gains (the seed's for the seed's
laws); ``CONTROLLERS`` lists the names with one line each.
"""

from __future__ import annotations

from collections.abc import Callable

from controllers.adaptive_robust import AdaptiveParams, AdaptiveRobust
from controllers.base import Controller, ForceGains, MotionGains, Vanishing
from controllers.model_based import ModelBased
from controllers.pd import PD, PDGains
from controllers.robust import Robust, RobustParams
from mobman_mj.errors import UnknownNameError

PLUS_MOTION = MotionGains(K_zeta=(2.0, 2.0, 2.0), K_p=(20.0, 20.0, 20.0), K_i=(0.0, 0.0, 0.0))
PLUS_FORCE = ForceGains(K_f=0.5, K_fi=20.0, compensate_bias=True)
PLUS_ADAPT = AdaptiveParams(delta=Vanishing(scale=1.0, floor=0.05), omega=Vanishing(scale=1.0, floor=0.01))


def adaptive_robust_plus(
    motion: MotionGains | None = None, force: ForceGains | None = None, params: AdaptiveParams | None = None
) -> AdaptiveRobust:
    """The project's answer to the seed: the adaptive robust law with floors on delta and omega
    (note E12), the nominal force-bias compensation and an integral of e_lambda (note E5), and
    stiffer motion gains."""
    c = AdaptiveRobust(motion or PLUS_MOTION, force or PLUS_FORCE, params or PLUS_ADAPT)
    c.name = "adaptive_robust_plus"
    return c


CONTROLLERS: dict[str, tuple[Callable[..., Controller], str]] = {
    "model_based": (ModelBased, "seed (24)-(26): nominal-model feed-forward, PI on r, force feedback (E1 sign)"),
    "robust": (Robust, "seed (33)-(34): known bounds C_r, boundary layer delta(t) (E2, E4)"),
    "adaptive_robust": (AdaptiveRobust, "seed (38)-(41): adapted bounds c_i, leakage omega(t) (E2-E4)"),
    "adaptive_robust_plus": (adaptive_robust_plus, "adaptive robust with delta/omega floors, force-bias compensation"),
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
