"""The motors between the law's torque and the plant: a brushed DC motor behind a gear and a current-controlled
driver, per joint, and its rotor and friction in MuJoCo's model.

A DC motor of torque constant k_t (N m/A, equal to its back-EMF constant in V s/rad), winding resistance R (ohm),
gear ratio G and driver supply V (V), at joint speed q' (rad/s, the motor turns at G q'), each plant step of dt::

    i_ref = tau_cmd / (G k_t)                          the current the command asks for (A)
    i    += (1 - exp(-dt / T)) (i_ref - i)             the driver's current loop, first order of time constant T
    i     = clip(i, -i_max, i_max)                     the driver's current limit (none if i_max = 0)
    i     = clip(i, (-V - k_t G q') / R, (V - k_t G q') / R)   the supply: the terminal voltage R i + k_t G q'
                                                                is within [-V, V] (the winding's inductance is
                                                                the driver's lag, T)
    tau   = G k_t i                                    the joint torque applied (N m)

so its torque-speed envelope is the line from the stall torque G k_t V / R (at q' = 0) to the no-load speed
V / (k_t G) (at tau = 0). The driver's lag is computed here and not by MuJoCo's actuator dynamics (``dyntype
filter``) because the supply's limit depends on the speed after the lag; what MuJoCo models the same, it does: the
rotor's inertia seen through the gear, G^2 J, is the joint's ``dof_armature``, and the joint-side viscous and
Coulomb friction are its ``dof_damping`` and ``dof_frictionloss`` (``apply_to_model``), in the plant only: the
nominal model does not know them.

The speed in the supply's limit is the step's start's (the loop's measurement), so the limit is a discrete loop of
gain dt (G k_t)^2 / (R J) on a joint of inertia J (its armature included): it rings at 1 and oscillates beyond 2.
``Motors.check_timestep`` refuses a motor whose joint is that light for the timestep.

The arithmetic is plain scalar Python (IEEE doubles, ``math.exp`` once at the start): the same bits on every CPU.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import mujoco
import numpy as np

from mobman_mj.errors import InvalidParameterError
from mobman_mj.hardware.config import MotorSpec


class Motors:
    """The motors of the actuated joints (ntau,), in the law's torque order; ``actuate`` turns the command into
    the torque applied (``out``), from the true joint speeds. An "ideal" joint passes its command through, bit for
    bit (the plant clips it to its range as before)."""

    def __init__(self, motors: Sequence[MotorSpec], dt: float):
        self.specs = tuple(motors)
        self.dc = tuple(i for i, m in enumerate(self.specs) if not m.is_ideal)
        n = len(self.specs)
        self.dt = dt
        self.current = [0.0] * n  # A, the motors' currents
        self.out = np.zeros(n)
        self.limited = False  # whether a current or voltage limit held the last step's current
        self._p = {}
        for i in self.dc:
            m = self.specs[i]
            T = m.driver_time_constant_s
            a = 1.0 if T == 0 else 1.0 - math.exp(-dt / T)
            imax = m.current_limit_a if m.current_limit_a > 0 else math.inf
            gk = m.gear_ratio * m.torque_constant_nm_per_a
            self._p[i] = (a, imax, gk, m.resistance_ohm, m.supply_v)

    def check_timestep(self, joints, inertia) -> None:
        """``InvalidParameterError`` naming ``actuators.<joint>`` for a dc_motor whose back-EMF loop
        dt (G k_t)^2 / (R J) is 1 or more on its joint of inertia ``inertia[i]`` (kg m^2, the mass matrix's
        diagonal at the start, armature included: ``dof_M0``)."""
        for i in self.dc:
            _, _, gk, R, _ = self._p[i]
            g = self.dt * gk * gk / (R * float(inertia[i]))
            if g >= 1.0:
                raise InvalidParameterError(
                    f"actuators.{joints[i]}", self.specs[i].model, f"its back-EMF loop dt (G k_t)^2 / (R J) = {g:.3g}"
                    f" on a joint of {float(inertia[i]):.3g} kg m^2 rings at this timestep ({self.dt:g} s): needs < 1"
                    " (a smaller timestep_s, a larger rotor_inertia_kgm2 or resistance)")  # fmt: skip

    def reset(self) -> None:
        self.current = [0.0] * len(self.specs)
        self.out[:] = 0.0
        self.limited = False

    def actuate(self, tau: np.ndarray, qd_joint: np.ndarray) -> np.ndarray:
        """The joint torques applied (ntau,) N m for the command ``tau`` (ntau,) N m at the joint speeds
        ``qd_joint`` (ntau,) rad/s (the true ones: the back-EMF is physics); into ``self.out``."""
        out, cur = self.out, self.current
        for i in range(out.shape[0]):
            out[i] = tau[i]
        limited = False
        for i in self.dc:
            a, imax, gk, R, V = self._p[i]
            i_ref = float(tau[i]) / gk
            c = cur[i] + a * (i_ref - cur[i])
            if c > imax:
                c, limited = imax, True
            elif c < -imax:
                c, limited = -imax, True
            emf = gk * float(qd_joint[i])  # k_t G q' (V)
            hi, lo = (V - emf) / R, (-V - emf) / R
            if c > hi:
                c, limited = hi, True
            elif c < lo:
                c, limited = lo, True
            cur[i] = c
            out[i] = gk * c
        self.limited = limited
        return out


def model_edits(motors: Sequence[MotorSpec]) -> dict[str, tuple[float, ...]]:
    """What the motors add to each joint's dof (ntau,): ``dof_armature`` G^2 J (kg m^2), ``dof_damping`` b
    (N m s/rad), ``dof_frictionloss`` (N m); 0 for an ideal motor."""
    return {
        "dof_armature": tuple(0.0 if m.is_ideal else m.gear_ratio**2 * m.rotor_inertia_kgm2 for m in motors),
        "dof_damping": tuple(0.0 if m.is_ideal else m.viscous_nms_per_rad for m in motors),
        "dof_frictionloss": tuple(0.0 if m.is_ideal else m.coulomb_nm for m in motors),
    }


def joint_dofs(model, actuators: Sequence[int]) -> tuple[int, ...]:
    """The dof address (``jnt_dofadr``) of each actuator's joint, for actuators (ids) that drive a joint."""
    return tuple(int(model.jnt_dofadr[model.actuator_trnid[a, 0]]) for a in actuators)


