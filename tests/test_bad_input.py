"""Bad input of every class a new user hits, and the exit-status rule of `mobman`.

Each class: the message names the file and the dotted field (or the path, or the option), the command
exits 2, and nothing prints a traceback. Exit status: 0 completed, 1 aborted (check: a check failed),
2 bad input, 3 an internal error, 130/143 interrupted (tests/test_interrupt.py).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
from helpers import cli, toml_text

from mobman_mj import limits, runner
from mobman_mj import scenario as scn
from mobman_mj.cli import EXIT, main
from mobman_mj.dims import TWO_LINK
from mobman_mj.errors import InvalidParameterError, OutputFolderError
from mobman_mj.loop import Event, Trajectory
from mobman_mj.metrics import finalize, validate
from mobman_mj.outputs import LOCK_NAME, OutputFolder
from mobman_mj.sensors import SensorModel, Sensors

PAPER = scn.SCENARIO_DIR / "paper.toml"
SHORT = ["--duration", "0.05", "--no-record"]


def paper() -> dict:
    return tomllib.loads(PAPER.read_text())


def write(tmp_path: Path, data: dict, name: str = "mine.toml") -> Path:
    p = tmp_path / name
    p.write_text(toml_text(data))
    return p


def edit(path: str, value):
    """An edit of the paper scenario's data: set the dotted ``path`` (creating tables) to ``value``."""

    def apply(d: dict) -> None:
        *parents, last = path.split(".")
        for p in parents:
            d = d.setdefault(p, {})
        d[last] = value

    return apply


