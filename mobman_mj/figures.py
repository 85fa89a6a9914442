"""PNG figures like the seed's Section IV (Figs. 3-11), one or several runs overlaid.

``write_figures(runs, out_dir=...)`` takes ``(label, Trajectory)`` pairs and writes, into
``out_dir`` (created with its parents if missing), the files of :data:`FIGURE_NAMES`:

* ``tracking.png``: each reduced coordinate zeta = (y, theta, theta_1) per run (solid) and the
  desired zeta_d once (dashed black), seed Figs. 3-5;
* ``tracking_error.png``: e_zeta = zeta - zeta_d per coordinate, all runs;
* ``velocities.png``: zeta' per run against zeta_d' (dashed black), seed Figs. 6 and 8;
* ``torques.png``: the applied torque of each of the four actuators, all runs, seed Figs. 7 and 9;
* ``force.png``: lambda_h per run against lambda_hd, and the error lambda_h - lambda_hd, seed Figs. 10-11;
* ``estimates.png``: the bound estimates c_hat (adaptive, or the robust law's fixed C_r) and the
  boundary layer delta_1, only for runs that have finite ones; the file is skipped when no run has any.

A run that aborted gets a dotted vertical line in its colour at the abort time, labelled
"<label> aborted" in the legend and annotated with the time. Figures are built on :class:`matplotlib.figure.Figure`
objects with the Agg canvas (no pyplot, no window, no global state), so calls are thread-safe
and leak nothing.

Decimation (:func:`decimate`): a line of more than ``max_points`` samples (default
:data:`MAX_POINTS` = 5000) is cut into ``max_points // 2`` contiguous buckets of near-equal
length, and from each bucket the sample with the smallest and the one with the largest value
are kept, in time order (one, if they coincide). The kept samples are original samples (no
averaging), so every peak and trough a pixel could show survives, the global minimum and
maximum are kept exactly, and a 600 s run at 1 kHz (600k rows) draws 5000 points per line.
NaN samples are kept only where a whole bucket is NaN, so gaps stay gaps.
"""

from __future__ import annotations

import textwrap
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from mobman_mj.errors import InvalidParameterError
from mobman_mj.loop import Trajectory
from mobman_mj.reduction import ZETA, ZETA_UNITS

MAX_POINTS = 5000
FIGURE_NAMES = (
    "tracking.png",
    "tracking_error.png",
    "velocities.png",
    "torques.png",
    "force.png",
    "estimates.png",
)
ACTUATORS = ("wheel_R", "wheel_L", "theta1", "theta2")
FIGSIZE = (8.0, 7.0)

_SYMBOL = {"y": "y", "theta": r"\theta", "theta1": r"\theta_1"}
_SYMBOL_D = {"y": "y_d", "theta": r"\theta_d", "theta1": r"\theta_{1d}"}
_SYMBOL_DOT = {"y": r"\dot y", "theta": r"\dot\theta", "theta1": r"\dot\theta_1"}
_VEL_UNITS = {"m": "m/s", "rad": "rad/s"}
_ACT_SYMBOL = {"wheel_R": r"\tau_R", "wheel_L": r"\tau_L", "theta1": r"\tau_1", "theta2": r"\tau_2"}
_STYLES = ("-", "--", ":", "-.")


def overlay_names() -> tuple[str, ...]:
    """The file names :func:`write_figures` may write (``estimates.png`` only when some run has estimates)."""
    return FIGURE_NAMES


