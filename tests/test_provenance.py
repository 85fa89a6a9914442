"""Provenance (mobman_mj.provenance): the resolved scenario saved beside a run and read back equal, the provenance
section of metrics.json with its hashes, a law file's hash, the recording's properties, a sweep table's metadata
and replay columns, and what ``differences`` names."""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import json
import shutil
import subprocess
from importlib import metadata
from pathlib import Path

import pyarrow.parquet as pq
import pytest
from rerun.chunk import RrdReader

from mobman_mj import baseline, overrides, provenance
from mobman_mj import scenario as scn
from mobman_mj.cli import main
from mobman_mj.metrics import SCHEMA_VERSION
from mobman_mj.runner import run_scenario
from mobman_mj.sweep import results, spec
from mobman_mj.sweep.execute import run_sweep

REPO = Path(__file__).resolve().parent.parent
LAW = REPO / "examples" / "ndob_law.py"
SHORT = {"duration_s": 0.1, "figures": False, "keep_rows": False}


def sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def cli(argv: list[str], capsys) -> int:
    rc = main(argv)
    err = capsys.readouterr().err
    assert "Traceback" not in err, err
    return rc


# --- scenario.toml: load(write(sc)) == sc ---------------------------------------------------------------------------
def _round_trip(sc: scn.Scenario, folder: Path) -> scn.Scenario:
    path = folder / "scenario.toml"
    text = scn.write(sc, path)
    assert path.read_bytes() == text.encode("utf-8")
    back = scn.load(path)
    assert back.source == str(path)
    assert scn.dumps(back) == text  # a fixpoint: the saved file written again is the same bytes (the same hash)
    return dataclasses.replace(back, source=sc.source)


@pytest.mark.parametrize("name", sorted(scn.shipped()))
def test_every_shipped_scenario_reads_back_equal(name, tmp_path):
    sc = scn.load(scn.shipped()[name])
    assert _round_trip(sc, tmp_path) == sc


def test_an_overridden_scenario_reads_back_equal(tmp_path):
    base = scn.resolve("paper")
    changes = {"nominal.scale": 1.3, "disturbance.sin_amp[0]": 2.0, "gains.adaptive_robust.gamma": 7.5,
               "plant.payload_kg": 0.25, "reference.lambda_step_time_s": float("inf"), "seed": 4}  # fmt: skip
    sc = overrides.apply(scn.to_dict(base), changes, source=base.source)
    assert sc.nominal.scale == 1.3 and sc.gains["adaptive_robust"]["gamma"] == 7.5
    assert _round_trip(sc, tmp_path) == sc


def test_a_tiago_scenario_reads_back_equal(tmp_path):
    base = scn.resolve("tiago_table")
    sc = base.with_overrides(duration_s=0.5, tail_start_s=-1.0, initial={**scn.to_dict(base)["initial"], "x": 0.01})
    assert sc.robot == "tiago"
    assert _round_trip(sc, tmp_path) == sc


def test_relative_paths_are_written_absolute(tmp_path):
    """A file law (and an MJCF scene) named relative to the scenario file are written as absolute paths, so that
    the saved file means the same from its own folder."""
    sc = scn.load(REPO / "examples" / "ndob.toml")
    assert sc.controllers[0] == "ndob_law.py:NDOBComputedTorque"
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    back = _round_trip(sc, elsewhere)
    assert back.controllers[0] == f"{LAW}:NDOBComputedTorque"
    assert back == scn.with_absolute_paths(sc) and back.controllers[1:] == sc.controllers[1:]


# --- a run's provenance -----------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def cli_run(tmp_path_factory):
    """`mobman run` with --set, --seed, --duration and --plant: its folder and metrics.json."""
    out = tmp_path_factory.mktemp("cli") / "run"
    argv = ["run", "paper", "--controller", "pd", "--duration", "0.1", "--seed", "3", "--plant", "ideal",
            "--set", "nominal.scale=1.2", "--no-record", "--no-figures", "--quiet", "--out", str(out)]  # fmt: skip
    assert main(argv) == 0
    return out, argv, json.loads((out / "metrics.json").read_text())


def test_the_rows_carry_the_provenance_as_metadata(tmp_path):
    """rows.parquet's schema metadata holds the same provenance as the run's metrics.json."""
    from mobman_mj.rows import metadata_of, read_rows

    out = tmp_path / "run"
    argv = ["run", "paper", "--controller", "pd", "--duration", "0.05", "--rows", "--no-record", "--no-figures",
            "--quiet", "--out", str(out)]  # fmt: skip
    assert main(argv) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert metadata_of(read_rows(out / "rows.parquet"))["provenance"] == m["provenance"]


