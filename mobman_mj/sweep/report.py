"""A sweep's report: ``summary.md`` and the figures in ``figures/``, from the rows of its table.

``summary.md``, per controller and plant: the runs and the fraction completed (and how many aborted, raised or
were lost with their workers); the median, 90th percentile and maximum over the completed runs of each
coordinate's tail RMS (``tracking.tail_rms.*``) and of the force error (``force.tail_rms_error``); and the
points where each law aborts, with the time and the guard that tripped.

Figures (PNG, matplotlib's Agg canvas on ``Figure`` objects, as ``mobman_mj.figures``):

* ``heatmap_<metric>.png`` for a grid with exactly two axes (keys with more than one value): one panel per
  controller and plant, the median of the metric over the seeds and random samples of the completed runs of each
  cell (log colour scale, shared by the panels), a cell with no completed run crossed out;
* ``survival.png``: the fraction of runs completed, per cell of a two-axis grid, along a one-axis grid, against
  the first two random keys (each run a dot), or per controller;
* ``box_<metric>.png`` when there are several seeds or random samples: the metric's spread over the completed
  runs, one box per controller and plant.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import LogNorm, Normalize
from matplotlib.figure import Figure

from mobman_mj.dims import Dims
from mobman_mj.metrics import units_note
from mobman_mj.sweep.results import STATUSES
from mobman_mj.sweep.spec import Sweep, canonical_json


def key_metrics(dims: Dims) -> tuple[tuple[str, str], ...]:
    """The key metrics of a robot of ``dims``: (column, label with unit), each zeta coordinate's tail RMS
    (``dims.zeta_names``, m or rad), then the force's tail RMS error (N)."""
    return (
        *(
            (f"tracking.tail_rms.{z}", f"tail RMS {z} ({u})")
            for z, u in zip(dims.zeta_names, dims.zeta_units, strict=True)
        ),
        ("force.tail_rms_error", "force tail RMS error (N)"),
    )


#: the key metrics of the seed's 2-link robot
MAX_POINTS = 60
_NUMBER = re.compile(r"[-+]?\d+(?:\.\d*)?(?:e[-+]?\d+)?")


def _finite(values: Sequence[Any]) -> np.ndarray:
    a = np.array([v for v in values if isinstance(v, (int, float)) and math.isfinite(v)], dtype=float)
    return a


def stats(values: Sequence[Any]) -> tuple[float, float, float] | None:
    """(median, 90th percentile (linear), max) of the finite values, or None if there are none."""
    a = _finite(values)
    if a.size == 0:
        return None
    return float(np.median(a)), float(np.percentile(a, 90)), float(a.max())


def groups(rows: Sequence[Mapping[str, Any]], sweep: Sweep) -> dict[tuple[str, str], list[Mapping[str, Any]]]:
    """Rows by (controller, plant), each group in the sweep's run order (the table's is the order runs finished)."""
    order = {r.run_id: i for i, r in enumerate(sweep.runs)}
    out: dict[tuple[str, str], list] = {(c, p): [] for c in sweep.controllers for p in sweep.plants}
    for r in sorted(rows, key=lambda r: order.get(r["run_id"], len(order))):
        out.setdefault((r["controller"], r["plant"]), []).append(r)
    return out


def _label(c: str, p: str, sweep: Sweep) -> str:
    return c if len(sweep.plants) == 1 else f"{c} ({p})"


def _g(x: float | None) -> str:
    return "-" if x is None else f"{x:.3g}"


