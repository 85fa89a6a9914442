"""The overlay figures: files written, what they draw, validation, and the min/max-preserving decimation (whole
lines, and streamed by the figure sink)."""

from __future__ import annotations

import functools

import numpy as np
import pytest

from mobman_mj.chunks import allocate
from mobman_mj.dims import TWO_LINK, Dims
from mobman_mj.errors import InvalidParameterError
from mobman_mj.figures import (
    FIGSIZE,
    FIGURE_NAMES,
    MAX_POINTS,
    PANEL_IN,
    PNG_COMPRESS_LEVEL,
    SERIES,
    FigureSink,
    bin_width,
    build_figures,
    decimate,
    overlay_names,
    write_figures,
)
from mobman_mj.loop import Event, Trajectory

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def synthetic(
    n: int = 400, *, estimates: bool, aborted: bool = False, dt: float = 1e-3, abort_step: int | None = None
) -> Trajectory:
    """A Trajectory filled by hand (no simulation): smooth signals, NaN estimates unless ``estimates``; an aborted
    one has an abort event at ``abort_step`` (default the last row)."""
    tr = Trajectory(capacity=n, nq=9, dt=dt, dims=TWO_LINK)
    t = np.arange(n) * dt
    a = tr.arrays
    a["t"][:] = t
    a["zeta_d"][:] = np.stack([1.5 * np.sin(t), np.sin(t), np.pi / 4 * (1 - np.cos(t))], axis=1)
    a["zeta"][:] = a["zeta_d"] + 0.1 * np.exp(-t)[:, None]
    a["zeta_d1"][:] = np.stack([1.5 * np.cos(t), np.cos(t), np.pi / 4 * np.sin(t)], axis=1)
    a["zetad"][:] = a["zeta_d1"] - 0.1 * np.exp(-t)[:, None]
    a["tau"][:] = np.sin(np.outer(t, [1.0, 2.0, 3.0, 4.0]))
    a["lambda_hd"][:] = 10.0
    a["lambda_h"][:] = 10.0 + np.exp(-t)
    a["c_hat"][:] = 1.0 + np.outer(t, np.arange(1, 6)) if estimates else np.nan
    a["delta"][:] = 1.0 / (1.0 + t) ** 2 if estimates else np.nan
    tr.steps = n
    if aborted:
        k = n - 1 if abort_step is None else abort_step
        tr.status, tr.reason = "aborted", "test abort"
        tr.events.append(Event(t=float(t[k]), step=k, kind="abort", message="test abort"))
    else:
        tr.status = "completed"
    return tr


def assert_pngs(paths, names):
    assert [p.name for p in paths] == list(names)
    for p in paths:
        data = p.read_bytes()
        assert len(data) > 1000 and data[:8] == PNG_MAGIC, p


@pytest.fixture(scope="module")
def real_runs():
    from mobman_mj.paper import run_paper

    return [(name, run_paper(name, duration_s=1.0)[0]) for name in ("adaptive_robust", "model_based")]


def test_names():
    assert overlay_names() == FIGURE_NAMES
    assert set(FIGURE_NAMES) == {
        "tracking.png", "tracking_error.png", "velocities.png", "torques.png", "force.png", "estimates.png",
    }  # fmt: skip


def test_real_runs_write_all_figures(real_runs, tmp_path):
    paths = write_figures(real_runs, out_dir=tmp_path, dpi=60)
    assert_pngs(paths, FIGURE_NAMES)
    assert all(p.parent == tmp_path for p in paths)


def test_no_estimates_no_file(tmp_path):
    paths = write_figures([("pd", synthetic(estimates=False))], out_dir=tmp_path, prefix="x_", dpi=50)
    assert_pngs(paths, [f"x_{n}" for n in FIGURE_NAMES if n != "estimates.png"])
    assert not (tmp_path / "x_estimates.png").exists()


def _legend_labels(ax) -> list[str]:
    leg = ax.get_legend()
    return [] if leg is None else [t.get_text() for t in leg.get_texts()]


