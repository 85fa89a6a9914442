"""Sensors and actuators as they are: the motors, the encoders and the force/torque sensor between the law and
any plant (the 2-link robot, TIAGo, a described robot), sized by the robot's actuated joints (``dims.tau_names``).

``Hardware`` is a scenario's models (``[actuators]``, ``[sensors.encoder]``, ``[sensors.force]``:
``hardware.config``); the loop ``start``s it on its plant once per run and calls, each step::

    hw.sense(k, t, seen)          after [sensors]' noise and delay: the force sensor's dynamics on seen.lambda_h,
                                  the encoders on the actuated joints of seen.q, seen.qd
    hw.actuate(tau, mb)           before the plant's clip: the motors' torque from the command and the true speeds
    hw.close()                    at the run's end: the plant's model as it was (rotor inertia, friction)

With every model at its default ``Hardware.is_ideal`` holds and the loop does not call it: the runs are bit for
bit as without.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mobman_mj.dims import Dims
from mobman_mj.errors import InvalidParameterError
from mobman_mj.hardware.config import ActuatorsSpec, EncoderSpec, ForceSensorSpec, MotorSpec
from mobman_mj.hardware.encoder import Encoders
from mobman_mj.hardware.force_sensor import ForceSensor
from mobman_mj.hardware.motor import Motors, apply_to_model, joint_dofs, restore

__all__ = ["ActuatorsSpec", "EncoderSpec", "ForceSensorSpec", "Hardware", "HardwareRun", "MotorSpec"]

#: the first actuated joint's nominal coordinate: q = [x, y, theta, phi_R, phi_L, q_a ...], tau = [wheel_R,
#: wheel_L, arm ...] (``dims.Dims``)
FIRST_JOINT_COORDINATE = 3


@dataclass(frozen=True)
class Hardware:
    """A run's motor, encoder and force sensor models (the scenario's ``actuators``, ``sensors.encoder``,
    ``sensors.force``)."""

    actuators: ActuatorsSpec = field(default_factory=ActuatorsSpec)
    encoder: EncoderSpec = field(default_factory=EncoderSpec)
    force: ForceSensorSpec = field(default_factory=ForceSensorSpec)

    @property
    def senses(self) -> bool:
        """Whether a sensor model changes what the law reads."""
        return not (self.encoder.is_ideal and self.force.is_ideal)

    @property
    def is_ideal(self) -> bool:
        return self.actuators.is_default and not self.senses

    def start(self, *, plant, dims: Dims, dt: float, seed: int, qd_offset: int) -> HardwareRun:
        """The models of one run on ``plant`` (a MuJoCo plant with ``model`` and ``actuators`` where a motor is a
        dc_motor) for a robot of ``dims``; ``qd_offset``: where the rates start in the flat measurement."""
        return HardwareRun(self, plant=plant, dims=dims, dt=dt, seed=seed, qd_offset=qd_offset)


class HardwareRun:
    """One run's state of ``Hardware`` (see the package docstring for the calls)."""

    def __init__(self, hw: Hardware, *, plant, dims: Dims, dt: float, seed: int, qd_offset: int):
        joints = dims.tau_names
        specs = hw.actuators.motors(joints)
        self.motors = None if all(m.is_ideal for m in specs) else Motors(specs, dt)
        self._model_edit = None
        if self.motors is not None:
            model, actuators = getattr(plant, "model", None), getattr(plant, "actuators", None)
            if model is None or actuators is None:
                raise InvalidParameterError("actuators.model", "dc_motor", f"needs a MuJoCo plant, not {type(plant)}")
            dofs = joint_dofs(model, actuators)
            self._model_edit = (model, dofs, apply_to_model(model, dofs, specs))
            try:
                self.motors.check_timestep(joints, model.dof_M0[list(dofs)])
            except InvalidParameterError:
                self.close()
                raise
        j0 = FIRST_JOINT_COORDINATE
        self._qd = np.arange(qd_offset + j0, qd_offset + j0 + dims.ntau)  # the joints' true rates in mb
        self._qd_joint = np.zeros(dims.ntau)
        enc = hw.encoder
        self.encoders = None
        if not enc.is_ideal:
            self.encoders = Encoders(range(j0, j0 + dims.ntau), enc.counts(joints), dt, velocity=enc.velocity,
                                     window=enc.window, cutoff_hz=enc.cutoff_hz)  # fmt: skip
        self.force = None if hw.force.is_ideal else ForceSensor(hw.force, dt, seed)
        self.senses = hw.senses

    @property
    def limited(self) -> bool:
        """Whether a motor's current or voltage limit held its torque at the last step."""
        return self.motors is not None and self.motors.limited

    def sense(self, k: int, t: float, seen) -> None:
        """What the law reads (``plant.Measurement`` ``seen``, in place) at step k (time t, s)."""
        if self.force is not None:
            seen.lambda_h = self.force.sense(k, t, seen.lambda_h)
        if self.encoders is not None:
            self.encoders.sense(seen.q, seen.qd)

    def actuate(self, tau: np.ndarray, mb: np.ndarray) -> np.ndarray:
        """The torques (ntau,) N m the motors apply for the command ``tau`` at the true joint rates of the flat
        measurement ``mb``; ``tau`` itself where every motor is ideal."""
        if self.motors is None:
            return tau
        qd = self._qd_joint
        for i, o in enumerate(self._qd):
            qd[i] = mb[o]
        return self.motors.actuate(tau, qd)

    def close(self) -> None:
        """The plant's model as it was before ``start`` (idempotent)."""
        if self._model_edit is not None:
            restore(*self._model_edit)
            self._model_edit = None
