"""``mobman check``: passes on our scenes and on generic MJCF files, fails on an injected discrepancy."""

from __future__ import annotations

import io
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from helpers import SCENES

from mobman_mj import check, resources
from mobman_mj.cli import build_parser, main

CHAIN = """
<mujoco model="chain">
  <worldbody>
    <body name="base" pos="0.1 -0.2 0.5" quat="0.9 0.1 0.3 0.2">
      <freejoint name="float"/>
      <geom type="box" size="0.1 0.2 0.05" mass="2"/>
      <body name="link" pos="0.1 0 0.05" euler="10 20 30">
        <joint name="elbow" type="hinge" axis="0.3 1 0.2"/>
        <geom type="capsule" fromto="0 0 0 0 0 0.4" size="0.03" mass="0.7"/>
        <site name="tip" pos="0 0 0.4"/>
      </body>
    </body>
  </worldbody>
</mujoco>
"""

BALL_CHAIN = """
<mujoco model="ball_chain">
  <option gravity="0.5 -0.3 -9.0"/>
  <worldbody>
    <body name="base" pos="0 0 1">
      <freejoint/>
      <inertial pos="0.02 0 0" mass="1.5" diaginertia="0.02 0.03 0.04"/>
      <body name="upper" pos="0 0 -0.1">
        <joint type="ball"/>
        <inertial pos="0 0 -0.2" quat="0.9 0.3 0.1 0" mass="0.8" diaginertia="0.01 0.012 0.003"/>
        <body name="lower" pos="0 0 -0.4">
          <joint name="knee" type="hinge" axis="0 1 0" range="-2 0.5" limited="true"/>
          <inertial pos="0 0.01 -0.2" mass="0.5" diaginertia="0.006 0.006 0.001"/>
          <site name="tip" pos="0 0 -0.4"/>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
"""

ARM = """
<mujoco model="arm">
  <compiler angle="radian"/>
  <worldbody>
    <body name="b1" pos="0 0 0.2">
      <joint name="a1" type="hinge" axis="0 0 1"/>
      <inertial pos="0 0 0.1" mass="1.5" diaginertia="0.01 0.02 0.03"/>
      <body name="b2" pos="0 0 0.2">
        <joint name="a2" type="hinge" axis="0 1 0" ref="0.4"/>
        <inertial pos="0.15 0 0" quat="0.9 0.2 0.1 0.3" mass="1.0" diaginertia="0.004 0.02 0.021"/>
        <body name="b3" pos="0.3 0 0">
          <joint name="a3" type="slide" axis="1 0 0"/>
          <inertial pos="0.1 0.01 0" mass="0.5" diaginertia="0.001 0.002 0.002"/>
          <site name="tip" pos="0.2 0 0"/>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
"""

WITH_TABLE = """
<mujoco model="with_table">
  <worldbody>
    <geom name="floor" type="plane" size="5 5 0.1"/>
    <body name="table" pos="2 0 0.5"><geom type="box" size="0.5 0.5 0.05" mass="20"/></body>
    <body name="pendulum" pos="0 0 1">
      <joint name="hinge" type="hinge" axis="0 1 0"/>
      <inertial pos="0.1 0 -0.2" mass="1" diaginertia="0.01 0.01 0.002"/>
      <site name="tip" pos="0.2 0 -0.4"/>
    </body>
  </worldbody>
</mujoco>
"""

TWO_JOINTS_ONE_BODY = """
<mujoco model="composite">
  <compiler angle="radian"/>
  <worldbody>
    <body name="b1" pos="0 0 0.2">
      <joint name="a1" type="hinge" axis="0 1 0"/>
      <inertial pos="0.1 0 0.1" mass="1.5" diaginertia="0.01 0.02 0.03"/>
      <body name="b2" pos="0.2 0 0">
        <joint name="a2" type="hinge" axis="0 1 0"/>
        <joint name="a3" type="hinge" axis="1 0 0"/>
        <inertial pos="0.15 0 0" mass="1.0" diaginertia="0.004 0.02 0.021"/>
      </body>
    </body>
  </worldbody>
</mujoco>
"""

TWO_TREES = """
<mujoco>
  <worldbody>
    <body name="left"><joint type="hinge"/><geom size="0.1"/></body>
    <body name="right" pos="1 0 0"><joint type="slide"/><geom size="0.1"/></body>
  </worldbody>
</mujoco>
"""

FREE_CHILD = """
<mujoco>
  <worldbody>
    <body name="arm"><joint type="hinge"/><geom size="0.1"/>
      <body name="loose" pos="1 0 0"><freejoint/><geom size="0.1"/></body>
    </body>
  </worldbody>
</mujoco>
"""

