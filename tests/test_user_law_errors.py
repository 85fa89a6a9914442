"""A user's law fails as the user's, and nothing a run would ignore is accepted silently (docs/user-law-errors.md).

Each failure kind of a user's law (an exception in ``__init__``, ``reset`` or ``law``, a wrong return, SystemExit,
``Gains = 5``) ends `mobman run` with exit 1, metrics.json of status aborted, and a message naming the law's file
and line; a traceback only with --debug. Before, each was "internal error ... (a bug: please report it)", exit 3
(or 7 for sys.exit(7)), and some wrote no metrics.json.
"""

from __future__ import annotations

import json
import textwrap
import tomllib
from pathlib import Path

import pytest
from helpers import toml_text

from mobman_mj import scenario as scn
from mobman_mj.cli import main

SHORT = ["--duration", "0.05", "--no-record", "--no-figures"]
PAPER = scn.SCENARIO_DIR / "paper.toml"

HEAD = """\
import sys

import numpy as np

from mobman_mj import Controller


"""
#: the law's body for each failure kind: (the class body, the hook the message names, the line's text, the
#: exception text the message shows)
KINDS = {
    "raise in law": ("def law(self, inp):\n    raise RuntimeError('boom')", "law", "raise RuntimeError",
                     "RuntimeError: boom"),
    "raise in reset": ("def reset(self):\n    super().reset()\n    raise KeyError('gone')\n" + "def law(self, inp):\n"
                       "    return np.zeros(3), 0.0", "reset", "raise KeyError", "KeyError: 'gone'"),
    "raise in __init__": ("def __init__(self, **kw):\n    super().__init__(**kw)\n    raise ValueError('no')\n"
                          "def law(self, inp):\n    return np.zeros(3), 0.0", "__init__", "raise ValueError",
                          "ValueError: no"),
    "wrong shape": ("def law(self, inp):\n    return np.zeros(2), 0.0", "law", "def law", "shape (2,)"),
    "None": ("def law(self, inp):\n    return None", "law", "def law", "returned None"),
    "strings": ("def law(self, inp):\n    return ['a', 'b', 'c'], 'd'", "law", "def law", "<U1 entries"),
    "complex": ("def law(self, inp):\n    return np.zeros(3) + 1j, 0.0", "law", "def law", "complex128 entries"),
    "complex u_b": ("def law(self, inp):\n    return np.zeros(3), 1j", "law", "def law", "u_b is a complex"),
    "RecursionError": ("def law(self, inp):\n    return self.law(inp)", "law", "return self.law", "RecursionError"),
    "MemoryError": ("def law(self, inp):\n    raise MemoryError('too big')", "law", "raise MemoryError",
                    "MemoryError: too big"),
    "sys.exit(7)": ("def law(self, inp):\n    sys.exit(7)", "law", "sys.exit(7)", "SystemExit: 7"),
    "Gains = 5": ("Gains = 5\ndef law(self, inp):\n    return np.zeros(3), 0.0", "Gains", "Gains = 5",
                  "must be a subclass of mobman_mj.Gains"),
}  # fmt: skip


def law_file(folder: Path, body: str, name: str = "mine") -> Path:
    p = folder / "raises.py"
    p.write_text(HEAD + f"class L(Controller):\n    name = {name!r}\n" + textwrap.indent(body, "    ") + "\n")
    return p


def line_of(path: Path, text: str) -> int:
    return next(i for i, line in enumerate(path.read_text().splitlines(), 1) if text in line)


def cli(argv, capsys) -> tuple[int, str, str]:
    rc = main(argv)
    out = capsys.readouterr()
    return rc, out.out, out.err