def _value(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    return str(v)


def _points(rows: Sequence[Mapping[str, Any]], sweep: Sweep) -> str:
    """Where the rows are: their swept values (and seeds) as tuples, at most MAX_POINTS of them."""
    keys = list(sweep.swept_keys) + (["seed"] if len(sweep.seeds) > 1 else [])
    if not keys:
        return "at the base scenario"
    pts = [", ".join(_value(r.get(k)) for k in keys) for r in rows]
    pts = [f"({p})" if len(keys) > 1 else p for p in pts]
    more = f", ... and {len(pts) - MAX_POINTS} more (see results.parquet)" if len(pts) > MAX_POINTS else ""
    head = f"({', '.join(keys)})" if len(keys) > 1 else keys[0]
    return f"at {head} = {', '.join(pts[:MAX_POINTS])}{more}"


def summary(sweep: Sweep, rows: Sequence[Mapping[str, Any]], *, dims: Dims) -> str:
    """The Markdown summary of ``rows`` (this sweep's rows of its table); dims: the robot the runs drove (its zeta
    coordinates' columns)."""
    keys = key_metrics(dims)
    sc = sweep.scenario
    lines = [f"# Sweep `{sweep.name}`", ""]
    if sweep.description:
        lines += [sweep.description, ""]
    points = len({canonical_json(r.swept) for r in sweep.runs})
    lines.append(f"Scenario `{sc.name}` ({sc.duration_s:g} s, tail t >= {sc.tail_start:g} s); {len(sweep.runs)} runs: "
                 f"{len(sweep.controllers)} controllers x {len(sweep.plants)} plants x {len(sweep.seeds)} seeds x "
                 f"{points} points.")  # fmt: skip
    if sweep.fixed:
        lines.append("Set: " + ", ".join(f"`{k} = {_value(v)}`" for k, v in sweep.fixed.items()) + ".")
    for k, vals in sweep.grid.items():
        lines.append(f"Grid: `{k}` in {', '.join(_value(v) for v in vals)}.")
    for k, d in sweep.random.items():
        lines.append(f"Random ({sweep.samples} samples, seed {sweep.random_seed}): `{k}` ~ {d.kind} "
                     f"{', '.join(_value(a) for a in d.args)}.")  # fmt: skip
    if len(rows) < len(sweep.runs):
        lines.append(f"**{len(sweep.runs) - len(rows)} of {len(sweep.runs)} runs are not in the table yet** "
                     "(`mobman sweep --resume` runs them).")  # fmt: skip
    lines += ["", f"Over the completed runs; units: {units_note(dims.zeta_names, dims.zeta_units)}, force in N.", ""]
    head = ["controller", "runs", "completed", *(s for s in STATUSES[1:])]
    for col, _ in keys:
        short = col.split(".")[-1] if col.startswith("tracking") else "force"
        head += [f"{short} median", f"{short} p90", f"{short} max"]
    lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    by = groups(rows, sweep)
    for (c, p), rs in by.items():
        n = len(rs)
        count = {s: sum(r["status"] == s for r in rs) for s in STATUSES}
        done = [r for r in rs if r["status"] == "completed"]
        cells = [_label(c, p, sweep), str(n), f"{count['completed'] / n:.0%}" if n else "-"]
        cells += [str(count[s]) for s in STATUSES[1:]]
        for col, _ in keys:
            st = stats([r.get(col) for r in done])
            cells += [_g(x) for x in st] if st else ["-"] * 3
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", "## Where each law does not complete", ""]
    any_bad = False
    for (c, p), rs in by.items():
        bad = [r for r in rs if r["status"] != "completed"]
        if not bad:
            continue
        any_bad = True
        lines.append(f"`{_label(c, p, sweep)}`: {len(bad)} of {len(rs)} runs did not complete")
        lines.append("")
        kinds: dict[tuple[str, str], list] = {}
        for r in bad:  # by status and reason, numbers aside (the same guard at different values)
            kinds.setdefault((r["status"], _NUMBER.sub("#", str(r["reason"]))), []).append(r)
        for (status, _), group in kinds.items():
            times = _finite([r.get("run.simulated_s") for r in group]) if status == "aborted" else np.array([])
            lo, hi = (f"{times.min():.2f}", f"{times.max():.2f}") if times.size else ("", "")
            when = "" if not lo else f" at t = {lo} s" if lo == hi else f" at t = {lo}-{hi} s"
            reason = str(group[0]["reason"]).splitlines()[0] if group[0]["reason"] else ""
            reason = reason if len(reason) <= 200 else reason[:197] + "..."
            lines.append(f"- {len(group)} {status}{when}: {reason}")
            lines.append("  at every point" if len(group) == len(rs) else f"  {_points(group, sweep)}")
        lines.append("")
    if not any_bad:
        lines += ["Every run completed.", ""]
    return "\n".join(lines).rstrip() + "\n"


# --- figures -------------------------------------------------------------------------------------------
def _key(v: Any) -> str:
    """A value as a tick label (long text, such as a path, cut to its end)."""
    text = _value(v)
    return text if len(text) <= 24 else "..." + text[-21:]


def _panels(n: int) -> tuple[int, int]:
    cols = min(n, 3)
    return math.ceil(n / cols), cols


def _save(fig: Figure, path: Path) -> Path:
    FigureCanvasAgg(fig)
    fig.savefig(path, dpi=110)
    return path


def _cells(rs: Sequence[Mapping[str, Any]], ax0: str, ax1: str, vals0, vals1, col: str | None):
    """Per cell (i over ax0, j over ax1): the median of ``col`` over completed runs (``col`` None: the fraction
    completed); NaN for a cell without runs (or without completed runs)."""
    idx0 = {canonical_json(v): i for i, v in enumerate(vals0)}
    idx1 = {canonical_json(v): j for j, v in enumerate(vals1)}
    bucket: dict[tuple[int, int], list] = {}
    for r in rs:
        i, j = idx0.get(canonical_json(r.get(ax0))), idx1.get(canonical_json(r.get(ax1)))
        if i is None or j is None:
            continue
        bucket.setdefault((i, j), []).append(r)
    z = np.full((len(vals0), len(vals1)), np.nan)
    for (i, j), cell in bucket.items():
        if col is None:
            z[i, j] = sum(r["status"] == "completed" for r in cell) / len(cell)
        else:
            a = _finite([r.get(col) for r in cell if r["status"] == "completed"])
            if a.size:
                z[i, j] = float(np.median(a))
    return z


def _grid_figure(sweep: Sweep, rows, col: str | None, title: str) -> Figure:
    ax0, ax1 = sweep.axes
    vals0, vals1 = sweep.values(ax0), sweep.values(ax1)
    by = {k: v for k, v in groups(rows, sweep).items()}
    zs = {k: _cells(rs, ax0, ax1, vals0, vals1, col) for k, rs in by.items()}
    nr, nc = _panels(len(zs))
    width = 4.2 * nc + 2.0
    fig = Figure(figsize=(width, 3.4 * nr + 0.8))
    right = 1.0 - 1.5 / width
    fig.subplots_adjust(left=0.9 / width, right=right, bottom=0.16, top=0.86, wspace=0.4, hspace=0.5)
    if col is None:
        norm, cmap = Normalize(0.0, 1.0), "RdYlGn"
    else:
        finite = np.concatenate([z[np.isfinite(z)] for z in zs.values()] or [np.array([])])
        pos = finite[finite > 0]
        norm = LogNorm(pos.min(), pos.max()) if pos.size and pos.max() > pos.min() else Normalize()
        cmap = "viridis"
    axes = fig.subplots(nr, nc, squeeze=False)
    im = None
    for ax, ((c, p), z) in zip(axes.flat, zs.items(), strict=False):
        im = ax.imshow(np.ma.masked_invalid(z.T), origin="lower", aspect="auto", norm=norm, cmap=cmap)
        ax.set_facecolor("0.85")
        gone = np.argwhere(~np.isfinite(z))
        if gone.size:
            ax.scatter(gone[:, 0], gone[:, 1], marker="x", color="0.3", s=60)
        for i in range(z.shape[0]):
            for j in range(z.shape[1]):
                if np.isfinite(z[i, j]) and len(vals0) <= 12 and len(vals1) <= 12:
                    r, g, b, _ = im.cmap(norm(z[i, j]))
                    ink = "k" if 0.299 * r + 0.587 * g + 0.114 * b > 0.5 else "w"  # readable on the cell's colour
                    text = f"{z[i, j]:.2g}" if col else f"{z[i, j]:.0%}"
                    text = text[1:] if text.startswith("0.") else text  # .0049: narrower cells
                    ax.text(i, j, text, ha="center", va="center", fontsize=6 if len(vals0) <= 8 else 5, color=ink)
        ax.set_xticks(range(len(vals0)), [_key(v) for v in vals0], rotation=45, fontsize=7)
        ax.set_yticks(range(len(vals1)), [_key(v) for v in vals1], fontsize=7)
        ax.set_xlabel(ax0)
        ax.set_ylabel(ax1)
        ax.set_title(_label(c, p, sweep), fontsize=9)
    for ax in list(axes.flat)[len(zs) :]:
        ax.set_visible(False)
    if im is not None:
        fig.colorbar(im, cax=fig.add_axes((right + 0.2 / width, 0.16, 0.15 / width, 0.7)), label=title)
    note = "median over the completed runs of each cell; x: no completed run" if col else "x: no run"
    fig.suptitle(f"sweep {sweep.name}: {title} ({note})", fontsize=10)
    return fig


def _survival(sweep: Sweep, rows) -> Figure:
    if len(sweep.axes) == 2:
        return _grid_figure(sweep, rows, None, "fraction of runs completed")
    by = groups(rows, sweep)
    fig = Figure(figsize=(7.5, 4.4), layout="tight")
    if len(sweep.axes) == 1:
        (k,) = sweep.axes
        vals = sweep.values(k)
        ax = fig.subplots()
        for (c, p), rs in by.items():
            frac = []
            for v in vals:
                cell = [r for r in rs if canonical_json(r.get(k)) == canonical_json(v)]
                frac.append(sum(r["status"] == "completed" for r in cell) / len(cell) if cell else np.nan)
            ax.plot(range(len(vals)), frac, marker="o", label=_label(c, p, sweep))
        ax.set_xticks(range(len(vals)), [_key(v) for v in vals], rotation=45)
        ax.set_xlabel(k)
        ax.set_ylabel("fraction completed")
        ax.set_ylim(-0.05, 1.05)
        ax.legend(fontsize=8)
    elif sweep.random:
        keys = list(sweep.random)[:2]
        nr, nc = _panels(len(by))
        axes = fig.subplots(nr, nc, squeeze=False)
        colours = {"completed": "tab:green", "aborted": "tab:red", "error": "tab:purple", "failed": "k"}
        for ax, ((c, p), rs) in zip(axes.flat, by.items(), strict=False):
            for s, colour in colours.items():
                pts = [r for r in rs if r["status"] == s]
                x = [r.get(keys[0]) for r in pts]
                y = [r.get(keys[1]) for r in pts] if len(keys) > 1 else [r["seed"] for r in pts]
                if pts:
                    ax.scatter(x, y, s=12, color=colour, label=s)
            ax.set_xlabel(keys[0])
            ax.set_ylabel(keys[1] if len(keys) > 1 else "seed")
            ax.set_title(_label(c, p, sweep), fontsize=9)
            ax.legend(fontsize=7)
        for ax in list(axes.flat)[len(by) :]:
            ax.set_visible(False)
    else:
        ax = fig.subplots()
        names = [_label(c, p, sweep) for c, p in by]
        frac = [sum(r["status"] == "completed" for r in rs) / len(rs) if rs else 0.0 for rs in by.values()]
        ax.bar(range(len(names)), frac, color="tab:green")
        ax.set_xticks(range(len(names)), names, rotation=20, fontsize=8)
        ax.set_ylabel("fraction completed")
        ax.set_ylim(0, 1.05)
    fig.suptitle(f"sweep {sweep.name}: survival (fraction of runs completed)", fontsize=10)
    return fig


def _box(sweep: Sweep, rows, col: str, title: str) -> Figure:
    """One panel per controller and plant, each on its own linear scale (the laws' errors differ by decades; the
    spread within one law is what the plot is for), the runs as dots over the box."""
    by = groups(rows, sweep)
    data = [_finite([r.get(col) for r in rs if r["status"] == "completed"]) for rs in by.values()]
    fig = Figure(figsize=(max(5.0, 2.4 * len(data) + 0.8), 4.0), layout="tight")
    axes = fig.subplots(1, len(data), squeeze=False)[0]
    rng = np.random.default_rng(0)  # the dots' horizontal jitter only
    for ax, ((c, p), d) in zip(axes, zip(by, data, strict=True), strict=True):
        if d.size:
            ax.boxplot([d], widths=0.5, showfliers=False)
            ax.plot(1 + rng.uniform(-0.12, 0.12, d.size), d, ".", color="tab:blue", alpha=0.6)
        ax.set_xticks([1], [f"{_label(c, p, sweep)}\n({d.size} runs)"], fontsize=8)
        ax.ticklabel_format(axis="y", style="sci", scilimits=(-3, 3), useOffset=False)
    axes[0].set_ylabel(title)
    over = " and ".join(w for w, on in (("seeds", len(sweep.seeds) > 1), ("random samples", bool(sweep.random))) if on)
    if sweep.axes:
        over += " and grid points"
    fig.suptitle(f"sweep {sweep.name}: {title} across {over} (completed runs)", fontsize=10)
    return fig


def figure_names(sweep: Sweep, *, dims: Dims) -> list[str]:
    """The figure files ``write`` produces for ``sweep`` (on a robot of ``dims``)."""
    keys = key_metrics(dims)
    names = ["survival.png"]
    if len(sweep.axes) == 2:
        names += [f"heatmap_{col}.png" for col, _ in keys]
    if len(sweep.seeds) > 1 or sweep.random:
        names += [f"box_{col}.png" for col, _ in keys]
    return names


def write(sweep: Sweep, rows: Sequence[Mapping[str, Any]], out_dir: Path, *, dims: Dims) -> dict[str, Path]:
    """Write ``summary.md`` and the figures (``figure_names``) into ``out_dir``; returns them by stem. dims: the
    robot the runs drove (its zeta coordinates' metrics)."""
    keys = key_metrics(dims)
    out_dir = Path(out_dir)
    fig_dir = out_dir / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    files = {"summary": out_dir / "summary.md"}
    files["summary"].write_text(summary(sweep, rows, dims=dims))
    files["survival"] = _save(_survival(sweep, rows), fig_dir / "survival.png")
    if len(sweep.axes) == 2:
        for col, title in keys:
            p = fig_dir / f"heatmap_{col}.png"
            files[p.stem] = _save(_grid_figure(sweep, rows, col, title), p)
    if len(sweep.seeds) > 1 or sweep.random:
        for col, title in keys:
            p = fig_dir / f"box_{col}.png"
            files[p.stem] = _save(_box(sweep, rows, col, title), p)
    return files
