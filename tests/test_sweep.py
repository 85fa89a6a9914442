"""Sweeps on Dask (mobman_mj.sweep): the file's validation, the points, the same rows serially, on a local cluster
and on a loopback scheduler, resume after a stop and after a kill, failure rows, worker deaths, the report."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mobman_mj import resources
from mobman_mj import scenario as scn
from mobman_mj.cli import main
from mobman_mj.dims import TWO_LINK
from mobman_mj.scenario import ScenarioError
from mobman_mj.sweep import execute, report, results, spec
from mobman_mj.sweep.execute import connect, run_sweep

REPO = Path(__file__).resolve().parent.parent

# 2 laws x 2 model errors x 2 initial headings, 0.3 s each; at theta(0) = 1.29 rad both laws abort (model_based at
# the tan(theta) guard at 0.18 s, adaptive_robust_plus on a lost contact at 0.24 s)
TINY = """
name = "tiny"
scenario = "paper"
controllers = ["adaptive_robust_plus", "model_based"]
[set]
duration_s = 0.3
[grid]
"nominal.scale" = [0.7, 1.0]
"initial.theta" = [0.785, 1.29]
"""

# the issue's example sweep file, shortened (0.3 s runs, 2 x 2 grid points, 1 random sample: 12 runs)
ISSUE = """
name = "robustness"
scenario = "paper"
controllers = ["adaptive_robust", "adaptive_robust_plus", "model_based"]
seeds = [0]
plants = ["mujoco"]
[set]
duration_s = 0.3
[grid]
"nominal.scale" = [0.4, 1.4]
"disturbance.sin_amp" = [[0.0, 0.0], [2.0, 0.0]]
[random]
samples = 1
seed = 1
"plant.payload_kg" = { uniform = [0.0, 1.0] }
"gains.adaptive_robust.gamma" = { loguniform = [1.0, 100.0] }
"""


def _write(folder: Path, text: str, name: str = "sweep.toml") -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    p = folder / name
    p.write_text(text)
    return p


def _no_timing(row: dict) -> dict:
    return {k: v for k, v in row.items() if not k.startswith("timing.")}


def _by_id(rows) -> dict[str, dict]:
    return {r["run_id"]: _no_timing(r) for r in rows}


@pytest.fixture(scope="module")
def tiny(tmp_path_factory) -> spec.Sweep:
    return spec.load(_write(tmp_path_factory.mktemp("tiny"), TINY))


@pytest.fixture(scope="module")
def serial(tiny, tmp_path_factory) -> list[dict]:
    """The tiny sweep run in this process (no Dask)."""
    out = run_sweep(tiny, tmp_path_factory.mktemp("serial"), workers=0, progress=False, report=False)
    return out.rows


@pytest.fixture(scope="module")
def issue(tmp_path_factory) -> tuple[spec.Sweep, list[dict]]:
    """The issue's sweep file, shortened, and its rows run in this process."""
    folder = tmp_path_factory.mktemp("issue")
    sweep = spec.load(_write(folder, ISSUE))
    return sweep, run_sweep(sweep, folder / "serial", workers=0, progress=False, report=False).rows


@pytest.fixture(scope="module")
def client():
    """A local cluster of 2 worker processes, one thread each, as `mobman sweep` starts it."""
    with connect(workers=2) as c:
        yield c


# --- the sweep file ----------------------------------------------------------------------------------------
def test_the_grid_spans_every_combination_first_key_slowest(tiny):
    assert len(tiny.runs) == 2 * 2 * 2
    points = [(r.swept["nominal.scale"], r.swept["initial.theta"]) for r in tiny.runs[::2]]
    assert points == [(0.7, 0.785), (0.7, 1.29), (1.0, 0.785), (1.0, 1.29)]
    assert [r.controller for r in tiny.runs[:2]] == ["adaptive_robust_plus", "model_based"]
    assert tiny.axes == ("nominal.scale", "initial.theta")


def test_each_run_carries_its_fully_resolved_scenario(tiny):
    r = tiny.runs[3]
    sc = scn.from_dict(r.scenario)
    assert (sc.nominal.scale, sc.initial.theta, sc.duration_s, sc.controllers, sc.seed) == (
        0.7, 1.29, 0.3, ("model_based",), 0)  # fmt: skip
    assert sc.tail_start == 0.15  # paper's 10 s tail moved to the last half of the shortened run
    json.dumps(r.task())  # plain data only


