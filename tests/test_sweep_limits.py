"""The edges of `mobman sweep` (docs/sweep-limits.md): the folder's lock, the size of a sweep counted before
anything is expanded, integers that fit NumPy's generator and the table's int64 columns, tables that `--resume`
refuses, and bad input that is exit 2 (never 3)."""

from __future__ import annotations

import os
import subprocess
import sys
import time
import tomllib
import tracemalloc
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from helpers import cli

from mobman_mj import limits, overrides, runner
from mobman_mj import scenario as scn
from mobman_mj.errors import InvalidParameterError
from mobman_mj.outputs import LOCK_NAME, OutputFolder
from mobman_mj.scenario import ScenarioError
from mobman_mj.sweep import execute, results, spec

# 2 laws x 3 model errors, 0.1 s each: 6 runs
SMALL = """
name = "small"
scenario = "paper"
controllers = ["pd", "model_based"]
[set]
duration_s = 0.1
[grid]
"nominal.scale" = [0.7, 1.0, 1.3]
"""


def _write(folder: Path, text: str, name: str = "sweep.toml") -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    p = folder / name
    p.write_text(text)
    return p


def _lock_text(folder: Path) -> str:
    """What the output folder's lock file says ("" while it is not there)."""
    try:
        return (folder / LOCK_NAME).read_text()
    except FileNotFoundError:
        return ""


def _ids(table: Path) -> list[str]:
    return pq.read_table(table, columns=["run_id"]).column("run_id").to_pylist()


# --- 1. the folder's lock -------------------------------------------------------------------------------------
def test_a_held_folder_is_refused_before_the_table_is_touched(tmp_path, capsys):
    path = _write(tmp_path, SMALL)
    out = tmp_path / "out"
    with OutputFolder(out):
        (out / results.FILE_NAME).write_bytes(b"kept as it is")
        rc, _, err = cli(["sweep", str(path), "--workers", "0", "--out", str(out), "--resume"], capsys)
        assert rc == 2 and f"pid {os.getpid()}" in err, err
    assert (out / results.FILE_NAME).read_bytes() == b"kept as it is"


def test_a_stale_lock_whose_process_is_dead_is_taken_over(tmp_path, capsys):
    path = _write(tmp_path, SMALL.replace("[0.7, 1.0, 1.3]", "[1.0]"))
    out = tmp_path / "out"
    out.mkdir()
    (out / LOCK_NAME).write_text("pid 999999999, started 2020-01-01 00:00:00: mobman sweep x\n")
    rc, _, err = cli(["sweep", str(path), "--workers", "0", "--out", str(out), "--quiet"], capsys)
    assert rc == 0, err
    assert len(_ids(out / results.FILE_NAME)) == 2 and not (out / LOCK_NAME).exists()


# --- 2. the size of a sweep ------------------------------------------------------------------------------------
HUGE = {
    "seeds": 'seeds = 1000000\n',
    "samples": '[random]\nsamples = 100000000\n"plant.payload_kg" = { uniform = [0.0, 1.0] }\n',
    "grid": "".join(f'"{k}" = [{", ".join(str(0.5 + i / 200) for i in range(100))}]\n'
                    for k in ("nominal.scale", "plant.scale", "nominal.payload_kg", "plant.payload_kg")),
}  # fmt: skip


@pytest.mark.parametrize("kind", sorted(HUGE))
def test_a_huge_sweep_is_refused_by_its_count_before_anything_is_expanded(tmp_path, monkeypatch, capsys, kind):
    text = SMALL.replace('"nominal.scale" = [0.7, 1.0, 1.3]\n', HUGE[kind] if kind == "grid" else "")
    if kind == "seeds":
        text = text.replace("[grid]\n", "").replace("[set]", HUGE[kind] + "[set]")
    elif kind == "samples":
        text = text.replace("[grid]\n", "") + HUGE[kind]
    path = _write(tmp_path, text)

    def never(*args, **kwargs):
        raise AssertionError("expanded")

    for fn in ("_axes", "_points", "_runs", "_runs_of_space", "_laws", "_tables", "_seeds"):
        monkeypatch.setattr(spec, fn, never)
    tracemalloc.start()
    rc, _, err = cli(["sweep", str(path), "--workers", "0", "--out", str(tmp_path / "out")], capsys)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    count = {"seeds": "2,000,000", "samples": "200,000,000", "grid": "200,000,000"}[kind]
    assert rc == 2 and f"has {count} runs" in err and f"limit of {limits.MAX_SWEEP_RUNS:,} runs" in err, err
    assert "--max-runs N" in err or "ceiling" in err, err
    assert peak < 50e6, peak  # nothing expanded (the expanding functions raise); its count alone refused it
    assert not (tmp_path / "out").exists()