# --- scenario values: (edit, the field named, words of the message) ---------------------------------------
SCENARIO_CASES = {
    # sizes
    "duration 1e9 s": (edit("duration_s", 1e9), "duration_s", "a run has 1 to 1e+08 steps"),
    "timestep 1e-300 s": (edit("timestep_s", 1e-300), "timestep_s", "[1e-06, 0.01] s"),
    "timestep 1e-9 s": (edit("timestep_s", 1e-9), "timestep_s", "[1e-06, 0.01] s"),
    "delay 1e9 steps": (edit("sensors.delay_steps", 10**9), "sensors.delay_steps", "from 0 to 10000"),
    "decimation 0": (edit("decimation", 0), "decimation", "must be 1 to"),
    # types
    "gain as text '2.0'": (edit("gains.robust.K_f", "2.0"), "gains.robust.K_f", "finite number"),
    "gain as text 'big'": (edit("gains.adaptive_robust.K_p", "big"), "gains.adaptive_robust.K_p", "finite number"),
    "text in a gain list": (edit("gains.adaptive_robust.K_p", [1, "2", 3]), "gains.adaptive_robust.K_p", "numbers"),
    "boolean gain": (edit("gains.adaptive_robust.K_p", True), "gains.adaptive_robust.K_p", "finite number"),
    "boolean in a gain list": (edit("gains.model_based.K_zeta", [True, 1, 1]), "gains.model_based.K_zeta", "numbers"),
    "number for a flag": (edit("gains.robust.compensate_bias", 1), "gains.robust.compensate_bias", "true or false"),
    "infinite gain": (edit("gains.robust.K_f", float("inf")), "gains.robust.K_f", "finite number"),
    "table as a gain": (edit("gains.robust.K_f", {"a": 1}), "gains.robust.K_f", "finite number"),
    "boolean noise": (edit("sensors.force_noise_std_n", True), "sensors.force_noise_std_n", "must be a number"),
    "boolean body scale": (edit("nominal.body_scales", {"link2": True}), "nominal.body_scales.link2", "a number"),
    "boolean delay": (edit("sensors.delay_steps", True), "sensors.delay_steps", "whole number"),
    # names that become folder names
    "name too long": (edit("name", "a" * 65), "name", "at most 64 characters"),
    "name with a slash": (edit("name", "../up"), "name", "ASCII letters"),
    "name starting with a dash": (edit("name", "-x"), "name", "not starting with"),
    # values accepted before, failing later with no field named
    "initial x = inf": (edit("initial.x", float("inf")), "initial.x", "finite"),
    "initial theta = -inf": (edit("initial.theta", -float("inf")), "initial.theta", "finite"),
    "negative tip friction": (edit("plant.tip_friction", -0.1), "plant.tip_friction", ">= 0"),
    "infinite tip friction": (edit("plant.tip_friction", float("inf")), "plant.tip_friction", "finite"),
    "unknown body, nominal": (edit("nominal.body_scales", {"arm": 0.9}), "nominal.body_scales.arm", "no body 'arm'"),
    "unknown body, plant": (edit("plant.body_scales", {"arm": 0.9}), "plant.body_scales.arm", "bodies: platform"),
    "infinite payload step mass": (
        edit("plant.payload_steps", [{"time_s": 1.0, "mass_kg": float("inf")}]),
        "plant.payload_steps[0].mass_kg",
        "finite",
    ),
    "huge payload step mass": (
        edit("plant.payload_steps", [{"time_s": 1.0, "mass_kg": 1e30}]),
        "plant.payload_steps[0].mass_kg",
        "[0, 10000]",
    ),
    "huge payload": (edit("nominal.payload_kg", 1e30), "nominal.payload_kg", "[0, 10000] kg"),
    "tiny body scale": (edit("nominal.body_scales", {"link2": 1e-300}), "nominal.body_scales.link2", "[0.001, 1000]"),
    "tiny plant scale": (edit("plant.scale", 1e-300), "plant.scale", "[0.001, 1000]"),
    "set-point negative through lambda_step_n": (
        lambda d: d["reference"].update(lambda_step_n=-20.0, lambda_step_time_s=5.0),
        "reference.lambda_step_n",
        "lambda_hd_n + lambda_step_n > 0 N",
    ),
    "negative delta_floor": (edit("gains.robust.delta_floor", -1.0), "gains.robust.delta_floor", ">= 0"),
    "negative omega_floor": (
        edit("gains.adaptive_robust.omega_floor", -1.0),
        "gains.adaptive_robust.omega_floor",
        ">= 0",
    ),
    "controller listed twice": (edit("controllers", ["robust", "robust"]), "controllers[1]", "listed twice"),
    "nan timeout": (edit("lost_contact_timeout_s", float("nan")), "lost_contact_timeout_s", "not nan"),
    "integer beyond float": (edit("initial.y", 10**400), "initial.y", "finite"),
}


@pytest.mark.parametrize("case", sorted(SCENARIO_CASES))
def test_a_bad_scenario_value_names_its_field_and_exits_2(tmp_path, capsys, case):
    change, field, words = SCENARIO_CASES[case]
    data = paper()
    change(data)
    path = write(tmp_path, data)
    with pytest.raises(scn.ScenarioError) as info:
        scn.load(path)
    assert info.value.field == field, str(info.value)
    assert words in str(info.value) and str(path) in str(info.value), str(info.value)
    rc, _, err = cli(["run", str(path), *SHORT, "--out", str(tmp_path / "out")], capsys)
    assert rc == 2 and f"{field}: " in err, err
    assert not (tmp_path / "out").exists()  # nothing started


def test_inf_where_it_means_never_is_accepted(tmp_path):
    data = paper()
    data["lost_contact_timeout_s"] = float("inf")
    data["reference"]["lambda_step_time_s"] = float("inf")
    sc = scn.load(write(tmp_path, data))
    assert sc.lost_contact_timeout_s == float("inf")


