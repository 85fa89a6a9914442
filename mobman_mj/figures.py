"""PNG figures like the seed's Section IV (Figs. 3-11), one or several runs overlaid.

``write_figures(runs, out_dir=...)`` takes ``(label, run)`` pairs, ``run`` a :class:`FigureSink` that
was a sink of the loop (what ``mobman run`` and ``mobman compare`` do: no row is kept) or a
:class:`~mobman_mj.loop.Trajectory` that kept its rows, and writes, into ``out_dir`` (created with its
parents if missing), the files of :data:`FIGURE_NAMES`:

* ``tracking.png``: each reduced coordinate zeta per run (solid) and the desired zeta_d once (dashed
  black), one panel per coordinate of the robot's ``dims.zeta_names`` (y, theta, theta_1 on the seed's
  2-link robot), seed Figs. 3-5;
* ``tracking_error.png``: e_zeta = zeta - zeta_d per coordinate, all runs;
* ``velocities.png``: zeta' per run against zeta_d' (dashed black), seed Figs. 6 and 8;
* ``torques.png``: the applied torque of each actuator (``dims.tau_names``: the two wheels and the arm's
  joints, four on the seed's robot), all runs, seed Figs. 7 and 9;
* ``force.png``: lambda_h per run against lambda_hd, and the error lambda_h - lambda_hd, seed Figs. 10-11;
* ``estimates.png``: the bound estimates c_hat (adaptive, or the robust law's fixed C_r) and the
  boundary layer delta_1, only for runs that have finite ones; the file is skipped when no run has any.

``build_figures(runs)`` returns the same figures as :class:`matplotlib.figure.Figure` objects, unsaved,
for a caller (or a test) to inspect.

The robot (``dims.Dims``) is the sink's (``FigureSink(dims=...)``); the runs of one call
must share it. Its coordinates are drawn with the seed's symbols: the travel coordinate ``y`` or ``x``,
``theta``, and arm joint k as ``theta_k`` (torque ``tau_k``; the wheels' ``tau_R``, ``tau_L``), the joint's
name under the symbol where it is not the seed's ``theta<k>``. A figure of up to four panels is
``FIGSIZE`` (8 x 7 in); each panel beyond four adds ``PANEL_IN`` to its height.

A run that aborted gets a dotted vertical line in its colour at the abort time, labelled
"<label> aborted" in the legend and annotated with the time. Figures are built on
:class:`matplotlib.figure.Figure` objects with the Agg canvas (no pyplot, no window, no global state), so
calls are thread-safe and leak nothing. The margins are fixed (``subplots_adjust``), not computed by
matplotlib's constrained layout, which cost about half the writing time; ``write_figures`` reuses one figure
per size and its axes (emptied, their tick objects kept, a figure of fewer panels hiding the rest), which gives
the same PNG bytes as fresh figures.

Decimation (:func:`decimate` on a whole line, :class:`FigureSink` streaming): a line of ``n >
max_points`` samples (default :data:`MAX_POINTS` = 2000) is cut into contiguous bins of ``width =
ceil(n / (max_points // 2))`` samples (the last one shorter), and from each bin the sample with the
smallest and the one with the largest value are kept, in time order (one, if they coincide; the first
of equal ones). The kept samples are original samples (no averaging), so every peak and trough a pixel
could show survives, the global minimum and maximum are kept exactly, and a 600 s run at 1 kHz (600k
rows) draws 2000 points per line: 1000 bins, more than the 690 pixel columns of a panel at the
default 100 dpi (up to 145 dpi every pixel column shows its own min and max). NaN samples are kept only
where a whole bin is NaN, so gaps stay gaps. The sink takes ``n`` from the loop's ``total_steps`` and
holds, per series and bin, its min and max samples (value, step, time) whatever the run's length (about
1.8 MB at the default ``max_points``); for a completed run its lines are bit for bit those of
:func:`decimate` on the full rows.
"""

from __future__ import annotations

import functools
import gc
import math
import textwrap
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from mobman_mj.chunks import columns
from mobman_mj.dims import Dims
from mobman_mj.errors import InvalidParameterError
from mobman_mj.loop import Event, Trajectory

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

MAX_POINTS = 2000
FIGURE_NAMES = (
    "tracking.png",
    "tracking_error.png",
    "velocities.png",
    "torques.png",
    "force.png",
    "estimates.png",
)
FIGSIZE = (8.0, 7.0)  # inches, up to four panels
PANEL_IN = 1.4  # inches of height each panel beyond four adds
DPI = 100  # 800 x 700 pixels
#: zlib level of the PNGs: 1 encodes the six about a third faster than the default 6, files about 12 % larger
PNG_COMPRESS_LEVEL = 1

#: The series the figures draw, each from the loop's row columns (``chunks.columns(dims)``, same width and units):
#: a column itself, or the difference of two. The sink's layout is generated from this table, per robot.
SERIES: dict[str, tuple[str, ...]] = {
    "zeta": ("zeta",),
    "zeta_d": ("zeta_d",),
    "e_zeta": ("zeta", "zeta_d"),  # zeta - zeta_d
    "zetad": ("zetad",),
    "zeta_d1": ("zeta_d1",),
    "tau": ("tau",),
    "lambda_h": ("lambda_h",),
    "lambda_hd": ("lambda_hd",),
    "e_lambda": ("lambda_h", "lambda_hd"),  # lambda_h - lambda_hd
    "c_hat": ("c_hat",),
    "delta": ("delta",),
}