def test_max_runs_raises_or_lowers_the_limit(tmp_path, capsys):
    path = _write(tmp_path, SMALL)
    rc, _, err = cli(["sweep", str(path), "--max-runs", "5", "--dry-run"], capsys)
    assert rc == 2 and "has 6 runs (3 grid points x 2 controllers)" in err and "limit of 5 runs" in err, err
    with pytest.raises(spec.SweepSizeError):
        spec.load(path, max_runs=5)
    assert len(spec.load(path, max_runs=6).runs) == 6
    rc, _, err = cli(["sweep", str(path), "--max-runs", str(limits.MAX_SWEEP_RUNS_CEILING + 1)], capsys)
    assert rc == 2 and "--max-runs" in err, err


def test_the_dry_run_prints_the_count_the_first_points_and_a_measured_estimate(tmp_path, capsys):
    path = _write(tmp_path, SMALL)
    rc, out, err = cli(["sweep", str(path), "--dry-run", "--workers", "2"], capsys)
    assert rc == 0, err
    assert "sweep small: 6 runs (2 controllers x 1 plants x 1 seeds x about 3 points); nothing is run" in out
    assert "pd on mujoco, seed 0: nominal.scale = 0.7" in out and "... and 1 more" in out
    assert "measured: 0.2 s of pd on mujoco at a real-time factor of" in out
    assert "estimated: 0.6 simulated s in all" in out and "on 2 workers" in out
    assert not (tmp_path / "out").exists()
    rc, _, err = cli(["sweep", str(path), "--dry-run", "--out", str(tmp_path / "o")], capsys)
    assert rc == 2 and "--out" in err and "does not apply with --dry-run" in err


def _grid(n1: int, n2: int, extra: str = "") -> str:
    a = ", ".join(f"{0.5 + i * 0.5 / n1:.6f}" for i in range(n1))
    b = ", ".join(f"{0.6 + i * 0.2 / n2:.6f}" for i in range(n2))
    return (f'name = "g"\nscenario = "paper"\ncontrollers = ["pd"]\n[set]\nduration_s = 0.1\n{extra}[grid]\n'
            f'"nominal.scale" = [{a}]\n"initial.theta" = [{b}]\n')  # fmt: skip


def test_a_grid_of_ten_thousand_points_is_validated_by_its_axes_and_starts_running(tmp_path, monkeypatch):
    """A 100 x 100 grid: its parameter space is validated once (each axis's 100 values, then the spot checks), not
    10^4 points one by one; the first run then starts. Counted in scenario builds (``overrides.apply``), not timed."""
    path = _write(tmp_path, _grid(100, 100))
    builds = 0
    apply = overrides.apply

    def counted(*args, **kwargs):
        nonlocal builds
        builds += 1
        return apply(*args, **kwargs)

    monkeypatch.setattr(overrides, "apply", counted)
    started: list[float] = []

    def first_task(task):
        started.append(time.perf_counter())
        raise KeyboardInterrupt  # stop at the first run

    t0 = time.perf_counter()
    sweep = spec.load(path)
    loaded = time.perf_counter() - t0
    assert len(sweep.runs) == 10_000
    # the base (its [set]), each axis's values, the spot checks; validated point by point it would be 10^4 + 1
    assert builds == 1 + 200 + spec.SPOT_CHECKS, builds
    outcome = execute.run_sweep(sweep, tmp_path / "out", workers=0, progress=False, report=False, task=first_task)
    assert outcome.interrupted and len(started) == 1
    print(
        f"10^4-point grid: {builds} scenario builds, loaded in {loaded:.2f} s, first run after {started[0] - t0:.2f} s"
    )


