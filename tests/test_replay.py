"""``mobman replay``: a run, each run of a comparison and a sweep's run replay identical; what the numbers follow
(a version, the law file, the saved scenario) refuses a replay unless forced; a forced one reports where the numbers
part (the first metric and the first row); the machine's facts do not refuse; bad input is exit 2 naming it."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import mujoco
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from mobman_mj import provenance, replay
from mobman_mj.cli import main

REPO = Path(__file__).resolve().parent.parent
LAW = REPO / "examples" / "ndob_law.py"
SHORT = ["--duration", "0.2", "--no-record", "--no-figures", "--quiet"]

# 2 runs of pd, 0.2 s each
SWEEP = """
name = "tiny_replay"
scenario = "paper"
controllers = ["pd"]
[set]
duration_s = 0.2
[grid]
"nominal.scale" = [0.7, 1.0]
"""


@pytest.fixture(scope="module")
def recorded(tmp_path_factory) -> dict[str, Path]:
    """A run with rows, one without, and a comparison of two laws with rows (each run once per module)."""
    root = tmp_path_factory.mktemp("recorded")
    assert main(["run", "paper", "--controller", "pd", *SHORT, "--rows", "--out", str(root / "rows")]) == 0
    assert main(["run", "paper", "--controller", "pd", *SHORT, "--out", str(root / "plain")]) == 0
    argv = ["compare", "paper", "--controllers", "pd,model_based", *SHORT, "--rows", "--out", str(root / "cmp")]
    assert main(argv) == 0
    return {"rows": root / "rows", "plain": root / "plain", "cmp": root / "cmp"}


@pytest.fixture
def run(recorded, tmp_path) -> Path:
    """A copy of the run with rows, to edit."""
    return Path(shutil.copytree(recorded["rows"], tmp_path / "run"))


def _edit_metrics(folder: Path, path: str, value) -> None:
    doc = json.loads((folder / "metrics.json").read_text())
    *parents, last = path.split(".")
    node = doc
    for p in parents:
        node = node[p]
    node[last] = value
    (folder / "metrics.json").write_text(json.dumps(doc, indent=2))


def _files(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()}


# --- identical ------------------------------------------------------------------------------------------------------
def test_a_run_replays_identical_row_by_row_and_exits_0(run, capsys):
    before = _files(run)
    assert main(["replay", str(run)]) == 0
    out = capsys.readouterr().out
    assert f"{run}: identical (the resolved scenario, metrics.json and rows.parquet, bit for bit" in out
    assert _files(run) == before  # the original untouched
    # written as the original was: rows, no recording, no figures
    assert {p.name for p in (run / "replay").iterdir()} == {"scenario.toml", "metrics.json", "rows.parquet"}
    assert (run / "replay" / "scenario.toml").read_bytes() == (run / "scenario.toml").read_bytes()


def test_a_run_without_rows_compares_its_metrics_and_writes_none(recorded, tmp_path, capsys):
    plain = Path(shutil.copytree(recorded["plain"], tmp_path / "plain"))
    out = tmp_path / "elsewhere"
    assert main(["replay", str(plain), "--out", str(out)]) == 0
    assert (
        f"{plain}: identical (the resolved scenario, metrics.json, bit for bit; the replay is in {out})"
        in capsys.readouterr().out
    )
    assert {p.name for p in out.iterdir()} == {"scenario.toml", "metrics.json"} and not (plain / "replay").exists()


def test_every_run_of_a_comparison_replays_one_line_each(recorded, tmp_path, capsys):
    cmp = Path(shutil.copytree(recorded["cmp"], tmp_path / "cmp"))
    assert main(["replay", str(cmp)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split(":")[0] for line in lines] == [str(cmp / "model_based"), str(cmp / "pd")]
    assert all("identical" in line for line in lines)
    assert (cmp / "pd" / "replay" / "rows.parquet").is_file()
    # one of its runs by its folder, and --out keeps the comparison's layout
    assert main(["replay", str(cmp / "model_based"), "--quiet"]) == 0
    assert main(["replay", str(cmp), "--out", str(tmp_path / "again"), "--quiet"]) == 0
    assert capsys.readouterr().out == ""
    assert {p.name for p in (tmp_path / "again").iterdir()} == {"model_based", "pd"}


def test_the_machine_is_no_reason_to_refuse_and_another_commit_is_a_warning(run, capsys):
    prov = json.loads((run / "metrics.json").read_text())["provenance"]
    _edit_metrics(run, "provenance.cpu.model", "Some Other CPU")
    _edit_metrics(run, "provenance.cpu.flags", "sse2")
    _edit_metrics(run, "provenance.mobman_mj.git_commit", "a" * 40)
    assert main(["replay", str(run)]) == 0
    out, err = capsys.readouterr()
    assert "identical" in out and "CPU" not in err
    assert (
        f"warning: {run}: mobman_mj commit {'a' * 40} recorded, {prov['mobman_mj']['git_commit'] or 'none'} here" in err
    )
    effects = {d.field: replay.effect(d) for d in replay.check(replay.targets(run)[0]).warns}
    assert effects["mobman_mj.git_commit"] == "warn"


# --- what the numbers follow: refused, or forced ----------------------------------------------------------------------
def test_another_mujoco_version_is_refused_naming_both_and_force_runs_it(run, capsys):
    _edit_metrics(run, "provenance.versions.mujoco", "0.0.1")
    assert main(["replay", str(run)]) == 2
    err = capsys.readouterr().err
    assert f"mujoco 0.0.1 recorded, {mujoco.__version__} here" in err and "--force" in err
    assert "Traceback" not in err and not (run / "replay").exists()
    assert main(["replay", str(run), "--force"]) == 0  # (the same engine in truth: the numbers agree)
    out, err = capsys.readouterr()
    assert "identical" in out and f"--force: {run}: replayed although mujoco 0.0.1 recorded" in err


def test_an_edited_law_file_is_refused_naming_both_hashes_and_force_reports_the_difference(tmp_path, capsys):
    law = tmp_path / "law.py"
    shutil.copy(LAW, law)
    folder = tmp_path / "ndob"
    # the original run in a process of its own: this one then imports the edited file, as a later session would
    argv = ["run", "paper", "--controller", f"{law}:NDOBComputedTorque", *SHORT, "--rows", "--out", str(folder)]
    proc = subprocess.run([sys.executable, "-m", "mobman_mj.cli", *argv], capture_output=True, text=True, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    old = provenance.sha256_file(law)
    text = law.read_text()
    edited = text.replace("K_f: float = gain(0.5,", "K_f: float = gain(0.8,")
    assert edited != text
    law.write_text(edited)
    new = provenance.sha256_file(law)
    assert main(["replay", str(folder)]) == 2
    err = capsys.readouterr().err
    assert f"law file law.py: sha256 {old} recorded, {new} now" in err and "Traceback" not in err
    assert main(["replay", str(folder), "--force"]) == 1
    out, err = capsys.readouterr()
    assert "--force" in err and "law file law.py" in err
    assert f"{folder}: differs from its replay in {folder / 'replay'}" in out
    assert "first metric difference: " in out and "(recorded) != " in out and "first row difference: step " in out


def test_an_edited_scenario_toml_is_refused_and_forced_it_differs_at_its_end(run, capsys):
    saved = run / "scenario.toml"
    old = provenance.sha256_file(saved)
    saved.write_text(saved.read_text().replace("duration_s = 0.2\n", "duration_s = 0.1\n"))
    assert main(["replay", str(run)]) == 2
    err = capsys.readouterr().err
    assert f"scenario: sha256 {old} recorded, {provenance.sha256_file(saved)} now" in err
    assert main(["replay", str(run), "--force"]) == 1
    out = capsys.readouterr().out
    assert "first metric difference: run.duration_s: 0.2 (recorded) != 0.1 (replay)" in out
    assert "first row difference: step 100 (t = 0.1" in out and "None (replay)" in out


def test_rows_are_compared_row_by_row_and_the_first_row_time_is_printed(run, capsys):
    """The recorded rows changed at step 123 (metrics kept): the replay names that row and its time."""
    path = run / "rows.parquet"
    f = pq.ParquetFile(path)
    table, meta = f.read(), f.metadata.metadata
    v = table.column("tau/wheel_L").to_numpy().copy()
    v[123] += 1.0
    i = table.column_names.index("tau/wheel_L")
    pq.write_table(table.set_column(i, table.schema.field(i), pa.array(v)).replace_schema_metadata(meta), path)
    assert main(["replay", str(run)]) == 1
    out = capsys.readouterr().out
    assert "first row difference: step 123 (t = 0.123" in out and "tau/wheel_L" in out
    assert "first metric difference" not in out


# --- a sweep's run ----------------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def sweeps(tmp_path_factory) -> dict[str, Path]:
    """The tiny sweep, with each run's rows and without."""
    root = tmp_path_factory.mktemp("sweeps")
    (root / "tiny.toml").write_text(SWEEP)
    for name, extra in (("rows", ["--rows"]), ("table", [])):
        argv = ["sweep", str(root / "tiny.toml"), "--workers", "0", "--quiet", "--out", str(root / name), *extra]
        assert main(argv) == 0
    return {"rows": root / "rows", "table": root / "table"}


