"""``mobman diff`` and ``rundiff.compare_runs``: identical runs are equal bit for bit, another seed or gain differs
at the first metric and the first row, --rtol accepts a small difference, NaN equals NaN, bad input is exit 2."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from mobman_mj.cli import main
from mobman_mj.rows import read_rows
from mobman_mj.rundiff import (
    IGNORED_METRICS,
    MISSING,
    RunDiffError,
    compare_runs,
    first_metric_difference,
    first_row_difference,
)

SHORT = ["--duration", "0.2", "--no-record", "--no-figures", "--quiet", "--rows"]


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Path]:
    """Runs of noisy (force noise: the seed matters): twice the same, another seed, another gain, TIAGo."""
    root = tmp_path_factory.mktemp("runs")
    argv = {
        "a": ["noisy"], "same": ["noisy"], "seed": ["noisy", "--seed", "7"],
        "gain": ["noisy", "--set", "gains.adaptive_robust.gamma=10"],
    }  # fmt: skip
    for name, args in argv.items():
        assert main(["run", *args, *SHORT, "--controller", "adaptive_robust", "--out", str(root / name)]) == 0
    return {name: root / name for name in argv}


def test_two_identical_runs_are_equal_and_exit_0(runs, capsys):
    assert compare_runs(runs["a"], runs["same"]) is None
    assert main(["diff", str(runs["a"]), str(runs["same"])]) == 0
    assert "equal bit for bit" in capsys.readouterr().out
    # (their timing differs: the ignored keys are the machine's and the clock's)
    a, b = (json.loads((runs[k] / "metrics.json").read_text()) for k in ("a", "same"))
    assert a["timing"] != b["timing"] and "timing" in IGNORED_METRICS


def test_another_seed_differs_at_the_first_noisy_row(runs, capsys):
    d = compare_runs(runs["a"], runs["seed"])
    assert d is not None and d.metric.key == "seed" and (d.metric.a, d.metric.b) == (1, 7)
    # the noise differs at the first step: the torque (the first column, in file order, that it reaches), not the
    # true state the torque has not acted on yet
    assert (d.row.step, d.row.t, d.row.column) == (0, 0.0, "tau/wheel_R")
    a, b = (read_rows(runs[k]).slice(0, 1) for k in ("a", "seed"))
    truth = [c for c in a.column_names if c.startswith(("q/", "qd/", "zeta/", "zetad/")) or c == "lambda_h"]
    assert all(a.column(c).equals(b.column(c)) for c in truth)
    assert not a.column("lambda_h_measured").equals(b.column("lambda_h_measured"))
    assert main(["diff", str(runs["a"]), str(runs["seed"])]) == 1
    out = capsys.readouterr().out
    assert "first metric difference: seed: 1 (A) != 7 (B)" in out and "first row difference: step 0" in out


def test_another_gain_differs_and_names_the_first_metric_and_row(runs, capsys):
    d = compare_runs(runs["a"], runs["gain"])
    assert d is not None and d.metric.key.startswith("tracking.") and d.metric.a != d.metric.b
    assert d.row.step > 0 and d.row.column != "t"
    assert main(["diff", str(runs["a"]), str(runs["gain"])]) == 1
    out = capsys.readouterr().out
    assert f"first metric difference: {d.metric.key}:" in out and f"{d.row.column}:" in out


def _nudged(src: Path, dst: Path, column: str, row: int, factor: float) -> Path:
    """A copy of run ``src`` with one entry of the rows scaled by ``factor``."""
    shutil.copytree(src, dst)
    path = dst / "rows.parquet"
    f = pq.ParquetFile(path)
    table, meta = f.read(), f.metadata.metadata
    v = table.column(column).to_numpy().copy()
    v[row] *= factor
    table = table.set_column(table.column_names.index(column), table.schema.field(column), pa.array(v))
    pq.write_table(table.replace_schema_metadata(meta), path)
    return dst


def test_rtol_accepts_a_small_difference_and_not_a_larger_one(runs, tmp_path, capsys):
    nudged = _nudged(runs["a"], tmp_path / "n", "tau/wheel_L", 17, 1 + 1e-9)
    d = compare_runs(runs["a"], nudged)
    assert d.metric is None and (d.row.step, d.row.column) == (17, "tau/wheel_L")
    assert compare_runs(runs["a"], nudged, rtol=1e-8) is None
    assert main(["diff", str(runs["a"]), str(nudged), "--rtol", "1e-8"]) == 0
    assert main(["diff", str(runs["a"]), str(nudged), "--rtol", "1e-10"]) == 1
    assert "step 17" in capsys.readouterr().out


def test_nan_equals_nan_and_other_values_do_not():
    a = pa.table({"t": [0.0, 0.001], "c_hat/c1": [np.nan, np.nan], "in_contact": [True, True]})
    assert first_row_difference(a, a) is None
    b = pa.table({"t": [0.0, 0.001], "c_hat/c1": [np.nan, 1.0], "in_contact": [True, True]})
    d = first_row_difference(a, b)
    assert (d.step, d.t, d.column, d.b) == (1, 0.001, "c_hat/c1", 1.0) and np.isnan(d.a)
    c = pa.table({"t": [0.0, 0.001], "c_hat/c1": [np.nan, np.nan], "in_contact": [True, False]})
    assert first_row_difference(a, c, rtol=0.5).column == "in_contact"
    short = a.slice(0, 1)
    d = first_row_difference(a, short)
    assert (d.step, d.column, d.b) == (1, "t", None)


def test_metric_differences_in_document_order_with_paths():
    a = {"status": "completed", "timing": {"wall_s": 1.0}, "tracking": {"rms": {"y": 0.1, "theta": 0.2}},
         "faults": [{"peak": 1.0}], "adaptation": {"c_hat": None}}  # fmt: skip
    b = json.loads(json.dumps(a))
    b["timing"]["wall_s"] = 2.0
    assert first_metric_difference(a, b) is None
    b["faults"][0]["peak"] = 2.0
    b["tracking"]["rms"]["theta"] = 0.3
    assert first_metric_difference(a, b).key == "tracking.rms.theta"
    assert first_metric_difference(a, b, rtol=0.4).key == "faults[0].peak"
    b = json.loads(json.dumps(a))
    b["adaptation"]["c_hat"] = [1.0]
    assert first_metric_difference(a, b).key == "adaptation.c_hat"
    del b["adaptation"]
    d = first_metric_difference(a, b)
    assert (d.key, d.b) == ("adaptation", MISSING)
    assert first_metric_difference({"x": True}, {"x": 1}).key == "x"  # a boolean is not a number


def test_runs_of_different_robots_are_exit_2(runs, tmp_path, capsys):
    tiago = tmp_path / "tiago"
    assert main(["run", "tiago_table", *SHORT, "--duration", "0.05", "--out", str(tiago)]) == 0
    with pytest.raises(RunDiffError, match="different columns"):
        compare_runs(runs["a"], tiago)
    assert main(["diff", str(runs["a"]), str(tiago)]) == 2
    err = capsys.readouterr().err
    assert "different columns" in err and "only in A: q/theta1, q/theta2" in err and "only in B: q/arm_" in err


def test_columns_of_another_robot_are_refused():
    a = pa.table({"t": [0.0], "zeta/y": [0.0]})
    b = pa.table({"t": [0.0], "zeta/x": [0.0]})
    with pytest.raises(RunDiffError, match="only in A: zeta/y; only in B: zeta/x"):
        first_row_difference(a, b)


@pytest.mark.parametrize(
    ("case", "words"),
    [
        ("missing_folder", "no such folder"),
        ("no_rows", "rerun with --rows"),
        ("no_metrics", "metrics.json: no such file"),
        ("bad_rtol", "--rtol: must be a finite number >= 0"),
    ],
)
def test_bad_diff_input_is_exit_2_naming_it(runs, tmp_path, capsys, case, words):
    b = tmp_path / "b"
    shutil.copytree(runs["a"], b)
    argv = ["diff", str(runs["a"]), str(b)]
    if case == "missing_folder":
        argv[2] = str(tmp_path / "nowhere")
    elif case == "no_rows":
        (b / "rows.parquet").unlink()
    elif case == "no_metrics":
        (b / "metrics.json").unlink()
    elif case == "bad_rtol":
        argv += ["--rtol", "-1"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert words in err and "Traceback" not in err
