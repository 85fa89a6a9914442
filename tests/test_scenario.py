"""Scenario files: every shipped one loads; malformed ones fail with a message naming the field."""

from __future__ import annotations

import functools
import math
from pathlib import Path

import pytest

from mobman_mj import controllers, runner
from mobman_mj import scenario as scn
from mobman_mj.cli import main
from mobman_mj.errors import UnknownNameError

PAPER = scn.SCENARIO_DIR / "paper.toml"


def paper_data() -> dict:
    return scn.tomllib.loads(PAPER.read_text())


def test_every_shipped_scenario_loads_and_has_its_script():
    files = scn.shipped()
    assert {"paper", "wall", "payload", "noisy"} <= set(files)
    for name, path in files.items():
        sc = scn.load(path)
        assert sc.name == name
        assert path.with_suffix(".py").is_file(), f"scenarios/{name}.py is missing"
        setup = runner.build(sc)  # (its start: for gains written { scale_by_inertia = k })
        start = functools.partial(setup.reduction.inertia_diagonal, setup.q0)
        for c in sc.controllers:
            scn.make_controller(sc, c, scn.scenario_dims(sc), inertia=start)


def test_paper_scenario_is_the_seeds_section_iv():
    sc = scn.resolve("paper")
    ref = sc.reference.build()
    import numpy as np

    for t in (0.0, 0.7, 3.0):
        zd, zd1, zd2 = np.zeros(3), np.zeros(3), np.zeros(3)
        lam = ref.evaluate(t, zd, zd1, zd2)
        assert zd == pytest.approx([1.5 * math.sin(t), math.sin(t), math.pi / 4 * (1 - math.cos(t))], abs=1e-15)
        assert lam == 10.0
    assert (sc.initial.x, sc.initial.y, sc.initial.theta, sc.initial.theta1) == (0.0, 0.4, 0.785, 0.1)
    assert sc.nominal.scale == 0.7 and sc.duration_s == 20.0
    assert sc.disturbance.sin_amp == (0.1, 0.0) and sc.disturbance.cos_amp == (0.0, 0.1)
    assert "adaptive_robust" in sc.controllers and "model_based" in sc.controllers


def test_round_trip_through_a_dict_gives_the_same_scenario():
    for path in scn.shipped().values():
        sc = scn.load(path)
        assert scn.from_dict(scn.to_dict(sc), source=sc.source) == sc


