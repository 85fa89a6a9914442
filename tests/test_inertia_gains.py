"""Gains without hand-computed inertias: ``K_p = { scale_by_inertia = k }`` is k times the nominal M_L's
diagonal at the start (``controllers.gains.resolve_inertia_scaled``, ``scenario.make_controller``), and the
switches whose default depends on the robot (``gain(..., robot_default=...)``: ``inertia_metric``)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from reference_laws import SEVEN

from mobman_mj import controllers, runner
from mobman_mj import scenario as scn
from mobman_mj.controllers.base import Controller
from mobman_mj.dims import TWO_LINK

LAWS = controllers.registered()


def _per_coordinate(law: type[Controller]) -> list[str]:
    return [f.name for f in dataclasses.fields(law.Gains) if f.metadata.get("gain", {}).get("per_coordinate")]


def _by_robot(law: type[Controller]) -> list[str]:
    return [f.name for f in dataclasses.fields(law.Gains) if f.metadata.get("gain", {}).get("robot_default")]


def _paper_with(gains: dict) -> scn.Scenario:
    data = scn.to_dict(scn.resolve("paper"))
    data["gains"] = gains
    return scn.from_dict(data)


@pytest.mark.parametrize("name", sorted(LAWS))
def test_a_scaled_gain_is_the_factor_times_the_inertia(name):
    """K[i] = k M_L[i, i] for each per-coordinate gain of each law, on the inertias given."""
    law = LAWS[name]
    diag = (12.0, 0.5, 0.03)
    for key in _per_coordinate(law):
        sc = _paper_with({name: {key: {"scale_by_inertia": 4.0}}})
        built = scn.make_controller(sc, name, TWO_LINK, inertia=diag)
        assert getattr(built.gains, key) == tuple(4.0 * m for m in diag)


@pytest.mark.parametrize("name", sorted(LAWS))
def test_every_per_coordinate_gain_says_its_factors_unit(name):
    """``mobman list --gains`` prints each per-coordinate gain's scale_by_inertia unit (declared or derived)."""
    text = controllers.format_gains(LAWS[name].Gains)
    for d in LAWS[name].Gains.describe():
        if d["per_coordinate"]:
            assert d["inertia_unit"]
            line = next(x for x in text.splitlines() if x.strip().startswith(f"{d['key']} ="))
            assert f"scale_by_inertia = k }} in {d['inertia_unit']}" in line


def test_the_start_inertia_is_the_diagonal_of_L_T_M1_L():
    """``Reduction.inertia_diagonal`` against a plain NumPy M_L = L^T M^1 L (eq. (17)) at the paper's start."""
    s = runner.build(scn.resolve("paper"))
    red = s.reduction.evaluate(s.q0, np.zeros(s.reduction.dims.nz))
    plain = np.diag(red.L.T @ red.M1 @ red.L).copy()
    got = s.reduction.inertia_diagonal(s.q0)
    np.testing.assert_allclose(got, plain, rtol=1e-12, atol=0)
    assert np.all(got > 0)


def test_a_scaled_run_has_the_bits_of_its_resolved_list():
    """A run with K_p = { scale_by_inertia = k } gives the same rows as one with the list it resolves to: the start's
    evaluation leaves nothing behind."""
    s = runner.build(scn.resolve("paper"))
    diag = s.reduction.inertia_diagonal(s.q0)
    law = "adaptive_robust"
    scaled = _paper_with({law: {"K_p": {"scale_by_inertia": 0.5}}})
    listed = _paper_with({law: {"K_p": [0.5 * float(m) for m in diag]}})
    a, b = (runner.run_scenario(sc, law, duration_s=0.2, record=False, figures=False) for sc in (scaled, listed))
    assert a.traj.steps == b.traj.steps > 0
    for col in ("zeta", "tau_cmd", "lambda_h"):
        np.testing.assert_array_equal(getattr(a.traj, col), getattr(b.traj, col))


@pytest.mark.parametrize(
    ("table", "field", "what"),
    [
        ({"K_p": {"scale": 1.0}}, "gains.adaptive_robust.K_p.scale", "unknown key"),
        ({"K_p": {"scale_by_inertia": -1.0}}, "gains.adaptive_robust.K_p.scale_by_inertia", "> 0"),
        ({"K_p": {"scale_by_inertia": "10"}}, "gains.adaptive_robust.K_p.scale_by_inertia", "finite number"),
        ({"K_p": {}}, "gains.adaptive_robust.K_p", "needs scale_by_inertia"),
        ({"K_f": {"scale_by_inertia": 1.0}}, "gains.adaptive_robust.K_f", "per-coordinate gains only"),
    ],
)
def test_a_bad_scaled_gain_names_the_gain_and_the_key(table, field, what):
    with pytest.raises(scn.ScenarioError) as info:
        _paper_with({"adaptive_robust": table})
    assert info.value.field == field and what in str(info.value)


def test_a_scaled_gain_without_the_start_is_refused_naming_it():
    sc = _paper_with({"adaptive_robust": {"K_i": {"scale_by_inertia": 1.0}}})
    with pytest.raises(scn.ScenarioError) as info:
        scn.make_controller(sc, "adaptive_robust")
    assert info.value.field == "gains.adaptive_robust.K_i" and "start" in str(info.value)


@pytest.mark.parametrize("name", [n for n in sorted(LAWS) if _by_robot(LAWS[n])])
def test_a_robot_default_follows_the_robot_and_yields_to_a_given_value(name):
    """inertia_metric: off on the seed's 2-link robot (its printed law, its runs' numbers), on for an arm of
    seven joints; a value given is kept on both."""
    law = LAWS[name]
    for key in _by_robot(law):
        assert getattr(law(dims=TWO_LINK).gains, key) is False
        assert getattr(law(dims=SEVEN).gains, key) is True
        for given in (False, True):
            assert getattr(law(dims=SEVEN, **{key: given}).gains, key) is given
            assert getattr(law(dims=TWO_LINK, **{key: given}).gains, key) is given