@pytest.mark.parametrize(
    "extra",
    ["", '"disturbance.sin_amp[0]" = [0.0, 1.0]\n', '"gains.pd.K_pd" = [[1.0, 1.0, 1.0], [2.0, 2.0, 2.0]]\n'],
)
def test_a_large_sweep_resolves_the_same_runs_as_one_validated_point_by_point(tmp_path, monkeypatch, extra):
    path = _write(tmp_path, _grid(17, 17) + extra)
    fast = spec.load(path)
    monkeypatch.setattr(spec, "FULL_CHECK_POINTS", 10**9)
    whole = spec.load(path)
    assert len(fast.runs) >= 289
    assert [(r.run_id, r.swept, r.scenario) for r in fast.runs] == [(r.run_id, r.swept, r.scenario) for r in whole.runs]


def test_keys_that_change_the_same_entry_fall_back_to_validating_every_point(tmp_path, monkeypatch):
    """duration_s moves tail_start_s: with both swept, the combination is validated point by point (and a bad
    combination named at load)."""
    text = _grid(17, 17).replace("[grid]\n", '[grid]\n"duration_s" = [0.1, 0.2]\n"tail_start_s" = [0.05, 0.15]\n')
    text = text.replace("[set]\nduration_s = 0.1\n", "")
    with pytest.raises(ScenarioError) as info:
        spec.load(_write(tmp_path, text))
    assert info.value.field == "tail_start_s" and "duration_s = 0.1" in str(info.value)


# --- 3. integers that fit ---------------------------------------------------------------------------------------
BIG = 2**64


def test_mobman_run_refuses_a_seed_beyond_int64(capsys):
    rc, _, err = cli(["run", "paper", "--seed", str(BIG), "--duration", "0.05", "--no-record"], capsys)
    assert rc == 2 and "--seed" in err and "0 .. 2^63 - 1" in err, err
    with pytest.raises(InvalidParameterError, match=r"seed = .*0 \.\. 2\^63 - 1"):
        runner.run_scenario(scn.resolve("paper"), "pd", out_dir=None, seed=2**63, duration_s=0.01)


def test_set_seed_and_a_scenario_files_seed_are_refused_beyond_int64(tmp_path, capsys):
    rc, _, err = cli(["run", "paper", "--set", f"seed={BIG}", "--duration", "0.05", "--no-record"], capsys)
    assert rc == 2 and "seed" in err and "0 .. 2^63 - 1" in err, err
    text = scn.resolve("paper").source
    p = tmp_path / "mine.toml"
    p.write_text(Path(text).read_text().replace("seed = 0", f"seed = {BIG}"))
    assert f"seed = {BIG}" in p.read_text()
    with pytest.raises(ScenarioError) as info:
        scn.load(p)
    assert info.value.field == "seed" and "0 .. 2^63 - 1" in str(info.value)
    assert scn.from_dict({**scn.to_dict(scn.resolve("paper")), "seed": limits.MAX_SEED}).seed == limits.MAX_SEED


@pytest.mark.parametrize(
    ("line", "field"),
    [(f"seeds = [0, {BIG}]", "seeds[1]"), (f"seeds = {2**63 + 1}", "seeds"), ("seeds = [0, -1]", "seeds[1]")],
)
def test_a_sweeps_seeds_beyond_int64_are_refused_at_load(tmp_path, capsys, line, field):
    path = _write(tmp_path, SMALL.replace("[set]", f"{line}\n[set]"))
    with pytest.raises(ScenarioError) as info:
        spec.load(path, max_runs=10**30)
    assert info.value.field == field and "2^63" in str(info.value), str(info.value)
    rc, _, err = cli(["sweep", str(path), "--workers", "0", "--out", str(tmp_path / "out"), "--max-runs", "6"], capsys)
    assert rc == 2 and field.split("[")[0] in err, err
    assert not (tmp_path / "out").exists()


def test_the_random_tables_seed_is_refused_beyond_int64(tmp_path):
    path = _write(
        tmp_path, SMALL + f'[random]\nsamples = 1\nseed = {BIG}\n"plant.payload_kg" = {{ uniform = [0.0, 1.0] }}\n'
    )
    with pytest.raises(ScenarioError) as info:
        spec.load(path)
    assert info.value.field == "random.seed" and "2^63 - 1" in str(info.value)


def test_an_integer_beyond_int64_in_a_column_is_written_as_text_not_lost():
    table = results.to_table([{"run_id": "a", "seed": 0, "x": BIG}, {"run_id": "b", "seed": 1, "x": 1}])
    assert table.column("x").to_pylist() == [str(BIG), "1"]