def _vlines_at(ax, x: float) -> list:
    """The vertical lines of ``ax`` at ``x`` (data coordinates)."""
    return [ln for ln in ax.get_lines() if len(ln.get_xdata()) == 2 and np.all(np.asarray(ln.get_xdata()) == x)]


def test_estimates_only_for_runs_that_have_them_and_abort_marker():
    a = synthetic(estimates=True, aborted=True, abort_step=250)
    b = synthetic(600, estimates=False)
    ta = float(a.t[250])
    figs = build_figures([("a", a), ("b", b)])
    assert list(figs) == list(FIGURE_NAMES)
    # the estimates figure: run a only (b has NaN estimates), its five components, its boundary layer
    ax_c, ax_d = figs["estimates.png"].axes
    assert figs["estimates.png"]._suptitle.get_text().endswith(": a")
    assert _legend_labels(ax_c) == [rf"$\hat c_{k}$" for k in range(1, 6)]
    assert ax_c.get_legend().get_title().get_text() == "a"
    marks = _vlines_at(ax_c, ta)
    drawn = [ln for ln in ax_c.get_lines() if ln not in marks]
    sink = FigureSink.from_trajectory(a)
    assert len(drawn) == 5
    for k, ln in enumerate(drawn):
        np.testing.assert_array_equal(ln.get_ydata(), sink.line("c_hat", k)[1])
    assert _legend_labels(ax_d) == ["a aborted", "a"]
    assert ax_d.get_yscale() == "log"  # every finite delta > 0
    # the abort marker: a dotted line in a's colour at its abort time on every panel of every figure, labelled
    # once per figure, with the time annotated; nothing for b, which completed
    for name, fig in figs.items():
        legend_ax = ax_d if name == "estimates.png" else fig.axes[0]
        for ax in fig.axes:
            marks = _vlines_at(ax, ta)
            assert len(marks) == 1, (name, ax.get_ylabel())
            assert marks[0].get_linestyle() == ":" and marks[0].get_color() == "C0"
        labels = [lb for ax in fig.axes for lb in _legend_labels(ax)]
        assert labels.count("a aborted") == 1 and "a aborted" in _legend_labels(legend_ax), name
        assert not any("b aborted" in lb for lb in labels), name
        notes = [t.get_text() for t in legend_ax.texts]
        assert f"a aborted\nt = {ta:.3g} s" in notes, name
        assert not any(t.startswith("b aborted") for ax in fig.axes for t in (x.get_text() for x in ax.texts)), name
    # and b is drawn where it belongs: in the tracking figure, as a second run
    assert _legend_labels(figs["tracking.png"].axes[0])[:2] == ["a", "b"]


def test_estimates_legend_marks_exact_duplicates_only():
    """c_hat_5 equal to c_hat_4 at every step is marked; equal except at one step that no bin keeps is not."""
    tr = synthetic(20_000, estimates=True)
    tr.arrays["c_hat"][:, 4] = tr.arrays["c_hat"][:, 3]
    assert _legend_labels(build_figures([("x", tr)])["estimates.png"].axes[0])[4] == r"$\hat c_5$ (= $\hat c_4$)"
    k = 10_001  # inside a bin, neither its min nor its max (the estimates grow linearly)
    tr.arrays["c_hat"][k, 4] = 0.5 * (tr.arrays["c_hat"][k - 1, 3] + tr.arrays["c_hat"][k, 3])
    sink = FigureSink.from_trajectory(tr)
    np.testing.assert_array_equal(sink.line("c_hat", 3)[1], sink.line("c_hat", 4)[1])  # decimated: alike
    assert not sink.same("c_hat", 3, 4)
    assert _legend_labels(build_figures([("x", tr)])["estimates.png"].axes[0])[4] == r"$\hat c_5$"


