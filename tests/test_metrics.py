"""Streaming metrics against the plain reference over the whole trajectory, and the schema."""

from __future__ import annotations

import copy
import json
import math

import jsonschema
import numpy as np
import pytest

from mobman_mj import scenario as scn
from mobman_mj.loop import run
from mobman_mj.metrics import SCHEMA, MetricsSink, from_trajectory, validate
from mobman_mj.runner import build, run_scenario


def _close(a, b, path=""):
    if isinstance(a, dict):
        assert a.keys() == b.keys(), path
        for k in a:
            _close(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, list):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _close(x, y, f"{path}[{i}]")
    elif a is None or b is None:
        assert a is None and b is None, (path, a, b)
    else:
        assert a == pytest.approx(b, rel=1e-9, abs=1e-12), (path, a, b)


@pytest.fixture(scope="module")
def paper_short():
    sc = scn.resolve("paper").with_overrides(duration_s=3.0, tail_start_s=1.5)
    setup = build(sc)
    sinks = [MetricsSink(tail_start_s=sc.tail_start, settle_band=sc.settle_band) for _ in range(2)]
    tr = run(
        plant=setup.plant, reduction=setup.reduction, controller=scn.make_controller(sc, "adaptive_robust"),
        reference=sc.reference.build(), q0=setup.q0, duration_s=sc.duration_s, disturbance=sc.disturbance.build(),
        sinks=sinks[:1], chunk_rows=777,
    )  # fmt: skip
    return sc, tr, sinks[0]


def test_streaming_metrics_match_the_reference(paper_short):
    sc, tr, sink = paper_short
    assert tr.status == "completed"
    _close(sink.result(), from_trajectory(tr, tail_start_s=sc.tail_start, settle_band=sc.settle_band))


def test_metrics_do_not_depend_on_the_chunk_size(paper_short):
    """Chunks of 1 row and of the whole run give the same figures as 777 rows (to rounding)."""
    sc, tr, sink = paper_short
    for size in (1, tr.steps):
        other = MetricsSink(tail_start_s=sc.tail_start, settle_band=sc.settle_band)
        other.begin(dt=tr.dt, total_steps=tr.steps)
        for s in range(0, tr.steps, size):
            other.write({k: v[s : s + size] for k, v in tr.arrays.items()}, s)
        for ev in tr.events:
            other.event(ev)
        _close(other.result(), sink.result())


def test_settling_time_and_tail_by_hand():
    """A synthetic run: error 1 until t = 0.5 s then 0; settled at 0.5 s; tail from 0.6 s has zero error."""
    n, dt = 1000, 1e-3
    t = np.arange(n) * dt
    rows = {
        "t": t, "zeta": np.zeros((n, 3)), "zeta_d": np.zeros((n, 3)), "e_lambda": np.where(t < 0.5, 2.0, 0.5),
        "slip": np.full(n, -0.01), "in_contact": t < 0.9, "tau": np.tile([1.0, -2.0, 0.0, 0.0], (n, 1)),
        "saturated": np.zeros(n, dtype=bool), "c_hat": np.full((n, 5), np.nan), "delta": np.full(n, np.nan),
    }  # fmt: skip
    rows["zeta"][t < 0.5, 0] = 1.0
    m = MetricsSink(tail_start_s=0.6, settle_band=(0.02, 0.02, 0.02))
    m.begin(dt=dt, total_steps=n)
    m.write(rows, 0)
    r = m.result()
    assert r["tracking"]["settling_time_s"] == {"y": pytest.approx(0.5), "theta": 0.0, "theta1": 0.0}
    assert r["tracking"]["rms"]["y"] == pytest.approx(math.sqrt(0.5))
    assert r["tracking"]["tail_max"]["y"] == 0.0
    assert r["force"]["tail_mean_error"] == 0.5 and r["force"]["max_abs_error"] == 2.0
    assert r["slip"]["max_lateral_speed"] == 0.01
    assert r["contact"]["lost_time_s"] == pytest.approx(0.1)
    assert r["effort"]["integral_tau_sq"] == pytest.approx(5.0 * n * dt)
    assert r["chattering"]["tau_total_variation_per_s"]["wheel_R"] == 0.0
    assert r["adaptation"]["c_hat"] is None


def test_metrics_json_follows_the_schema_and_the_schema_can_fail(tmp_path):
    res = run_scenario(scn.resolve("paper"), "adaptive_robust", duration_s=0.5, out_dir=tmp_path, record=False)
    data = json.loads((tmp_path / "metrics.json").read_text())
    validate(data)
    for key in ("status", "scenario", "controller", "seed", "versions", "tracking", "force", "slip", "contact"):
        assert key in data
    assert data["versions"]["mujoco"] and data["determinism"]["machine"]
    assert res.metrics["tracking"]["rms"] == data["tracking"]["rms"]
    bad = copy.deepcopy(data)
    del bad["tracking"]["tail_rms"]["y"]
    with pytest.raises(jsonschema.ValidationError):
        validate(bad)
    bad = copy.deepcopy(data)
    bad["status"] = "crashed"
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(bad, SCHEMA)
    bad = copy.deepcopy(data)
    bad["slip"]["max_lateral_speed"] = float("nan")
    with pytest.raises(jsonschema.ValidationError, match="non-finite"):
        validate(bad)