TWO_FREE_BODIES = """
<mujoco>
  <worldbody>
    <body name="a"><freejoint/><geom size="0.1"/></body>
    <body name="b" pos="1 0 0"><freejoint/><geom size="0.1"/></body>
  </worldbody>
</mujoco>
"""

NAMES = [
    "mass matrix M (rel)",
    "bias C v + G (rel)",
    "gravity G (rel)",
    "tip position (m)",
    "tip Jacobian (rel)",
    "M' - 2C skew residual (rel)",
    "C v = b - G identity (rel)",
    "tip drift J'v vs FD (rel)",
]


def run_cli(args: list[str], capsys) -> tuple[int, str, str]:
    rc = main(args)
    out = capsys.readouterr()
    return rc, out.out, out.err


def check_lines(out: str) -> dict[str, list[str]]:
    """The check lines of the output, by name: [value, '<=', limit, ok/FAIL]."""
    lines = {}
    for line in out.splitlines():
        for name in NAMES:
            if line.strip().startswith(name):
                lines[name] = line.strip()[len(name) :].split()
    return lines


def _write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    ("text", "mode"),
    [(CHAIN, "free-flyer"), (BALL_CHAIN, "free-flyer"), (ARM, "fixed base"), (WITH_TABLE, "fixed base")],
    ids=["free 2-link chain", "free chain with a ball joint", "fixed 3-link arm", "pendulum beside a table"],
)
def test_check_passes_on_generic_models(tmp_path, capsys, text, mode):
    path = _write(tmp_path, "model.xml", text)
    rc, out, _ = run_cli(["check", "--model", str(path)], capsys)
    assert rc == 0, out
    assert mode in out
    lines = check_lines(out)
    assert set(lines) == set(NAMES)  # the tip site is found, so all eight checks run
    for name, (value, le, limit, verdict) in lines.items():
        assert verdict == "ok" and le == "<=", name
        assert float(value) <= float(limit)
    assert re.search(r"^all \d+ checks ok$", out, re.M)


@pytest.mark.parametrize("scene", sorted(SCENES))
@pytest.mark.parametrize("generic", [False, True], ids=["nominal", "generic"])
def test_check_passes_on_our_scenes(capsys, scene, generic):
    rc, out, _ = run_cli(["check", "--model", str(SCENES[scene]), *(["--generic"] if generic else [])], capsys)
    assert rc == 0, out
    assert ("free-flyer" if generic else "NominalModel") in out
    lines = check_lines(out)
    assert set(lines) == set(NAMES)
    assert all(v[-1] == "ok" for v in lines.values())
    # the cross-engine agreement is at round-off level, far below the limits
    assert float(lines["mass matrix M (rel)"][0]) < 1e-13


def test_check_defaults_to_the_surface_scene(capsys, monkeypatch, tmp_path):
    monkeypatch.chdir(tmp_path)  # the default path does not depend on the working directory
    rc, out, _ = run_cli(["check", "--states", "3"], capsys)
    assert rc == 0
    assert str(check.DEFAULT_MODEL) in out and "3 random states" in out
    assert check.DEFAULT_MODEL == resources.models_dir() / "scene_surface.xml"


@pytest.mark.parametrize("scene", ["surface", "chain"])
def test_check_fails_on_a_wrong_nominal_model(tmp_path, capsys, scene):
    path = SCENES["surface"] if scene == "surface" else _write(tmp_path, "chain.xml", CHAIN)
    rc, out, _ = run_cli(["check", "--model", str(path), "--nominal-scale", "0.7"], capsys)
    assert rc == 1
    lines = check_lines(out)
    for name in ("mass matrix M (rel)", "bias C v + G (rel)", "gravity G (rel)"):
        assert lines[name][-1] == "FAIL"
        assert float(lines[name][0]) == pytest.approx(0.3, rel=1e-6)  # the 30 % error, measured
    # kinematics and Pinocchio's own identities are untouched by a mass error
    for name in ("tip position (m)", "tip Jacobian (rel)", "C v = b - G identity (rel)"):
        assert lines[name][-1] == "ok"
    if scene == "chain":
        assert re.search(r"^3 of \d+ checks FAILED$", out, re.M)
        return
    # our scene adds the reduction's rows, checked on the same wrong model: its identities hold for any
    # inertia, its predictions against MuJoCo do not
    reduction = {ln.split("reduction: ")[1]: ln.split()[-1] for ln in out.splitlines() if "reduction: " in ln}
    for name, verdict in (
        ("max |L^T J^1T|", "ok"), ("max |Z J^1T - 1|", "ok"), ("skew residual of M_L' - 2 C_L", "ok"),
        ("lambda_h prediction error", "FAIL"), ("zeta'' prediction error", "FAIL"),
    ):  # fmt: skip
        assert [v for k, v in reduction.items() if k.startswith(name)] == [verdict], (name, reduction)
    assert re.search(r"^5 of \d+ checks FAILED$", out, re.M)


