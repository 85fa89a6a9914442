"""Sensor faults: what the controller sees differs from the plant's true measurement. Each edits the sensed
``Measurement`` (nominal q (5 + n,), qd (5 + n,), lambda_h N) after the scenario's noise and delay; the plant and
the rows' true measurement are untouched. Coordinates (``dims.Dims``): q = [x, y, theta, phi_R, phi_L, the arm's n
joints] (the seed's robot: theta1, theta2); the encoders are on the wheels and the arm joints (q[3:])."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from mobman_mj.faults.base import FaultState, SensorFault, param

#: the joints with encoders, as indices into q: phi_R, phi_L, then the arm's joints
ENCODERS = slice(3, None)


@dataclass(frozen=True, kw_only=True)
class ForceBias(SensorFault):
    """lambda_h seen = lambda_h + bias + drift (t - start_s): an offset that grows (a drifting strain gauge)."""

    kind = "force_bias"
    example: ClassVar[dict[str, Any]] = {"bias_n": 2.0, "drift_n_per_s": 1.0}
    summary = "the force sensor reads an offset that drifts"
    bias_n: float = param(0.0, unit="N", doc="offset at the start", minimum=-1000.0, maximum=1000.0)
    drift_n_per_s: float = param(0.0, unit="N/s", doc="its growth", minimum=-1000.0, maximum=1000.0)

    def sense(self, st: FaultState, t: float, seen: Any, active: bool = True) -> None:
        seen.lambda_h = seen.lambda_h + self.bias_n + self.drift_n_per_s * (t - st.start_t)


@dataclass(frozen=True, kw_only=True)
class ForceDropout(SensorFault):
    """The force sensor stops delivering: it reads NaN (a lost packet flagged as invalid), zero, or holds the
    last value it read before the dropout (a frozen bus). NaN aborts the run unless the law declares it handles
    non-finite input (``Controller.handles_nonfinite``)."""

    kind = "force_dropout"
    example: ClassVar[dict[str, Any]] = {"mode": "hold"}
    summary = "the force sensor reads nan, zero, or its last value"
    mode: str = param("hold", unit="", doc="what it reads", choices=("nan", "zero", "hold"))
    every_step = True  # "hold" needs the last value before the start

    def sense(self, st: FaultState, t: float, seen: Any, active: bool = True) -> None:
        if not active:
            st.last = seen.lambda_h
        elif self.mode == "nan":
            seen.lambda_h = math.nan
        elif self.mode == "zero":
            seen.lambda_h = 0.0
        else:
            seen.lambda_h = getattr(st, "last", 0.0)


@dataclass(frozen=True, kw_only=True)
class EncoderQuantisation(SensorFault):
    """The wheel and arm encoders (q[3:]) read whole counts: q = step round(q / step), step = 2 pi / counts
    (a coarser encoder, or lost high bits). With ``differentiate`` their rates are the backward difference of
    the quantised angles over the plant step, as a controller without a tachometer computes them."""

    kind = "encoder_quantisation"
    example: ClassVar[dict[str, Any]] = {"counts_per_rev": 256}
    summary = "the wheel and arm encoders read whole counts (optionally rates from differences)"
    counts_per_rev: float = param(unit="counts", doc="encoder resolution", minimum=4.0, maximum=1e9, whole=True)
    differentiate: bool = param(False, unit="", doc="rates from the difference of the quantised angles")

    def begin(self, st: FaultState, plant) -> None:
        st.prev = None

    def sense(self, st: FaultState, t: float, seen: Any, active: bool = True) -> None:
        step = 2.0 * math.pi / self.counts_per_rev
        q = seen.q[ENCODERS]
        np.multiply(np.round(q / step), step, out=q)
        if self.differentiate:
            if st.prev is not None:
                np.subtract(q, st.prev, out=seen.qd[ENCODERS])
                seen.qd[ENCODERS] /= st.dt
            st.prev = q.copy()


@dataclass(frozen=True, kw_only=True)
class VelocityNoiseBurst(SensorFault):
    """A burst of white noise on every measured rate qd (5 + n,) (m/s, rad/s): a loose connector, EMI."""

    kind = "velocity_noise_burst"
    example: ClassVar[dict[str, Any]] = {"std": 0.05}
    summary = "a burst of white noise on the measured rates"
    std: float = param(unit="m/s, rad/s", doc="standard deviation", minimum=0.0, maximum=1000.0, strict=True)

    def sense(self, st: FaultState, t: float, seen: Any, active: bool = True) -> None:
        seen.qd += self.std * st.rng.standard_normal(len(seen.qd))


@dataclass(frozen=True, kw_only=True)
class DelayJump(SensorFault):
    """The measurement delay grows by ``extra_steps`` plant steps (a congested bus): the controller sees the
    sensed measurement (q, qd, lambda_h, in_contact) of that many steps ago."""

    kind = "delay_jump"
    example: ClassVar[dict[str, Any]] = {"extra_steps": 20}
    summary = "the measurement delay jumps by a number of plant steps"
    extra_steps: int = param(unit="steps", doc="the added delay (plant steps)", minimum=1, maximum=10000, whole=True)
    every_step = True  # the history from before the start

    def sense(self, st: FaultState, t: float, seen: Any, active: bool = True) -> None:
        n = self.extra_steps + 1
        if not hasattr(st, "q"):
            st.q, st.qd = np.zeros((n, len(seen.q))), np.zeros((n, len(seen.qd)))
            st.lam, st.contact = np.zeros(n), np.zeros(n, dtype=bool)
            st.k = st.filled = 0
        k = st.k
        st.q[k], st.qd[k], st.lam[k], st.contact[k] = seen.q, seen.qd, seen.lambda_h, seen.in_contact
        st.filled = min(st.filled + 1, n)
        st.k = (k + 1) % n
        if active:
            j = st.k if st.filled == n else 0  # the oldest sample held
            seen.q[:], seen.qd[:] = st.q[j], st.qd[j]
            seen.lambda_h, seen.in_contact = float(st.lam[j]), bool(st.contact[j])