def decimate(t: np.ndarray, y: np.ndarray, *, max_points: int = MAX_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """Min/max-preserving decimation of one line ``y(t)`` to at most ``max_points`` samples (see module doc).

    Returns ``(t_kept, y_kept)``, original samples in time order; the input itself when it is short enough.
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.ndim != 1 or y.shape != t.shape:
        raise InvalidParameterError("y", y.shape, f"must be 1-D with the shape of t {t.shape}")
    if isinstance(max_points, bool) or not isinstance(max_points, int) or max_points < 2:
        raise InvalidParameterError("max_points", max_points, "must be an int >= 2")
    n = y.shape[0]
    if n <= max_points:
        return t, y
    nb = max_points // 2
    width = -(-n // nb)  # ceil: nb buckets of `width` samples cover n (the last one padded)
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
    idx = np.unique(np.concatenate([i_lo, i_hi]))  # sorted, each bucket's min and max, at most 2 nb
    return t[idx], y[idx]


def write_figures(
    runs: Sequence[tuple[str, Trajectory]], *, out_dir: Path | str, prefix: str = "", dpi: int = 120
) -> list[Path]:
    """Write the overlay figures of ``runs`` (``(label, Trajectory)`` pairs) as PNGs; returns the paths written.

    out_dir: created with its parents if missing (an existing non-directory is an error).
    prefix: prepended to each file name (e.g. ``"seed_"`` -> ``seed_tracking.png``); no path separators.
    dpi: 30..600.
    """
    runs = _check_runs(runs)
    out = _check_out_dir(out_dir)
    if not isinstance(prefix, str) or "/" in prefix or "\\" in prefix or prefix in (".", ".."):
        raise InvalidParameterError("prefix", prefix, "must be a str without path separators")
    if isinstance(dpi, bool) or not isinstance(dpi, int) or not 30 <= dpi <= 600:
        raise InvalidParameterError("dpi", dpi, "must be an int in [30, 600]")
    out.mkdir(parents=True, exist_ok=True)

    title = " vs ".join(label for label, _ in runs)
    builders = (
        _tracking, _tracking_error, _velocities, _torques, _force, _estimates,
    )  # fmt: skip
    written = []
    for name, build in zip(FIGURE_NAMES, builders, strict=True):
        fig = build(runs, title)
        if fig is None:
            continue
        path = out / f"{prefix}{name}"
        fig.savefig(path, dpi=dpi, format="png")
        written.append(path)
    return written


# -- validation ---------------------------------------------------------------------------------


def _check_runs(runs: object) -> list[tuple[str, Trajectory]]:
    if isinstance(runs, (str, bytes)) or not isinstance(runs, Sequence):
        raise InvalidParameterError("runs", runs, "must be a sequence of (label, Trajectory) pairs")
    if len(runs) == 0:
        raise InvalidParameterError("runs", runs, "must hold at least one (label, Trajectory) pair")
    checked = []
    for i, pair in enumerate(runs):
        if not isinstance(pair, tuple) or len(pair) != 2:
            raise InvalidParameterError(f"runs[{i}]", pair, "must be a (label, Trajectory) pair")
        label, traj = pair
        if not isinstance(label, str) or not label:
            raise InvalidParameterError(f"runs[{i}] label", label, "must be a non-empty str")
        if not isinstance(traj, Trajectory):
            raise InvalidParameterError(f"runs[{i}] trajectory", type(traj).__name__, "must be a Trajectory")
        if traj.steps < 1:
            raise InvalidParameterError(f"runs[{i}] trajectory", f"{traj.steps} rows", "must hold at least one row")
        checked.append((label, traj))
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


def _new_figure(nrows: int, title: str, what: str) -> tuple[Figure, list[Axes]]:
    fig = Figure(figsize=FIGSIZE, layout="constrained")
    FigureCanvasAgg(fig)
    axes = list(np.atleast_1d(fig.subplots(nrows, 1, sharex=True)))
    # wrapped so that a comparison of many laws stays inside the figure
    fig.suptitle(textwrap.fill(f"{what}: {title}", width=90), fontsize=12)
    for ax in axes:
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("t [s]")
    return fig, axes


def _color(i: int) -> str:
    return f"C{i % 10}"


def _line(ax: Axes, t: np.ndarray, y: np.ndarray, **kw) -> None:
    ts, ys = decimate(t, y)
    ax.plot(ts, ys, linewidth=kw.pop("linewidth", 1.3), **kw)


def _longest(runs: list[tuple[str, Trajectory]]) -> Trajectory:
    """The run covering the most time: the desired signals (the same reference for all runs) are drawn from it."""
    return max((tr for _, tr in runs), key=lambda tr: tr.t[-1])


def _abort_time(traj: Trajectory) -> float | None:
    for ev in traj.events:
        if ev.kind == "abort":
            return float(ev.t)
    if traj.status == "aborted":
        return float(traj.t[-1])
    return None


def _mark_aborts(axes: list[Axes], runs: list[tuple[int, str, Trajectory]], legend_ax: Axes) -> None:
    """A dotted line in the run's colour at its abort time on every panel, labelled on ``legend_ax``."""
    t_lo = min(float(tr.t[0]) for _, _, tr in runs)
    t_hi = max(float(tr.t[-1]) for _, _, tr in runs)
    for i, label, traj in runs:
        ta = _abort_time(traj)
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


def _finish(fig: Figure, axes: list[Axes], runs: list[tuple[str, Trajectory]]) -> Figure:
    _mark_aborts(axes, [(i, lb, tr) for i, (lb, tr) in enumerate(runs)], axes[0])
    axes[0].legend(loc="best", fontsize=8, framealpha=0.8)
    return fig


# -- the figures --------------------------------------------------------------------------------


def _tracking(runs: list[tuple[str, Trajectory]], title: str) -> Figure:
    fig, axes = _new_figure(3, title, "Tracking of the reduced coordinates")
    ref = _longest(runs)
    for j, ax in enumerate(axes):
        for i, (label, tr) in enumerate(runs):
            _line(ax, tr.t, tr.zeta[:, j], color=_color(i), label=label)
        _line(ax, ref.t, ref.zeta_d[:, j], color="k", linestyle="--", linewidth=1.1, label="desired")
        ax.set_ylabel(f"${_SYMBOL.get(ZETA[j], ZETA[j])}$ [{ZETA_UNITS[j]}]")
    return _finish(fig, axes, runs)


def _shade_faults(axes: list[Axes], runs: list[tuple[str, Trajectory]]) -> None:
    """Shade each fault's window (its fault_start to its fault_end event, or to the end of the run) on every
    panel, from the run that lasted longest (the runs of one scenario share its faults)."""
    tr = _longest(runs)
    starts: dict[str, float] = {}
    spans = []
    for ev in tr.events:
        who = ev.message.split(" ", 1)[0]  # "faults[i]"
        if ev.kind == "fault_start":
            starts[who] = float(ev.t)
        elif ev.kind == "fault_end" and who in starts:
            spans.append((starts.pop(who), float(ev.t)))
    spans += [(t0, float(tr.t[-1])) for t0 in starts.values()]
    for k, (t0, t1) in enumerate(spans):
        for ax in axes:
            label = "fault" if ax is axes[0] and k == 0 else None
            ax.axvspan(t0, max(t1, t0 + tr.dt), color="tab:red", alpha=0.12, linewidth=0, label=label)


def _tracking_error(runs: list[tuple[str, Trajectory]], title: str) -> Figure:
    fig, axes = _new_figure(3, title, "Tracking error")
    _shade_faults(axes, runs)
    for j, ax in enumerate(axes):
        for i, (label, tr) in enumerate(runs):
            _line(ax, tr.t, tr.zeta[:, j] - tr.zeta_d[:, j], color=_color(i), label=label)
        ax.axhline(0.0, color="0.5", linewidth=0.8)
        name = ZETA[j]
        ax.set_ylabel(f"${_SYMBOL.get(name, name)} - {_SYMBOL_D.get(name, name + '_d')}$ [{ZETA_UNITS[j]}]")
    return _finish(fig, axes, runs)


def _velocities(runs: list[tuple[str, Trajectory]], title: str) -> Figure:
    fig, axes = _new_figure(3, title, "Velocities")
    ref = _longest(runs)
    for j, ax in enumerate(axes):
        for i, (label, tr) in enumerate(runs):
            _line(ax, tr.t, tr.zetad[:, j], color=_color(i), label=label)
        _line(ax, ref.t, ref.zeta_d1[:, j], color="k", linestyle="--", linewidth=1.1, label="desired")
        unit = _VEL_UNITS.get(ZETA_UNITS[j], ZETA_UNITS[j] + "/s")
        ax.set_ylabel(f"${_SYMBOL_DOT.get(ZETA[j], ZETA[j])}$ [{unit}]")
    return _finish(fig, axes, runs)


def _torques(runs: list[tuple[str, Trajectory]], title: str) -> Figure:
    fig, axes = _new_figure(4, title, "Applied torques")
    for k, ax in enumerate(axes):
        for i, (label, tr) in enumerate(runs):
            _line(ax, tr.t, tr.tau[:, k], color=_color(i), label=label)
        ax.set_ylabel(f"${_ACT_SYMBOL[ACTUATORS[k]]}$ [N m]\n({ACTUATORS[k]})")
    return _finish(fig, axes, runs)


def _force(runs: list[tuple[str, Trajectory]], title: str) -> Figure:
    fig, axes = _new_figure(2, title, "Constraint force")
    ref = _longest(runs)
    for i, (label, tr) in enumerate(runs):
        _line(axes[0], tr.t, tr.lambda_h, color=_color(i), label=label)
        _line(axes[1], tr.t, tr.lambda_h - tr.lambda_hd, color=_color(i), label=label)
    _line(axes[0], ref.t, ref.lambda_hd, color="k", linestyle="--", linewidth=1.1, label="desired")
    axes[1].axhline(0.0, color="0.5", linewidth=0.8)
    axes[0].set_ylabel(r"$\lambda_h$ [N]")
    axes[1].set_ylabel(r"$\lambda_h - \lambda_{hd}$ [N]")
    return _finish(fig, axes, runs)


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    return bool(np.array_equal(a, b, equal_nan=True))


def _has(values: np.ndarray) -> bool:
    return bool(np.isfinite(values).any())


def _estimates(runs: list[tuple[str, Trajectory]], title: str) -> Figure | None:
    with_c = [(i, lb, tr) for i, (lb, tr) in enumerate(runs) if _has(tr.c_hat)]
    with_d = [(i, lb, tr) for i, (lb, tr) in enumerate(runs) if _has(tr.delta)]
    if not with_c and not with_d:
        return None
    shown = sorted({i for i, _, _ in with_c} | {i for i, _, _ in with_d})
    fig, axes = _new_figure(2, " vs ".join(runs[i][0] for i in shown), "Bound estimates and boundary layer")
    ax_c, ax_d = axes
    _mark_aborts(axes, [(i, *runs[i]) for i in shown], ax_d)  # before the legends, so that they list it
    ncomp = runs[with_c[0][0]][1].c_hat.shape[1] if with_c else 0
    handles = []
    for k in range(ncomp):  # colour = component, the same in every run
        name = rf"$\hat c_{k + 1}$"
        same = [m + 1 for m in range(k) if all(_same(tr.c_hat[:, m], tr.c_hat[:, k]) for _, _, tr in with_c)]
        if same:  # an exact duplicate hides under the later line: say so in the legend
            name += rf" (= $\hat c_{same[0]}$)"
        handles.append(Line2D([], [], color=_color(k), linewidth=2.0, label=name))
    for r, (_, label, tr) in enumerate(with_c):  # line style = run
        style = _STYLES[r % len(_STYLES)]
        for k in range(ncomp):
            # widths shrink with k so that coinciding components still show as a halo
            _line(ax_c, tr.t, tr.c_hat[:, k], color=_color(k), linestyle=style, linewidth=2.4 - 0.3 * k)
        if len(with_c) > 1:
            handles.append(Line2D([], [], color="0.3", linestyle=style, linewidth=1.5, label=label))
    if with_c:
        title = with_c[0][1] if len(with_c) == 1 else "colour: component, line style: run"
        ax_c.legend(handles=handles, loc="best", fontsize=8, ncol=3, framealpha=0.8, title=title, title_fontsize=8)
    else:
        ax_c.text(0.5, 0.5, "no run has adaptive estimates", transform=ax_c.transAxes, ha="center", va="center")
    ax_c.set_ylabel(r"$\hat c_i$ (bounds $C_r$, estimated or fixed)")
    positive = True
    for i, label, tr in with_d:
        d = tr.delta[np.isfinite(tr.delta)]
        positive = positive and bool((d > 0).all())
        _line(ax_d, tr.t, tr.delta, color=_color(i), label=label)
    if with_d:
        if positive:
            ax_d.set_yscale("log")
        ax_d.legend(loc="best", fontsize=8, framealpha=0.8)
    else:
        ax_d.text(0.5, 0.5, "no run has a boundary layer", transform=ax_d.transAxes, ha="center", va="center")
    ax_d.set_ylabel(r"$\delta_1$ (boundary layer)")
    return fig