def test_the_same_run_has_the_same_id_from_another_sweep_file(tmp_path, tiny):
    """A fixed [set] value and a grid value reach the same run: one run_id, which --resume matches on."""
    other = spec.load(_write(tmp_path, TINY.replace('"nominal.scale" = [0.7, 1.0]\n', "").replace(
        "duration_s = 0.3", 'duration_s = 0.3\n"nominal.scale" = 1'), name="other.toml"))  # fmt: skip
    ids = {r.run_id for r in tiny.runs}
    assert len(other.runs) == 4 and all(r.run_id in ids for r in other.runs)


@settings(max_examples=25, deadline=None)
@given(st.permutations(list(scn.to_dict(scn.resolve("paper")))), st.integers(0, 10**6))
def test_run_id_depends_on_the_content_not_on_key_order(order, seed):
    d = json.loads(spec.canonical_json(scn.to_dict(scn.resolve("paper"))))
    shuffled = {k: d[k] for k in order}
    a = spec.run_id(d, "pd", "mujoco", seed)
    assert spec.run_id(shuffled, "pd", "mujoco", seed) == a
    assert spec.run_id(d, "pd", "mujoco", seed + 1) != a
    assert spec.run_id(d, "robust", "mujoco", seed) != a


def test_random_points_are_seeded_and_within_their_ranges(tmp_path):
    text = """
name = "mc"
scenario = "paper"
controllers = ["pd"]
seeds = 2
[grid]
"nominal.scale" = [0.7, 1.0]
[random]
samples = 30
seed = 4
"plant.payload_kg" = { uniform = [0.0, 1.0] }
"gains.pd.K_pd" = { choice = [[1.0, 1.0, 1.0], [2.0, 2.0, 2.0]] }
"disturbance.omega" = { loguniform = [0.1, 10.0] }
"initial.theta" = { normal = [0.785, 0.01] }
"""
    a, b = spec.load(_write(tmp_path, text)), spec.load(_write(tmp_path / "b", text))
    assert [r.swept for r in a.runs] == [r.swept for r in b.runs]
    assert len(a.runs) == 2 * 30 * 2
    pts = [r.swept for r in a.runs]
    assert all(0.0 <= p["plant.payload_kg"] < 1.0 for p in pts)
    assert all(0.1 <= p["disturbance.omega"] < 10.0 for p in pts)
    assert {tuple(p["gains.pd.K_pd"]) for p in pts} == {(1.0, 1.0, 1.0), (2.0, 2.0, 2.0)}
    theta = np.array([p["initial.theta"] for p in pts[::2]][:30])
    assert abs(theta.mean() - 0.785) < 0.01 and 0.005 < theta.std() < 0.02
    # the same samples at every grid point
    first = [p["plant.payload_kg"] for p in pts if p["nominal.scale"] == 0.7]
    assert first == [p["plant.payload_kg"] for p in pts if p["nominal.scale"] == 1.0]
    c = spec.load(_write(tmp_path / "c", text.replace("seed = 4", "seed = 5")))
    assert [r.swept for r in c.runs] != [r.swept for r in a.runs]


