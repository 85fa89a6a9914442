"""The `mobman` command line as a user runs it: list, run, compare, and their outputs."""

from __future__ import annotations

import json

import pytest

from mobman_mj import controllers
from mobman_mj import scenario as scn
from mobman_mj.cli import main
from mobman_mj.figures import FIGURE_NAMES


def test_list_names_every_scenario_and_controller(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    for name in [*scn.shipped(), *controllers.registered()]:
        assert f"  {name} " in out, name


def test_run_writes_metrics_recording_and_figures(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", "wall", "--controller", "adaptive_robust_plus", "--duration", "0.3", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "adaptive_robust_plus: completed" in printed and "rerun " in printed
    m = json.loads((out / "metrics.json").read_text())
    assert (m["scenario"], m["controller"], m["status"], m["run"]["steps"]) == ("wall", "adaptive_robust_plus",
                                                                                "completed", 300)  # fmt: skip
    assert (out / "recording.rrd").stat().st_size > 0
    assert {p.name for p in (out / "figures").iterdir()} >= {"tracking.png", "force.png", "torques.png"}


def test_run_exits_1_when_the_run_aborts(tmp_path, capsys):
    """pd on the paper scenario reaches the tan(theta) guard at 4.68 s."""
    out = tmp_path / "pd"
    assert main(["run", "paper", "--controller", "pd", "--duration", "6", "--no-record", "--out", str(out)]) == 1
    assert "ABORTED at 4.6" in capsys.readouterr().out
    m = json.loads((out / "metrics.json").read_text())
    assert m["status"] == "aborted" and "theta" in m["reason"]


def test_compare_writes_each_run_the_overlays_and_the_table(tmp_path, capsys):
    out = tmp_path / "cmp"
    argv = ["compare", "paper", "--controllers", "adaptive_robust,model_based", "--duration", "0.5", "--out", str(out)]
    assert main([*argv, "--no-record", "--quiet"]) == 0
    assert capsys.readouterr().out == ""
    for c in ("adaptive_robust", "model_based"):
        assert (out / c / "metrics.json").is_file()
        assert not (out / c / "recording.rrd").exists()
    assert {p.name for p in (out / "figures").iterdir()} == set(FIGURE_NAMES)
    table = (out / "comparison.md").read_text()
    assert "| adaptive_robust | completed |" in table and "| model_based | completed |" in table


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["run", "paper", "--duration", "-1"], "must be > 0 s"),
        (["run", "paper", "--seed", "x"], "whole number"),
        (["compare", "paper", "--controllers", ","], "must name at least one controller"),
        (["compare", "paper", "--controllers", "adaptive_robust,mpc", "--duration", "0.1"], "unknown controller"),
        (["run", "nowhere"], "unknown scenario 'nowhere'"),
    ],
)
def test_bad_command_lines_are_clear_errors(tmp_path, capsys, argv, words):
    with pytest.raises(SystemExit) as info:
        code = main([*argv, "--out", str(tmp_path / "o")])
        raise SystemExit(code)
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert words in err and "Traceback" not in err