@functools.cache
def _series_layout(dims: Dims) -> tuple[dict[str, tuple[int, int]], int]:
    """(first column, width) of each series in the sink's (rows, K) block for a robot of ``dims``, and K."""
    cols_of = columns(dims)
    out, o = {}, 0
    for name, cols in SERIES.items():
        w = int(np.prod(cols_of[cols[0]], dtype=int))
        out[name] = (o, w)
        o += w
    return out, o


#: the series whose components :meth:`FigureSink.same` compares (the estimates figure's legend)
_PAIRWISE = ("c_hat",)
_NEEDED = tuple(sorted({"t", *(c for cols in SERIES.values() for c in cols)}))

_VEL_UNITS = {"m": "m/s", "rad": "rad/s"}
_STYLES = ("-", "--", ":", "-.")


def _sub(base: str, index: str) -> str:
    """``base`` with subscript ``index`` in mathtext (braced only when longer than a character)."""
    return f"{base}_{index}" if len(index) == 1 else f"{base}_{{{index}}}"


def _text(name: str) -> str:
    """A coordinate's name as plain label text (a ``$`` would start mathtext)."""
    return name.replace("$", r"\$")


@functools.cache
def _zeta_symbols(dims: Dims) -> tuple[tuple[str, str, str, str], ...]:
    """Per zeta coordinate: its mathtext symbol, the desired one's, the rate's, and a second label line naming it
    (empty where the symbol says it: ``y``, ``x``, ``theta`` and the seed's ``theta<k>``). Arm joint k (1-based,
    base to tip) is ``theta_k``, as the seed's theta_1."""
    out = []
    for i in dims.zeta_xi:
        name = dims.xi_names[i]
        if i == 0:  # the travel coordinate eta_1: y or x
            out.append((name, f"{name}_d", rf"\dot {name}", ""))
        elif i == 1:
            out.append((r"\theta", r"\theta_d", r"\dot\theta", ""))
        else:
            k = str(i - 1)
            note = "" if name == f"theta{k}" else f"\n({_text(name)})"
            out.append((_sub(r"\theta", k), rf"\theta_{{{k}d}}", _sub(r"\dot\theta", k), note))
    return tuple(out)


@functools.cache
def _tau_symbols(dims: Dims) -> tuple[str, ...]:
    """Per actuator (``dims.tau_names``): its mathtext symbol, ``tau_R``, ``tau_L``, then ``tau_k`` for arm joint k."""
    return (r"\tau_R", r"\tau_L", *(_sub(r"\tau", str(k)) for k in range(1, dims.n_arm + 1)))


def _figsize(nrows: int) -> tuple[float, float]:
    """FIGSIZE up to four panels, PANEL_IN taller per panel beyond."""
    return FIGSIZE if nrows <= 4 else (FIGSIZE[0], FIGSIZE[1] + PANEL_IN * (nrows - 4))


def overlay_names() -> tuple[str, ...]:
    """The file names :func:`write_figures` may write (``estimates.png`` only when some run has estimates)."""
    return FIGURE_NAMES


def _check_max_points(max_points: object) -> int:
    if isinstance(max_points, bool) or not isinstance(max_points, int) or max_points < 2:
        raise InvalidParameterError("max_points", max_points, "must be an int >= 2")
    return max_points