def test_a_run_saves_its_resolved_scenario(cli_run):
    out = cli_run[0]
    sc = scn.load(out / "scenario.toml")
    assert (sc.duration_s, sc.seed, sc.plant.engine, sc.nominal.scale) == (0.1, 3, "ideal", 1.2)
    base = scn.resolve("paper")
    assert sc == dataclasses.replace(
        overrides.apply(scn.to_dict(base), {"nominal.scale": 1.2, "duration_s": 0.1, "seed": 3, "plant.engine":
                        "ideal"}, source=base.source), source=str(out / "scenario.toml"))  # fmt: skip


def test_the_provenance_section_and_its_hashes(cli_run):
    out, argv, m = cli_run
    assert m["schema_version"] == SCHEMA_VERSION
    p = m["provenance"]  # (valid: every write is checked against metrics.SCHEMA)
    assert p["scenario"] == {"file": "scenario.toml", "sha256": sha256(out / "scenario.toml"),
                             "source": str(scn.shipped()["paper"])}  # fmt: skip
    assert p["law"] == {"spec": "pd", "name": "pd", "kind": "builtin", "module": None, "file": None, "sha256": None}
    assert p["seed"] == 3 == m["seed"]
    assert p["command"]["entry"] == "cli" and p["command"]["argv"] == ["mobman", *argv]
    assert "run_scenario(" in p["command"]["call"] and "seed=3" in p["command"]["call"]
    dists = {"mujoco": "mujoco", "pin": "pin", "numpy": "numpy", "numba": "numba", "rerun": "rerun-sdk"}
    for k, dist in dists.items():
        assert p["versions"][k] == metadata.version(dist)
    assert {k: p["versions"][k] for k in ("mujoco", "pin", "numpy", "python")} == {
        k: m["versions"][k] for k in ("mujoco", "pin", "numpy", "python")}  # fmt: skip
    assert p["mobman_mj"]["version"] == m["versions"]["mobman_mj"]
    assert p["cpu"]["model"]
    if Path("/proc/cpuinfo").is_file():
        assert set(m["determinism"]["cpu_flags"].split()) <= set(p["cpu"]["flags"].split())


def test_the_git_commit_of_a_checkout(cli_run):
    commit = p_commit = cli_run[2]["provenance"]["mobman_mj"]["git_commit"]
    import mobman_mj

    if REPO not in Path(mobman_mj.__file__).resolve().parents:  # an installed wheel (make test-latest): no checkout
        assert p_commit is None and cli_run[2]["provenance"]["mobman_mj"]["git_dirty"] is None
        return
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=REPO, capture_output=True, text=True, check=True)
    except (OSError, subprocess.CalledProcessError):
        assert p_commit is None
        return
    assert commit == head.stdout.strip()
    assert isinstance(cli_run[2]["provenance"]["mobman_mj"]["git_dirty"], bool)


def test_not_a_checkout_or_no_git_gives_null(monkeypatch):
    monkeypatch.setattr(provenance, "_git", lambda args, cwd: None)
    provenance.git_state.cache_clear()
    try:
        assert provenance.mobman_info()["git_commit"] is None and provenance.mobman_info()["git_dirty"] is None
    finally:
        monkeypatch.undo()
        provenance.git_state.cache_clear()


def test_a_library_call_records_the_call(tmp_path):
    res = run_scenario(scn.resolve("paper"), "pd", out_dir=tmp_path, record=False, **SHORT)
    cmd = res.metrics["provenance"]["command"]
    assert cmd["entry"] == "library" and cmd["call"].startswith("mobman_mj.runner.run_scenario(")
    assert "duration_s=0.1" in cmd["call"]
    assert res.scenario_toml.encode() == (tmp_path / "scenario.toml").read_bytes()


def test_a_run_without_a_folder_still_hashes_its_scenario():
    res = run_scenario(scn.resolve("paper"), "pd", record=False, **SHORT)
    s = res.metrics["provenance"]["scenario"]
    assert s["file"] is None and s["sha256"] == hashlib.sha256(res.scenario_toml.encode()).hexdigest()