@pytest.mark.parametrize(
    ("old", "new", "field", "words"),
    [
        ('name = "tiny"', 'name = "a b"', "name", "a word"),
        ('scenario = "paper"', 'scenario = "paper"\nwheels = 4', "wheels", "unknown key"),
        ('scenario = "paper"', 'scenario = "nowhere"', "scenario", "no shipped scenario 'nowhere'"),
        ('"model_based"]', '"mpc"]', "controllers[1]", "unknown controller 'mpc'"),
        (
            'scenario = "paper"',
            'scenario = "paper"\nplants = ["gazebo"]',
            "plants[0]",
            "'gazebo'; valid: mujoco, ideal",
        ),
        ('scenario = "paper"', 'scenario = "paper"\nseeds = 0', "seeds", ">= 1"),
        ('scenario = "paper"', 'scenario = "paper"\nseeds = [1, -1]', "seeds[1]", "in 0 .. 2^63 - 1"),
        ("duration_s = 0.3", 'duration_s = "short"', "set.duration_s", "must be a number"),
        ("duration_s = 0.3", "duration_s = 0.3\ncontrollers = []", "set.controllers", "use the sweep's `controllers`"),
        ('"nominal.scale" = [0.7, 1.0]', '"nominal.scale" = 0.7', "grid.nominal.scale", "non-empty list"),
        ('"nominal.scale" = [0.7, 1.0]', '"nominal.scale" = [0.7, 0.7]', "grid.nominal.scale", "twice"),
        ('"nominal.scale" = [0.7, 1.0]', '"nominal.scale" = [0.7, -1.0]', "nominal.scale", "at the point"),
        ('"nominal.scale" = [0.7, 1.0]', '"seed" = [1, 2]', "grid.seed", "use the sweep's `seeds`"),
        ("duration_s = 0.3", 'duration_s = 0.3\n"plant.engine" = "ideal"', "set.plant.engine", "`plants`"),
        ('"nominal.scale" = [0.7, 1.0]', '"duration_s" = [1.0]', "grid.duration_s", "also in [set]"),
        ('"nominal.scale" = [0.7, 1.0]', '"nominal.scal" = [0.7, 1.0]', "nominal.scal", "unknown key"),
        ('"nominal.scale" = [0.7, 1.0]', '"nominal..scale" = [0.7, 1.0]', "grid.nominal..scale", "not a dotted key"),
    ],
)
def test_a_bad_sweep_file_is_a_scenario_error_naming_the_field(tmp_path, old, new, field, words):
    assert old in TINY
    with pytest.raises(ScenarioError) as info:
        spec.load(_write(tmp_path, TINY.replace(old, new, 1)))
    assert info.value.field == field, str(info.value)
    assert words in str(info.value)
    assert str(tmp_path / "sweep.toml") in str(info.value)


@pytest.mark.parametrize(
    ("table", "field", "words"),
    [
        ('samples = 3\n"nominal.scale" = { gaussian = [1, 2] }', "random.nominal.scale", "one of uniform"),
        ('samples = 3\n"nominal.scale" = { uniform = [1.0, 0.5] }', "random.nominal.scale.uniform", "below high"),
        ('samples = 3\n"nominal.scale" = { loguniform = [0.0, 2.0] }', "random.nominal.scale.loguniform", "> 0"),
        ('samples = 3\n"nominal.scale" = { normal = [1.0, 0.0] }', "random.nominal.scale.normal", "deviation"),
        ('samples = 3\n"nominal.scale" = { choice = [] }', "random.nominal.scale.choice", "non-empty"),
        ('"nominal.scale" = { uniform = [0.5, 1.0] }', "random.samples", "required"),
        ('samples = 3\n"initial.theta" = { uniform = [0.5, 1.0] }', "random.initial.theta", "also in [grid]"),
    ],
)
def test_a_bad_random_table_names_its_entry(tmp_path, table, field, words):
    with pytest.raises(ScenarioError) as info:
        spec.load(_write(tmp_path, TINY + "[random]\n" + table + "\n"))
    assert (info.value.field, words in str(info.value)) == (field, True), str(info.value)


def test_unquoted_dotted_keys_mean_the_same_entries(tmp_path, tiny):
    text = TINY.replace('"nominal.scale"', "nominal.scale").replace('"initial.theta"', "initial.theta")
    assert [r.run_id for r in spec.load(_write(tmp_path, text)).runs] == [r.run_id for r in tiny.runs]


@pytest.mark.parametrize("name", sorted(spec.shipped()))
def test_every_shipped_sweep_loads_and_is_not_a_scenario(name):
    sw = spec.resolve(name)
    assert sw.name == name and sw.runs and len({r.run_id for r in sw.runs}) == len(sw.runs)
    assert name not in scn.shipped()


# --- execution --------------------------------------------------------------------------------------------
def test_a_row_is_the_flattened_metrics_of_mobman_run_with_the_same_overrides(tmp_path, serial, tiny):
    """The sweep's row of a point equals what `mobman run --set ...` writes to metrics.json, in a fresh process
    (so also: a run done after others in one process gives the bits of the run done alone)."""
    run = tiny.runs[2]  # adaptive_robust_plus at nominal.scale 0.7, theta(0) 1.29: not the first run
    sets = [f"--set={k}={v}" for k, v in {**tiny.fixed, **run.swept}.items()]
    out = tmp_path / "one"
    cmd = [sys.executable, "-P", "-m", "mobman_mj.cli", "run", "paper", "--controller", run.controller, "--no-record",
           "--quiet", "--out", str(out), *sets]  # fmt: skip
    subprocess.run(cmd, check=False, timeout=120)
    metrics = json.loads((out / "metrics.json").read_text())
    row = next(r for r in serial if r["run_id"] == run.run_id)
    want = {k: v for k, v in results.flatten(metrics).items() if not k.startswith("timing.")}
    got = {k: row[k] for k in want}
    assert got == want
    assert (row["status"], row["reason"]) == (metrics["status"], metrics["reason"])


