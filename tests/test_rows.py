"""rows.parquet (``mobman_mj.rows``): the rows as the in-memory Trajectory holds them, bit for bit; columns named
from the robot's dims with units; the measured columns; flat memory; an aborted or interrupted run's file;
``mobman export``."""

from __future__ import annotations

import json
import tracemalloc
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv
import pyarrow.parquet as pq
import pytest

from mobman_mj import scenario as scn
from mobman_mj.chunks import BOOL_COLUMNS, allocate, columns
from mobman_mj.cli import main
from mobman_mj.dims import TWO_LINK, Dims
from mobman_mj.recording import series
from mobman_mj.rows import FILE_NAME, TMP_NAME, RowsSink, metadata_of, read_rows, row_columns, units
from mobman_mj.runner import run_scenario
from mobman_mj.stop import StopRequest


def _traj_column(traj, c) -> np.ndarray:
    v = getattr(traj, c.field)
    return v if c.index is None else v[:, c.index]


def _assert_rows_equal_trajectory(table: pa.Table, res) -> None:
    cols = row_columns(res.traj.dims, qpos=[f.name.removeprefix("qpos/") for f in table.schema
                                            if f.name.startswith("qpos/")], reports=res.traj_reports)  # fmt: skip
    assert table.column_names == [c.name for c in cols]
    assert table.num_rows == res.traj.steps > 0
    for c in cols:
        got = table.column(c.name).to_numpy(zero_copy_only=False)
        want = _traj_column(res.traj, c)
        assert got.dtype == (bool if c.field in BOOL_COLUMNS else np.float64), c.name
        # bit for bit, NaN where the Trajectory has NaN
        assert np.array_equal(got.view(np.uint8), np.ascontiguousarray(want).view(np.uint8)), c.name


def _run(tmp_path: Path, name: str = "paper", controller: str = "adaptive_robust", **kw):
    sc = scn.resolve(name)
    res = run_scenario(sc, controller, out_dir=tmp_path, record=False, figures=False, keep_rows=True, rows=True,
                       duration_s=kw.pop("duration_s", 0.2), **kw)  # fmt: skip
    from mobman_mj.scenario import make_controller

    # (the law's reports do not depend on its gains: unit inertias for gains written { scale_by_inertia = k })
    res.traj_reports = make_controller(sc, res.controller, res.traj.dims, inertia=(1.0,) * res.traj.dims.nz).reports
    return res


def test_rows_equal_the_trajectory_bit_for_bit_with_units_and_metadata(tmp_path):
    res = _run(tmp_path)
    table = read_rows(tmp_path)
    _assert_rows_equal_trajectory(table, res)
    u = units(table)
    assert (u["t"], u["zeta/y"], u["zeta/theta"], u["zetad/theta1"], u["lambda_h"]) == ("s", "m", "rad", "rad/s", "N")
    assert (u["tau/wheel_R"], u["qd/y"], u["slip"], u["saturated"], u["qpos/root/qw"]) == ("N m", "m/s", "m/s",
                                                                                          "bool", "1")  # fmt: skip
    field = table.schema.field("zeta_d/theta1").metadata
    assert (field[b"rerun_entity"], field[b"rerun_series"]) == (b"plots/zeta/theta1", b"theta1_d")
    meta = metadata_of(table)
    assert (meta["scenario"], meta["controller"], meta["dt"]) == ("paper", "adaptive_robust", 0.001)
    assert meta["dims"]["zeta_names"] == ["y", "theta", "theta1"]
    assert meta["end"] == {"status": "completed", "reason": "", "steps": 200}
    assert "rows" in res.files and not (tmp_path / TMP_NAME).exists()


def test_every_recorded_series_names_its_column_and_entity():
    cols = {(c.field, c.index): c for c in row_columns(TWO_LINK)}
    recorded = {k: v for k, v in series(TWO_LINK).items() if v[0] in columns(TWO_LINK)}
    assert recorded
    for (path, _), src in recorded.items():
        assert cols[src].rerun_entity == path


def test_measured_columns_are_what_the_controller_saw(tmp_path):
    """noisy: force noise and a delay; the measured columns differ from the truth, and without noise they do not."""
    res = _run(tmp_path, "noisy", duration_s=0.1)
    t = read_rows(tmp_path)
    lam, lam_m = (t.column(n).to_numpy() for n in ("lambda_sensed", "lambda_h_measured"))
    assert np.abs(lam - lam_m).max() > 0.1  # 0.5 N of noise
    assert not np.array_equal(t.column("zeta/y").to_numpy(), t.column("zeta_measured/y").to_numpy())
    ideal = _run(tmp_path / "ideal", duration_s=0.1)
    assert np.array_equal(ideal.traj.lambda_h_measured, ideal.traj.lambda_sensed)
    assert np.array_equal(ideal.traj.zeta_measured, ideal.traj.zeta)
    assert np.array_equal(ideal.traj.zetad_measured, ideal.traj.zetad)
    assert res.metrics["status"] == "completed"


