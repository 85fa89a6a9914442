"""The baseline machinery itself: comparison both ways, tolerances, messages, stable regeneration."""

from __future__ import annotations

import re

import pytest

from mobman_mj import baseline
from mobman_mj import scenario as scn
from mobman_mj.cli import main
from mobman_mj.errors import EngineMismatchError, InvalidParameterError


def _run(**metrics):
    base = {"tracking.tail_rms.y": 0.01, "force.tail_rms_error": 0.2, "contact.losses": 3}
    base.update(metrics)
    return {"status": "completed", "metrics": base}


def test_within_tolerance_passes_and_beyond_fails_both_ways():
    old = _run()
    assert baseline.compare_run("paper", "pd", old, _run(**{"tracking.tail_rms.y": 0.0101})) == []
    worse = baseline.compare_run("paper", "pd", old, _run(**{"tracking.tail_rms.y": 0.012}))
    assert [f.kind for f in worse] == ["worse"]
    assert "paper/pd: tracking.tail_rms.y regressed from 0.01 to 0.012 (+20.0%)" == str(worse[0])
    better = baseline.compare_run("paper", "pd", old, _run(**{"force.tail_rms_error": 0.1}))
    assert [f.kind for f in better] == ["better"] and "mobman baseline --update" in str(better[0])
    # counts: an absolute tolerance of 2
    assert baseline.compare_run("paper", "pd", old, _run(**{"contact.losses": 5})) == []
    assert baseline.compare_run("paper", "pd", old, _run(**{"contact.losses": 6}))[0].kind == "worse"


def test_status_and_undefined_metrics():
    old = _run()
    new = {"status": "aborted", "metrics": {**old["metrics"], "tracking.tail_rms.y": None}}
    kinds = {f.kind for f in baseline.compare_run("paper", "pd", old, new)}
    assert kinds == {"status", "worse"}
    assert "status changed from 'completed' to 'aborted'" in str(baseline.compare_run("a", "b", old, new)[0])


def test_extract_takes_every_key():
    from mobman_mj.runner import run_scenario

    res = run_scenario(scn.resolve("paper"), "pd", duration_s=0.2, record=False, figures=False)
    flat = baseline.extract(res.metrics)
    assert "tracking.tail_rms.theta1" in flat and "effort.max_abs_tau.wheel_L" in flat
    assert flat["slip.max_lateral_speed"] == res.metrics["slip"]["max_lateral_speed"]


def test_update_is_stable_and_check_fails_on_a_degraded_gain(tmp_path, capsys):
    """Two regenerations give identical bytes; a scenario whose gain is degraded fails the check with a
    message naming the run and the metric."""
    paper = scn.to_dict(scn.resolve("paper"))
    paper.update(name="mine", duration_s=1.0, tail_start_s=0.5, controllers=["adaptive_robust_plus"])
    src = tmp_path / "mine.toml"
    sc = scn.from_dict(paper, source=str(src))
    names = ["adaptive_robust_plus"]
    assert baseline.update([sc], tmp_path, names=names) == ["mine: new baseline with adaptive_robust_plus"]
    first = (tmp_path / "mine.json").read_bytes()
    assert baseline.update([sc], tmp_path, names=names) == []
    assert (tmp_path / "mine.json").read_bytes() == first
    findings, _ = baseline.check([sc], tmp_path)
    assert findings == []
    degraded = scn.from_dict({**paper, "gains": {"adaptive_robust_plus": {"K_p": 2.0}}}, source=str(src))
    findings, _ = baseline.check([degraded], tmp_path)
    assert findings and all(f.controller == "adaptive_robust_plus" for f in findings)
    assert any(f.kind == "worse" and f.metric.startswith("tracking.") for f in findings), [str(f) for f in findings]


def test_cli_reports_a_missing_baseline(tmp_path, capsys):
    assert main(["baseline", "paper", "--dir", str(tmp_path)]) == 1
    assert "no baseline for this run" in capsys.readouterr().out


@pytest.mark.parametrize(("bad", "words"), [("{not json", "not valid JSON"), ("[]", "not a baseline file")])
def test_a_corrupt_baseline_file_is_a_clear_error(tmp_path, bad, words):
    (tmp_path / "paper.json").write_text(bad)
    with pytest.raises(InvalidParameterError, match=words):
        baseline.load(tmp_path, "paper")