def test_provenance_does_not_change_a_metric_nor_the_baselines_view(tmp_path):
    """The baseline comparison reads only its KEYS: provenance and the saved scenario are not among them."""
    res = run_scenario(scn.resolve("paper"), "pd", out_dir=tmp_path, record=False, **SHORT)
    edited = copy.deepcopy(res.metrics)
    edited["provenance"]["versions"]["mujoco"] = "0.0.0"
    edited["provenance"]["scenario"]["sha256"] = "f" * 64
    assert baseline.extract(edited) == baseline.extract(res.metrics)
    assert not any(k.startswith("provenance") for k in baseline.extract(res.metrics))


def test_a_file_law_is_hashed_and_the_hash_follows_the_file(tmp_path):
    law = tmp_path / "law.py"
    shutil.copy(LAW, law)
    sc = scn.resolve("paper")
    first = run_scenario(sc, f"{law}:NDOBComputedTorque", out_dir=tmp_path / "a", record=False, **SHORT)
    p = first.metrics["provenance"]["law"]
    assert p == {"spec": f"{law}:NDOBComputedTorque", "name": "ndob_computed_torque", "kind": "file", "module": None,
                 "file": str(law.resolve()), "sha256": sha256(law)}  # fmt: skip
    law.write_text(law.read_text() + "\n# an edit\n")
    second = run_scenario(sc, f"{law}:NDOBComputedTorque", out_dir=tmp_path / "b", record=False, **SHORT)
    q = second.metrics["provenance"]["law"]
    assert q["sha256"] == sha256(law) != p["sha256"]
    found = provenance.differences(first.metrics["provenance"], second.metrics["provenance"])
    assert [d.field for d in found] == ["law.sha256"]
    assert str(found[0]) == f"law file law.py: sha256 {p['sha256']} recorded, {q['sha256']} now"


def test_a_module_law_hashes_its_module_file(tmp_path, monkeypatch):
    shutil.copy(LAW, tmp_path / "prov_test_law_module.py")
    monkeypatch.syspath_prepend(str(tmp_path))
    res = run_scenario(scn.resolve("paper"), "prov_test_law_module:NDOBComputedTorque", record=False, **SHORT)
    p = res.metrics["provenance"]["law"]
    assert (p["kind"], p["module"]) == ("module", "prov_test_law_module")
    assert p["file"] == str((tmp_path / "prov_test_law_module.py").resolve()) and p["sha256"] == sha256(LAW)


# --- the recording ----------------------------------------------------------------------------------------------------
def test_the_recording_carries_the_provenance_as_properties(tmp_path):
    res = run_scenario(scn.resolve("paper"), "pd", out_dir=tmp_path, record=True, **SHORT)
    props = {}
    for c in RrdReader(tmp_path / "recording.rrd").stream().collect().stream():
        path = c.entity_path.lstrip("/")
        if path.startswith("__properties/"):
            row = c.to_record_batch().to_pylist()[-1]
            props[path.removeprefix("__properties/")] = {k: v[0] for k, v in row.items() if isinstance(v, list)}
    prov = res.metrics["provenance"]
    assert json.loads(props["provenance"]["json"]) == prov
    assert props["provenance_versions"]["mujoco"] == prov["versions"]["mujoco"]
    assert props["provenance_scenario"]["sha256"] == sha256(tmp_path / "scenario.toml")
    assert props["provenance_law"]["name"] == "pd" and props["provenance_seed"]["value"] == "0"


# --- a sweep ----------------------------------------------------------------------------------------------------------
TINY = """
name = "tiny"
scenario = "paper"
controllers = ["pd", "law.py:NDOBComputedTorque"]
seeds = [0, 2]
[set]
duration_s = 0.1
"""


@pytest.fixture(scope="module")
def sweep_out(tmp_path_factory):
    folder = tmp_path_factory.mktemp("sweep")
    shutil.copy(LAW, folder / "law.py")
    (folder / "sweep.toml").write_text(TINY)
    sweep = spec.load(folder / "sweep.toml")
    out = run_sweep(sweep, folder / "out", workers=0, limit=3, progress=False, report=False)
    return folder, sweep, out