@pytest.mark.parametrize(
    ("edit", "field", "words"),
    [
        (lambda d: d.update(colour="red"), "colour", "unknown key"),
        (lambda d: d["reference"].update(sine_amp=[1, 2, 3]), "reference.sine_amp", "valid keys"),
        (lambda d: d.update(duration_s="long"), "duration_s", "must be a number"),
        (lambda d: d["reference"].update(sin_amp=[1.5, 1.0]), "reference.sin_amp", "must have 3 entries"),
        (lambda d: d["initial"].update(y=True), "initial.y", "must be a number"),
        (lambda d: d.pop("controllers"), "controllers", "missing"),
        (lambda d: d.pop("name"), "name", "missing"),
        (lambda d: d.update(controllers=["adaptive_robust", "lqr"]), "controllers[1]", "unknown controller 'lqr'"),
        (lambda d: d.update(gains={"adaptive_robust": {"K_p": -1.0}}), "gains.adaptive_robust.K_p", ">"),
        (lambda d: d.update(gains={"adaptive_robust": {"Kp": 2.0}}), "gains.adaptive_robust.Kp", "valid for"),
        (lambda d: d.update(gains={"mpc": {"K_p": 2.0}}), "gains.mpc", "unknown controller"),
        (lambda d: d.update(gains={"robust": {"K_f": "high"}}), "gains.robust.K_f", "must be"),
        (lambda d: d.update(duration_s=-1.0), "duration_s", "> 0"),
        (lambda d: d.update(scene="moon"), "scene", "surface, wall"),
        (lambda d: d["reference"].update(lambda_hd_n=-5.0), "reference.lambda_hd_n", "positive"),
        (lambda d: d.update(sensors={"delay_steps": 1.5}), "sensors.delay_steps", "whole number"),
        (lambda d: d.update(sensors={"force_noise_std_n": -0.1}), "sensors.force_noise_std_n", ">= 0"),
        (lambda d: d["nominal"].update(scale=0.0), "nominal.scale", "must be in [0.001, 1000]"),
        (lambda d: d.update(plant={"payload_steps": [{"time_s": -1.0, "mass_kg": 1.0}]}), "plant.payload_steps", ">="),
        (lambda d: d.update(plant={"payload_steps": [{"mass_kg": 1.0}]}), "plant.payload_steps[0].time_s", "missing"),
        (lambda d: d.update(tail_start_s=25.0), "tail_start_s", "before the end"),
    ],
)
def test_malformed_scenario_names_the_field(tmp_path: Path, capsys, edit, field, words):
    data = paper_data()
    edit(data)
    path = _write(tmp_path, data)
    with pytest.raises(scn.ScenarioError) as info:
        scn.load(path)
    assert info.value.field.startswith(field), (info.value.field, str(info.value))
    assert words in str(info.value), str(info.value)
    assert str(path) in str(info.value)
    # the CLI: exit status 2, the message on stderr, no traceback
    assert main(["run", str(path), "--no-record", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert field in err and "Traceback" not in err


def test_the_unedited_paper_data_written_back_loads(tmp_path: Path):
    """The writer used above is faithful: without an edit, the file loads to the shipped scenario."""
    sc = scn.load(_write(tmp_path, paper_data()))
    assert scn.to_dict(sc) == scn.to_dict(scn.resolve("paper"))


def test_bad_toml_syntax_and_missing_file(tmp_path: Path):
    p = tmp_path / "bad.toml"
    p.write_text('name = "x"\nduration_s = = 3\n')
    with pytest.raises(scn.ScenarioError, match="not valid TOML"):
        scn.load(p)
    with pytest.raises(scn.ScenarioError, match="no scenario file"):
        scn.load(tmp_path / "nope.toml")
    with pytest.raises(UnknownNameError, match=r"valid scenario names: .*noisy, paper"):
        scn.resolve("papr")


def test_unknown_controller_on_the_command_line(capsys):
    assert main(["run", "paper", "--controller", "lqr", "--no-record", "--duration", "0.01"]) == 2
    err = capsys.readouterr().err
    assert "unknown controller 'lqr'" in err and "adaptive_robust" in err and "Traceback" not in err


def test_gains_table_overrides_only_what_it_names():
    sc = scn.from_dict({**paper_data(), "gains": {"adaptive_robust": {"K_p": [3.0, 4.0, 5.0], "omega_floor": 0.1}}})
    c = scn.make_controller(sc, "adaptive_robust")
    assert c.gains.K_p == (3.0, 4.0, 5.0)
    assert c.gains.K_zeta == (1.0, 1.0, 1.0)  # the seed's default kept
    assert c.omega.floor == 0.1 and c.delta.floor == 0.0
    plus = scn.make_controller(sc, "adaptive_robust_plus")  # no table: the plus defaults
    assert plus.gains == controllers.AdaptiveRobustPlusGains().for_robot(plus.dims)  # sized for its robot


def _write(tmp_path: Path, data: dict) -> Path:
    """Write ``data`` as TOML (a tiny writer for the flat/nested tables scenarios use)."""
    lines: list[str] = []

    def val(v) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
        if isinstance(v, float) and math.isinf(v):
            return "inf" if v > 0 else "-inf"
        if isinstance(v, (list, tuple)):
            if v and isinstance(v[0], dict):
                return "[" + ", ".join("{" + ", ".join(f"{k} = {val(x)}" for k, x in e.items()) + "}" for e in v) + "]"
            return "[" + ", ".join(val(x) for x in v) + "]"
        if isinstance(v, dict):
            return "{" + ", ".join(f"{k} = {val(x)}" for k, x in v.items()) + "}"
        return repr(v)

    for k, v in data.items():
        if not isinstance(v, dict):
            lines.append(f"{k} = {val(v)}")
    for k, v in data.items():
        if isinstance(v, dict):
            lines.append(f"[{k}]")
            lines += [f"{kk} = {val(vv)}" for kk, vv in v.items()]
    p = tmp_path / "scenario.toml"
    p.write_text("\n".join(lines) + "\n")
    return p
