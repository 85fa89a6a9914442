"""The rows of a run: their columns (one field table), the flat chunk the loop writes, and the sinks it feeds.

Every step writes one row into a preallocated chunk of ``rows`` rows (``ChunkBuffer.F``, one flat float row per
step, offsets from ``layout``); a full chunk, and the last partial one, goes to each sink as one array per
column (``Sink.write``). With streaming sinks memory does not grow with the run's length.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Protocol

import numpy as np

from mobman_mj.dims import Dims
from mobman_mj.guards import Event
from mobman_mj.layout import offsets

#: the row's fields: name and what its per-row length is, "" for a scalar, a ``Dims`` size ("nq", "nz", "ntau",
#: "n_floor") or a fixed length (``columns`` gives the shapes for a robot)
_COLUMN_TABLE: tuple[tuple[str, str | int], ...] = (
    ("t", ""), ("q", "nq"), ("qd", "nq"), ("zeta", "nz"), ("zetad", "nz"), ("zeta_d", "nz"), ("zeta_d1", "nz"),
    ("lambda_h", ""), ("lambda_hd", ""), ("e_lambda", ""), ("tau", "ntau"), ("tau_cmd", "ntau"), ("saturated", ""),
    ("c_hat", 5), ("delta", ""), ("r", "nz"), ("slip", ""), ("tilt", ""), ("wheel_normal", "n_floor"),
    ("in_contact", ""), ("contact_pos", 3), ("lambda_sensed", ""), ("lambda_h_measured", ""),
    ("zeta_measured", "nz"), ("zetad_measured", "nz"), ("q_measured", "nq"), ("qd_measured", "nq"),
)  # fmt: skip


def columns(dims: Dims) -> dict[str, tuple[int, ...]]:
    """The columns of a row and their per-row shapes for a robot of ``dims`` (n arm joints, nq = 5 + n,
    nz = 1 + n, ntau = 2 + n, nf floor contacts).

    Units: t s; q, qd (nq,) nominal coordinates [x, y, theta, phi_R, phi_L, q_a ...] (m, rad) and rates;
    zeta, zetad, zeta_d, zeta_d1 (nz,) (``dims.zeta_names``; m, rad) and rates (measured; desired); lambda_h,
    lambda_hd, e_lambda N (the contact force MuJoCo computes, desired, error); tau, tau_cmd (ntau,) N m
    [wheel_R, wheel_L, arm ...] (applied after clipping, and as commanded); saturated bool; c_hat (5,)
    estimates (NaN without); delta (NaN without); r (nz,); slip m/s; tilt rad; wheel_normal (nf,) N;
    in_contact bool; contact_pos (3,) m (NaN without contact); lambda_sensed N (what the force sensor read,
    ``measurement``); lambda_h_measured N, zeta_measured, zetad_measured (nz,) what the controller received
    (``ControlInput``: after the sensor model's noise and delay and the sensor faults; held between control steps
    when ``decimation`` > 1); q_measured, qd_measured (nq,) the sensors' output of every nominal coordinate at
    this step (after the noise, the delay, the encoders and the sensor faults: what the law reads at a control
    step; the truth with ideal sensors); then per run: qpos (nq_mujoco,) the plant's configuration, reports (n,)
    the law's declared reports.
    """
    if not isinstance(dims, Dims):
        raise TypeError(f"columns: dims must be a mobman_mj.dims.Dims, got {type(dims).__name__}")
    return {
        name: () if size == "" else (size,) if isinstance(size, int) else (getattr(dims, size),)
        for name, size in _COLUMN_TABLE
    }


#: the row's column names, in order (every robot's; their shapes: ``columns(dims)``)
COLUMN_NAMES: tuple[str, ...] = tuple(name for name, _ in _COLUMN_TABLE)
BOOL_COLUMNS = ("saturated", "in_contact")


def _fields(nq: int, n_reports: int, dims: Dims) -> tuple[tuple[str, tuple[int, ...]], ...]:
    """``columns(dims)``, then the run's own: qpos (nq,) of the plant, reports (n_reports,) of the law."""
    return (*columns(dims).items(), ("qpos", (nq,)), ("reports", (n_reports,)))


