"""What the controller sees: the plant's measurement with optional noise and delay.

Noise is Gaussian, from one seeded generator (``numpy.random.PCG64``), drawn
every step in a fixed order, so a run is reproducible bit for bit and a
different seed changes only the noise. The delay holds the last
``delay_steps`` measurements in a ring buffer (preallocated; at most ``limits.MAX_DELAY_STEPS``, so its
size never depends on the run's duration).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mobman_mj.errors import InvalidParameterError
from mobman_mj.limits import MAX_DELAY_STEPS
from mobman_mj.measurement import Measurement


@dataclass(frozen=True)
class SensorModel:
    """force_noise_std_n: std of additive noise on lambda_h (N); position_noise_std: on q (m or rad);
    velocity_noise_std: on q' (m/s or rad/s); delay_steps: whole plant steps of delay, 0 to MAX_DELAY_STEPS."""

    force_noise_std_n: float = 0.0
    position_noise_std: float = 0.0
    velocity_noise_std: float = 0.0
    delay_steps: int = 0

    def __post_init__(self) -> None:
        for name in ("force_noise_std_n", "position_noise_std", "velocity_noise_std"):
            v = getattr(self, name)
            if isinstance(v, bool) or not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise InvalidParameterError(name, v, "must be a finite number >= 0")
        d = self.delay_steps
        if isinstance(d, bool) or not (isinstance(d, int) and 0 <= d <= MAX_DELAY_STEPS):
            raise InvalidParameterError("delay_steps", d, f"must be a whole number from 0 to {MAX_DELAY_STEPS}")

    @property
    def is_ideal(self) -> bool:
        return (
            self.force_noise_std_n == 0 and self.position_noise_std == 0 and self.velocity_noise_std == 0
        ) and self.delay_steps == 0


class Sensors:
    """Turns each true measurement into the sensed one (``sense``), in place."""

    def __init__(self, model: SensorModel, seed: int, nq: int = 7):
        """``nq``: the robot's nominal coordinates (``dims.Dims.nq``; 7 for the seed's robot)."""
        self.model = model
        self.rng = np.random.Generator(np.random.PCG64(seed))
        n = model.delay_steps + 1
        self._nq = nq
        self._q = np.zeros((n, nq))
        self._qd = np.zeros((n, nq))
        self._lam = np.zeros(n)
        self._contact = np.zeros(n, dtype=bool)
        self._k = 0
        self._filled = 0
        self._noise = np.zeros(2 * nq + 1)

    def sense(self, true: Measurement, out: Measurement) -> Measurement:
        """Write into ``out`` the measurement the controller sees now (noisy, delayed copy of ``true``)."""
        m = self.model
        if m.is_ideal:
            out.q[:] = true.q
            out.qd[:] = true.qd
            out.lambda_h = true.lambda_h
            out.in_contact = true.in_contact
            return out
        n = self._lam.shape[0]
        k = self._k
        self._q[k] = true.q
        self._qd[k] = true.qd
        self._lam[k] = true.lambda_h
        self._contact[k] = true.in_contact
        self._filled = min(self._filled + 1, n)
        # the oldest sample in the buffer (the first one until the buffer is full)
        j = (k + 1) % n if self._filled == n else 0
        self._k = (k + 1) % n
        nq = self._nq
        z = self.rng.standard_normal(2 * nq + 1, out=self._noise)
        out.q[:] = self._q[j] + m.position_noise_std * z[:nq]
        out.qd[:] = self._qd[j] + m.velocity_noise_std * z[nq : 2 * nq]
        out.lambda_h = float(self._lam[j] + m.force_noise_std_n * z[2 * nq])
        out.in_contact = bool(self._contact[j])
        return out
