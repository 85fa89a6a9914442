"""Regression on the metrics that matter: every shipped scenario with every controller at full length,
against the committed baselines in tests/baselines (update them on purpose with `mobman baseline --update`).

A metric worse than its tolerance fails; one better beyond it fails too, asking for the baseline to be
updated, so that the baselines stay true. Tolerances and keys: mobman_mj/baseline.py.
"""

from __future__ import annotations

import json

import pytest
from helpers import BASELINES, shipped_case, shipped_run

from mobman_mj import baseline
from mobman_mj import scenario as scn

pytestmark = pytest.mark.slow

DOCS = {p.stem: json.loads(p.read_text()) for p in sorted(BASELINES.glob("*.json"))}
CASES = [(s, c) for s, doc in DOCS.items() for c in doc["runs"]]


def test_every_shipped_scenario_and_controller_has_a_baseline():
    from mobman_mj import controllers

    assert set(DOCS) == set(scn.shipped()), "scenarios without baselines: run `mobman baseline --update`"
    for name, doc in DOCS.items():
        assert set(doc["runs"]) == set(controllers.CONTROLLERS), name
        assert doc["settings"]["duration_s"] == scn.resolve(name).duration_s, "baselines are full length"


@pytest.mark.parametrize(("scenario", "controller"), [shipped_case(s, c) for s, c in CASES])
def test_metrics_match_the_baseline(scenario, controller):
    doc = DOCS[scenario]
    baseline.check_engine(doc, f"the baseline of {scenario}")  # another MuJoCo or Pinocchio: refused, naming both
    assert doc["settings"]["duration_s"] == scn.resolve(scenario).duration_s  # shipped_run is full length
    res = shipped_run(scenario, controller)
    new = {"status": res.metrics["status"], "metrics": baseline.extract(res.metrics)}
    findings = baseline.compare_run(scenario, controller, doc["runs"][controller], new)
    assert not findings, "\n".join([*map(str, findings), baseline.platform_note(doc)])