@pytest.mark.parametrize("kind", list(KINDS))
def test_a_user_law_failing_exits_1_aborted_naming_its_file_and_line(kind, tmp_path, monkeypatch, capsys):
    body, hook, text, what = KINDS[kind]
    monkeypatch.chdir(tmp_path)
    path = law_file(tmp_path, body)
    rc, out, err = cli(["run", "paper", "--controller", "raises.py:L", *SHORT, "--out", "o"], capsys)
    assert rc == 1, (out, err)
    assert "internal error" not in err and "Traceback" not in err and "Traceback" not in out
    where = f"law raises.py:{line_of(path, text)} (L.{hook}): "
    assert where in err and what in err, err
    m = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert m["status"] == "aborted" and m["reason"].startswith(where) and what in m["reason"], m["reason"]
    if hook in ("__init__", "Gains", "reset"):
        assert m["run"]["steps"] == 0  # ended before its first step: no rows
    # with --debug: the law's traceback, and still exit 1
    rc, out, err = cli(["run", "paper", "--controller", "raises.py:L", *SHORT, "--out", "o", "--debug"], capsys)
    assert rc == 1 and "Traceback (most recent call last)" in err and where in err, err


def test_a_user_law_failing_in_a_comparison_aborts_its_run_only(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    law_file(tmp_path, KINDS["raise in law"][0])
    rc, _, err = cli(["compare", "paper", "--controllers", "pd,raises.py:L", *SHORT, "--out", "c"], capsys)
    assert rc == 0 and "law raises.py:" in err and "RuntimeError: boom" in err and "Traceback" not in err
    assert json.loads((tmp_path / "c" / "pd" / "metrics.json").read_text())["status"] == "completed"
    assert json.loads((tmp_path / "c" / "mine" / "metrics.json").read_text())["status"] == "aborted"


def test_a_builtin_law_raising_is_still_the_projects_bug(tmp_path, monkeypatch, capsys):
    from mobman_mj.controllers.pd import PD

    def broken(self, inp):
        raise RuntimeError("a bug of ours")

    monkeypatch.setattr(PD, "compute", broken)
    rc, _, err = cli(["run", "paper", "--controller", "pd", *SHORT, "--out", str(tmp_path)], capsys)
    assert rc == 3 and "internal error: RuntimeError: a bug of ours" in err


def test_a_user_law_that_works_is_untouched(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    law_file(tmp_path, "def law(self, inp):\n    return list(self.feedback() + inp.red.GL), np.float64(0.5)")
    rc, _, err = cli(["run", "paper", "--controller", "raises.py:L", *SHORT, "--out", "o"], capsys)
    assert rc == 0 and err == "", err
    assert json.loads((tmp_path / "o" / "metrics.json").read_text())["status"] == "completed"


# --- a user's law taking a built-in's name -------------------------------------------------------------------------
def test_a_module_law_named_as_a_builtin_is_refused(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "shadow_mod.py").write_text(HEAD + "class L(Controller):\n    name = 'adaptive_robust'\n"
                                            "    def law(self, inp):\n        return np.zeros(3), 0.0\n")  # fmt: skip
    monkeypatch.syspath_prepend(str(tmp_path))
    rc, _, err = cli(["run", "paper", "--controller", "shadow_mod:L", *SHORT, "--out", "o"], capsys)
    assert rc == 2 and "'adaptive_robust', the name of a built-in law" in err, err
    assert not (tmp_path / "o").exists()


def test_a_file_law_named_as_a_builtin_is_named_by_its_path(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    law_file(tmp_path, "def law(self, inp):\n    return np.zeros(3), 0.0", name="adaptive_robust")
    rc, _, _ = cli(["compare", "paper", "--controllers", "adaptive_robust,raises.py:L", *SHORT, "--out", "c"],
                     capsys)  # fmt: skip
    assert rc == 0
    assert json.loads((tmp_path / "c" / "raises_L" / "metrics.json").read_text())["controller"] == "raises_L"
    assert json.loads((tmp_path / "c" / "adaptive_robust" / "metrics.json").read_text())["controller"] == (
        "adaptive_robust"
    )
    assert "| raises_L |" in (tmp_path / "c" / "comparison.md").read_text()


# --- what was accepted silently ------------------------------------------------------------------------------------
def write_paper(tmp_path: Path, **changes) -> Path:
    d = tomllib.loads(PAPER.read_text())
    d.update(changes)
    p = tmp_path / "mine.toml"
    p.write_text(toml_text(d))
    return p


def test_gains_for_a_law_the_run_does_not_use_are_refused(tmp_path, capsys):
    rc, _, err = cli(["run", "paper", "--set", "gains.pd.K_pd=[1, 1, 1]", *SHORT, "--out", str(tmp_path)], capsys)
    assert rc == 2 and "gains.pd: gains for a law this run does not use" in err and "adaptive_robust" in err, err
    assert not (tmp_path / "metrics.json").exists()
    # the law the command runs may have its table
    rc, _, err = cli(["run", "paper", "--controller", "pd", "--set", "gains.pd.K_pd=[1, 1, 1]", *SHORT, "--out",
                      str(tmp_path)], capsys)  # fmt: skip
    assert rc == 0, err


def test_gains_for_a_law_the_comparison_does_not_use_are_refused_before_any_run(tmp_path, capsys):
    argv = ["compare", "paper", "--controllers", "robust", "--set", "gains.pd.K_pd=[1, 1, 1]", *SHORT]
    rc, _, err = cli([*argv, "--out", str(tmp_path)], capsys)
    assert rc == 2 and "gains.pd" in err and not (tmp_path / "robust").exists()
    argv = ["compare", "paper", "--controllers", "robust,pd", "--set", "gains.pd.K_pd=[1, 1, 1]", *SHORT]
    assert cli([*argv, "--out", str(tmp_path)], capsys)[0] == 0


def fault(**kw) -> dict:
    return {"kind": "torque_bias", "actuator": "wheel_R", "bias_nm": 1.0, **kw}


def test_a_fault_after_the_end_is_refused_naming_it_and_the_duration(tmp_path, capsys):
    p = write_paper(tmp_path, duration_s=0.05, tail_start_s=-1.0, faults=[fault(start_s=1.0)])
    rc, _, err = cli(["run", str(p), "--no-record", "--no-figures", "--out", str(tmp_path / "o")], capsys)
    assert rc == 2 and "faults[0].start_s" in err and "1 s" in err and "duration_s = 0.05 s" in err, err


def test_a_fault_after_a_shortened_end_is_a_warning_in_the_events_and_the_summary(tmp_path, capsys):
    p = write_paper(tmp_path, faults=[fault(start_s=1.0)])
    rc, out, _ = cli(["run", str(p), *SHORT, "--out", str(tmp_path / "o")], capsys)
    assert rc == 0 and "1 warning: faults[0] torque_bias starts at 1 s, after the end of this run shortened" in out
    assert json.loads((tmp_path / "o" / "metrics.json").read_text())["events"]["warning"] == 1


def test_overlapping_faults_on_one_motor_are_a_warning(tmp_path, capsys):
    limit = {"kind": "torque_limit", "actuator": "wheel_R", "limit_nm": 2.0, "start_s": 0.01, "end_s": 0.03}
    p = write_paper(tmp_path, faults=[fault(start_s=0.0), limit])
    d = tomllib.loads(p.read_text())
    rc, out, _ = cli(["run", str(p), *SHORT, "--out", str(tmp_path / "o")], capsys)
    assert rc == 0
    assert "faults[0] torque_bias and faults[1] torque_limit act on wheel_R together from 0.01 s to 0.03 s" in out
    assert json.loads((tmp_path / "o" / "metrics.json").read_text())["events"]["warning"] == 1
    # on two motors, or one after the other: no warning
    d["faults"][1]["actuator"] = "wheel_L"
    p.write_text(toml_text(d))
    rc, out, _ = cli(["run", str(p), *SHORT, "--out", str(tmp_path / "o")], capsys)
    assert rc == 0 and "warning" not in out


def test_a_folder_where_the_recording_goes_is_refused_before_the_run(tmp_path, capsys):
    (tmp_path / "recording.rrd").mkdir()
    rc, _, err = cli(["run", "paper", "--duration", "0.05", "--no-figures", "--out", str(tmp_path)], capsys)
    assert rc == 2 and "recording.rrd is a folder" in err and "internal error" not in err, err
    assert not (tmp_path / "metrics.json").exists() and not (tmp_path / "scenario.toml").exists()


@pytest.mark.parametrize("fld", ["y", "x", "theta"])
def test_a_huge_initial_pose_is_refused_at_load_naming_the_key(fld, tmp_path):
    with pytest.raises(scn.ScenarioError, match=rf"initial\.{fld}: must be within"):
        scn.load(write_paper(tmp_path, initial={fld: 1e300}))