def test_plants_and_a_law_from_a_file_beside_the_sweep(tmp_path):
    """`plants` runs each point in each engine (the row's plant is the engine that ran); a `file.py:Name` law is
    found beside the sweep file, by absolute path in the task (what a worker elsewhere opens)."""
    shutil.copy(REPO / "examples" / "ndob_law.py", tmp_path / "law.py")
    text = TINY.replace('"model_based"]', '"law.py:NDOBComputedTorque"]\nplants = ["mujoco", "ideal"]').replace(
        '"initial.theta" = [0.785, 1.29]', "")  # fmt: skip
    sweep = spec.load(_write(tmp_path, text))
    assert sweep.controllers == ("adaptive_robust_plus", "ndob_computed_torque")
    assert {r.law for r in sweep.runs} == {"adaptive_robust_plus", f"{tmp_path / 'law.py'}:NDOBComputedTorque"}
    rows = run_sweep(sweep, tmp_path / "out", workers=0, progress=False, report=False).rows
    assert len(rows) == 2 * 2 * 2 and {(r["controller"], r["plant"]) for r in rows} == {
        (c, p) for c in sweep.controllers for p in ("mujoco", "ideal")}  # fmt: skip
    mujoco_, ideal = ([r["tracking.rms.y"] for r in rows if r["plant"] == p] for p in ("mujoco", "ideal"))
    assert all(a != b for a, b in zip(mujoco_, ideal, strict=True))


def test_aborted_runs_are_rows_with_their_reason_and_metrics(serial):
    aborted = [r for r in serial if r["status"] == "aborted"]
    assert {r["initial.theta"] for r in aborted} == {1.29}
    assert {r["controller"] for r in aborted} == {"adaptive_robust_plus", "model_based"}
    for r in aborted:
        assert r["reason"] and r["run.simulated_s"] < 0.3 and r["tracking.rms.y"] is not None
    assert all(r["status"] == "completed" for r in serial if r["initial.theta"] == 0.785)


def test_columns_lead_with_the_run_then_the_swept_keys_and_end_with_timing_and_the_replay(tiny, tmp_path):
    out = run_sweep(tiny, tmp_path, workers=0, limit=2, progress=False, report=False)
    names = pq.read_table(out.table).schema.names
    assert names[:8] == ["run_id", "controller", "seed", "plant", "nominal.scale", "initial.theta", "status",
                         "reason"]  # fmt: skip
    assert {"tracking.tail_rms.y", "force.tail_rms_error", "adaptation.c_hat[0]", "effort.max_abs_tau.wheel_R",
            "versions.mujoco", "determinism.cpu_flags"} <= set(names)  # fmt: skip
    timing = [n for n in names if n.startswith("timing.")]
    assert names[-2:] == ["scenario_sha256", "scenario_toml"]  # what replays the run (results.REPLAY)
    assert names[-len(timing) - 2 : -2] == timing and "timing.task_s" in timing and "timing.wall_s" in timing
    assert not any(n.startswith("provenance.") for n in names)  # the sweep's: the table's metadata


def test_missing_event_counts_are_zero_and_errors_have_no_metrics():
    rows = [
        {"run_id": "a", "status": "completed", "reason": "", "events.contact_lost": 2, "timing.wall_s": 1.0},
        {"run_id": "b", "status": "aborted", "reason": "x", "tracking.rms.y": 0.5},
        {"run_id": "c", "status": "error", "reason": "ValueError: no"},
    ]
    t = results.to_table(rows).to_pylist()
    assert [r["events.contact_lost"] for r in t] == [2, 0, None]
    assert [r["tracking.rms.y"] for r in t] == [None, 0.5, None]
    assert list(t[0])[-1] == "timing.wall_s"


def test_the_local_cluster_gives_the_serial_rows(client, issue, tmp_path):
    sweep, serial = issue
    assert len(serial) == 12 and {r["status"] for r in serial} == {"completed"}
    out = run_sweep(sweep, tmp_path, client=client, progress=False, report=False)
    assert _by_id(out.rows) == _by_id(serial) and out.warnings == []  # (the workers run this process's versions)