def test_check_fails_on_a_discrepancy_in_mujocos_model(capsys):
    """The same error on the other engine: a heavier link in MuJoCo than in Pinocchio."""
    pair = check.build_pair(SCENES["surface"])
    link2 = pair.mj_model.body("link2").id
    pair.mj_model.body_mass[link2] *= 1.01
    _, checks = check.run_checks(SCENES["surface"], pair=pair)
    by_name = {c.name: c for c in checks}
    assert not by_name["mass matrix M (rel)"].ok and not by_name["gravity G (rel)"].ok
    assert by_name["tip position (m)"].ok
    assert not check.print_checks(checks, io.StringIO())


def test_a_registered_check_runs_and_can_fail(capsys):
    seen = []

    def extra(ctx: check.CheckContext):
        seen.append((ctx.mode, len(ctx.states), ctx.plant is not None, ctx.nominal is not None))
        return [check.Check.at_most("extra check", 2.0, 1.0)]

    check.register("test-extra")(extra)
    try:
        assert "test-extra" in check.registered()
        with pytest.raises(check.InvalidParameterError, match="already registered"):
            check.register("test-extra")(extra)
        rc, out, _ = run_cli(["check", "--states", "2"], capsys)
    finally:
        check.unregister("test-extra")
    assert rc == 1
    assert seen == [("nominal", 2, True, True)]
    assert "extra check" in out and "FAIL" in out
    assert "test-extra" not in check.registered()


def test_check_records():
    assert check.Check.at_most("x", 1e-12, 1e-9).ok
    assert not check.Check.at_most("x", 2e-9, 1e-9).ok
    assert not check.Check.at_most("x", math.nan, 1e-9).ok
    buf = io.StringIO()
    assert check.print_checks([check.Check.at_most("a", 0.5, 1.0)], buf)
    assert buf.getvalue().split("\n")[0].split() == ["a", "5.000e-01", "<=", "1.0e+00", "ok"]
    assert not check.print_checks([], io.StringIO())  # no checks is no pass


def test_bad_input_exits_with_status_2(tmp_path, capsys):
    rc, _, err = run_cli(["check", "--model", str(tmp_path / "missing.xml")], capsys)
    assert rc == 2 and "not found" in err and "missing.xml" in err
    rc, _, err = run_cli(["check", "--states", "0"], capsys)
    assert rc == 2 and "--states" in err
    rc, _, err = run_cli(["check", "--nominal-scale", "-1"], capsys)
    assert rc == 2 and "nominal_scale" in err
    rc, _, err = run_cli(["check", "--model", str(_write(tmp_path, "two.xml", TWO_FREE_BODIES))], capsys)
    assert rc == 2 and "one moving body tree" in err and "a, b" in err
    rc, _, err = run_cli(["check", "--model", str(_write(tmp_path, "child.xml", FREE_CHILD))], capsys)
    assert rc == 2 and "cannot compile" in err and "free joint" in err  # MuJoCo itself refuses it
    rc, _, err = run_cli(["check", "--model", str(_write(tmp_path, "trees.xml", TWO_TREES))], capsys)
    assert rc == 2 and "one moving body tree" in err and "left, right" in err


def test_check_flags_pinocchios_coriolis_matrix_of_a_composite_joint(tmp_path, capsys):
    """A body with two hinges becomes a Pinocchio composite joint. M, bias and gravity agree with MuJoCo,
    but Pinocchio 4.1's computeCoriolisMatrix is inconsistent there (C v != b - G, as in
    stack-of-tasks/pinocchio#2053): the check reports it. If this starts passing, Pinocchio was fixed."""
    rc, out, _ = run_cli(["check", "--model", str(_write(tmp_path, "composite.xml", TWO_JOINTS_ONE_BODY))], capsys)
    lines = check_lines(out)
    for name in ("mass matrix M (rel)", "bias C v + G (rel)", "gravity G (rel)"):
        assert lines[name][-1] == "ok", name
    assert lines["C v = b - G identity (rel)"][-1] == "FAIL"
    assert rc == 1


def test_parser_has_subcommands():
    parser = build_parser()
    with pytest.raises(SystemExit) as info:
        parser.parse_args([])  # a subcommand is required
    assert info.value.code == 2
    args = parser.parse_args(["check"])
    assert args.command == "check" and args.model == check.DEFAULT_MODEL and args.states == 20


def test_console_entry_point_runs(tmp_path):
    """The module runs as a program (what the console script ``mobman`` calls), from any directory."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    proc = subprocess.run(
        [sys.executable, "-P", "-m", "mobman_mj.cli", "check", "--states", "2"],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert re.search(r"^all \d+ checks ok$", proc.stdout, re.M)