def _ids(folder: Path) -> list[str]:
    return pq.read_table(folder / "results.parquet").column("run_id").to_pylist()


@pytest.mark.parametrize("kind", ["rows", "table"])
def test_a_sweeps_run_replays_identical_to_its_row_and_its_run_folder(sweeps, tmp_path, kind, capsys):
    sweep = Path(shutil.copytree(sweeps[kind], tmp_path / kind))
    run_id = _ids(sweep)[1]
    assert main(["replay", str(sweep), "--run", run_id]) == 0
    out = capsys.readouterr().out
    compared = "the resolved scenario, its row of results.parquet" + (
        f", runs/{run_id}/metrics.json and rows.parquet" * (kind == "rows")
    )
    assert f"{sweep} --run {run_id}: identical ({compared}, bit for bit" in out
    assert (sweep / "replay" / run_id / "metrics.json").is_file()
    assert (sweep / "replay" / run_id / "rows.parquet").is_file() == (kind == "rows")


def test_a_sweep_row_that_differs_names_its_column(sweeps, tmp_path, capsys):
    sweep = Path(shutil.copytree(sweeps["table"], tmp_path / "sweep"))
    path = sweep / "results.parquet"
    table = pq.read_table(path)
    run_id = table.column("run_id")[0].as_py()
    v = table.column("tracking.rms.y").to_pylist()
    recorded, v[0] = v[0], v[0] * 2
    i = table.column_names.index("tracking.rms.y")
    pq.write_table(table.set_column(i, table.schema.field(i), pa.array(v)), path)
    assert main(["replay", str(sweep), "--run", run_id]) == 1
    out = capsys.readouterr().out
    assert "against its row of results.parquet:" in out
    assert f"first metric difference: tracking.rms.y: {recorded * 2!r} (recorded) != {recorded!r} (replay)" in out