def test_a_tiago_run_has_columns_sized_by_its_robot(tmp_path):
    res = _run(tmp_path, "tiago_table", duration_s=0.05)
    table = read_rows(tmp_path)
    d = res.traj.dims
    assert d.n_arm == 7
    names = table.column_names
    assert [n for n in names if n.startswith("zeta/")] == [f"zeta/{z}" for z in d.zeta_names]
    assert [n for n in names if n.startswith("tau/")] == [f"tau/{z}" for z in d.tau_names]
    assert [n for n in names if n.startswith("q/")] == [f"q/{z}" for z in d.coordinates]
    assert len(d.zeta_names) == 8 and "zeta/theta1" not in names
    assert metadata_of(table)["dims"]["arm"] == list(d.arm)
    _assert_rows_equal_trajectory(table, res)


def test_an_aborted_run_leaves_the_rows_it_wrote(tmp_path):
    """pd on the paper scenario reaches the tan(theta) guard at 4.68 s (tests/test_cli.py)."""
    res = run_scenario(scn.resolve("paper"), "pd", out_dir=tmp_path, record=False, figures=False, rows=True,
                       keep_rows=True, duration_s=6.0)  # fmt: skip
    table = read_rows(tmp_path)
    end = metadata_of(table)["end"]
    assert res.metrics["status"] == end["status"] == "aborted" and end["reason"] == res.metrics["reason"]
    assert table.num_rows == res.traj.steps == end["steps"] == res.metrics["run"]["steps"] < 6000
    assert np.array_equal(table.column("tau/wheel_R").to_numpy(), res.traj.tau[:, 0])


def _stopping_build(monkeypatch, at_s: float, action):
    """runner.build with an ``events_at`` that calls ``action()`` from ``at_s`` on (the seam tests patch)."""
    from mobman_mj import runner

    real_build = runner.build

    def build(sc, **kw):
        setup = real_build(sc, **kw)

        def events_at(t):
            if t >= at_s:
                action()

        setup.events_at = events_at
        return setup

    monkeypatch.setattr(runner, "build", build)


def test_an_interrupted_run_leaves_a_readable_file(tmp_path, monkeypatch):
    stop = StopRequest()
    _stopping_build(monkeypatch, 0.05, lambda: stop.request("SIGINT"))
    res = run_scenario(scn.resolve("paper"), "adaptive_robust", out_dir=tmp_path, record=False, figures=False,
                       rows=True, duration_s=0.5, stop=stop)  # fmt: skip
    table = read_rows(tmp_path)
    assert res.metrics["status"] == "interrupted" == metadata_of(table)["end"]["status"]
    assert table.num_rows == res.traj.steps == 51


def test_a_run_that_raises_leaves_the_rows_before_it(tmp_path, monkeypatch):
    def fail():
        raise RuntimeError("the plant change failed")

    _stopping_build(monkeypatch, 0.02, fail)
    with pytest.raises(RuntimeError, match="plant change"):
        run_scenario(scn.resolve("paper"), "adaptive_robust", out_dir=tmp_path, record=False, figures=False,
                     rows=True, duration_s=0.5)  # fmt: skip
    table = read_rows(tmp_path)
    assert table.num_rows == 20 and metadata_of(table)["end"]["status"] == "aborted"
    assert json.loads((tmp_path / "metrics.json").read_text())["run"]["steps"] == 20


def test_a_run_that_raises_in_a_sink_still_closes_the_file(tmp_path):
    class Boom:
        def begin(self, **kw): ...
        def write(self, rows, start):
            if start >= 300:
                raise RuntimeError("boom")

        def event(self, e): ...
        def end(self, **kw): ...

    sink = RowsSink(tmp_path / FILE_NAME, dims=TWO_LINK)
    from mobman_mj.chunks import ChunkBuffer

    buf = ChunkBuffer(nq=7, rows=100, sinks=[sink, Boom()], total_steps=1000, dims=TWO_LINK)
    buf.begin(0.001)
    t_col = buf.layout["t"][0]
    with pytest.raises(RuntimeError, match="boom"):
        try:
            for k in range(1000):
                buf.F[buf.j, t_col] = k
                buf.advance()
        finally:
            buf.end("aborted", "boom")
    table = read_rows(tmp_path)
    assert table.num_rows >= 300 and table.column("t").to_pylist()[:3] == [0.0, 1.0, 2.0]
    assert metadata_of(table)["end"]["status"] == "aborted"


def _feed(sink: RowsSink, steps: int, chunk: int, dims: Dims = TWO_LINK) -> int:
    """Feed ``steps`` synthetic rows in chunks of ``chunk`` through the sink; the most rows it held."""
    rows = allocate(chunk, 7, 0, dims)
    rows["t"][:] = np.arange(chunk)
    sink.begin(dt=0.001, total_steps=steps)
    held = 0
    for start in range(0, steps, chunk):
        sink.write(rows, start)
        held = max(held, sink.held_rows)
    sink.end(status="completed", reason="")
    return held