def test_the_sweep_table_carries_the_provenance_as_metadata(sweep_out):
    folder, sweep, out = sweep_out
    latest, earlier = provenance.from_parquet_metadata(pq.read_schema(out.table).metadata)
    assert earlier == []
    assert latest["sweep"] == {"file": str(folder / "sweep.toml"), "sha256": sha256(folder / "sweep.toml"),
                               "name": "tiny"}  # fmt: skip
    assert latest["laws"]["pd"]["kind"] == "builtin"
    ndob = latest["laws"]["ndob_computed_torque"]
    assert (ndob["kind"], ndob["sha256"]) == ("file", sha256(folder / "law.py"))
    assert latest["versions"] == provenance.package_versions() and latest["cpu"] == provenance.cpu()
    assert provenance.differences(latest, provenance.sweep_provenance(sweep)) == []


def test_each_row_carries_its_resolved_scenario(sweep_out, tmp_path):
    """Each row's scenario_toml is the text the run hashed (its metrics' provenance), and replays it: loaded, it
    names the row's law, seed and plant, and running it gives the row's metrics."""
    _, sweep, out = sweep_out
    runs = {r.run_id: r for r in sweep.runs}
    for row in out.rows:
        text = row["scenario_toml"]
        assert row["scenario_sha256"] == hashlib.sha256(text.encode()).hexdigest()
        (tmp_path / "replay.toml").write_text(text)
        sc = scn.load(tmp_path / "replay.toml")
        law = runs[row["run_id"]].law
        assert (list(sc.controllers), sc.seed, sc.plant.engine) == ([law], row["seed"], row["plant"])
        again = run_scenario(sc, sc.controllers[0], record=False, figures=False, keep_rows=False)
        assert again.metrics["provenance"]["scenario"]["sha256"] == row["scenario_sha256"]
        assert again.metrics["tracking"]["rms"]["y"] == row["tracking.rms.y"]


def test_a_resumed_sweep_keeps_the_earlier_sessions_provenance(sweep_out, tmp_path):
    _, sweep, out = sweep_out
    table = tmp_path / "out"
    shutil.copytree(out.out_dir, table)
    again = run_sweep(sweep, table, workers=0, resume=True, limit=1, progress=False, report=False)
    latest, earlier = provenance.from_parquet_metadata(results.read_metadata(again.table))
    first, _ = provenance.from_parquet_metadata(results.read_metadata(out.table))
    assert earlier == [first] and latest["command"]["call"].count("resume=True") == 1
    assert len(again.rows) == len(out.rows) + 1


# --- differences ------------------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def recorded():
    res = run_scenario(scn.resolve("paper"), "pd", record=False, **SHORT)
    return res.metrics["provenance"]


def test_nothing_differs_from_itself(recorded):
    assert provenance.differences(recorded, copy.deepcopy(recorded)) == []


@pytest.mark.parametrize(
    ("path", "value", "words"),
    [
        ("versions.mujoco", "9.9.9", "mujoco {old} recorded, 9.9.9 here"),
        ("versions.numba", "0.1.0", "numba {old} recorded, 0.1.0 here"),
        ("versions.rerun", "0.99.0", "rerun {old} recorded, 0.99.0 here"),
        ("versions.python", "3.99.0", "python {old} recorded, 3.99.0 here"),
        ("mobman_mj.version", "9.0.0", "mobman_mj {old} recorded, 9.0.0 here"),
        ("mobman_mj.git_commit", "a" * 40, "mobman_mj commit {old_none} recorded, " + "a" * 40 + " here"),
        ("cpu.model", "Some Other CPU", "CPU model {old} recorded, Some Other CPU here"),
        ("cpu.flags", "sse2 avx512f", "CPU flags differ"),
        ("law.sha256", "b" * 64, "law.sha256: none recorded, " + "b" * 64 + " now"),
        ("scenario.sha256", "c" * 64, "scenario: sha256 {old} recorded, " + "c" * 64 + " now"),
    ],
)
def test_differences_names_each_edited_field(recorded, path, value, words):
    current = copy.deepcopy(recorded)
    *parents, last = path.split(".")
    node = current
    for p in parents:
        node = node[p]
    old = node[last]
    node[last] = value
    found = provenance.differences(recorded, current)
    assert [d.field for d in found] == [path]
    assert (found[0].recorded, found[0].current) == (old, value)
    assert words.format(old=old, old_none="none" if old is None else old) in str(found[0])


def test_differences_of_a_missing_law_and_a_missing_version(recorded):
    current = copy.deepcopy(recorded)
    del current["law"], current["versions"]["pin"]
    fields = [d.field for d in provenance.differences(recorded, current)]
    assert fields == ["versions.pin", "law"]