def apply_to_model(model, dofs: Sequence[int], motors: Sequence[MotorSpec]) -> dict[str, np.ndarray]:
    """Add the motors' rotor inertia and friction (``model_edits``) to the MjModel ``model`` at the dofs ``dofs``
    (one per motor); returns the values these dofs had, for ``restore`` (a model reused by the next run of a sweep
    gets them back). An ideal motor's dof is not touched. MuJoCo keeps the mass matrix's armature among its derived
    constants (``dof_M0``): they are recomputed (``mj_setConst``, in a scratch MjData, as the plant's own edits do)."""
    idx = np.asarray(dofs, dtype=np.int64)
    before = {name: getattr(model, name)[idx].copy() for name in ("dof_armature", "dof_damping", "dof_frictionloss")}
    for name, add in model_edits(motors).items():
        arr = getattr(model, name)
        for d, v in zip(dofs, add, strict=True):
            if v != 0.0:
                arr[d] += v
    mujoco.mj_setConst(model, mujoco.MjData(model))
    return before


def restore(model, dofs: Sequence[int], before: dict[str, np.ndarray]) -> None:
    """Put back what ``apply_to_model`` returned (and the derived constants)."""
    idx = np.asarray(dofs, dtype=np.int64)
    for name, values in before.items():
        getattr(model, name)[idx] = values
    mujoco.mj_setConst(model, mujoco.MjData(model))