def test_spread_widens_the_tolerance_only_where_measured():
    old = {**_run(), "spread": {"tracking.tail_rms.y": 0.004}}
    # 0.012 is 20 % off, beyond 2 %, but within 3 x the measured spread of 0.004
    assert baseline.compare_run("paper", "pd", old, _run(**{"tracking.tail_rms.y": 0.012})) == []
    assert baseline.compare_run("paper", "pd", old, _run(**{"tracking.tail_rms.y": 0.023}))[0].kind == "worse"
    assert baseline.tolerance("tracking.tail_rms.y", 0.01) == pytest.approx(2e-4)
    assert baseline.tolerance("tracking.tail_rms.y", 0.01, spread=0.004) == pytest.approx(0.012)


def test_a_status_a_nudged_rerun_had_is_no_regression():
    old = {**_run(), "perturbed_statuses": ["aborted", "completed"]}
    assert baseline.compare_run("paper", "pd", old, {**_run(), "status": "aborted"}) == []
    strict = _run()
    assert baseline.compare_run("paper", "pd", strict, {**_run(), "status": "aborted"})[0].kind == "status"


def test_the_spread_is_the_largest_move_over_the_nudged_reruns():
    assert baseline._largest_move(0.28, [0.28, 0.107, None, 0.094]) == pytest.approx(0.186)
    assert baseline._largest_move(None, [0.1, 0.2]) is None
    assert baseline._largest_move(0.1, [None, None]) is None
    assert len(baseline.PERTURBATIONS) >= 3  # one nudge misses a two-outcome run half of the time


def test_check_of_some_controllers_compares_only_those(tmp_path):
    sc = scn.resolve("paper")
    baseline.update([sc], tmp_path, names=["pd", "model_based"], duration_s=0.3)
    findings, _ = baseline.check([sc], tmp_path, names=["pd"])
    assert findings == []
    findings, _ = baseline.check([sc], tmp_path, names=["robust"])
    assert [f.kind for f in findings] == ["missing"]


@pytest.mark.parametrize("library", baseline.ENGINE)
def test_a_baseline_of_another_engine_is_refused_naming_both_versions(tmp_path, capsys, library):
    """A baseline written under another MuJoCo or Pinocchio is exit 2 with both versions named, not a list of
    regressions; `--update` rewrites it under this engine, and the check then passes."""
    import json

    sc = scn.resolve("paper")
    baseline.update([sc], tmp_path, names=["pd"], duration_s=0.2)
    path = tmp_path / "paper.json"
    doc = json.loads(path.read_text())
    here = doc["engine"][library]
    assert here == baseline.engine()[library]
    doc["engine"][library] = "0.0.1"
    path.write_text(baseline.dumps(doc))
    assert main(["baseline", "paper", "--dir", str(tmp_path), "--controllers", "pd"]) == 2
    err = capsys.readouterr().err
    assert f"{library} 0.0.1" in err and f"{library} {here}" in err and "Traceback" not in err
    assert "mobman baseline --update" in err and "bits follow" in err
    assert (
        main(["baseline", "paper", "--dir", str(tmp_path), "--controllers", "pd", "--update", "--duration", "0.2"]) == 0
    )
    assert "engine {'mujoco'" in capsys.readouterr().out  # the diff names the change of engine
    assert main(["baseline", "paper", "--dir", str(tmp_path), "--controllers", "pd"]) == 0


def test_a_baseline_from_before_the_engine_was_recorded_is_checked_by_its_versions(tmp_path):
    """Files without an ``engine`` table (written before it existed) are judged by their ``versions``."""
    doc = {"versions": {"mujoco": "4.0.1", "pin": "4.1.0", "numpy": "2.4.6"}, "runs": {}, "settings": {}}
    if baseline.engine() == {"mujoco": "4.0.1", "pin": "4.1.0"}:
        pytest.skip("this machine runs the old engine")
    with pytest.raises(EngineMismatchError, match=re.escape("mujoco 4.0.1")):
        baseline.check_engine(doc, "the old baseline")


def test_an_update_of_some_controllers_keeps_the_others_entries(tmp_path):
    """``--update --controllers`` adds or replaces only the named controllers' entries: the others stay byte for
    byte; a file written with other settings is refused, naming it."""
    sc = scn.resolve("paper")
    baseline.update([sc], tmp_path, names=["pd", "model_based"], duration_s=0.3)
    before = baseline.load(tmp_path, "paper")
    assert baseline.update([sc], tmp_path, names=["robust"], duration_s=0.3) == ["paper/robust: added"]
    after = baseline.load(tmp_path, "paper")
    assert set(after["runs"]) == {"pd", "model_based", "robust"}
    assert {k: after["runs"][k] for k in ("pd", "model_based")} == before["runs"]
    with pytest.raises(InvalidParameterError, match=r"paper\.json was written with other settings"):
        baseline.update([sc], tmp_path, names=["robust"], duration_s=0.2)