def layout(nq: int, n_reports: int, dims: Dims) -> dict[str, tuple[int, tuple[int, ...]]]:
    """Column offsets and per-row shapes of the flat chunk of a robot of ``dims`` (a plant configuration of ``nq``,
    a law reporting ``n_reports`` values)."""
    fields = _fields(nq, n_reports, dims)
    off, _ = offsets(fields)
    return {name: (off[name], shape) for name, shape in fields}


def row_size(nq: int, n_reports: int, dims: Dims) -> int:
    """Floats in one flat row."""
    return offsets(_fields(nq, n_reports, dims))[1]


def allocate(rows: int, nq: int, n_reports: int, dims: Dims) -> dict[str, np.ndarray]:
    """Arrays for ``rows`` rows of every column."""
    return {
        name: np.zeros((rows, *shape), dtype=bool if name in BOOL_COLUMNS else float)
        for name, shape in _fields(nq, n_reports, dims)
    }


class Sink(Protocol):
    """Receives a run's rows in chunks. ``rows[name]`` has shape (m, *columns(dims)[name]) for steps
    ``start .. start + m - 1``; the arrays are views valid only during the call."""

    def begin(self, *, dt: float, total_steps: int) -> None: ...
    def write(self, rows: Mapping[str, np.ndarray], start: int) -> None: ...
    def event(self, event: Event) -> None: ...
    def end(self, *, status: str, reason: str) -> None: ...


class ChunkBuffer:
    """The flat chunk ``F`` (rows, row_size(nq, n_reports, dims)) of a robot of ``dims`` and the sinks it feeds.

    The loop writes row ``j`` of ``F`` and calls ``advance``; a full chunk is flushed to every sink (and
    ``progress(steps, total)`` is called). ``begin``/``end`` open and close every sink; ``end`` flushes first
    and always ends every sink, even when a sink raises."""

    def __init__(
        self,
        *,
        nq: int,
        rows: int,
        sinks: Sequence[Sink],
        total_steps: int,
        dims: Dims,
        progress: Callable | None = None,
        n_reports: int = 0,
    ):
        self.layout = layout(nq, n_reports, dims)
        self.F = np.zeros((rows, row_size(nq, n_reports, dims)))
        self.rows = rows
        self.sinks = tuple(sinks)
        self.total = total_steps
        self.progress = progress
        self.start = 0  # step of the chunk's first row
        self.j = 0  # rows in the chunk

    def begin(self, dt: float) -> None:
        for s in self.sinks:
            s.begin(dt=dt, total_steps=self.total)

    def emit(self, event: Event) -> None:
        for s in self.sinks:
            s.event(event)

    def advance(self) -> None:
        """Row ``j`` is written: count it, and flush a full chunk."""
        self.j += 1
        if self.j == self.rows:
            self.flush()

    def flush(self) -> None:
        j = self.j
        if j:
            F = self.F
            view = {}
            for name, (o, shape) in self.layout.items():
                w = int(np.prod(shape, dtype=int))
                col = F[:j, o : o + w].reshape(j, *shape)
                view[name] = col.astype(bool) if name in BOOL_COLUMNS else np.ascontiguousarray(col)
            for s in self.sinks:
                s.write(view, self.start)
            self.start += j
            self.j = 0
        if self.progress is not None:
            self.progress(self.start, self.total)

    def end(self, status: str, reason: str) -> None:
        """Flush, then end every sink; the first exception (of the flush or a sink) is raised after all ended."""
        error: BaseException | None = None
        try:
            self.flush()
        except BaseException as exc:
            error = exc
        for s in self.sinks:
            try:
                s.end(status=status, reason=reason)
            except BaseException as exc:
                error = error or exc
        if error is not None:
            raise error
