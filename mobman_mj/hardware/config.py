"""The hardware's scenario tables, as data: the motors (``[actuators]``), the encoders (``[sensors.encoder]``) and
the force/torque sensor (``[sensors.force]``), each with its checks. Every default is the ideal part (today's
clipped torque, exact positions and velocities, the sensor's reading as it is), so a scenario without these
tables runs bit for bit as before.

``scenario.py`` parses these tables (types, unknown keys) and calls the checks here with the robot's actuated
joints and the plant's timestep; the models themselves are ``motor``, ``encoder`` and ``force_sensor``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from mobman_mj.limits import MAX_DELAY_STEPS

#: the motor models of ``[actuators] model``
MOTOR_MODELS = ("ideal", "dc_motor")
#: the encoders' velocity estimators (``[sensors.encoder] velocity``)
VELOCITY_ESTIMATORS = ("difference", "filter")
#: the most samples the encoders' finite difference spans (``window``)
MAX_ENCODER_WINDOW = 1000
#: the most counts per revolution (a 32-bit counter)
MAX_COUNTS_PER_REV = 2**32


@dataclass(frozen=True)
class MotorSpec:
    """One joint's motor. ``model = "ideal"``: the law's torque, clipped to the actuator's range (MJCF
    ``ctrlrange``). ``model = "dc_motor"``: a brushed DC motor behind a gear and a current-controlled driver
    (``hardware.motor.Motors``):

    torque_constant_nm_per_a  k_t (N m/A; also the back-EMF constant, V s/rad, in SI units)
    resistance_ohm            R (ohm), the winding's
    supply_v                  V (V), the driver's supply: the terminal voltage is within [-V, V]
    gear_ratio                G (1), motor turns per joint turn: joint torque = G k_t i, motor speed = G q'
    rotor_inertia_kgm2        J (kg m^2), the rotor's, seen at the joint as G^2 J (MuJoCo's ``dof_armature``)
    current_limit_a           |i| <= this (A); 0: the supply's limit only
    viscous_nms_per_rad       b (N m s/rad) at the joint (MuJoCo's ``dof_damping``)
    coulomb_nm                Coulomb friction (N m) at the joint (MuJoCo's ``dof_frictionloss``)
    driver_time_constant_s    T (s), the driver's current loop as a first-order lag; 0: instantaneous

    Its envelope: stall torque G k_t V / R (or G k_t current_limit_a, the smaller), no-load speed V / (k_t G).
    """

    model: str = "ideal"
    torque_constant_nm_per_a: float = 0.0
    resistance_ohm: float = 0.0
    supply_v: float = 0.0
    gear_ratio: float = 1.0
    rotor_inertia_kgm2: float = 0.0
    current_limit_a: float = 0.0
    viscous_nms_per_rad: float = 0.0
    coulomb_nm: float = 0.0
    driver_time_constant_s: float = 0.0

    @property
    def is_ideal(self) -> bool:
        return self.model == "ideal"

    @property
    def stall_torque_nm(self) -> float:
        """The torque at zero speed (N m at the joint): G k_t min(V / R, current_limit_a)."""
        i = self.supply_v / self.resistance_ohm
        if self.current_limit_a > 0:
            i = min(i, self.current_limit_a)
        return self.gear_ratio * self.torque_constant_nm_per_a * i

    @property
    def no_load_speed_rad_s(self) -> float:
        """The joint speed at zero torque (rad/s): V / (k_t G)."""
        return self.supply_v / (self.torque_constant_nm_per_a * self.gear_ratio)

    def problem(self) -> tuple[str, str] | None:
        """(key, what is wrong) for the first bad value, or None."""
        if self.model not in MOTOR_MODELS:
            return "model", f"must be one of {', '.join(MOTOR_MODELS)}; got {self.model!r}"
        if self.model == "dc_motor":
            for name in ("torque_constant_nm_per_a", "resistance_ohm", "supply_v", "gear_ratio"):
                if not getattr(self, name) > 0:
                    return name, f"a dc_motor needs it > 0, got {getattr(self, name):g}"
            for name in ("rotor_inertia_kgm2", "current_limit_a", "viscous_nms_per_rad", "coulomb_nm",
                         "driver_time_constant_s"):  # fmt: skip
                if not getattr(self, name) >= 0:
                    return name, f"must be >= 0, got {getattr(self, name):g}"
        return None


#: the dc_motor's parameters (every MotorSpec key but ``model``)
MOTOR_PARAMETERS = tuple(f.name for f in dataclasses.fields(MotorSpec) if f.name != "model")


@dataclass(frozen=True)
class ActuatorsSpec:
    """``[actuators]`` (every motor) and ``[actuators.<joint>]`` (one motor, a name of ``dims.tau_names``): each
    table's own keys as written. A joint's motor is the ``[actuators]`` table updated by its own table
    (``motor``). A motor parameter written in a table whose model is "ideal" does not apply and is refused (a
    joint that sets ``model = "ideal"`` under a dc_motor ``[actuators]`` is ideal: the table's parameters are
    the other joints')."""

    common: dict[str, Any] = field(default_factory=dict)
    joints: dict[str, dict[str, Any]] = field(default_factory=dict)

    @property
    def is_default(self) -> bool:
        return not self.common and not self.joints

    def motor(self, joint: str) -> MotorSpec:
        return MotorSpec(**{**self.common, **self.joints.get(joint, {})})

    def motors(self, joints: Sequence[str]) -> tuple[MotorSpec, ...]:
        return tuple(self.motor(j) for j in joints)

    def to_table(self) -> dict[str, Any]:
        """The TOML table (``[actuators]``'s keys, then one sub-table per joint)."""
        return {**self.common, **{j: dict(t) for j, t in self.joints.items()}}

    def problem(self, joints: Sequence[str], engine: str) -> tuple[str, str] | None:
        """(dotted key under ``actuators``, what is wrong) for a robot whose actuated joints are ``joints`` on the
        plant ``engine``, or None."""
        for j in self.joints:
            if j not in joints:
                return j, f"no actuated joint {j!r}; the robot's: {', '.join(joints)}"
        for where, table in (("", self.common), *((f"{j}.", t) for j, t in self.joints.items())):
            merged = MotorSpec(**{**self.common, **table}) if where else MotorSpec(**table)
            bad = merged.problem()
            if bad is not None:
                return where + bad[0], bad[1]
            if merged.is_ideal:
                extra = [k for k in table if k != "model"]
                if extra:
                    return where + extra[0], 'does not apply to model "ideal" (set model = "dc_motor")'
        if engine != "mujoco" and any(not m.is_ideal for m in self.motors(joints)):
            return "model", 'a dc_motor\'s rotor and friction act in MuJoCo: it needs plant.engine = "mujoco"'
        return None


@dataclass(frozen=True)
class EncoderSpec:
    """Incremental encoders on the actuated joints (the wheels and the arm): positions quantised to whole counts,
    velocities estimated from the quantised positions (``encoder.Encoders``).

    counts_per_rev: counts per joint revolution for every actuated joint; 0: exact positions and velocities.
    per_joint: a joint's own counts per revolution (a name of ``dims.tau_names``; 0: that joint exact).
    velocity: "difference" (the quantised positions' finite difference over ``window`` plant steps) or
    "filter" (the one-step difference through a first-order low-pass of ``cutoff_hz``).
    """

    counts_per_rev: int = 0
    per_joint: dict[str, int] = field(default_factory=dict)
    velocity: str = "difference"
    window: int = 1
    cutoff_hz: float = 0.0

    @property
    def is_ideal(self) -> bool:
        return self.counts_per_rev == 0 and not any(self.per_joint.values())

    def counts(self, joints: Sequence[str]) -> tuple[int, ...]:
        """Counts per revolution of each of ``joints`` (0: exact)."""
        return tuple(self.per_joint.get(j, self.counts_per_rev) for j in joints)

    def problem(self, joints: Sequence[str], dt: float) -> tuple[str, str] | None:
        for name, c in (("counts_per_rev", self.counts_per_rev), *((f"per_joint.{j}", c) for j, c in
                                                                    self.per_joint.items())):  # fmt: skip
            if not 0 <= c <= MAX_COUNTS_PER_REV:
                return name, f"must be 0 (exact) to {MAX_COUNTS_PER_REV}, got {c}"
        for j in self.per_joint:
            if j not in joints:
                return f"per_joint.{j}", f"no actuated joint {j!r}; the robot's: {', '.join(joints)}"
        if self.velocity not in VELOCITY_ESTIMATORS:
            return "velocity", f"must be one of {', '.join(VELOCITY_ESTIMATORS)}; got {self.velocity!r}"
        if not 1 <= self.window <= MAX_ENCODER_WINDOW:
            return "window", f"must be 1 to {MAX_ENCODER_WINDOW} plant steps, got {self.window}"
        if self.velocity == "difference" and self.cutoff_hz != 0:
            return "cutoff_hz", 'is the "filter" estimator\'s (velocity = "filter")'
        if self.velocity == "filter":
            if self.window != 1:
                return "window", 'is the "difference" estimator\'s (velocity = "difference")'
            if not 0 < self.cutoff_hz < 0.5 / dt:
                return "cutoff_hz", f"the filter's needs 0 < cutoff_hz < {0.5 / dt:g} Hz (Nyquist at {dt:g} s)"
        return None


@dataclass(frozen=True)
class ForceSensorSpec:
    """The force/torque sensor between the force the robot's sensor reads (``lambda_sensed``: the tip's contact
    force, or TIAGo's wrist sensor) and the law (``force_sensor.ForceSensor``), in this order: a low-pass, a
    delay, a drifting bias and white noise, sampled at ``rate_hz`` and held.

    cutoff_hz: the low-pass's -3 dB frequency (Hz), below Nyquist; 0: no filter. order: 1 (first order) or 2
    (second-order Butterworth). delay_s: the transport delay (s, any value: between plant steps it is
    interpolated). noise_n: white noise (N RMS), one draw per sample. bias_drift_n_per_s: a bias growing as
    drift * t (N/s). rate_hz: the sensor's sample rate (Hz), held between samples; 0: every plant step.
    """

    cutoff_hz: float = 0.0
    order: int = 1
    delay_s: float = 0.0
    noise_n: float = 0.0
    bias_drift_n_per_s: float = 0.0
    rate_hz: float = 0.0

    @property
    def is_ideal(self) -> bool:
        return (self.cutoff_hz, self.delay_s, self.noise_n, self.bias_drift_n_per_s, self.rate_hz) == (0,) * 5

    def problem(self, dt: float) -> tuple[str, str] | None:
        nyquist = 0.5 / dt
        if not 0 <= self.cutoff_hz < nyquist:
            return "cutoff_hz", (f"must be 0 (no filter) or below the Nyquist frequency {nyquist:g} Hz of the "
                                 f"timestep {dt:g} s, got {self.cutoff_hz:g}")  # fmt: skip
        if self.order not in (1, 2):
            return "order", f"must be 1 or 2, got {self.order}"
        if self.order == 2 and self.cutoff_hz == 0:
            return "order", "a second-order filter needs its cutoff_hz"
        if not 0 <= self.delay_s <= MAX_DELAY_STEPS * dt:
            return "delay_s", f"must be 0 to {MAX_DELAY_STEPS} plant steps ({MAX_DELAY_STEPS * dt:g} s), got " \
                              f"{self.delay_s:g}"  # fmt: skip
        if not self.noise_n >= 0:
            return "noise_n", f"must be >= 0 N, got {self.noise_n:g}"
        if not 0 <= self.rate_hz <= 1 / dt:
            return "rate_hz", f"must be 0 (every plant step) to {1 / dt:g} Hz (the plant's), got {self.rate_hz:g}"
        if not math.isfinite(self.bias_drift_n_per_s):
            return "bias_drift_n_per_s", "must be finite"
        return None


def motor_tables(table: Mapping[str, Any]) -> tuple[dict[str, Any], dict[str, dict[str, Any]]]:
    """``[actuators]`` as parsed from TOML split into its own keys and its joints' sub-tables."""
    common = {k: v for k, v in table.items() if not isinstance(v, Mapping)}
    joints = {k: dict(v) for k, v in table.items() if isinstance(v, Mapping)}
    return common, joints