def test_the_sink_holds_at_most_one_row_group(tmp_path):
    sink = RowsSink(tmp_path / FILE_NAME, dims=TWO_LINK, row_group_rows=2500)
    held = _feed(sink, 20_000, 1000)
    assert held < 2500 and sink.row_groups == 8
    assert pq.ParquetFile(tmp_path / FILE_NAME).metadata.num_row_groups == 8


def test_the_sinks_memory_does_not_grow_with_the_run(tmp_path):
    """Peak Python memory (tracemalloc: NumPy's buffers, which the Arrow arrays wrap) of a run 10x longer."""
    peaks = []
    for steps in (20_000, 200_000):
        sink = RowsSink(tmp_path / f"{steps}.parquet", dims=TWO_LINK, row_group_rows=4000)
        tracemalloc.start()
        _feed(sink, steps, 1000)
        peaks.append(tracemalloc.get_traced_memory()[1])
        tracemalloc.stop()
    assert peaks[1] < 1.2 * peaks[0], peaks


def test_a_run_without_rows_removes_an_earlier_runs_file(tmp_path):
    _run(tmp_path, duration_s=0.05)
    assert (tmp_path / FILE_NAME).exists()
    run_scenario(scn.resolve("paper"), "adaptive_robust", out_dir=tmp_path, record=False, figures=False,
                 duration_s=0.05)  # fmt: skip
    assert not (tmp_path / FILE_NAME).exists()


def test_rows_without_an_output_folder_is_refused():
    with pytest.raises(ValueError, match="rows"):
        run_scenario(scn.resolve("paper"), "adaptive_robust", rows=True, duration_s=0.01)


# --- the command line -------------------------------------------------------------------------------------
SHORT = ["--duration", "0.2", "--no-record", "--no-figures", "--quiet"]


def test_run_rows_then_export_csv_round_trips(tmp_path):
    assert main(["run", "paper", *SHORT, "--rows", "--out", str(tmp_path / "a")]) == 0
    table = read_rows(tmp_path / "a")
    assert main(["export", str(tmp_path / "a"), "--format", "csv", "--quiet"]) == 0
    opts = pacsv.ConvertOptions(column_types=table.schema, null_values=[], strings_can_be_null=False)
    back = pacsv.read_csv(tmp_path / "a" / "rows.csv", convert_options=opts)
    assert back.column_names == table.column_names
    for name in table.column_names:
        x, y = (t.column(name).to_numpy(zero_copy_only=False) for t in (table, back))
        assert np.array_equal(x, y, equal_nan=x.dtype != bool), name
    out = tmp_path / "copy" / "r.parquet"
    assert main(["export", str(tmp_path / "a"), "--format", "parquet", "--out", str(out), "--quiet"]) == 0
    assert pq.read_table(out).equals(table)


def test_compare_rows_writes_one_file_per_controller(tmp_path):
    argv = ["compare", "paper", *SHORT, "--rows", "--controllers", "adaptive_robust,robust", "--out", str(tmp_path)]
    assert main(argv) == 0
    for law in ("adaptive_robust", "robust"):
        assert metadata_of(read_rows(tmp_path / law))["controller"] == law


def test_sweep_rows_writes_each_runs_folder(tmp_path):
    sweep = tmp_path / "s.toml"
    sweep.write_text('name = "s"\nscenario = "paper"\ncontrollers = ["adaptive_robust"]\nseeds = [0, 1]\n'
                     '[set]\nduration_s = 0.05\n')  # fmt: skip
    assert main(["sweep", str(sweep), "--workers", "0", "--rows", "--quiet", "--out", str(tmp_path / "o")]) == 0
    results = pq.read_table(tmp_path / "o" / "results.parquet")
    for run_id in results.column("run_id").to_pylist():
        folder = tmp_path / "o" / "runs" / run_id
        m = json.loads((folder / "metrics.json").read_text())
        assert read_rows(folder).num_rows == m["run"]["steps"] == 50


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["export", "{tmp}", "--format", "csv"], "rerun with --rows"),
        (["export", "{tmp}/nowhere", "--format", "csv"], "no such folder"),
        (["export", "{run}", "--format", "parquet"], "needs --out"),
        (["export", "{run}", "--format", "parquet", "--out", "{run}/rows.parquet"], "the rows file itself"),
        (["export", "{run}", "--format", "xlsx"], "invalid choice"),
        (["run", "paper", "--rows", "--view"], "--rows"),
    ],
)
def test_bad_export_input_is_exit_2_with_a_message(tmp_path, capsys, argv, words):
    run = tmp_path / "run"
    if "{run}" in " ".join(argv):
        assert main(["run", "paper", *SHORT, "--duration", "0.02", "--rows", "--out", str(run)]) == 0
    capsys.readouterr()
    argv = [a.format(tmp=tmp_path, run=run) for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert words in err and "Traceback" not in err
