"""Control laws, one per file, and the registry (``registry.py``): built-ins, entry points, module or file paths.

``make(name, **gains)`` builds a law with its default gains (the seed's for the seed's laws) and the given
gains on top; ``CONTROLLERS`` maps each built-in name to its class (``registered()`` adds the entry points').
"""

from __future__ import annotations

from mobman_mj.controllers.adaptive_robust import AdaptiveRobust, AdaptiveRobustGains
from mobman_mj.controllers.adaptive_robust_plus import AdaptiveRobustPlus, AdaptiveRobustPlusGains
from mobman_mj.controllers.adaptive_robust_soft import AdaptiveRobustSoft, AdaptiveRobustSoftGains
from mobman_mj.controllers.base import CompiledLaw, ControlInput, Controller, Diagnostics, Vanishing
from mobman_mj.controllers.gains import Gains, MotionForceGains, format_gains, gain
from mobman_mj.controllers.model_based import ModelBased
from mobman_mj.controllers.pd import PD, PDGains
from mobman_mj.controllers.registry import BUILTIN, ENTRY_POINT_GROUP, make, registered, resolve
from mobman_mj.controllers.robust import Robust, RobustGains

#: the built-in laws by name
CONTROLLERS: dict[str, type[Controller]] = {c.name: c for c in BUILTIN}

__all__ = [
    "BUILTIN",
    "CONTROLLERS",
    "ENTRY_POINT_GROUP",
    "PD",
    "AdaptiveRobust",
    "AdaptiveRobustGains",
    "AdaptiveRobustPlus",
    "AdaptiveRobustPlusGains",
    "AdaptiveRobustSoft",
    "AdaptiveRobustSoftGains",
    "CompiledLaw",
    "ControlInput",
    "Controller",
    "Diagnostics",
    "Gains",
    "ModelBased",
    "MotionForceGains",
    "PDGains",
    "Robust",
    "RobustGains",
    "Vanishing",
    "format_gains",
    "gain",
    "make",
    "registered",
    "resolve",
]