def _dask(*args: str, log: Path) -> subprocess.Popen:
    exe = Path(sys.executable).with_name("dask")
    cmd = [str(exe)] if exe.exists() else [shutil.which("dask") or "dask"]
    return subprocess.Popen([*cmd, *args], stdout=log.open("w"), stderr=subprocess.STDOUT, start_new_session=True)


def _stop(p: subprocess.Popen) -> None:
    if p.poll() is None:
        os.killpg(p.pid, signal.SIGTERM)
        try:
            p.wait(timeout=15)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait(timeout=15)


def _scheduler_address(sched_file: Path, proc: subprocess.Popen, log: Path, timeout_s: float = 60.0) -> str:
    """The address in the scheduler's `--scheduler-file`, once the file holds all of it. The scheduler creates the file
    and then writes it, so a file that exists can still be empty or cut short: wait until it parses."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and proc.poll() is None:
        try:
            return json.loads(sched_file.read_text())["address"]
        except (FileNotFoundError, json.JSONDecodeError, KeyError):
            time.sleep(0.1)
    raise AssertionError(f"no scheduler address in {sched_file} after {timeout_s:.0f} s:\n{log.read_text()}")


def test_a_loopback_scheduler_and_worker_give_the_serial_rows(issue, tmp_path):
    """`dask scheduler` and `dask worker` started on 127.0.0.1 (as docs/sweeps.md shows), torn down after."""
    sched_file = tmp_path / "scheduler.json"
    procs = [_dask("scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard", "--scheduler-file",
                   str(sched_file), log=tmp_path / "scheduler.log")]  # fmt: skip
    try:
        address = _scheduler_address(sched_file, procs[0], tmp_path / "scheduler.log")
        assert address.startswith("tcp://127.0.0.1:")
        procs.append(_dask("worker", address, "--nthreads", "1", "--no-nanny", "--host", "127.0.0.1",
                           "--no-dashboard", "--death-timeout", "60", log=tmp_path / "worker.log"))  # fmt: skip
        rows = run_sweep(issue[0], tmp_path / "out", scheduler=address, progress=False, report=False).rows
    finally:
        for p in reversed(procs):
            _stop(p)
    assert _by_id(rows) == _by_id(issue[1])


def test_resume_runs_only_the_missing_runs_and_keeps_finished_rows(client, tiny, serial, tmp_path):
    first = run_sweep(tiny, tmp_path, client=client, limit=3, progress=False, report=False)
    assert (first.ran, len(first.rows)) == (3, 3)
    again = run_sweep(tiny, tmp_path, client=client, resume=True, progress=False, report=False)
    assert (again.ran, again.skipped) == (5, 3)
    assert again.rows[:3] == first.rows  # the finished rows as they were, timing included
    assert _by_id(again.rows) == _by_id(serial)
    nothing = run_sweep(tiny, tmp_path, client=client, resume=True, progress=False, report=False)
    assert nothing.ran == 0 and nothing.rows == again.rows


def test_a_killed_sweep_resumes_with_nothing_lost(client, tmp_path):
    """`mobman sweep` killed (SIGKILL) while runs go on: the table it left is readable, and --resume completes it to
    the rows of a sweep never interrupted. (The killed sweep runs in its own process, --workers 0, which writes the
    table as a cluster's client does.)"""
    path = _write(tmp_path, TINY.replace("[set]", "seeds = 3\n[set]"))
    sweep = spec.load(path)
    whole = run_sweep(sweep, tmp_path / "whole", client=client, progress=False, report=False).rows
    out = tmp_path / "killed"
    proc = subprocess.Popen([sys.executable, "-P", "-m", "mobman_mj.cli", "sweep", str(path), "--workers", "0", "--out",
                             str(out), "--quiet"], start_new_session=True)  # fmt: skip
    table = out / results.FILE_NAME
    try:
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline and proc.poll() is None:
            if table.exists() and pq.read_metadata(table).num_rows >= 2:
                break
            time.sleep(0.02)
        os.killpg(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=30)
    left = pq.read_table(table).num_rows
    assert 2 <= left < len(sweep.runs), "the kill came too late to test anything"
    resumed = run_sweep(sweep, out, client=client, resume=True, progress=False, report=False)
    assert resumed.skipped == left and len(resumed.rows) == len(sweep.runs)
    assert _by_id(resumed.rows) == _by_id(whole)


def test_a_task_whose_worker_dies_is_retried_once_then_recorded_as_failed(client, tmp_path):
    """model_based's seed-1 task kills its worker each time it starts: it runs twice (one retry), then becomes a
    `failed` row; the other runs are not affected. (Last of the tests on the shared cluster: its nannies restart
    the killed workers.)"""
    text = TINY.replace('"initial.theta" = [0.785, 1.29]', "").replace("[set]", "seeds = [0, 1]\n[set]")
    sweep = spec.load(_write(tmp_path, text.replace('"nominal.scale" = [0.7, 1.0]', '"nominal.scale" = [0.7]')))
    attempts = tmp_path / "attempts"

    def dying_task(task: dict) -> dict:
        if task["seed"] == 1 and task["controller"] == "model_based":
            with attempts.open("a") as f:
                f.write("x")
            os._exit(3)
        return execute.run_task(task)

    out = run_sweep(sweep, tmp_path / "out", client=client, task=dying_task, progress=False, report=False)
    by = {(r["controller"], r["seed"]): r for r in out.rows}
    assert attempts.read_text() == "xx"
    assert by[("model_based", 1)]["status"] == "failed" and "KilledWorker" in by[("model_based", 1)]["reason"]
    assert [by[k]["status"] for k in sorted(by) if k != ("model_based", 1)] == ["completed"] * 3


def test_sigterm_ends_a_sweep_with_143_and_its_rows_written(tmp_path):
    """As a batch system stops a job: the finished rows are in the table, the exit status is 128 + SIGTERM."""
    path = _write(tmp_path, TINY.replace("[set]", "seeds = 3\n[set]"))
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-P", "-m", "mobman_mj.cli", "sweep", str(path), "--workers", "0", "--out",
                             str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)  # fmt: skip
    table = out / results.FILE_NAME
    try:
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline and proc.poll() is None:
            if table.exists() and pq.read_metadata(table).num_rows >= 1:
                break
            time.sleep(0.02)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    rows = pq.read_metadata(table).num_rows
    assert proc.returncode == 143, err
    assert f"interrupted: {rows} of 24 runs are in {table}" in err and 1 <= rows < 24