# --- 4. tables that cannot rot --------------------------------------------------------------------------------
def _resume(tmp_path: Path, table: pa.Table, capsys) -> str:
    path = _write(tmp_path, SMALL)
    out = tmp_path / "out"
    out.mkdir(exist_ok=True)
    pq.write_table(table, out / results.FILE_NAME)
    before = (out / results.FILE_NAME).read_bytes()
    rc, _, err = cli(["sweep", str(path), "--workers", "0", "--out", str(out), "--resume"], capsys)
    assert rc == 2, err
    assert (out / results.FILE_NAME).read_bytes() == before  # left as it was
    return err


def _lead(**cols) -> pa.Table:
    base = {"run_id": ["a", "b"], "controller": ["pd", "pd"], "seed": [0, 1], "plant": ["mujoco", "mujoco"],
            "status": ["completed", "completed"], "reason": ["", ""]}  # fmt: skip
    base.update(cols)
    return pa.table(base)


@pytest.mark.parametrize(
    ("table", "words"),
    [
        (pa.table({"run_id": ["a"], "x": [1.0]}), "no controller column"),
        (_lead(run_id=[1, 2]), "column run_id holds int64, not a string"),
        (_lead(run_id=["a", None]), "column run_id has 1 empty rows"),
        (_lead(run_id=["a", "a"]), "column run_id names 1 run(s) twice (a)"),
        (_lead(seed=["0", "1"]), "column seed holds string, not an integer"),
        (_lead(controller=[1, 2]), "column controller holds int64"),
        (_lead(status=["completed", "exploded"]), "column status holds 'exploded'"),
        (_lead(**{"timing.task_s": ["fast", "slow"]}), "column timing.task_s holds string, not a number"),
    ],
)
def test_resume_refuses_a_foreign_or_damaged_table_naming_the_column(tmp_path, capsys, table, words):
    err = _resume(tmp_path, table, capsys)
    assert words in err, err


def test_a_run_is_never_written_twice(tmp_path):
    table = results.ResultsTable(tmp_path / results.FILE_NAME)
    table.add({"run_id": "a", "controller": "pd", "seed": 0, "plant": "mujoco", "status": "completed",
               "reason": ""})  # fmt: skip
    with pytest.raises(results.ResultsError, match="run a has a row already"):
        table.add({"run_id": "a", "controller": "pd", "seed": 0, "plant": "mujoco", "status": "error",
                   "reason": "again"})  # fmt: skip
    table.flush()
    assert _ids(tmp_path / results.FILE_NAME) == ["a"]
    with pytest.raises(results.ResultsError, match="twice"):
        results.ResultsTable(tmp_path / "t.parquet", [{"run_id": "a"}, {"run_id": "a"}])


def test_a_resumed_sweep_adds_each_missing_run_once(tmp_path, capsys):
    path = _write(tmp_path, SMALL)
    out = tmp_path / "out"
    assert cli(["sweep", str(path), "--workers", "0", "--out", str(out), "--quiet", "--limit", "2"], capsys)[0] == 1
    assert cli(["sweep", str(path), "--workers", "0", "--out", str(out), "--quiet", "--resume"], capsys)[0] == 0
    assert cli(["sweep", str(path), "--workers", "0", "--out", str(out), "--quiet", "--resume"], capsys)[0] == 0
    ids = _ids(out / results.FILE_NAME)
    assert len(ids) == 6 == len(set(ids))


# --- 5. exit 3 only for bugs -----------------------------------------------------------------------------------
def test_a_latin1_sweep_file_is_exit_2(tmp_path, capsys):
    path = tmp_path / "latin1.toml"
    path.write_bytes(SMALL.replace('name = "small"', 'name = "small"\ndescription = "café"').encode("latin-1"))
    rc, _, err = cli(["sweep", str(path), "--workers", "0", "--out", str(tmp_path / "out")], capsys)
    assert rc == 2 and "not UTF-8 text (byte 0xe9" in err and str(path) in err, err
    big = tmp_path / "big.toml"
    big.write_text(SMALL + "#" * limits.MAX_SWEEP_BYTES)
    rc, _, err = cli(["sweep", str(big), "--dry-run"], capsys)
    assert rc == 2 and "a sweep file has at most" in err, err