def assert_as_fresh(runs, paths, tmp_path, dpi):
    """Each PNG that write_figures wrote (reusing one figure per size and its axes, and writing RGB) has pixel for
    pixel the colours, the size and the dpi of the fresh figure that build_figures makes, saved plainly by
    savefig, whose alpha channel is 255 everywhere."""
    from PIL import Image

    fresh = build_figures(runs)
    assert [p.name for p in paths] == list(fresh)
    for p in paths:
        plain = tmp_path / "fresh" / p.name
        plain.parent.mkdir(exist_ok=True)
        fresh[p.name].savefig(plain, dpi=dpi, format="png", pil_kwargs={"compress_level": PNG_COMPRESS_LEVEL})
        with Image.open(p) as got, Image.open(plain) as want:
            assert (got.mode, want.mode) == ("RGB", "RGBA"), p.name
            assert got.info["dpi"] == pytest.approx(want.info["dpi"]) and got.text == want.text, p.name
            want_px = np.asarray(want)
            assert (want_px[..., 3] == 255).all(), p.name
            np.testing.assert_array_equal(np.asarray(got), want_px[..., :3], err_msg=p.name)


def test_written_figures_are_the_built_ones(tmp_path):
    runs = [("a", synthetic(3000, estimates=True, aborted=True, abort_step=2000)), ("b", synthetic(estimates=False))]
    assert_as_fresh(runs, write_figures(runs, out_dir=tmp_path / "reused", dpi=50), tmp_path, 50)


def test_a_transparent_figure_face_keeps_its_alpha_channel(tmp_path):
    import matplotlib
    from PIL import Image

    runs = [("a", synthetic(estimates=False))]
    with matplotlib.rc_context({"figure.facecolor": (1.0, 1.0, 1.0, 0.0)}):
        paths = write_figures(runs, out_dir=tmp_path, dpi=30)
        plain = tmp_path / "plain.png"
        build_figures(runs)["force.png"].savefig(plain, dpi=30, format="png")
    with Image.open(tmp_path / "force.png") as got, Image.open(plain) as want:
        assert got.mode == want.mode == "RGBA"
        np.testing.assert_array_equal(np.asarray(got), np.asarray(want))
    assert len(paths) == len(FIGURE_NAMES) - 1


def test_missing_parent_dirs_are_created(tmp_path):
    out = tmp_path / "a" / "b"
    paths = write_figures([("pd", synthetic(estimates=False))], out_dir=str(out), dpi=50)
    assert out.is_dir() and len(paths) == len(FIGURE_NAMES) - 1


@pytest.mark.parametrize(
    ("runs", "name"),
    [
        ([], "runs"),
        ("abc", "runs"),
        (None, "runs"),
        ([("x", object())], "runs[0] trajectory"),
        ([synthetic(estimates=False)], "runs[0]"),
        ([("", synthetic(estimates=False))], "runs[0] label"),
        ([("ok", synthetic(estimates=False)), ("bad", np.zeros(3))], "runs[1] trajectory"),
        ([("empty", Trajectory(capacity=5, nq=9, dt=1e-3, dims=TWO_LINK))], "runs[0] trajectory"),
    ],
)
def test_bad_runs(runs, name, tmp_path):
    with pytest.raises(InvalidParameterError) as exc:
        write_figures(runs, out_dir=tmp_path)
    assert exc.value.name == name
    assert list(tmp_path.iterdir()) == []


def test_bad_other_arguments(tmp_path):
    runs = [("pd", synthetic(estimates=False))]
    afile = tmp_path / "file"
    afile.write_text("x")
    cases = [
        ({"out_dir": afile}, "out_dir"),
        ({"out_dir": afile / "sub"}, "out_dir"),
        ({"out_dir": 3}, "out_dir"),
        ({"out_dir": tmp_path, "prefix": "a/b"}, "prefix"),
        ({"out_dir": tmp_path, "prefix": 1}, "prefix"),
        ({"out_dir": tmp_path, "dpi": 0}, "dpi"),
        ({"out_dir": tmp_path, "dpi": 100.0}, "dpi"),
    ]
    for kwargs, name in cases:
        with pytest.raises(InvalidParameterError) as exc:
            write_figures(runs, **kwargs)
        assert exc.value.name == name, kwargs
    with pytest.raises(TypeError):
        write_figures(runs, tmp_path)  # keyword-only