def test_a_run_that_raises_is_an_error_row_and_the_sweep_goes_on(tmp_path):
    """A scene file that a worker cannot open (here: removed after the sweep was validated, as on a worker without
    the shared file system) makes those runs raise; they become `error` rows with the exception as the reason."""
    for name in ("scene_surface.xml", "robot.xml"):
        shutil.copy(resources.models_dir() / name, tmp_path / name)
    scene = tmp_path / "scene_surface.xml"
    text = TINY.replace('"initial.theta" = [0.785, 1.29]', f'scene = ["surface", "{scene}"]')
    sweep = spec.load(_write(tmp_path, text))
    scene.unlink()
    out = run_sweep(sweep, tmp_path / "out", workers=0, progress=False, report=False)
    bad = [r for r in out.rows if r["status"] == "error"]
    assert len(bad) == 4 and all(r["scene"] == str(scene) for r in bad)
    assert all(r["reason"].startswith("ScenarioError: scene: must be") and r["tracking.rms.y"] is None for r in bad)
    assert sum(r["status"] == "completed" for r in out.rows) == 4
    text = report.summary(sweep, out.rows, dims=TWO_LINK)
    assert text.count("- 2 error: ScenarioError: scene") == 2
    assert f"at (nominal.scale, scene) = (0.7, {scene}), (1, {scene})" in text


# --- outputs ----------------------------------------------------------------------------------------------
def test_the_summary_gives_fractions_quantiles_and_abort_points(tiny):
    rows = []
    for i, run in enumerate(tiny.runs):
        ok = run.controller == "model_based" or run.swept["initial.theta"] == 0.785
        rows.append({"run_id": run.run_id, "controller": run.controller, "plant": "mujoco", "seed": 0, **run.swept,
                     "status": "completed" if ok else "aborted", "reason": "" if ok else "theta = 1.31 beyond",
                     "run.simulated_s": 0.3 if ok else 0.12, "tracking.tail_rms.y": float(i),
                     "tracking.tail_rms.theta": 1.0, "tracking.tail_rms.theta1": None,
                     "force.tail_rms_error": 2.0})  # fmt: skip
    text = report.summary(tiny, rows, dims=TWO_LINK)
    plus = next(line for line in text.splitlines() if line.startswith("| adaptive_robust_plus |"))
    # plus completed runs 0 and 4 (theta 0.785): y median 2, p90 3.6, max 4; theta1 has no finite value
    assert plus.split(" | ")[1:7] == ["4", "50%", "2", "0", "0", "2"]
    assert plus.split(" | ")[7:9] == ["3.6", "4"] and "| - | - | - |" in plus
    mb = next(line for line in text.splitlines() if line.startswith("| model_based |"))
    assert mb.split(" | ")[1:3] == ["4", "100%"]
    assert "`adaptive_robust_plus`: 2 of 4 runs did not complete\n\n- 2 aborted at t = 0.12 s: theta = 1.31 beyond\n" \
        "  at (nominal.scale, initial.theta) = (0.7, 1.29), (1, 1.29)\n" in text  # fmt: skip
    assert "`model_based`" not in text.split("## Where")[1]