def bin_width(n: int, max_points: int = MAX_POINTS) -> int:
    """Samples per decimation bin for a line of ``n`` samples: 1 (every sample kept) up to ``max_points``."""
    return 1 if n <= max_points else -(-n // (max_points // 2))


def decimate(t: np.ndarray, y: np.ndarray, *, max_points: int = MAX_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """Min/max-preserving decimation of one line ``y(t)`` to at most ``max_points`` samples (see module doc).

    Returns ``(t_kept, y_kept)``, original samples in time order; the input itself when it is short enough.
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.ndim != 1 or y.shape != t.shape:
        raise InvalidParameterError("y", y.shape, f"must be 1-D with the shape of t {t.shape}")
    _check_max_points(max_points)
    n = y.shape[0]
    if n <= max_points:
        return t, y
    width = bin_width(n, max_points)
    nb = -(-n // width)
    padded = np.empty(nb * width)
    padded[:n] = y
    padded[n:] = y[-1]
    nan = np.isnan(padded)
    lo = np.where(nan, np.inf, padded).reshape(nb, width)
    hi = np.where(nan, -np.inf, padded).reshape(nb, width)
    base = np.arange(nb) * width
    i_lo = np.minimum(base + np.argmin(lo, axis=1), n - 1)
    i_hi = np.minimum(base + np.argmax(hi, axis=1), n - 1)
    idx = np.unique(np.concatenate([i_lo, i_hi]))  # sorted, each bin's min and max, at most 2 nb
    return t[idx], y[idx]


class FigureSink:
    """A loop sink (``loop.Sink``) that keeps the min/max decimation of every series in :data:`SERIES`, streaming.

    ``begin`` fixes the bins from ``total_steps`` (:func:`bin_width`); each ``write`` folds a chunk of rows
    into them, so memory is fixed by ``max_points`` and does not grow with the run. Per bin and per series
    column it holds the smallest and the largest sample (NaN counted as neither, a whole-NaN bin keeps its
    first sample), their step and time. Also kept, exactly over all rows: whether a series has any finite
    sample (:meth:`has`), whether two components of a series are equal at every step (:meth:`same`), the
    smallest finite sample (:meth:`finite_min`), the first and last time, the first abort event, the fault
    windows (``fault_windows``, from the fault_start and fault_end events), the status.

    dims: the robot whose rows it takes (zeta columns (m, nz), tau (m, ntau)) and whose names the figures print;
    the seed's 2-link robot by default.
    """

    def __init__(self, *, max_points: int = MAX_POINTS, dims: Dims) -> None:
        if not isinstance(dims, Dims):
            raise InvalidParameterError("dims", dims, "must be a dims.Dims")
        self.max_points = _check_max_points(max_points)
        self.dims = dims
        self._slots, self._K = _series_layout(dims)
        self.steps = 0
        self.status = "running"
        self.reason = ""
        self.abort_t: float | None = None
        #: each fault's window from its events: "faults[i]" -> [start, end or None] (s)
        self.fault_windows: dict[str, list] = {}
        self.t_first = math.nan
        self.t_last = math.nan
        self.width = 1
        self.nbins = 0
        self._began = False

    @classmethod
    def from_trajectory(
        cls, traj: Trajectory, *, max_points: int = MAX_POINTS, chunk_rows: int = 100_000, dims: Dims | None = None
    ):
        """The sink fed with a Trajectory's kept rows (in chunks of ``chunk_rows``), events and status. dims: the
        robot that ran (default: the trajectory's ``dims``); its
        zeta and tau columns must have the robot's widths."""
        if dims is None:
            dims = traj.dims
        if traj.steps:
            for c, w in (("zeta", dims.nz), ("tau", dims.ntau)):
                if traj.arrays[c].shape[1:] != (w,):
                    raise InvalidParameterError(
                        f"trajectory column {c}", traj.arrays[c].shape[1:], f"must be ({w},) for a robot of {w}"
                    )
        sink = cls(max_points=max_points, dims=dims)
        sink.begin(dt=traj.dt, total_steps=traj.steps)
        for a in range(0, traj.steps, chunk_rows):
            b = min(a + chunk_rows, traj.steps)
            sink.write({c: traj.arrays[c][a:b] for c in _NEEDED}, a)
        for ev in traj.events:
            sink.event(ev)
        sink.end(status=traj.status, reason=traj.reason)
        return sink

    # --- the sink interface -------------------------------------------------------------------
    def begin(self, *, dt: float, total_steps: int) -> None:
        n = max(int(total_steps), 1)
        self.width = bin_width(n, self.max_points)
        self.nbins = -(-n // self.width)
        K = self._K
        shape = (self.nbins, K)
        # per bin and column: the comparison value (NaN as +inf / -inf), the sample's value, step and time
        self._lo_cmp, self._hi_cmp = np.full(shape, np.inf), np.full(shape, -np.inf)
        self._lo_y, self._hi_y = np.full(shape, np.nan), np.full(shape, np.nan)
        self._lo_t, self._hi_t = np.full(shape, np.nan), np.full(shape, np.nan)
        self._lo_i, self._hi_i = np.full(shape, -1, dtype=np.int64), np.full(shape, -1, dtype=np.int64)
        self._finite = np.zeros(K, dtype=bool)
        self._finite_min = np.full(K, np.inf)
        self._same = {name: np.ones((self._slots[name][1],) * 2, dtype=bool) for name in _PAIRWISE}
        self._began = True

    def write(self, rows: Mapping[str, np.ndarray], start: int) -> None:
        if not self._began:
            raise RuntimeError("FigureSink.write before begin")
        t = np.asarray(rows["t"], dtype=float)
        m = t.shape[0]
        if m == 0:
            return
        if (start + m - 1) // self.width >= self.nbins:
            raise InvalidParameterError("rows", f"steps {start}..{start + m - 1}", "go beyond begin's total_steps")
        K, slots = self._K, self._slots
        v = np.empty((m, K))
        for name, (o, w) in slots.items():
            cols = SERIES[name]
            x = rows[cols[0]] if len(cols) == 1 else rows[cols[0]] - rows[cols[1]]
            if np.size(x) != m * w:
                raise InvalidParameterError(
                    f"rows[{cols[0]!r}] shape", np.shape(x), f"must be ({m}, {w}) for this sink's robot"
                )
            v[:, o : o + w] = np.reshape(x, (m, w))
        if self.steps == 0:
            self.t_first = float(t[0])
        self.t_last = float(t[-1])
        self.steps = start + m
        nan = np.isnan(v)
        fin = np.isfinite(v)
        self._finite |= fin.any(axis=0)
        np.minimum(self._finite_min, np.where(fin, v, np.inf).min(axis=0), out=self._finite_min)
        for name, eq in self._same.items():
            o, w = slots[name]
            blk, bnan = v[:, o : o + w], nan[:, o : o + w]
            eq &= ((blk[:, :, None] == blk[:, None, :]) | (bnan[:, :, None] & bnan[:, None, :])).all(axis=0)
        lo_all, hi_all = np.where(nan, np.inf, v), np.where(nan, -np.inf, v)
        col = np.arange(K)[None, :]
        for a, b in self._pieces(start, m):  # each piece: whole bins, or a part of one bin
            pw = min(self.width, b - a)  # rows per bin in the piece
            nb = (b - a) // pw
            b0 = (start + a) // self.width
            base = a + pw * np.arange(nb)[:, None]
            for cmp_all, arg, better, s_cmp, s_y, s_t, s_i in (
                (lo_all, np.argmin, np.less, self._lo_cmp, self._lo_y, self._lo_t, self._lo_i),
                (hi_all, np.argmax, np.greater, self._hi_cmp, self._hi_y, self._hi_t, self._hi_i),
            ):
                x = cmp_all[a:b].reshape(nb, pw, K)
                first = base + arg(x, axis=1)  # (nb, K): the chunk row of each bin's first min (max)
                ext = cmp_all[first, col]
                old_cmp, old_i = s_cmp[b0 : b0 + nb], s_i[b0 : b0 + nb]
                take = (old_i < 0) | better(ext, old_cmp)  # strictly better: the earlier of equal samples stays
                s_cmp[b0 : b0 + nb] = np.where(take, ext, old_cmp)
                s_y[b0 : b0 + nb] = np.where(take, v[first, col], s_y[b0 : b0 + nb])
                s_t[b0 : b0 + nb] = np.where(take, t[first], s_t[b0 : b0 + nb])
                s_i[b0 : b0 + nb] = np.where(take, start + first, old_i)

    def _pieces(self, start: int, m: int) -> list[tuple[int, int]]:
        """Chunk rows ``[a, b)`` in at most three pieces: the end of a bin begun in an earlier chunk, whole bins,
        the start of a bin that a later chunk ends."""
        w = self.width
        out, a = [], 0
        if start % w:
            a = min(m, w - start % w)
            out.append((0, a))
        body = a + (m - a) // w * w
        if body > a:
            out.append((a, body))
        if body < m and a < m:
            out.append((body, m))
        return out

    def event(self, event: Event) -> None:
        if event.kind == "abort" and self.abort_t is None:
            self.abort_t = float(event.t)
        elif event.kind in ("fault_start", "fault_end"):
            who = event.message.split(" ", 1)[0]  # "faults[i]"
            if event.kind == "fault_start":
                self.fault_windows[who] = [float(event.t), None]
            elif who in self.fault_windows:
                self.fault_windows[who][1] = float(event.t)

    def end(self, *, status: str, reason: str) -> None:
        self.status, self.reason = status, reason

    # --- reading ------------------------------------------------------------------------------
    def _col(self, name: str, k: int) -> int:
        if name not in self._slots:
            raise InvalidParameterError("series", name, f"must be one of {', '.join(SERIES)}")
        o, w = self._slots[name]
        if not (isinstance(k, int) and 0 <= k < w):
            raise InvalidParameterError("component", k, f"must be an int in [0, {w}) for {name}")
        return o + k

    def _used(self) -> int:
        return -(-self.steps // self.width)

    def ncomp(self, name: str) -> int:
        """Components of series ``name``."""
        self._col(name, 0)
        return self._slots[name][1]

    def line(self, name: str, k: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """``(t, y)`` of component ``k`` of series ``name``: each bin's min and max samples, in time order."""
        c, u = self._col(name, k), self._used()
        i = np.concatenate([self._lo_i[:u, c], self._hi_i[:u, c]])
        tt = np.concatenate([self._lo_t[:u, c], self._hi_t[:u, c]])
        yy = np.concatenate([self._lo_y[:u, c], self._hi_y[:u, c]])
        _, keep = np.unique(i, return_index=True)  # sorted by step; one of a coinciding min and max
        return tt[keep], yy[keep]

    def envelope(self, name: str, k: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """Per bin (``width`` steps each, the last one shorter): the min and the max of component ``k`` of
        ``name`` over the bin's finite-or-infinite samples (NaN for a bin that is all NaN)."""
        c, u = self._col(name, k), self._used()
        return self._lo_y[:u, c].copy(), self._hi_y[:u, c].copy()

    def has(self, name: str) -> bool:
        """Whether any component of ``name`` has a finite sample at any step."""
        self._col(name, 0)
        o, w = self._slots[name]
        return bool(self._finite[o : o + w].any())

    def finite_min(self, name: str, k: int = 0) -> float:
        """The smallest finite sample of component ``k`` of ``name`` over every step (NaN if none)."""
        m = self._finite_min[self._col(name, k)]
        return float(m) if math.isfinite(m) else math.nan

    def same(self, name: str, a: int, b: int) -> bool:
        """Whether components ``a`` and ``b`` of ``name`` (one of ``_PAIRWISE``) are equal at every step (NaN equal
        to NaN)."""
        self._col(name, a), self._col(name, b)
        if name not in self._same:
            raise InvalidParameterError("series", name, f"must be one of {', '.join(_PAIRWISE)} to compare components")
        return True if a == b else bool(self._same[name][a, b])

    @property
    def abort_time(self) -> float | None:
        """The first abort event's time; the last row's for an aborted run without one; None otherwise."""
        if self.abort_t is not None:
            return self.abort_t
        return self.t_last if self.status == "aborted" else None


def build_figures(
    runs: Sequence[tuple[str, FigureSink | Trajectory]], *, dims: Dims | None = None
) -> dict[str, Figure]:
    """The overlay figures of ``runs`` as unsaved Figures, by file name (``estimates.png`` absent when no run
    has estimates); see :func:`write_figures`."""
    return dict(_figures(_check_runs(runs, dims)))


def write_figures(
    runs: Sequence[tuple[str, FigureSink | Trajectory]],
    *,
    out_dir: Path | str,
    prefix: str = "",
    dpi: int = DPI,
    dims: Dims | None = None,
) -> list[Path]:
    """Write the overlay figures of ``runs`` (``(label, FigureSink or Trajectory)`` pairs) as PNGs; returns the
    paths written.

    out_dir: created with its parents if missing (an existing non-directory is an error).
    prefix: prepended to each file name (e.g. ``"seed_"`` -> ``seed_tracking.png``); no path separators.
    dpi: 30..600.
    dims: the robot that ran: a Trajectory's (default: its own ``dims`` where it has one, else the seed's 2-link
    robot); a FigureSink has its own, which must be this one when given. Every run must be of one robot.
    """
    checked = _check_runs(runs, dims)
    out = _check_out_dir(out_dir)
    if not isinstance(prefix, str) or "/" in prefix or "\\" in prefix or prefix in (".", ".."):
        raise InvalidParameterError("prefix", prefix, "must be a str without path separators")
    if isinstance(dpi, bool) or not isinstance(dpi, int) or not 30 <= dpi <= 600:
        raise InvalidParameterError("dpi", dpi, "must be an int in [30, 600]")
    out.mkdir(parents=True, exist_ok=True)
    written = []
    # the cyclic collector paused while matplotlib is imported and draws: its objects would start full
    # collections, each walking the whole heap (after a run, over a million objects of numba's), about 0.05 s of
    # the six figures; refcounting frees nearly all of theirs anyway, and the collector resumes after
    collecting = gc.isenabled()
    gc.disable()
    try:
        for name, fig in _figures(checked, reuse=True):
            path = out / f"{prefix}{name}"
            _save_png(fig, path, dpi)
            written.append(path)
    finally:
        if collecting:
            gc.enable()
    return written


def _save_png(fig: Figure, path: Path, dpi: int) -> None:
    """``fig`` drawn at ``dpi`` and written as ``savefig(path, dpi=dpi, format="png")`` writes it (its pixels, its
    dpi, its "Software" text), at zlib level PNG_COMPRESS_LEVEL, but as 8-bit RGB where every pixel is opaque (a
    figure's face is, unless a style makes it transparent): savefig's RGBA PNG carries an alpha channel of 255
    everywhere, which costs a quarter more bytes to filter and compress."""
    import matplotlib
    from PIL import Image, PngImagePlugin

    fig.set_dpi(dpi)
    fig.canvas.draw()
    rgba = np.asarray(fig.canvas.buffer_rgba())
    image = Image.fromarray(rgba[..., :3] if rgba[..., 3].min() == 255 else rgba)
    info = PngImagePlugin.PngInfo()
    info.add_text("Software", f"Matplotlib version{matplotlib.__version__}, https://matplotlib.org/")
    image.save(path, format="png", compress_level=PNG_COMPRESS_LEVEL, pnginfo=info, dpi=(dpi, dpi))


# -- validation ---------------------------------------------------------------------------------


def _check_runs(runs: object, dims: Dims | None = None) -> list[tuple[str, FigureSink]]:
    if dims is not None and not isinstance(dims, Dims):
        raise InvalidParameterError("dims", dims, "must be a dims.Dims or None")
    if isinstance(runs, (str, bytes)) or not isinstance(runs, Sequence):
        raise InvalidParameterError("runs", runs, "must be a sequence of (label, FigureSink or Trajectory) pairs")
    if len(runs) == 0:
        raise InvalidParameterError("runs", runs, "must hold at least one (label, FigureSink or Trajectory) pair")
    checked = []
    for i, pair in enumerate(runs):
        if not isinstance(pair, tuple) or len(pair) != 2:
            raise InvalidParameterError(f"runs[{i}]", pair, "must be a (label, FigureSink or Trajectory) pair")
        label, run = pair
        if not isinstance(label, str) or not label:
            raise InvalidParameterError(f"runs[{i}] label", label, "must be a non-empty str")
        if isinstance(run, Trajectory):
            if not run.keep_rows:
                raise InvalidParameterError(
                    f"runs[{i}] trajectory", "keep_rows=False", "kept no rows; pass the run's FigureSink"
                )
            if run.steps < 1:
                raise InvalidParameterError(f"runs[{i}] trajectory", f"{run.steps} rows", "must hold at least one row")
            run = FigureSink.from_trajectory(run, dims=dims)
        elif isinstance(run, FigureSink):
            if run.steps < 1:
                raise InvalidParameterError(f"runs[{i}] figure sink", f"{run.steps} rows", "must hold at least one row")
            if dims is not None and run.dims != dims:
                raise InvalidParameterError(
                    f"runs[{i}] figure sink", run.dims, f"is not of the robot asked for, {dims}"
                )
        else:
            raise InvalidParameterError(
                f"runs[{i}] trajectory", type(run).__name__, "must be a FigureSink or Trajectory"
            )
        if checked and run.dims != checked[0][1].dims:
            raise InvalidParameterError(
                f"runs[{i}]",
                f"zeta {run.dims.zeta_names}",
                f"must be of the same robot as runs[0]: {checked[0][1].dims.zeta_names}",
            )
        checked.append((label, run))
    return checked


def _check_out_dir(out_dir: object) -> Path:
    if not isinstance(out_dir, (str, Path)) or str(out_dir) == "":
        raise InvalidParameterError("out_dir", out_dir, "must be a path (str or Path)")
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InvalidParameterError("out_dir", out_dir, "exists and is not a directory")
    for parent in out.parents:
        if parent.exists():
            if not parent.is_dir():
                raise InvalidParameterError("out_dir", out_dir, f"its ancestor {parent} is not a directory")
            break
    return out


# -- plotting helpers ---------------------------------------------------------------------------

Run = tuple[str, FigureSink]


def _figures(runs: list[Run], *, reuse: bool = False) -> Iterator[tuple[str, Figure]]:
    """Each figure in turn; with ``reuse``, a figure yielded is cleared and rebuilt by a later one of the same
    panel count (save it before taking the next)."""
    title = " vs ".join(label for label, _ in runs)
    builders = (_tracking, _tracking_error, _velocities, _torques, _force, _estimates)
    canvases = _Canvases(reuse)
    for name, build in zip(FIGURE_NAMES, builders, strict=True):
        fig = build(runs, title, canvases)
        if fig is not None:
            yield name, fig


# fixed margins (figure fractions of FIGSIZE) in place of the constrained layout
_LEFT, _RIGHT, _BOTTOM = 0.115, 0.975, 0.07
_TITLE_LINE_IN = 0.24  # inches per line of the 12 pt suptitle


class _Canvases:
    """Figures with their Agg canvas and ``nrows`` panels sharing x. With ``reuse``, one figure per size (one
    canvas, so one renderer: its caches of text metrics and parsed mathtext serve all the figures of that size)
    and one pool of axes in it, the first ``nrows`` of which a figure of ``nrows`` panels shows, laid out on an
    ``nrows`` x 1 grid, the rest hidden (an invisible axes is not drawn). An axes is emptied and kept with its tick
    objects, which cost most of a figure's drawing time to make: the six figures make four axes, not nine."""

    def __init__(self, reuse: bool):
        self.reuse = reuse
        self._kept: dict[tuple[float, float], tuple[Figure, list[Axes]]] = {}

    def get(self, nrows: int) -> tuple[Figure, list[Axes]]:
        size = _figsize(nrows)
        if size in self._kept:
            fig, pool = self._kept[size]
            for ax in pool:
                for artist in (*ax.lines, *ax.texts, *ax.collections, *ax.patches, *ax.artists):
                    artist.remove()
                if ax.legend_ is not None:
                    ax.legend_.remove()
                ax.set_yscale("linear")
                ax.set_ylabel("")
                ax.relim()
                ax.autoscale(True)
        else:
            from matplotlib.backends.backend_agg import FigureCanvasAgg
            from matplotlib.figure import Figure

            fig, pool = Figure(figsize=size), []
            FigureCanvasAgg(fig)
            if self.reuse:
                self._kept[size] = fig, pool
        grid = fig.add_gridspec(nrows, 1)
        for i in range(nrows):
            if i < len(pool):
                pool[i].set_subplotspec(grid[i])
            else:  # as Figure.subplots(nrows, 1, sharex=True) makes them
                pool.append(fig.add_subplot(grid[i], sharex=pool[0] if pool else None))
                pool[-1].grid(True, alpha=0.3)
        for i, ax in enumerate(pool):  # the x tick labels and label on the bottom panel only (Axes.label_outer)
            bottom = i == nrows - 1
            ax.set_visible(i < nrows)
            ax.xaxis.set_tick_params(which="both", labelbottom=bottom)
            ax.xaxis.offsetText.set_visible(bottom)
            ax.set_xlabel("t [s]" if bottom else "")
        return fig, pool[:nrows]


def _new_figure(
    canvases: _Canvases, nrows: int, title: str, what: str, *, left: float = _LEFT
) -> tuple[Figure, list[Axes]]:
    fig, axes = canvases.get(nrows)
    height = _figsize(nrows)[1]
    # wrapped so that a comparison of many laws stays inside the figure
    text = textwrap.fill(f"{what}: {title}", width=90)
    lines = text.count("\n") + 1
    top = 1.0 - (0.12 + _TITLE_LINE_IN * lines) / height
    bottom = _BOTTOM if height == FIGSIZE[1] else _BOTTOM * FIGSIZE[1] / height  # the same inches
    fig.subplots_adjust(left=left, right=_RIGHT, bottom=bottom, top=top, hspace=0.1)
    fig.suptitle(text, fontsize=12, y=1.0 - 0.06 / height, va="top")
    return fig, axes


def _color(i: int) -> str:
    return f"C{i % 10}"


def _line(ax: Axes, ty: tuple[np.ndarray, np.ndarray], **kw) -> None:
    ax.plot(*ty, linewidth=kw.pop("linewidth", 1.3), **kw)


def _longest(runs: list[Run]) -> FigureSink:
    """The run covering the most time: the desired signals (the same reference for all runs) are drawn from it."""
    return max((r for _, r in runs), key=lambda r: r.t_last)


def _mark_aborts(axes: list[Axes], runs: list[tuple[int, str, FigureSink]], legend_ax: Axes) -> None:
    """A dotted line in the run's colour at its abort time on every panel, labelled on ``legend_ax``."""
    t_lo = min(r.t_first for _, _, r in runs)
    t_hi = max(r.t_last for _, _, r in runs)
    for i, label, run in runs:
        ta = run.abort_time
        if ta is None:
            continue
        for ax in axes:
            lab = f"{label} aborted" if ax is legend_ax else None
            ax.axvline(ta, color=_color(i), linestyle=":", linewidth=1.8, label=lab)
        right = ta > t_lo + 0.75 * (t_hi - t_lo)  # near the right edge: put the text left of the line
        legend_ax.annotate(
            f"{label} aborted\nt = {ta:.3g} s", xy=(ta, 1.0), xycoords=("data", "axes fraction"),
            xytext=(-3 if right else 3, -3), textcoords="offset points", ha="right" if right else "left", va="top",
            fontsize=8, color=_color(i),
            bbox={"boxstyle": "round,pad=0.2", "fc": "white", "ec": "none", "alpha": 0.85},
        )  # fmt: skip


def _finish(fig: Figure, axes: list[Axes], runs: list[Run]) -> Figure:
    _mark_aborts(axes, [(i, lb, r) for i, (lb, r) in enumerate(runs)], axes[0])
    axes[0].legend(loc="best", fontsize=8, framealpha=0.8)
    return fig


# -- the figures --------------------------------------------------------------------------------


def _dims(runs: list[Run]) -> Dims:
    """The robot of the runs (one, ``_check_runs``)."""
    return runs[0][1].dims


def _zeta_figure(canvases: _Canvases, runs: list[Run], title: str, what: str) -> tuple[Figure, list[Axes]]:
    """A figure of one panel per zeta coordinate (wider left margin where a label has a second line)."""
    syms = _zeta_symbols(_dims(runs))
    left = _LEFT + 0.02 if any(note for *_, note in syms) else _LEFT
    return _new_figure(canvases, len(syms), title, what, left=left)


def _tracking(runs: list[Run], title: str, canvases: _Canvases) -> Figure:
    fig, axes = _zeta_figure(canvases, runs, title, "Tracking of the reduced coordinates")
    dims = _dims(runs)
    ref = _longest(runs)
    for j, ax in enumerate(axes):
        for i, (label, r) in enumerate(runs):
            _line(ax, r.line("zeta", j), color=_color(i), label=label)
        _line(ax, ref.line("zeta_d", j), color="k", linestyle="--", linewidth=1.1, label="desired")
        sym, _, _, note = _zeta_symbols(dims)[j]
        ax.set_ylabel(f"${sym}$ [{dims.zeta_units[j]}]{note}")
    return _finish(fig, axes, runs)


def _shade_faults(axes: list[Axes], runs: list[Run]) -> None:
    """Shade each fault's window (its fault_start to its fault_end event, or to the end of the run) on every
    panel, from the run that lasted longest (the runs of one scenario share its faults)."""
    r = _longest(runs)
    for k, (t0, t1) in enumerate(r.fault_windows.values()):
        t1 = r.t_last if t1 is None else t1
        for ax in axes:
            label = "fault" if ax is axes[0] and k == 0 else None
            ax.axvspan(t0, max(t1, t0 + 1e-3 * (r.t_last - r.t_first)), color="tab:red", alpha=0.12, linewidth=0,
                       label=label)  # fmt: skip


def _tracking_error(runs: list[Run], title: str, canvases: _Canvases) -> Figure:
    fig, axes = _zeta_figure(canvases, runs, title, "Tracking error")
    dims = _dims(runs)
    _shade_faults(axes, runs)
    for j, ax in enumerate(axes):
        for i, (label, r) in enumerate(runs):
            _line(ax, r.line("e_zeta", j), color=_color(i), label=label)
        ax.axhline(0.0, color="0.5", linewidth=0.8)
        sym, sym_d, _, note = _zeta_symbols(dims)[j]
        ax.set_ylabel(f"${sym} - {sym_d}$ [{dims.zeta_units[j]}]{note}")
    return _finish(fig, axes, runs)


def _velocities(runs: list[Run], title: str, canvases: _Canvases) -> Figure:
    fig, axes = _zeta_figure(canvases, runs, title, "Velocities")
    dims = _dims(runs)
    ref = _longest(runs)
    for j, ax in enumerate(axes):
        for i, (label, r) in enumerate(runs):
            _line(ax, r.line("zetad", j), color=_color(i), label=label)
        _line(ax, ref.line("zeta_d1", j), color="k", linestyle="--", linewidth=1.1, label="desired")
        u = dims.zeta_units[j]
        _, _, sym_dot, note = _zeta_symbols(dims)[j]
        ax.set_ylabel(f"${sym_dot}$ [{_VEL_UNITS.get(u, u + '/s')}]{note}")
    return _finish(fig, axes, runs)


def _torques(runs: list[Run], title: str, canvases: _Canvases) -> Figure:
    dims = _dims(runs)
    names, syms = dims.tau_names, _tau_symbols(dims)
    fig, axes = _new_figure(canvases, len(names), title, "Applied torques", left=_LEFT + 0.02)  # two-line labels
    for k, ax in enumerate(axes):
        for i, (label, r) in enumerate(runs):
            _line(ax, r.line("tau", k), color=_color(i), label=label)
        ax.set_ylabel(f"${syms[k]}$ [N m]\n({_text(names[k])})")
    return _finish(fig, axes, runs)


def _force(runs: list[Run], title: str, canvases: _Canvases) -> Figure:
    fig, axes = _new_figure(canvases, 2, title, "Constraint force")
    ref = _longest(runs)
    for i, (label, r) in enumerate(runs):
        _line(axes[0], r.line("lambda_h"), color=_color(i), label=label)
        _line(axes[1], r.line("e_lambda"), color=_color(i), label=label)
    _line(axes[0], ref.line("lambda_hd"), color="k", linestyle="--", linewidth=1.1, label="desired")
    axes[1].axhline(0.0, color="0.5", linewidth=0.8)
    axes[0].set_ylabel(r"$\lambda_h$ [N]")
    axes[1].set_ylabel(r"$\lambda_h - \lambda_{hd}$ [N]")
    return _finish(fig, axes, runs)


def _estimates(runs: list[Run], title: str, canvases: _Canvases) -> Figure | None:
    from matplotlib.lines import Line2D

    with_c = [(i, lb, r) for i, (lb, r) in enumerate(runs) if r.has("c_hat")]
    with_d = [(i, lb, r) for i, (lb, r) in enumerate(runs) if r.has("delta")]
    if not with_c and not with_d:
        return None
    shown = sorted({i for i, _, _ in with_c} | {i for i, _, _ in with_d})
    fig, axes = _new_figure(canvases, 2, " vs ".join(runs[i][0] for i in shown), "Bound estimates and boundary layer")
    ax_c, ax_d = axes
    _mark_aborts(axes, [(i, *runs[i]) for i in shown], ax_d)  # before the legends, so that they list it
    ncomp = runs[with_c[0][0]][1].ncomp("c_hat") if with_c else 0
    handles = []
    for k in range(ncomp):  # colour = component, the same in every run
        name = rf"$\hat c_{k + 1}$"
        same = [m + 1 for m in range(k) if all(r.same("c_hat", m, k) for _, _, r in with_c)]
        if same:  # an exact duplicate hides under the later line: say so in the legend
            name += rf" (= $\hat c_{same[0]}$)"
        handles.append(Line2D([], [], color=_color(k), linewidth=2.0, label=name))
    for n, (_, label, r) in enumerate(with_c):  # line style = run
        style = _STYLES[n % len(_STYLES)]
        for k in range(ncomp):
            # widths shrink with k so that coinciding components still show as a halo
            _line(ax_c, r.line("c_hat", k), color=_color(k), linestyle=style, linewidth=2.4 - 0.3 * k)
        if len(with_c) > 1:
            handles.append(Line2D([], [], color="0.3", linestyle=style, linewidth=1.5, label=label))
    if with_c:
        title = with_c[0][1] if len(with_c) == 1 else "colour: component, line style: run"
        ax_c.legend(handles=handles, loc="best", fontsize=8, ncol=3, framealpha=0.8, title=title, title_fontsize=8)
    else:
        ax_c.text(0.5, 0.5, "no run has adaptive estimates", transform=ax_c.transAxes, ha="center", va="center")
    ax_c.set_ylabel(r"$\hat c_i$ (bounds $C_r$, estimated or fixed)")
    positive = True
    for i, label, r in with_d:
        positive = positive and not r.finite_min("delta") <= 0.0  # every finite sample > 0 (or none)
        _line(ax_d, r.line("delta"), color=_color(i), label=label)
    if with_d:
        if positive:
            ax_d.set_yscale("log")
        ax_d.legend(loc="best", fontsize=8, framealpha=0.8)
    else:
        ax_d.text(0.5, 0.5, "no run has a boundary layer", transform=ax_d.transAxes, ha="center", va="center")
    ax_d.set_ylabel(r"$\delta_1$ (boundary layer)")
    return fig