def test_strict_gain_types_are_the_laws_own_declaration():
    """The gains' strict types come from each law's Gains declaration (controllers/gains.py), for any law."""
    base = paper()
    ok = {**base, "gains": {"adaptive_robust": {"K_p": [1.0, 2, 3], "gamma": 25, "feedforward": True}}}
    scn.make_controller(scn.from_dict(ok), "adaptive_robust")
    for bad in ("2.0", True, [1, [2]], [], float("nan")):
        data = {**base, "gains": {"adaptive_robust": {"gamma": bad}}}
        with pytest.raises(scn.ScenarioError) as info:
            scn.from_dict(data, source="f.toml")
        assert info.value.field == "gains.adaptive_robust.gamma", info.value
    with pytest.raises(scn.ScenarioError, match="true or false"):
        scn.from_dict({**base, "gains": {"adaptive_robust": {"feedforward": 1}}})


# --- files ------------------------------------------------------------------------------------------------
FILE_CASES = {
    "latin-1 bytes": (b'name = "caf\xe9"\n', "(file)", "not UTF-8 text (byte 0xe9 at offset 11)"),
    "UTF-16": (PAPER.read_text().encode("utf-16"), "(file)", "not UTF-8"),
    "deeply nested array": (b'name = "x"\nx = ' + b"[" * 100_000 + b"]" * 100_000, "(syntax)", "nested too deeply"),
    "deeply nested table": (b"x = " + b"{a = " * 5000 + b"1" + b"}" * 5000, "(syntax)", "nested too deeply"),
    "larger than 1 MiB": (b"# " + b"x" * limits.MAX_SCENARIO_BYTES + b"\n", "(file)", "bytes; a scenario file"),
    "not TOML": (b"name = = 1\n", "(syntax)", "not valid TOML"),
}


@pytest.mark.parametrize("case", sorted(FILE_CASES))
def test_a_bad_file_is_a_scenario_error(tmp_path, capsys, case):
    raw, field, words = FILE_CASES[case]
    path = tmp_path / "bad.toml"
    path.write_bytes(raw)
    with pytest.raises(scn.ScenarioError) as info:
        scn.load(path)
    assert info.value.field == field and words in str(info.value), str(info.value)
    rc, _, err = cli(["run", str(path), *SHORT, "--out", str(tmp_path / "out")], capsys)
    assert rc == 2 and words in err


def test_a_byte_order_mark_is_accepted(tmp_path):
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + PAPER.read_bytes())
    assert scn.to_dict(scn.load(path)) == scn.to_dict(scn.load(PAPER))


# --- the command line -----------------------------------------------------------------------------------------
def test_bad_command_lines_exit_2(tmp_path, capsys):
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    out = ["--out", str(tmp_path / "o")]
    cases = [
        (["run", "paper", "--duration", "1e-9", "--no-record", *out], "duration_s: 1e-09 s is 0 steps"),
        (["run", "paper", "--duration", "1e9", "--no-record", *out], "a run has 1 to 1e+08 steps"),
        (["run", "paper", *SHORT, "--out", ""], "must be a folder path, got an empty string"),
        (["run", "paper", *SHORT, "--controller", "", *out], "must be a name, got an empty string"),
        (["compare", "paper", *SHORT, "--controllers", "robust,robust", *out], "names the controller robust twice"),
        (["compare", "paper", *SHORT, "--controllers", "robust,,pd", *out], "has an empty controller name"),
        (["baseline", "paper", "--dir", str(a_file)], "is a file, not a folder of baselines"),
        (["baseline", "paper", "--dir", str(tmp_path / "none")], "no such folder"),
        (["baseline", "paper", "--controllers", "pd,pd", "--dir", str(tmp_path)], "twice"),
        (["check", "--seed", "-1"], "argument --seed: must be >= 0"),
        (["check", "--states", str(10**9)], "argument --states: must be from 1 to 100000"),
        (["run", "paper", *SHORT, "--out", str(a_file)], f"output folder {str(a_file)!r}: is a file, not a folder"),
        (["run", "paper", *SHORT, "--out", str(a_file / "sub")], "which is a file, not a folder"),
        (["run", "paper", *SHORT, "--out", "/proc/mobman-test/out"], "'/proc/mobman-test/out': cannot be created"),
    ]
    for argv, words in cases:
        rc, _, err = cli(argv, capsys)
        assert rc == 2 and words in err, (argv, err)