def test_decimate_keeps_extrema_exactly_and_bounds_points():
    rng = np.random.default_rng(0)
    n = 600_001
    t = np.arange(n) * 1e-3
    y = np.cumsum(rng.normal(size=n)) + 50 * np.sin(t)
    y[123_457] = 1e6  # a lone spike
    y[400_001] = -1e6
    for m in (2, 3, 100, MAX_POINTS, 7777):
        ts, ys = decimate(t, y, max_points=m)
        assert len(ys) <= m and len(ts) == len(ys)
        assert ys.max() == y.max() and ys.min() == y.min()
        assert np.all(np.diff(ts) > 0)  # original samples, in time order
        idx = np.searchsorted(t, ts)
        np.testing.assert_array_equal(y[idx], ys)
    ts, ys = decimate(t[:100], y[:100])
    np.testing.assert_array_equal(ys, y[:100])


def test_decimate_nan_and_validation():
    y = np.arange(20_000, dtype=float)
    y[:5000] = np.nan
    _, ys = decimate(np.arange(y.size, dtype=float), y, max_points=100)
    assert len(ys) <= 100 and np.isnan(ys).any() and np.nanmax(ys) == 19_999 and np.nanmin(ys) == 5000
    with pytest.raises(InvalidParameterError):
        decimate(np.arange(3.0), np.arange(4.0))
    with pytest.raises(InvalidParameterError):
        decimate(np.arange(3.0), np.arange(3.0), max_points=1)


def test_a_long_runs_lines_are_drawn_decimated(tmp_path):
    """600,000 rows (10 min at 1 kHz): every line of every figure has at most MAX_POINTS samples, and the six PNGs
    are written. (Drawing time follows the points drawn; it is measured by `mobman bench`, not here.)"""
    tr = synthetic(600_000, estimates=True)
    figures = build_figures([("long", tr)])
    sizes = [len(line.get_xdata()) for fig in figures.values() for ax in fig.axes for line in ax.get_lines()]
    assert sizes and max(sizes) <= MAX_POINTS, max(sizes)
    assert max(sizes) > MAX_POINTS // 2  # decimated to the limit, not to nothing
    paths = write_figures([("long", tr)], out_dir=tmp_path, dpi=50)
    assert len(paths) == len(FIGURE_NAMES)


# -- the streaming decimation (FigureSink) against the full rows -----------------------------------


@functools.lru_cache(maxsize=8)
def rough_cached(n: int) -> Trajectory:
    """rough(n), built once per size (the tests only read it)."""
    return rough(n)


