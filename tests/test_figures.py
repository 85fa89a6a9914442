"""The overlay figures: files written, validation, and the min/max-preserving decimation."""

from __future__ import annotations

import time

import numpy as np
import pytest

from mobman_mj.errors import InvalidParameterError
from mobman_mj.figures import FIGURE_NAMES, MAX_POINTS, decimate, overlay_names, write_figures
from mobman_mj.loop import Event, Trajectory

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def synthetic(n: int = 400, *, estimates: bool, aborted: bool = False, dt: float = 1e-3) -> Trajectory:
    """A Trajectory filled by hand (no simulation): smooth signals, NaN estimates unless ``estimates``."""
    tr = Trajectory(capacity=n, nq=9, dt=dt)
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
        tr.status, tr.reason = "aborted", "test abort"
        tr.events.append(Event(t=float(t[-1]), step=n - 1, kind="abort", message="test abort"))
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


def test_estimates_only_for_runs_that_have_them_and_abort_marker(tmp_path):
    runs = [("a", synthetic(estimates=True, aborted=True)), ("b", synthetic(600, estimates=False))]
    paths = write_figures(runs, out_dir=tmp_path, dpi=50)
    assert_pngs(paths, FIGURE_NAMES)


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
        ([("empty", Trajectory(capacity=5, nq=9, dt=1e-3))], "runs[0] trajectory"),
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


def test_long_run_is_fast(tmp_path):
    tr = synthetic(600_000, estimates=True)
    t0 = time.perf_counter()
    paths = write_figures([("long", tr)], out_dir=tmp_path, dpi=50)
    assert len(paths) == len(FIGURE_NAMES)
    assert time.perf_counter() - t0 < 20.0
