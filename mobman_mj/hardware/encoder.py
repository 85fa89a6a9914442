"""Incremental encoders on the actuated joints: what the controller reads of the wheels' and the arm's angles.

A joint with c counts per revolution reads its angle q (rad) as a whole number of counts of r = 2 pi / c::

    q_meas = r * floor(q / r + 1/2)          within +-r/2 of q (the encoder's count, the nearest)

and its velocity is estimated from the quantised angles, each plant step k of dt (``velocity``):

    "difference"  qd_meas[k] = (q_meas[k] - q_meas[k - N]) / (N dt)   a finite difference over N = ``window``
                  steps (its lag is N dt / 2; its resolution r / (N dt))
    "filter"      v[k] = (q_meas[k] - q_meas[k - 1]) / dt, qd_meas[k] = qd_meas[k - 1] + a (v[k] - qd_meas[k - 1]),
                  a = 1 - exp(-2 pi f_c dt): the one-step difference through a first-order low-pass of f_c =
                  ``cutoff_hz``

The history starts at the first reading (the estimate is 0 until the first count changes). A joint with 0 counts
reads exactly. Plain scalar Python: the same bits on every CPU.
"""

from __future__ import annotations

import math
from collections.abc import Sequence


class Encoders:
    """Encoders on the nominal coordinates ``coords`` (the actuated joints' indices into q) with ``counts``
    per revolution each (0: exact). ``sense(q, qd)`` overwrites those entries of q and qd in place."""

    def __init__(self, coords: Sequence[int], counts: Sequence[int], dt: float, *, velocity: str = "difference",
                 window: int = 1, cutoff_hz: float = 0.0):  # fmt: skip
        pairs = [(int(k), int(c)) for k, c in zip(coords, counts, strict=True) if c > 0]
        self.coords = tuple(k for k, _ in pairs)
        self.resolution = tuple(2.0 * math.pi / c for _, c in pairs)  # rad per count
        self.dt, self.velocity, self.window = dt, velocity, window
        self.alpha = 1.0 - math.exp(-2.0 * math.pi * cutoff_hz * dt) if velocity == "filter" else 0.0
        self.reset()

    def reset(self) -> None:
        n = len(self.coords)
        h = self.window + 1 if self.velocity == "difference" else 2
        self._hist = [[0.0] * h for _ in range(n)]  # ring buffers of the quantised angles
        self._k = 0  # readings so far
        self._v = [0.0] * n  # the filter's state

    def sense(self, q, qd) -> None:
        """Quantise q's encoder coordinates and replace qd's by the estimate (both (nq,), in place)."""
        k, dt = self._k, self.dt
        for j, c in enumerate(self.coords):
            r = self.resolution[j]
            qm = r * math.floor(float(q[c]) / r + 0.5)
            hist = self._hist[j]
            h = len(hist)
            if k == 0:
                for i in range(h):
                    hist[i] = qm
            hist[k % h] = qm
            if self.velocity == "difference":
                qd[c] = (qm - hist[(k + 1) % h]) / (self.window * dt)  # the reading N steps ago
            else:
                v = (qm - hist[(k + 1) % h]) / dt
                self._v[j] = self._v[j] + self.alpha * (v - self._v[j])
                qd[c] = self._v[j]
            q[c] = qm
        self._k = k + 1
