"""Every shipped scenario with every controller, at a short horizon: it completes, every logged number is
finite, metrics.json validates, and two runs with the same seed are bit-identical (dm_control-style)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from mobman_mj import controllers
from mobman_mj import scenario as scn
from mobman_mj.metrics import validate
from mobman_mj.runner import run_scenario

HORIZON_S = 0.4
CASES = [(s, c) for s in scn.shipped() for c in controllers.registered()]  # every law, no list to edit
# columns that are NaN by definition somewhere: estimates of laws without them, the contact point off contact
MAY_BE_NAN = {"c_hat", "delta", "contact_pos"}
# ... and per engine: the ideal world has no floor contact (its wheel forces are not modelled)
MAY_BE_NAN_IN = {"mujoco": set(), "ideal": {"wheel_normal"}}

TIMING = ("timing",)
#: runs that abort within the horizon, a finding of the law and not of the testbed (docs/soft-law.md), with the
#: start of their reason: they must keep aborting so (else remove the entry), finite, valid and deterministic
KNOWN_ABORTS: dict[tuple[str, str], str] = {}  # (wall_friction, adaptive_robust_soft) completes since its force clamp


def _strip_timing(m: dict) -> dict:
    """The metrics but timing, and with provenance's scenario.file cleared: it names the saved scenario of a run
    that wrote a folder and is null for one that did not (the rest of the provenance is the same)."""
    out = {k: v for k, v in m.items() if k not in TIMING}
    prov = out["provenance"]
    out["provenance"] = {**prov, "scenario": {**prov["scenario"], "file": None}}
    return out


@pytest.mark.parametrize(("scenario", "controller"), CASES, ids=[f"{s}-{c}" for s, c in CASES])
def test_scenario_runs_finite_valid_and_deterministic(tmp_path, scenario, controller):
    sc = scn.resolve(scenario)
    a = run_scenario(sc, controller, duration_s=HORIZON_S, out_dir=tmp_path, record=False, figures=False)
    tr = a.traj
    if (scenario, controller) in KNOWN_ABORTS:
        assert a.metrics["status"] == "aborted" and a.metrics["reason"].startswith(KNOWN_ABORTS[scenario, controller])
    else:
        assert a.metrics["status"] == "completed", a.metrics["reason"]
        assert tr.steps == round(HORIZON_S / tr.dt)
    for name, arr in tr.arrays.items():
        if name in MAY_BE_NAN | MAY_BE_NAN_IN[sc.plant.engine]:
            continue
        assert np.isfinite(arr[: tr.steps]).all(), name
    # estimates: finite for the laws that have them, all NaN for the others
    has = issubclass(controllers.registered()[controller], (controllers.Robust, controllers.AdaptiveRobust))
    assert a.metrics["plant"] == sc.plant.engine
    assert np.isfinite(tr.c_hat).all() if has else np.isnan(tr.c_hat).all()
    validate(json.loads((tmp_path / "metrics.json").read_text()), scn.scenario_dims(sc))
    # bit-for-bit: the same seed gives the same rows and the same metrics (timing aside)
    b = run_scenario(sc, controller, duration_s=HORIZON_S, record=False, figures=False)
    for name, arr in tr.arrays.items():
        np.testing.assert_array_equal(arr[: tr.steps], b.traj.arrays[name][: tr.steps], err_msg=name)
    assert _strip_timing(a.metrics) == _strip_timing(b.metrics)


def _rows_equal(a, b) -> bool:
    return all(np.array_equal(a.traj.arrays[k], b.traj.arrays[k], equal_nan=True) for k in a.traj.arrays)


def test_seed_changes_the_noise_and_nothing_else():
    noisy = scn.resolve("noisy")
    a = run_scenario(noisy, "adaptive_robust", duration_s=0.2, seed=1, record=False, figures=False)
    b = run_scenario(noisy, "adaptive_robust", duration_s=0.2, seed=2, record=False, figures=False)
    assert not _rows_equal(a, b)
    # where nothing is random, the seed changes nothing
    paper = scn.resolve("paper")
    c = run_scenario(paper, "adaptive_robust", duration_s=0.2, seed=1, record=False, figures=False)
    d = run_scenario(paper, "adaptive_robust", duration_s=0.2, seed=2, record=False, figures=False)
    assert _rows_equal(c, d)


def test_payload_jump_happens_once_and_keeps_the_state_continuous():
    """The mid-run payload change is an event, changes the plant's mass, and does not move the robot."""
    sc = scn.from_dict({**scn.to_dict(scn.resolve("payload")), "plant": {"payload_kg": 0.5, "payload_steps": [
        {"time_s": 0.1, "mass_kg": 1.5}]}, "duration_s": 0.3, "tail_start_s": -1.0})  # fmt: skip
    res = run_scenario(sc, "adaptive_robust", record=False, figures=False)
    tr = res.traj
    jumps = [e for e in tr.events if e.kind == "payload_change"]
    assert len(jumps) == 1 and jumps[0].t == pytest.approx(0.1, abs=tr.dt)
    k = jumps[0].step
    # one step across the jump moves the state by about what one step before it did
    before = np.abs(tr.q[k] - tr.q[k - 1]).max()
    across = np.abs(tr.q[k + 1] - tr.q[k]).max()
    assert across < 10 * before + 1e-9, (before, across)
    assert res.metrics["events"]["payload_change"] == 1


def test_wall_reference_keeps_the_constraint_solvable_with_margin():
    """Along the wall scenario's reference (platform on x = 0), |dh/dtheta_2| stays >= 0.2 m/rad, four
    times the reduction's guard, and |theta| far from the tan(theta) singularity (docs/running.md states the margin)."""
    from mobman_mj.runner import build

    sc = scn.resolve("wall")
    red = build(sc).reduction
    ref = sc.reference.build()
    zd, zd1, zd2 = np.zeros(3), np.zeros(3), np.zeros(3)
    worst, max_theta = np.inf, 0.0
    for t in np.arange(0.0, sc.duration_s, 0.01):
        ref.evaluate(t, zd, zd1, zd2)
        q = np.array([0.0, zd[0], zd[1], 0.0, 0.0, zd[2], -0.7])
        q[6] = red.solve_dependent(q)
        worst = min(worst, abs(red.constraint(q)[1]))
        max_theta = max(max_theta, abs(zd[1]))
    assert worst >= 0.2 >= 4 * red.guards.min_lever_m, worst
    assert max_theta <= 0.2
