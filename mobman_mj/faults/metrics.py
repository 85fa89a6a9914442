"""The ``faults`` list of metrics.json, computed while the run goes (a loop sink), and its plain reference.

One entry per fault of the scenario, in its order (e = zeta - zeta_d per zeta coordinate, ``dims.zeta_names`` of the
robot's ``dims.Dims``: y (m), theta, theta1 (rad) on the seed's 2-link robot, the default; from the rows' true
measurement; the window in whole plant steps, ``Fault.window_steps``):

- ``index``, ``kind``, ``start_s``, ``end_s`` (null: to the end of the run), the window's times;
- ``started``: whether the run reached the fault's start;
- ``peak_error``: max |e| per coordinate from the start until ``PEAK_AFTER_END_S`` (2 s) after the end (to the
  end of the run for a fault without end); ``peak_force_error_n``: max |lambda_h - lambda_hd| (N) there;
  null where the run ended before the start;
- ``recovery_time_s``: from the start until |e| stays within the scenario's ``settle_band`` on every
  coordinate to the end of the run: (the last row at or after the start outside the band) + dt - start, 0 if no
  row is outside; null if the run did not complete, or ended outside the band, or ended before the start;
- ``survived``: whether the run completed.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from mobman_mj.dims import Dims
from mobman_mj.faults.base import Fault
from mobman_mj.metrics import settle_band_of

PEAK_AFTER_END_S = 2.0


def _windows(faults: Sequence[Fault], dt: float) -> list[tuple[float, float]]:
    """(start, end of the peak window) in s per fault, from the steps it acts at."""
    out = []
    for f in faults:
        first, stop = f.window_steps(dt)
        out.append((first * dt, math.inf if stop is None else stop * dt + PEAK_AFTER_END_S))
    return out


def _entry(
    f: Fault, dt: float, started: bool, peak, peak_f, recovery, survived: bool, zeta: tuple[str, ...]
) -> dict[str, Any]:
    """One fault's entry; ``peak`` (nz,) per coordinate of ``zeta`` or None (null where the run never started it)."""
    first, stop = f.window_steps(dt)
    return {
        "index": 0,
        "kind": f.kind,
        "start_s": first * dt,
        "end_s": None if stop is None else stop * dt,
        "started": started,
        "peak_error": dict(zip(zeta, (None,) * len(zeta) if peak is None else map(float, peak), strict=True)),
        "peak_force_error_n": None if peak_f is None else float(peak_f),
        "recovery_time_s": recovery,
        "survived": survived,
    }


class FaultMetrics:
    """A loop sink: per fault, the running peak of |e| and |e_lambda| in its window, and the last time at or
    after its start that |e| was outside ``settle_band`` ((nz,): m for the travel coordinate, rad for the rest).
    ``result()`` gives the list. dims: the robot (the rows' zeta columns are (m, nz)); the seed's 2-link robot by
    default."""

    def __init__(self, faults: Sequence[Fault], *, settle_band: Sequence[float], dims: Dims):
        self.faults = tuple(faults)
        self.dims = dims
        self.band = settle_band_of(settle_band, dims)
        n = len(self.faults)
        self.dt = 0.0
        self.win: list[tuple[float, float]] = []
        self.peak = np.zeros((n, dims.nz))
        self.peak_f = np.zeros(n)
        self.reached = np.zeros(n, dtype=bool)
        self.last_out = np.full(n, -math.inf)
        self.t_last = -math.inf
        self.status = "running"

    def begin(self, *, dt: float, total_steps: int) -> None:
        self.dt = dt
        self.win = _windows(self.faults, dt)

    def write(self, rows: Mapping[str, np.ndarray], start: int) -> None:
        t = rows["t"]
        if not self.faults or t.shape[0] == 0:
            return
        a = np.abs(rows["zeta"] - rows["zeta_d"])
        af = np.abs(rows["e_lambda"])
        out = (a > self.band).any(axis=1)
        for i, (t0, t1) in enumerate(self.win):
            after = t >= t0 - 1e-9
            if not after.any():
                continue
            self.reached[i] = True
            w = after & (t <= t1 + 1e-9)
            if w.any():
                np.maximum(self.peak[i], a[w].max(axis=0), out=self.peak[i])
                self.peak_f[i] = max(self.peak_f[i], float(af[w].max()))
            idx = np.flatnonzero(out & after)
            if idx.size:
                self.last_out[i] = t[idx[-1]]
        self.t_last = float(t[-1])

    def event(self, event: Any) -> None:
        pass

    def end(self, *, status: str, reason: str) -> None:
        self.status = status

    def result(self) -> list[dict[str, Any]]:
        survived = self.status == "completed"
        out = []
        for i, f in enumerate(self.faults):
            reached = bool(self.reached[i])
            t0 = self.win[i][0] if self.win else 0.0
            recovery = None
            if reached and survived:
                if self.last_out[i] == -math.inf:
                    recovery = 0.0
                elif self.last_out[i] < self.t_last:
                    recovery = float(self.last_out[i] + self.dt - t0)
            e = _entry(f, self.dt, reached, self.peak[i] if reached else None, self.peak_f[i] if reached else None,
                       recovery, survived, self.dims.zeta_names)  # fmt: skip
            e["index"] = i
            out.append(e)
        return out


def from_trajectory(
    traj: Any, faults: Sequence[Fault], *, settle_band: Sequence[float], dims: Dims
) -> list[dict[str, Any]]:
    """The same list from a whole Trajectory (columns of ``chunks.columns(dims)``), written plainly (the reference
    for the tests)."""
    t, dt = traj.t, traj.dt
    a = np.abs(traj.zeta - traj.zeta_d)
    af = np.abs(traj.e_lambda)
    band = settle_band_of(settle_band, dims)
    survived = traj.status == "completed"
    out = []
    for i, f in enumerate(faults):
        first, stop = f.window_steps(dt)
        t0 = first * dt
        t1 = math.inf if stop is None else stop * dt + PEAK_AFTER_END_S
        reached = bool((t >= t0 - 1e-9).any())
        peak = peak_f = recovery = None
        if reached:
            k0 = int(np.flatnonzero(t >= t0 - 1e-9)[0])
            k1 = int(np.flatnonzero(t <= t1 + 1e-9)[-1]) + 1
            peak = a[k0:k1].max(axis=0)
            peak_f = af[k0:k1].max()
            if survived:
                outside = [k for k in range(k0, len(t)) if any(a[k, j] > band[j] for j in range(dims.nz))]
                if not outside:
                    recovery = 0.0
                elif outside[-1] < len(t) - 1:
                    recovery = float(t[outside[-1]] + dt - t0)
        e = _entry(f, dt, reached, peak, peak_f, recovery, survived, dims.zeta_names)
        e["index"] = i
        out.append(e)
    return out