def test_check_refuses_a_negative_seed_through_the_api_too():
    from mobman_mj.check import run_checks

    with pytest.raises(InvalidParameterError, match="seed"):
        run_checks(n_states=1, seed=-1)


def test_debug_shows_the_traceback(tmp_path, capsys):
    data = paper()
    data["duration_s"] = 1e9
    path = write(tmp_path, data)
    assert main(["run", str(path), "--debug"]) == 2
    assert "Traceback" in capsys.readouterr().err
    assert main(["--debug", "run", str(path)]) == 2
    assert "Traceback" in capsys.readouterr().err


def test_an_internal_error_is_exit_3_without_a_traceback(monkeypatch, capsys):
    from mobman_mj import commands

    def broken(args):
        raise RuntimeError("a bug")

    monkeypatch.setattr(commands, "_list", broken)
    rc, _, err = cli(["list"], capsys)
    assert rc == EXIT["internal_error"] == 3 and "internal error: RuntimeError: a bug" in err and "--debug" in err


# --- output folders ---------------------------------------------------------------------------------------
def test_a_folder_in_use_is_refused_naming_the_other_run(tmp_path, capsys):
    out = tmp_path / "o"
    holder = subprocess.Popen(
        [sys.executable, "-P", "-c", "import sys, time\nfrom mobman_mj.outputs import OutputFolder\n"
         "OutputFolder(sys.argv[1]).__enter__()\nprint('held', flush=True)\ntime.sleep(60)\n", str(out)],
        stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        assert holder.stdout.readline().strip() == "held"
        rc, _, err = cli(["run", "paper", *SHORT, "--out", str(out)], capsys)
        assert rc == 2 and f"in use by another run (pid {holder.pid}, started" in err, err
        assert f"-c {out})" in err  # the other run's command line
    finally:
        holder.kill()
        holder.wait()
    # the holder died without letting go: its lock file is still there, but the lock is not
    assert (out / LOCK_NAME).exists()
    rc, _, _ = cli(["run", "paper", *SHORT, "--out", str(out)], capsys)
    assert rc == 0 and not (out / LOCK_NAME).exists()


def test_the_lock_is_held_for_the_whole_run_and_released(tmp_path):
    folder = OutputFolder(tmp_path / "o")
    with folder as p:
        with pytest.raises(OutputFolderError, match=f"in use by another run \\(pid {os.getpid()}"):
            OutputFolder(p).__enter__()
    with OutputFolder(tmp_path / "o"):  # free again
        pass
    with pytest.raises(OutputFolderError, match="empty path"):
        OutputFolder("")


def test_no_output_of_an_earlier_run_is_left(tmp_path, capsys):
    out = tmp_path / "o"
    assert cli(["run", "paper", "--duration", "0.05", "--out", str(out)], capsys)[0] == 0
    assert (out / "recording.rrd").is_file() and (out / "figures" / "tracking.png").is_file()
    (out / "notes.txt").write_text("the user's own file")
    (out / "figures" / "mine.png").write_bytes(b"not ours")
    # a run without recording, too short for figures: the earlier recording and figures must go
    assert cli(["run", "paper", "--duration", "0.001", "--no-record", "--out", str(out)], capsys)[0] == 0
    left = sorted(str(p.relative_to(out)) for p in out.rglob("*"))
    assert left == ["figures", "figures/mine.png", "metrics.json", "notes.txt", "scenario.toml"], left
    assert json.loads((out / "metrics.json").read_text())["run"]["steps"] == 1


def test_a_comparison_clears_an_earlier_comparisons_other_controllers(tmp_path, capsys):
    out = tmp_path / "cmp"
    argv = ["compare", "paper", "--duration", "0.02", "--no-record", "--quiet", "--out", str(out)]
    assert cli([*argv, "--controllers", "robust,pd"], capsys)[0] == 0
    assert (out / "pd" / "metrics.json").is_file()
    assert cli([*argv, "--controllers", "robust"], capsys)[0] == 0
    assert not (out / "pd").exists() and (out / "robust" / "metrics.json").is_file()
    assert "| pd |" not in (out / "comparison.md").read_text()


def test_compare_refuses_a_repeated_controller_through_the_api_too(tmp_path):
    with pytest.raises(InvalidParameterError, match="names 'robust' twice"):
        runner.compare(scn.resolve("paper"), ["robust", "robust"], out_dir=tmp_path, duration_s=0.01)


# --- metrics.json for every run that started --------------------------------------------------------------------
def test_a_non_finite_metric_is_null_with_its_reason(tmp_path):
    data = paper()
    data["reference"]["lambda_hd_n"] = 1e160  # e_lambda^2 overflows
    data["tail_start_s"] = 0.0
    res = runner.run_scenario(scn.from_dict(data), "model_based", duration_s=0.2, out_dir=tmp_path, record=False)
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert m == res.metrics
    assert m["force"]["tail_rms_error"] is None and m["nonfinite"] == {"force.tail_rms_error": "+inf"}
    assert m["force"]["max_abs_error"] == 1e160
    validate(m, TWO_LINK)


def test_finalize_never_fails_on_a_number():
    m = finalize({"a": {"b": float("nan"), "c": [1.0, -float("inf")], "d": np.float64(2.5), "e": np.int64(3)}})
    assert m == {"a": {"b": None, "c": [1.0, None], "d": 2.5, "e": 3}, "nonfinite": {"a.b": "nan", "a.c[1]": "-inf"}}
    assert type(m["a"]["d"]) is float and type(m["a"]["e"]) is int


def test_a_run_that_raises_still_writes_its_metrics(tmp_path, capsys, monkeypatch):
    """A failure inside the loop (here a plant change that raises at t = 0.02 s) ends the run as aborted,
    writes metrics.json with the reason, and the CLI reports it (as an internal error: it is a bug)."""
    real_build = runner.build

    def build(sc):
        setup = real_build(sc)

        def events_at(t):
            if t >= 0.02:
                raise RuntimeError("the plant change failed")

        setup.events_at = events_at
        return setup

    monkeypatch.setattr(runner, "build", build)
    out = tmp_path / "o"
    rc, _, err = cli(["run", "paper", "--duration", "1", "--out", str(out)], capsys)
    assert rc == 3 and "the plant change failed" in err
    m = json.loads((out / "metrics.json").read_text())
    assert m["status"] == "aborted" and m["reason"] == "RuntimeError: the plant change failed"
    assert m["run"]["steps"] == 20
    validate(m, TWO_LINK)


# --- sizes: nothing allocated in proportion to the duration ----------------------------------------------
def test_a_trajectory_allocates_as_rows_arrive():
    tr = Trajectory(capacity=limits.MAX_STEPS, nq=13, dt=1e-3, grow=True, dims=TWO_LINK)  # as the loop makes it
    assert len(tr.arrays["t"]) == 1 << 16  # not 1e8 rows (57 GB)
    rows = {k: np.repeat(np.arange(70_000.0).reshape(-1, *([1] * (v.ndim - 1))), 1, axis=0) * np.ones(v.shape[1:])
            for k, v in tr.arrays.items()}  # fmt: skip
    tr.write({k: v[:40_000] for k, v in rows.items()}, 0)
    tr.write({k: v[40_000:] for k, v in rows.items()}, 40_000)
    assert tr.steps == 70_000 and len(tr.arrays["t"]) == 1 << 17
    np.testing.assert_array_equal(tr.t, np.arange(70_000.0))
    np.testing.assert_array_equal(tr.qpos[:, 3], np.arange(70_000.0))


def test_a_trajectory_keeps_a_bounded_number_of_events():
    tr = Trajectory(capacity=10, nq=1, dt=1e-3, keep_rows=False, dims=TWO_LINK)
    for k in range(limits.MAX_KEPT_EVENTS + 5):
        tr.event(Event(0.0, k, "saturation_start", ""))
    assert len(tr.events) == limits.MAX_KEPT_EVENTS and tr.events_dropped == 5


def test_the_sensors_delay_line_is_bounded():
    with pytest.raises(InvalidParameterError, match="delay_steps"):
        SensorModel(delay_steps=limits.MAX_DELAY_STEPS + 1)
    s = Sensors(SensorModel(delay_steps=limits.MAX_DELAY_STEPS), seed=0)
    assert s._q.nbytes == (limits.MAX_DELAY_STEPS + 1) * 7 * 8  # 0.56 MB, whatever the duration


def test_the_loop_refuses_more_than_max_steps():
    from mobman_mj.loop import run

    sc = scn.resolve("paper")
    setup = runner.build(sc)
    kw = {"plant": setup.plant, "reduction": setup.reduction, "controller": scn.make_controller(sc, "pd"),
          "reference": sc.reference.build(), "q0": setup.q0}  # fmt: skip
    with pytest.raises(InvalidParameterError, match="must be 1 to 1e\\+08 steps"):
        run(**kw, duration_s=limits.MAX_STEPS * 1e-3 + 1.0)
    with pytest.raises(InvalidParameterError, match="must be 1 to"):
        run(**kw, duration_s=1e-9)
    assert run(**kw, duration_s=0.002).grow  # the loop's trajectory allocates as its rows arrive


# --- mobman check: what it does not compare ----------------------------------------------------------------
EQUALITY_AND_TENDON = """<mujoco>
  <worldbody>
    <body name="base"><freejoint/><geom type="box" size=".1 .1 .1" mass="1"/>
      <body name="a" pos="0 0 .3"><joint name="ja" type="hinge" damping="0.1"/><geom type="capsule" size=".02"
        fromto="0 0 0 0 0 .2" mass=".5"/><site name="sa" pos="0 0 .2"/></body>
      <body name="b" pos="0 .2 .3"><joint name="jb" type="hinge"/><geom type="capsule" size=".02"
        fromto="0 0 0 0 0 .2" mass=".5"/><site name="sb" pos="0 0 .2"/></body>
    </body>
  </worldbody>
  <equality><joint joint1="ja" joint2="jb"/></equality>
  <tendon><spatial><site site="sa"/><site site="sb"/></spatial></tendon>
</mujoco>
"""


def test_check_warns_about_features_it_does_not_compare(tmp_path, capsys):
    model = tmp_path / "eq.xml"
    model.write_text(EQUALITY_AND_TENDON)
    rc, out, err = cli(["check", "--model", str(model), "--states", "3"], capsys)
    assert "checks ok" in out or "FAILED" in out
    for what in ("1 equality constraints", "1 tendons", "1 degrees of freedom with joint damping"):
        assert f"has {what}, which these checks do not compare" in err, err
    rc, _, err = cli(["check", "--states", "2"], capsys)
    assert rc == 0 and "warning" not in err  # the testbed's own scene has none of them


def test_an_initial_state_that_cannot_reach_the_surface_names_initial(tmp_path, capsys):
    """Checked when the run is built (the constraint is solved on the nominal model), still naming the field."""
    data = tomllib.loads((scn.SCENARIO_DIR / "wall.toml").read_text())
    data["initial"]["x"] = 50.0  # 50 m from the wall
    path = write(tmp_path, data)
    rc, _, err = cli(["run", str(path), *SHORT, "--out", str(tmp_path / "o")], capsys)
    assert rc == 2 and f"{path}: initial: " in err and "cannot be solved for theta2" in err, err
    assert not (tmp_path / "o").exists()


def test_a_comparison_of_single_steps_has_a_table_and_no_figures(tmp_path, capsys):
    out = tmp_path / "cmp"
    rc, _, _ = cli(["compare", "paper", "--duration", "0.001", "--no-record", "--quiet", "--out", str(out)], capsys)
    assert rc == 0 and (out / "comparison.md").is_file() and not (out / "figures").exists()