def test_the_report_writes_the_summary_heatmaps_and_survival_map(tiny, serial, tmp_path):
    files = report.write(tiny, serial, tmp_path, dims=TWO_LINK)
    names = {p.name for p in (tmp_path / "figures").iterdir()}
    assert names == set(report.figure_names(tiny, dims=TWO_LINK))
    assert {"survival.png", "heatmap_tracking.tail_rms.y.png", "heatmap_force.tail_rms_error.png"} <= names
    assert all(p.stat().st_size > 5000 for p in (tmp_path / "figures").iterdir())
    assert "| model_based | 4 | 50% | 2 |" in files["summary"].read_text()


def test_seeds_give_box_plots(tmp_path):
    sweep = spec.load(_write(tmp_path, TINY.replace("[set]", "seeds = 2\n[set]")))
    names = report.figure_names(sweep, dims=TWO_LINK)
    assert "box_tracking.tail_rms.y.png" in names and "heatmap_tracking.tail_rms.y.png" in names


def test_the_progress_line_gives_the_eta_at_the_mean_rate():
    line = execute.progress_line("x", 10, 40, {"completed": 9, "aborted": 1}, 20.0)
    assert line == "sweep x: 10/40 runs (25 %); 9 completed, 1 aborted; elapsed 0m20s, ETA 1m00s"


# --- the command line -------------------------------------------------------------------------------------
def test_mobman_sweep_writes_the_table_and_refuses_to_overwrite_it(tmp_path, capsys):
    path = _write(tmp_path, TINY.replace('"initial.theta" = [0.785, 1.29]', ""))
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--workers", "0", "--out", str(out), "--quiet", "--limit", "1"]) == 1
    assert main(["sweep", str(path), "--workers", "0", "--out", str(out), "--quiet"]) == 2
    assert "--resume" in capsys.readouterr().err
    assert main(["sweep", str(path), "--workers", "0", "--out", str(out), "--resume"]) == 0
    printed = capsys.readouterr().out
    assert "ran 3 runs, 1 already in the table; 4 completed" in printed
    assert (out / "summary.md").is_file() and pq.read_metadata(out / results.FILE_NAME).num_rows == 4


def test_resuming_from_a_table_that_is_not_one_is_exit_2(tmp_path, capsys):
    path = _write(tmp_path, TINY)
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / results.FILE_NAME).write_text("not parquet")
    assert main(["sweep", str(path), "--workers", "0", "--out", str(tmp_path / "out"), "--resume"]) == 2
    err = capsys.readouterr().err
    assert "is not a readable Parquet table" in err and "Traceback" not in err


def test_a_bad_point_is_exit_2_before_anything_runs(tmp_path, capsys):
    path = _write(tmp_path, TINY.replace("[0.785, 1.29]", "[0.785, 1.29, 1.35]").replace(
        '"nominal.scale" = [0.7, 1.0]', '"nominal.scale" = [0.7, 1.0, 0.0]'))  # fmt: skip
    assert main(["sweep", str(path), "--workers", "0", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "nominal.scale" in err and "at the point nominal.scale = 0.0" in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()


def test_bench_sweep_prints_the_speed_up_and_the_overhead(capsys):
    assert main(["bench", "--sweep", "--quick"]) == 0
    out = capsys.readouterr().out
    assert "speed-up of 2 workers over 1" in out and "(target >= 1.8)" in out
    assert "overhead per run" in out and "(target <= 5%)" in out
    for engine in ("mujoco", "ideal"):
        assert f"build per run ({engine} engine" in out and "plant and models reused" in out
