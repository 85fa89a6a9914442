"""The example user law (examples/ndob_law.py), run as a user would: from a copy outside the project."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from helpers import REPO

from mobman_mj.cli import main

EXAMPLES = REPO / "examples"


@pytest.fixture
def user_folder(tmp_path) -> Path:
    """The example law and its scenario copied into a folder of the user's, outside the project."""
    for name in ("ndob_law.py", "ndob.toml"):
        shutil.copy(EXAMPLES / name, tmp_path / name)
    return tmp_path


def test_example_law_runs_from_its_own_scenario_file(user_folder, monkeypatch, capsys):
    monkeypatch.chdir(user_folder)
    rc = main(["run", "ndob.toml", "--duration", "0.3", "--no-record", "--out", "run"])
    out = capsys.readouterr().out
    assert rc == 0, out
    m = json.loads((user_folder / "run" / "metrics.json").read_text())
    assert m["controller"] == "ndob_computed_torque" and m["status"] == "completed"
    assert m["run"]["steps"] == 300


def test_example_law_on_another_scenario_from_the_command_line(user_folder, monkeypatch, capsys):
    """``--controller file.py:Name`` is relative to the current folder; its gains are the law's defaults."""
    monkeypatch.chdir(user_folder)
    rc = main(["run", "payload", "--controller", "ndob_law.py:NDOBComputedTorque", "--duration", "0.2",
               "--no-record", "--out", "run"])  # fmt: skip
    assert rc == 0, capsys.readouterr()
    assert json.loads((user_folder / "run" / "metrics.json").read_text())["controller"] == "ndob_computed_torque"


def test_a_misspelt_gain_of_the_example_law_is_exit_2_naming_the_key(user_folder, monkeypatch, capsys):
    monkeypatch.chdir(user_folder)
    text = (user_folder / "ndob.toml").read_text().replace("K_vel = ", "K_veel = ")
    (user_folder / "ndob.toml").write_text(text)
    assert main(["run", "ndob.toml", "--duration", "0.01", "--no-record"]) == 2
    err = capsys.readouterr().err
    assert "gains.ndob_computed_torque.K_veel: unknown gain" in err and "K_vel" in err and "Traceback" not in err


def test_a_bad_value_of_the_example_law_is_exit_2_naming_the_key(user_folder, monkeypatch, capsys):
    monkeypatch.chdir(user_folder)
    text = (user_folder / "ndob.toml").read_text().replace("observer = [100.0, 100.0, 100.0]", 'observer = "fast"')
    (user_folder / "ndob.toml").write_text(text)
    assert main(["run", "ndob.toml", "--duration", "0.01", "--no-record"]) == 2
    assert "gains.ndob_computed_torque.observer" in capsys.readouterr().err


def test_the_example_law_uses_only_the_public_interface():
    """The file imports from mobman_mj's top level only (what a user outside the package can rely on)."""
    src = (EXAMPLES / "ndob_law.py").read_text()
    imports = [line for line in src.splitlines() if line.startswith(("import ", "from "))]
    public = "from mobman_mj import Controller, Gains, dot, gain, matvec, spd_inverse"
    assert [i for i in imports if "mobman_mj" in i] == [public]


def test_the_example_laws_reports_reach_the_rows_and_the_recording(user_folder, monkeypatch):
    """A law's declared reports (here d_hat (3,)) land in the rows' ``reports`` column and in the recording."""
    from rerun.chunk import RrdReader

    from mobman_mj import scenario as scn
    from mobman_mj.runner import run_scenario

    monkeypatch.chdir(user_folder)
    sc = scn.load(user_folder / "ndob.toml")
    res = run_scenario(sc, "ndob_law.py:NDOBComputedTorque", out_dir=user_folder / "rec", duration_s=0.2,
                       figures=False)  # fmt: skip
    reports = res.traj.reports
    assert reports.shape == (200, 3) and np.isfinite(reports).all() and np.abs(reports).max() > 0
    store = RrdReader(res.files["recording"]).stream().collect()
    assert "/plots/reports/d_hat" in {str(p) for p in store.schema().entity_paths()}


def test_the_residual_search_example_runs_at_a_tiny_size(capsys):
    """examples/residual_search.py (cross-entropy search over a linear residual on the seed's law, environments in
    parallel) at a tiny size: it prints the law's return and tail RMS, the search's, and the improvement."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("residual_search", EXAMPLES / "residual_search.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert mod.main(["--iterations", "1", "--population", "2", "--envs", "2", "--duration", "0.2"]) == 0
    out = capsys.readouterr().out
    assert "adaptive_robust alone: return -" in out and "tail RMS y" in out and "force tail RMS error" in out
    assert "iteration 1/1: best return" in out and "improvement: return" in out