def rough(n: int, seed: int = 0) -> Trajectory:
    """A Trajectory with every column random-walk noise, spikes, repeated values and NaN gaps: the hard cases."""
    rng = np.random.default_rng(seed)
    tr = Trajectory(capacity=n, nq=9, dt=1e-3, dims=TWO_LINK)
    tr.arrays["t"][:] = np.cumsum(np.full(n, 1e-3)) - 1e-3  # MuJoCo's accumulated time, not k dt
    for name, a in tr.arrays.items():
        if name == "t":
            continue
        a[:] = np.cumsum(rng.normal(size=a.shape), axis=0) if a.dtype == float else rng.random(a.shape) < 0.5
    for name in ("tau", "c_hat", "lambda_h"):
        a = tr.arrays[name].reshape(n, -1)
        a[rng.integers(0, n, 5)] = 1e6  # lone spikes
        a[rng.integers(0, n, 5)] = -1e6
        a[n // 3 : n // 3 + 50] = 7.0  # a plateau: equal values, the first one kept
    tr.arrays["delta"][n // 2 : n // 2 + 3 * bin_width(n)] = np.nan  # whole bins of NaN
    tr.arrays["delta"][: n // 4 : 3] = np.nan  # NaN inside bins
    tr.steps = n
    tr.status = "completed"
    return tr


def _full(tr: Trajectory, name: str) -> np.ndarray:
    """Series ``name`` (figures.SERIES) from the full rows, (n, width)."""
    cols = SERIES[name]
    x = getattr(tr, cols[0]) if len(cols) == 1 else getattr(tr, cols[0]) - getattr(tr, cols[1])
    return x.reshape(tr.steps, -1)


def _streamed(tr: Trajectory, chunks: list[int], total_steps: int | None = None) -> FigureSink:
    sink = FigureSink(dims=TWO_LINK)
    sink.begin(dt=tr.dt, total_steps=tr.steps if total_steps is None else total_steps)
    start = 0
    for m in chunks:
        sink.write({c: tr.arrays[c][start : start + m] for c in tr.arrays}, start)
        start += m
    assert start == tr.steps
    sink.end(status=tr.status, reason="")
    return sink


def _chunking(n: int, kind: str) -> list[int]:
    if kind == "loop":  # what the loop sends: chunk_rows = 1000, the last one partial
        return [1000] * (n // 1000) + ([n % 1000] if n % 1000 else [])
    if kind == "random":
        rng = np.random.default_rng(n)
        sizes = []
        while sum(sizes) < n:
            sizes.append(int(min(rng.integers(1, 3 * bin_width(n) + 2), n - sum(sizes))))
        return sizes
    return [n]  # one chunk


@functools.lru_cache(maxsize=4)
def _streamed_cached(n: int, chunks: str) -> FigureSink:
    """``_streamed`` of ``rough_cached(n)`` in ``chunks``, once for every series checked on it (only read after)."""
    return _streamed(rough_cached(n), _chunking(n, chunks))


@pytest.mark.xdist_group("figures-envelope")  # (one process: its streamed sinks are computed once)
@pytest.mark.parametrize("series", list(SERIES))  # (varying fastest: one streamed sink serves each series in turn)
@pytest.mark.parametrize("n", [1, 1999, 2000, 2001, 20_000, 300_007])
@pytest.mark.parametrize("chunks", ["loop", "random", "one"])
def test_streamed_envelope_is_the_full_rows_min_max_per_bin(n, chunks, series):
    """Per bin of ``width`` steps: the sink's min and max equal the plain min/max of the full rows (NaN ignored,
    NaN for a whole-NaN bin); its line equals decimate() of the full rows, bit for bit."""
    tr = rough_cached(n)
    sink = _streamed_cached(n, chunks)
    full = _full(tr, series)
    w = sink.width
    assert w == bin_width(n) and sink.nbins == -(-n // w) <= max(n, MAX_POINTS // 2)
    for k in range(full.shape[1]):
        lo, hi = sink.envelope(series, k)
        ref_lo, ref_hi = [], []
        for b in range(0, n, w):  # the plain reference
            seg = full[b : b + w, k]
            seg = seg[~np.isnan(seg)]
            ref_lo.append(seg.min() if seg.size else np.nan)
            ref_hi.append(seg.max() if seg.size else np.nan)
        np.testing.assert_array_equal(lo, ref_lo)
        np.testing.assert_array_equal(hi, ref_hi)
        ts, ys = sink.line(series, k)
        t_ref, y_ref = decimate(tr.t, full[:, k])
        np.testing.assert_array_equal(ts, t_ref)
        np.testing.assert_array_equal(ys, y_ref)
        assert len(ys) <= max(MAX_POINTS, 1)
    assert sink.has(series) == bool(np.isfinite(full).any())


def test_sink_state_does_not_grow_with_the_run():
    sizes = {}
    for n in (20_000, 600_000):
        sink = FigureSink(dims=TWO_LINK)
        sink.begin(dt=1e-3, total_steps=n)
        sizes[n] = sum(v.nbytes for v in vars(sink).values() if isinstance(v, np.ndarray))
    assert sizes[600_000] == sizes[20_000] < 4e6


def test_aborted_run_keeps_the_bins_of_its_plan():
    """A run that stops early fills only the first bins of the width planned from total_steps; the envelope is
    still each bin's min and max, and the abort time is the abort event's."""
    tr = rough(20_000)
    tr.status = "aborted"
    tr.events.append(Event(t=float(tr.t[-1]), step=19_999, kind="abort", message="x"))
    sink = _streamed(tr, _chunking(20_000, "loop"), total_steps=600_000)
    sink.event(tr.events[0])
    w = bin_width(600_000)
    assert sink.width == w
    lo, hi = sink.envelope("tau", 2)
    full = tr.tau[:, 2]
    assert len(lo) == -(-20_000 // w)
    np.testing.assert_array_equal(lo, [full[b : b + w].min() for b in range(0, 20_000, w)])
    np.testing.assert_array_equal(hi, [full[b : b + w].max() for b in range(0, 20_000, w)])
    assert sink.abort_time == float(tr.t[-1])


def test_sink_rejects_rows_beyond_its_plan_and_unknown_series():
    sink = FigureSink(dims=TWO_LINK)
    sink.begin(dt=1e-3, total_steps=10)
    tr = rough(20)
    with pytest.raises(InvalidParameterError):
        sink.write({c: tr.arrays[c] for c in tr.arrays}, 0)
    with pytest.raises(InvalidParameterError):
        sink.line("q")
    with pytest.raises(InvalidParameterError):
        sink.line("zeta", 3)
    with pytest.raises(InvalidParameterError):
        FigureSink(max_points=1, dims=TWO_LINK)


# -- the user's path: figures from the loop's sink, no rows kept ---------------------------------------------------


def test_loop_sink_equals_the_kept_rows_and_writes_their_figures(tmp_path):
    """The sink the loop fed (run_scenario, figures on) holds what the same run's kept rows give, and the PNGs it
    wrote are byte for byte those of the rows."""
    from mobman_mj import scenario as scn
    from mobman_mj.runner import run_scenario

    res = run_scenario(scn.resolve("paper"), "adaptive_robust", duration_s=0.5, out_dir=tmp_path / "run",
                       record=False, keep_rows=True)  # fmt: skip
    sink, ref = res.figure_data, FigureSink.from_trajectory(res.traj)
    assert sink is not None and sink.steps == ref.steps == res.traj.steps
    for name in SERIES:
        for k in range(sink.ncomp(name)):
            for a, b in zip(sink.line(name, k), ref.line(name, k), strict=True):
                np.testing.assert_array_equal(a, b)
    rows = write_figures([("adaptive_robust", res.traj)], out_dir=tmp_path / "rows")
    assert [p.name for p in rows] == list(FIGURE_NAMES)
    for p in rows:
        assert (tmp_path / "run" / "figures" / p.name).read_bytes() == p.read_bytes(), p.name


def test_mobman_run_keeps_no_rows_and_no_figures_flag(tmp_path, monkeypatch):
    from mobman_mj import runner
    from mobman_mj.cli import main

    seen = []
    real = runner.run_scenario

    def spy(*a, **kw):
        res = real(*a, **kw)
        seen.append(res)
        return res

    monkeypatch.setattr(runner, "run_scenario", spy)
    base = ["run", "paper", "--duration", "0.2", "--no-record", "--quiet"]
    assert main([*base, "--out", str(tmp_path / "a")]) == 0
    assert not seen[-1].traj.keep_rows and seen[-1].figure_data.steps == 200
    assert sorted(p.name for p in (tmp_path / "a" / "figures").iterdir()) == sorted(FIGURE_NAMES)
    assert main([*base, "--out", str(tmp_path / "b"), "--no-figures"]) == 0
    assert seen[-1].figure_data is None and not (tmp_path / "b" / "figures").exists()
    assert (tmp_path / "b" / "metrics.json").is_file()


def test_compare_overlays_come_from_the_runs_sinks(tmp_path, monkeypatch):
    from mobman_mj import figures
    from mobman_mj import scenario as scn
    from mobman_mj.runner import compare

    got = []
    real = figures.write_figures
    monkeypatch.setattr(figures, "write_figures", lambda runs, **kw: got.append(runs) or real(runs, **kw))
    results = compare(scn.resolve("paper"), ["adaptive_robust", "model_based"], out_dir=tmp_path, record=False,
                      duration_s=0.2)  # fmt: skip
    overlay = got[-1]
    assert [lb for lb, _ in overlay] == ["adaptive_robust", "model_based"]
    assert [r for _, r in overlay] == [res.figure_data for res in results]
    assert all(not res.traj.keep_rows for res in results)
    assert sorted(p.name for p in (tmp_path / "figures").iterdir()) == sorted(FIGURE_NAMES)
    compare(scn.resolve("paper"), ["pd"], out_dir=tmp_path / "nofig", record=False, duration_s=0.1, figures=False)
    assert not (tmp_path / "nofig" / "figures").exists() and not (tmp_path / "nofig" / "pd" / "figures").exists()


@pytest.mark.parametrize("enabled", [True, False])
def test_write_figures_leaves_the_garbage_collector_as_it_was(tmp_path, enabled):
    import gc

    was = gc.isenabled()
    try:
        gc.enable() if enabled else gc.disable()
        write_figures([("pd", synthetic(estimates=False))], out_dir=tmp_path, dpi=50)
        assert gc.isenabled() is enabled
    finally:
        gc.enable() if was else gc.disable()


# -- any robot: one panel per zeta coordinate and per actuator, named from dims ---------------------------------

SEVEN = Dims(arm=tuple(f"arm_{i}" for i in range(1, 8)), dependent=3, along="x")
ROBOTS = pytest.mark.parametrize("dims", [TWO_LINK, SEVEN], ids=["two_link", "seven"])


def robot_sink(dims: Dims, n: int = 3000, *, estimates: bool = False, chunk: int = 700) -> tuple[FigureSink, dict]:
    """A FigureSink of ``dims`` fed synthetic rows (``chunks.allocate``, filled by hand) in chunks; and the rows."""
    rows = allocate(n, dims.nq, 0, dims)
    t = np.arange(n) * 1e-3
    rows["t"][:] = t
    k = np.arange(1, dims.nz + 1)
    rows["zeta_d"][:] = np.sin(np.outer(t, k))
    rows["zeta"][:] = rows["zeta_d"] + 0.1 * np.exp(-np.outer(t, k))
    rows["zeta_d1"][:] = np.cos(np.outer(t, k)) * k
    rows["zetad"][:] = rows["zeta_d1"] - 0.1 * np.exp(-t)[:, None]
    rows["tau"][:] = np.sin(np.outer(t, np.arange(1, dims.ntau + 1))) * np.arange(1, dims.ntau + 1)
    rows["lambda_hd"][:] = 10.0
    rows["lambda_h"][:] = 10.0 + np.exp(-t)
    rows["c_hat"][:] = 1.0 + np.outer(t, np.arange(1, 6)) if estimates else np.nan
    rows["delta"][:] = 1.0 / (1.0 + t) if estimates else np.nan
    sink = FigureSink(dims=dims, max_points=500)
    sink.begin(dt=1e-3, total_steps=n)
    for s in range(0, n, chunk):
        sink.write({c: v[s : s + chunk] for c, v in rows.items()}, s)
    sink.end(status="completed", reason="")
    return sink, rows


#: the seed's robot's axis labels, as they were before the figures were sized by the robot
TWO_LINK_LABELS = {
    "tracking.png": ["$y$ [m]", r"$\theta$ [rad]", r"$\theta_1$ [rad]"],
    "tracking_error.png": ["$y - y_d$ [m]", r"$\theta - \theta_d$ [rad]", r"$\theta_1 - \theta_{1d}$ [rad]"],
    "velocities.png": [r"$\dot y$ [m/s]", r"$\dot\theta$ [rad/s]", r"$\dot\theta_1$ [rad/s]"],
    "torques.png": [
        "$\\tau_R$ [N m]\n(wheel_R)", "$\\tau_L$ [N m]\n(wheel_L)", "$\\tau_1$ [N m]\n(theta1)",
        "$\\tau_2$ [N m]\n(theta2)",
    ],
}  # fmt: skip


@ROBOTS
def test_one_panel_per_coordinate_and_actuator_named_from_dims(dims):
    sink, rows = robot_sink(dims)
    figs = build_figures([("pd", sink)])
    assert list(figs) == [n for n in FIGURE_NAMES if n != "estimates.png"]
    for name in ("tracking.png", "tracking_error.png", "velocities.png"):
        assert len(figs[name].axes) == dims.nz, name
    assert len(figs["torques.png"].axes) == dims.ntau
    labels = {n: [ax.get_ylabel() for ax in figs[n].axes] for n in TWO_LINK_LABELS}
    if dims == TWO_LINK:
        assert labels == TWO_LINK_LABELS
        assert tuple(figs["tracking.png"].get_size_inches()) == FIGSIZE
    else:
        assert labels["tracking.png"][0] == "$x$ [m]"
        for j, name in enumerate(dims.zeta_names[2:], start=2):  # the arm's joints, named under their symbol
            for fig in ("tracking.png", "tracking_error.png", "velocities.png"):
                assert labels[fig][j].endswith(f"\n({name})"), (fig, labels[fig][j])
        assert labels["tracking.png"][5] == "$\\theta_5$ [rad]\n(arm_5)"  # arm_4 is the dependent one
        assert [lb.split("\n(")[1][:-1] for lb in labels["torques.png"]] == list(dims.tau_names)
        assert figs["torques.png"].get_size_inches()[1] == FIGSIZE[1] + PANEL_IN * (dims.ntau - 4)
    # each panel draws its own component: the last coordinate's and the last actuator's lines are the rows'
    ax = figs["tracking.png"].axes[-1]
    np.testing.assert_array_equal(
        ax.get_lines()[0].get_ydata(), decimate(rows["t"], rows["zeta"][:, -1], max_points=500)[1]
    )
    ax = figs["torques.png"].axes[-1]
    np.testing.assert_array_equal(
        ax.get_lines()[0].get_ydata(), decimate(rows["t"], rows["tau"][:, -1], max_points=500)[1]
    )


@ROBOTS
def test_write_figures_of_any_robot(dims, tmp_path):
    a, _ = robot_sink(dims, estimates=True)
    b, _ = robot_sink(dims, 2000)
    paths = write_figures([("a", a), ("b", b)], out_dir=tmp_path, dpi=40)
    assert_pngs(paths, FIGURE_NAMES)
    assert_as_fresh([("a", a), ("b", b)], paths, tmp_path, 40)  # the larger figures of a robot of > 4 panels too


def test_runs_of_different_robots_do_not_mix_and_rows_must_fit_the_sink(tmp_path):
    two, _ = robot_sink(TWO_LINK, 500)
    seven, rows7 = robot_sink(SEVEN, 500)
    with pytest.raises(InvalidParameterError, match="same robot"):
        build_figures([("a", two), ("b", seven)])
    with pytest.raises(InvalidParameterError, match="robot asked for"):
        write_figures([("a", two)], out_dir=tmp_path, dims=SEVEN)
    sink = FigureSink(dims=TWO_LINK)  # the seed's robot
    sink.begin(dt=1e-3, total_steps=500)
    with pytest.raises(InvalidParameterError, match="zeta"):
        sink.write(rows7, 0)
    tr = synthetic(estimates=False)  # a 2-link trajectory
    with pytest.raises(InvalidParameterError, match="zeta"):
        FigureSink.from_trajectory(tr, dims=SEVEN)
    assert FigureSink.from_trajectory(tr).dims == TWO_LINK
