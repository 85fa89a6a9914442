"""Actuator faults: what the plant receives differs from what the law commanded (tau (2 + n,) N m, in the order of
the robot's actuators, ``dims.Dims.tau_names``: ``base.ACTUATORS`` on the 2-link robot). Each acts on one motor,
between ``controller.compute`` and ``plant.actuate``; the rows keep the commanded torque (``tau_cmd``) and the
applied one (``tau``, after the fault and the actuators' clipping)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from mobman_mj.faults.base import ActuatorFault, FaultState, param


def _motor(doc: str = "the motor") -> str:
    return param(unit="", doc=doc, names="actuator")


@dataclass(frozen=True, kw_only=True)
class TorqueBias(ActuatorFault):
    """tau_applied = tau + bias on one motor (a drifted current offset)."""

    kind = "torque_bias"
    example: ClassVar[dict[str, Any]] = {"actuator": "wheel_R", "bias_nm": 5.0}
    summary = "a constant torque added to one motor's command"
    actuator: str = _motor()
    bias_nm: float = param(unit="N m", doc="the torque added", minimum=-1000.0, maximum=1000.0)

    def actuate(self, st: FaultState, t: float, tau: np.ndarray) -> bool:
        tau[self.motor(st)] += self.bias_nm
        return False


@dataclass(frozen=True, kw_only=True)
class LossOfEffectiveness(ActuatorFault):
    """tau_applied = gain tau on one motor, gain < 1 (a weakened motor or a slipping gear)."""

    kind = "loss_of_effectiveness"
    example: ClassVar[dict[str, Any]] = {"actuator": "wheel_L", "gain": 0.3}
    summary = "one motor delivers a fraction (gain < 1) of its command"
    actuator: str = _motor()
    gain: float = param(unit="1", doc="the fraction of the command delivered", minimum=0.0, maximum=1.0,
                        strict_max=True)  # fmt: skip

    def actuate(self, st: FaultState, t: float, tau: np.ndarray) -> bool:
        tau[self.motor(st)] *= self.gain
        return False


@dataclass(frozen=True, kw_only=True)
class DeadMotor(ActuatorFault):
    """tau_applied = 0 on one motor (an open circuit: the joint is free)."""

    kind = "dead_motor"
    example: ClassVar[dict[str, Any]] = {"actuator": "theta1"}
    summary = "one motor delivers no torque"
    actuator: str = _motor()

    def actuate(self, st: FaultState, t: float, tau: np.ndarray) -> bool:
        tau[self.motor(st)] = 0.0
        return False


@dataclass(frozen=True, kw_only=True)
class StuckMotor(ActuatorFault):
    """One motor keeps delivering the torque it applied just before the fault (a frozen driver)."""

    kind = "stuck_motor"
    example: ClassVar[dict[str, Any]] = {"actuator": "theta2"}
    summary = "one motor holds the torque it applied at the fault's start"
    actuator: str = _motor()

    def begin(self, st: FaultState, plant) -> None:
        st.held = float(plant.tau_applied[self.motor(st)])

    def actuate(self, st: FaultState, t: float, tau: np.ndarray) -> bool:
        tau[self.motor(st)] = st.held
        return False


@dataclass(frozen=True, kw_only=True)
class TorqueLimit(ActuatorFault):
    """One motor's torque range shrinks to [-limit, limit] (an overheated driver's current limit); a torque cut
    to it counts as saturated."""

    kind = "torque_limit"
    example: ClassVar[dict[str, Any]] = {"actuator": "wheel_R", "limit_nm": 2.0}
    summary = "one motor's torque limit is lowered"
    actuator: str = _motor()
    limit_nm: float = param(unit="N m", doc="the lowered limit |tau| <= limit", minimum=0.0, maximum=1000.0)

    def actuate(self, st: FaultState, t: float, tau: np.ndarray) -> bool:
        i = self.motor(st)
        x = tau[i]
        c = min(max(x, -self.limit_nm), self.limit_nm)
        tau[i] = c
        return bool(c != x)