def test_an_unknown_run_id_lists_valid_ones(sweeps, capsys):
    assert main(["replay", str(sweeps["table"]), "--run", "0123456789abcdef"]) == 2
    err = capsys.readouterr().err
    assert "--run 0123456789abcdef: no such run in" in err and all(i in err for i in _ids(sweeps["table"]))
    assert main(["replay", str(sweeps["table"])]) == 2
    err = capsys.readouterr().err
    assert "is a sweep's folder: name one of its runs with --run RUN_ID (e.g. " in err and "Traceback" not in err


# --- bad input --------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("case", "words"),
    [
        ("no_folder", "no such folder"),
        ("empty_folder", "not a run's folder (no metrics.json), a comparison's (no comparison.md) nor a sweep's"),
        ("bad_json", "metrics.json: not valid JSON"),
        ("no_provenance", "metrics.json: no provenance (schema_version 1"),
        ("no_scenario", "scenario.toml: no such file"),
        ("run_without_sweep", "--run 0123456789abcdef: applies to a sweep's folder"),
        ("out_is_the_run", "is the recorded run's folder; a replay never overwrites it"),
        ("empty_out", "--out: must be a folder path"),
    ],
)
def test_bad_input_is_exit_2_naming_it(run, tmp_path, capsys, case, words):
    argv = ["replay", str(run)]
    if case == "no_folder":
        argv[1] = str(tmp_path / "nowhere")
    elif case == "empty_folder":
        (tmp_path / "empty").mkdir()
        argv[1] = str(tmp_path / "empty")
    elif case == "bad_json":
        (run / "metrics.json").write_text("{")
    elif case == "no_provenance":
        doc = json.loads((run / "metrics.json").read_text())
        del doc["provenance"]
        doc["schema_version"] = 1  # as an old run's
        (run / "metrics.json").write_text(json.dumps(doc))
    elif case == "no_scenario":
        (run / "scenario.toml").unlink()
    elif case == "run_without_sweep":
        argv += ["--run", "0123456789abcdef"]
    elif case == "out_is_the_run":
        argv += ["--out", str(run / ".")]
    elif case == "empty_out":
        argv += ["--out", ""]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert words in err and "Traceback" not in err
    assert not (run / "replay").exists()
