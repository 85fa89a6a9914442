"""The force/torque sensor's dynamics: what the law reads of the force the robot's sensor measures.

From the sensor's input u (N: ``lambda_sensed``, the tip's contact force or TIAGo's wrist sensor along the surface
normal) to its output y, each plant step k of dt (t = k dt), in this order::

    low-pass     the -3 dB frequency f_c = ``cutoff_hz``: first order H(s) = w / (s + w), or (``order = 2``) the
                 second-order Butterworth w^2 / (s^2 + sqrt(2) w s + w^2), w = 2 pi f_c; discretised by the
                 bilinear transform prewarped at f_c (gain 1/sqrt(2) and phase -45 deg or -90 deg exactly at f_c,
                 no half-step shift), so f_c must be below Nyquist, 1 / (2 dt)
    delay        by d = ``delay_s``: u_f(t - d), the samples on either side of t - d linearly interpolated when d
                 is not a whole number of steps
    bias, noise  + ``bias_drift_n_per_s`` * t, + ``noise_n`` * n with n ~ N(0, 1), one draw per sample
    sampling     at ``rate_hz``: a new sample at the steps where floor(k dt rate) changes (and at k = 0), the
                 output held between (zero-order hold; its mean delay is half a period); 0: every step

The noise comes from its own generator (``numpy.random.PCG64`` seeded from the scenario's seed and this module's
stream key), so it does not move the draws of ``[sensors]``'s noise. Plain scalar Python: the same bits on every
CPU.
"""

from __future__ import annotations

import math

import numpy as np

from mobman_mj.hardware.config import ForceSensorSpec

#: the stream key of the sensor's noise generator (beside the scenario's seed)
NOISE_STREAM = 0x46_54  # "FT"


def lowpass_coefficients(cutoff_hz: float, order: int, dt: float) -> tuple[float, ...]:
    """(b0, b1, b2, a1, a2) of the bilinear-transform low-pass prewarped at ``cutoff_hz``:
    y[k] = b0 u[k] + b1 u[k-1] + b2 u[k-2] - a1 y[k-1] - a2 y[k-2] (b2 = a2 = 0 for the first order)."""
    c = 1.0 / math.tan(math.pi * cutoff_hz * dt)
    if order == 1:
        b0 = 1.0 / (1.0 + c)
        return b0, b0, 0.0, (1.0 - c) * b0, 0.0
    s2 = math.sqrt(2.0)
    b0 = 1.0 / (1.0 + s2 * c + c * c)
    return b0, 2.0 * b0, b0, 2.0 * (1.0 - c * c) * b0, (1.0 - s2 * c + c * c) * b0


class ForceSensor:
    """One force channel through ``ForceSensorSpec``'s model; ``sense(k, t, u)`` returns the output at step k."""

    def __init__(self, spec: ForceSensorSpec, dt: float, seed: int):
        self.spec, self.dt = spec, dt
        self.filtered = spec.cutoff_hz > 0
        self.coef = lowpass_coefficients(spec.cutoff_hz, spec.order, dt) if self.filtered else (1.0, 0, 0, 0, 0)
        d = spec.delay_s / dt
        self.delay_whole = math.floor(d)
        self.delay_frac = d - self.delay_whole
        self.rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed, spawn_key=(NOISE_STREAM,))))
        self.reset()

    def reset(self) -> None:
        self._u1 = self._u2 = self._y1 = self._y2 = 0.0
        self._buf = [0.0] * (self.delay_whole + 2)
        self._k = 0
        self._sample = -1
        self._held = 0.0

    def sense(self, k: int, t: float, u: float) -> float:
        """The sensor's output (N) at plant step k (time t, s) for the input u (N)."""
        b0, b1, b2, a1, a2 = self.coef
        if self._k == 0:  # at rest at the first input
            self._u1 = self._u2 = self._y1 = self._y2 = u
        if self.filtered:
            y = b0 * u + b1 * self._u1 + b2 * self._u2 - a1 * self._y1 - a2 * self._y2
            self._u2, self._u1, self._y2, self._y1 = self._u1, u, self._y1, y
        else:
            y = u
        buf, n, i = self._buf, len(self._buf), self._k
        if i == 0:
            for j in range(n):
                buf[j] = y
        buf[i % n] = y
        self._k = i + 1
        w = self.delay_whole
        y = buf[(i - w) % n]
        if self.delay_frac != 0.0:
            y = (1.0 - self.delay_frac) * y + self.delay_frac * buf[(i - w - 1) % n]
        spec = self.spec
        s = k if spec.rate_hz == 0 else math.floor(k * self.dt * spec.rate_hz)
        if s != self._sample:  # a new sample
            self._sample = s
            if spec.bias_drift_n_per_s != 0.0:
                y += spec.bias_drift_n_per_s * t
            if spec.noise_n != 0.0:
                y += spec.noise_n * float(self.rng.standard_normal())
            self._held = y
        return self._held
