"""The two engines' models of one robot at a state: Pinocchio's and MuJoCo's, and the map between their states.

``EnginePair`` is what ``mobman check`` compares (``check.py``: its checks and the testbed's own pairs,
``NominalPair`` and ``GenericPair``; ``robots.engines.RobotPair`` for a described robot). A subclass says how a
Pinocchio state ``(q_pin, v_pin)`` is written into MuJoCo and what ``T`` (MuJoCo's ``qvel = T v_pin``) and
``T' v_pin`` are.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin

#: the name of the tip: a MuJoCo site and a Pinocchio frame, where the model has one
TIP = "tip"


class EnginePair:
    """Pinocchio's and MuJoCo's models of one file, and the map between their states.

    Subclasses say how a Pinocchio state ``(q_pin, v_pin)`` is written into
    MuJoCo and what ``T`` (MuJoCo's ``qvel = T v_pin``) and ``T' v_pin`` are.
    """

    mode: str
    description: str
    pin_model: pin.Model
    pin_data: pin.Data
    mj_model: mujoco.MjModel
    mj_data: mujoco.MjData
    pin_tip: int | None  # Pinocchio frame id of the tip, if any
    mj_tip: int | None  # MuJoCo site id of the tip, if any

    def random_state(self, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    def set_state(self, q: np.ndarray, v: np.ndarray) -> None:
        """Write the state into MuJoCo's data and run ``mj_forward``."""
        raise NotImplementedError

    def velocity_map(self, q: np.ndarray) -> np.ndarray:
        """``T`` (mj nv, pin nv)."""
        raise NotImplementedError

    def velocity_map_rate(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """``T' v`` (mj nv,)."""
        raise NotImplementedError

    def _find_tip(self) -> None:
        site = mujoco.mj_name2id(self.mj_model, mujoco.mjtObj.mjOBJ_SITE, TIP)
        has_frame = self.pin_model.existFrame(TIP)
        if site >= 0 and has_frame:
            self.mj_tip, self.pin_tip = site, self.pin_model.getFrameId(TIP)
        else:
            self.mj_tip = self.pin_tip = None