@pytest.mark.parametrize("address", ["not a url", "tcp://", "tcp://host:99999", "http://x y"])
def test_a_scheduler_that_is_not_an_address_is_exit_2(tmp_path, capsys, address):
    path = _write(tmp_path, SMALL)
    rc, _, err = cli(["sweep", str(path), "--scheduler", address, "--out", str(tmp_path / "out")], capsys)
    assert rc == 2 and "--scheduler" in err and "scheduler address" in err, err
    assert not (tmp_path / "out").exists()


def test_an_address_dask_cannot_parse_is_a_sweep_error(tmp_path):
    with pytest.raises(execute.SweepError, match="cannot reach the Dask scheduler"):
        with execute.connect(scheduler="not a url"):
            pass


def test_workers_with_a_scheduler_is_refused_not_ignored(tmp_path, capsys):
    path = _write(tmp_path, SMALL)
    rc, _, err = cli(["sweep", str(path), "--scheduler", "tcp://127.0.0.1:8786", "--workers", "2"], capsys)
    assert rc == 2 and "--workers" in err and "does not apply with --scheduler" in err, err


# --- the lock, with a real second process (last: the laws' kernels are compiled by now) -------------------------
def test_a_second_sweep_into_a_running_sweeps_folder_is_refused_and_no_row_is_lost(tmp_path, capsys):
    """The issue's case: a sweep runs into D; a second one (--resume), and a `mobman run`, into D meanwhile."""
    laws = SMALL.replace('["pd", "model_based"]', '["pd"]')  # (pd's kernels are in this session's cache by now)
    first = _write(tmp_path, laws.replace("[0.7, 1.0, 1.3]", "[0.6, 0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.3]"), "a.toml")
    second = _write(tmp_path, SMALL.replace('name = "small"', 'name = "other"'), "b.toml")
    out = tmp_path / "D"
    proc = subprocess.Popen([sys.executable, "-P", "-m", "mobman_mj.cli", "sweep", str(first), "--workers", "0",
                             "--out", str(out), "--quiet"], stderr=subprocess.PIPE, text=True)  # fmt: skip
    try:
        t0 = time.monotonic()
        # the lock is created, then taken, then given the holder's pid: wait for the pid, which the refusals name
        while not _lock_text(out).startswith("pid ") and proc.poll() is None and time.monotonic() - t0 < 120:
            time.sleep(0.05)
        assert proc.poll() is None, proc.stderr.read() if proc.stderr else ""
        rc, _, err = cli(["sweep", str(second), "--workers", "0", "--out", str(out), "--resume", "--quiet"], capsys)
        assert rc == 2 and f"pid {proc.pid}" in err and "in use by another run" in err, err
        rc, _, err = cli(["run", "paper", "--duration", "0.05", "--no-record", "--no-figures", "--out", str(out),
                          "--quiet"], capsys)  # fmt: skip
        assert rc == 2 and f"pid {proc.pid}" in err, err
    finally:
        assert proc.wait(timeout=300) == 0, proc.stderr.read() if proc.stderr else ""
    ids = _ids(out / results.FILE_NAME)
    assert len(ids) == 8 == len(set(ids)), ids  # the first sweep's 8 rows, and nothing of the second
    assert {r.run_id for r in spec.load(first).runs} == set(ids)
    assert not (out / LOCK_NAME).exists()


@pytest.mark.parametrize(
    ("table", "entry"),
    [("set", '"gains.robust.K_p" = 2.0'), ("grid", '"gains.robust.K_p" = [1.0, 2.0]'),
     ("random", 'samples = 2\n"gains.robust.K_p" = { uniform = [1.0, 2.0] }')],
)  # fmt: skip
def test_gains_of_a_law_the_sweep_does_not_run_are_refused(tmp_path, capsys, table, entry):
    """A gain set, gridded or drawn for a law outside the sweep's controllers (pd, model_based) would change no
    run: refused, naming the key and the sweep's laws."""
    head = f"[{table}]\n"
    text = SMALL.replace(head, f"{head}{entry}\n") if head in SMALL else f"{SMALL}\n{head}{entry}\n"
    path = _write(tmp_path, text)
    assert spec.from_dict(tomllib.loads(SMALL), source="small") is not None  # the sweep without the entry is fine
    rc, _, err = cli(["sweep", str(path), "--dry-run"], capsys)
    assert rc == 2 and f"{table}.gains.robust.K_p" in err and "pd, model_based" in err, err
