"""mobman-mj: a physics testbed for motion/force control of wheeled mobile manipulators.

MuJoCo simulates the true plant; Pinocchio holds the nominal model the
controllers use. See docs/control-step.md for the data flow of one control step.

The public interface of a control law is importable from here (loaded on first use, so that
``import mobman_mj`` stays cheap)::

    from mobman_mj import Controller, ControlInput, MotionForceGains, gain
    from mobman_mj import dot, matvec, spd_inverse   # fixed-order products (the same bits on every CPU)
"""

__version__ = "0.1.0"

_PUBLIC = {
    "Controller": "mobman_mj.controllers.base",
    "ControlInput": "mobman_mj.controllers.base",
    "Diagnostics": "mobman_mj.controllers.base",
    "Vanishing": "mobman_mj.controllers.base",
    "Gains": "mobman_mj.controllers.gains",
    "MotionForceGains": "mobman_mj.controllers.gains",
    "gain": "mobman_mj.controllers.gains",
    "Reduced": "mobman_mj.reduction",
    # products and an inverse in a fixed order: a law using them gives the same bits on every CPU (NumPy's @ and
    # linalg go to a BLAS whose kernel depends on the CPU)
    "dot": "mobman_mj.fixed_order",
    "matvec": "mobman_mj.fixed_order",
    "vecmat": "mobman_mj.fixed_order",
    "matmul": "mobman_mj.fixed_order",
    "spd_inverse": "mobman_mj.fixed_order",
}

__all__ = ["__version__", *_PUBLIC]


def __getattr__(name: str):
    if name in _PUBLIC:
        import importlib

        return getattr(importlib.import_module(_PUBLIC[name]), name)
    raise AttributeError(f"module 'mobman_mj' has no attribute {name!r}")
