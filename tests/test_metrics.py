"""Streaming metrics against the plain reference over the whole trajectory, and the schema."""

from __future__ import annotations

import copy
import json
import math
from types import SimpleNamespace

import jsonschema
import numpy as np
import pytest

from mobman_mj import chunks, faults
from mobman_mj import scenario as scn
from mobman_mj.dims import TWO_LINK, Dims
from mobman_mj.errors import InvalidParameterError
from mobman_mj.loop import run
from mobman_mj.metrics import (
    SCHEMA_VERSION,
    MetricsSink,
    _validator,
    finalize,
    from_trajectory,
    schema,
    units_note,
    validate,
    zeta_names_of,
)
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
    sinks = [MetricsSink(tail_start_s=sc.tail_start, settle_band=sc.settle_band, dims=TWO_LINK) for _ in range(2)]
    tr = run(
        plant=setup.plant, reduction=setup.reduction, controller=scn.make_controller(sc, "adaptive_robust"),
        reference=sc.reference.build(), q0=setup.q0, duration_s=sc.duration_s, disturbance=sc.disturbance.build(),
        sinks=sinks[:1], chunk_rows=777,
    )  # fmt: skip
    return sc, tr, sinks[0]


def test_streaming_metrics_match_the_reference(paper_short):
    sc, tr, sink = paper_short
    assert tr.status == "completed"
    _close(sink.result(), from_trajectory(tr, tail_start_s=sc.tail_start, settle_band=sc.settle_band, dims=TWO_LINK))


def test_metrics_do_not_depend_on_the_chunk_size(paper_short):
    """Chunks of 1 row and of the whole run give the same figures as 777 rows (to rounding)."""
    sc, tr, sink = paper_short
    for size in (1, tr.steps):
        other = MetricsSink(tail_start_s=sc.tail_start, settle_band=sc.settle_band, dims=TWO_LINK)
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
        "lambda_h": np.full(n, 10.0), "lambda_sensed": np.where(t < 0.25, 13.0, 10.0),
    }  # fmt: skip
    rows["zeta"][t < 0.5, 0] = 1.0
    m = MetricsSink(tail_start_s=0.6, settle_band=(0.02, 0.02, 0.02), dims=TWO_LINK)
    m.begin(dt=dt, total_steps=n)
    m.write(rows, 0)
    r = m.result()
    assert r["tracking"]["settling_time_s"] == {"y": pytest.approx(0.5), "theta": 0.0, "theta1": 0.0}
    assert r["tracking"]["rms"]["y"] == pytest.approx(math.sqrt(0.5))
    assert r["tracking"]["tail_max"]["y"] == 0.0
    assert r["force"]["tail_mean_error"] == 0.5 and r["force"]["max_abs_error"] == 2.0
    assert r["force"]["sensor_max_abs_error"] == 3.0 and r["force"]["sensor_rms_error"] == pytest.approx(1.5)
    assert r["slip"]["max_lateral_speed"] == 0.01
    assert r["contact"]["lost_time_s"] == pytest.approx(0.1)
    assert r["effort"]["integral_tau_sq"] == pytest.approx(5.0 * n * dt)
    assert r["chattering"]["tau_total_variation_per_s"]["wheel_R"] == 0.0
    assert r["adaptation"]["c_hat"] is None


def test_metrics_json_follows_the_schema_and_the_schema_can_fail(tmp_path):
    res = run_scenario(scn.resolve("paper"), "adaptive_robust", duration_s=0.5, out_dir=tmp_path, record=False)
    data = json.loads((tmp_path / "metrics.json").read_text())
    validate(data, TWO_LINK)
    for key in ("status", "scenario", "controller", "seed", "versions", "tracking", "force", "slip", "contact"):
        assert key in data
    assert data["versions"]["mujoco"] and data["determinism"]["machine"]
    assert res.metrics["tracking"]["rms"] == data["tracking"]["rms"]
    bad = copy.deepcopy(data)
    del bad["tracking"]["tail_rms"]["y"]
    with pytest.raises(jsonschema.ValidationError):
        validate(bad, TWO_LINK)
    bad = copy.deepcopy(data)
    bad["status"] = "crashed"
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(bad, schema(TWO_LINK))
    bad = copy.deepcopy(data)
    bad["slip"]["max_lateral_speed"] = float("nan")
    with pytest.raises(jsonschema.ValidationError, match="non-finite"):
        validate(bad, TWO_LINK)


# -- any robot: the sinks sized by dims.Dims, on synthetic rows ----------------------------------------------------

SEVEN = Dims(arm=tuple(f"arm_{i}" for i in range(1, 8)), dependent=3, along="x")
ROBOTS = pytest.mark.parametrize("dims", [TWO_LINK, SEVEN], ids=["two_link", "seven"])


def synthetic_rows(dims: Dims, n: int = 3000, dt: float = 1e-3, seed: int = 0) -> dict[str, np.ndarray]:
    """Rows of every column (``chunks.allocate``) filled with known numbers: coordinate j's error decays as
    (j + 1) 0.1 exp(-t (j + 1)) plus a little noise, one coordinate left outside its band to the end, torques
    that differ per actuator, contact lost for a stretch, a few saturated rows, estimates on."""
    rng = np.random.default_rng(seed)
    rows = chunks.allocate(n, dims.nq, 0, dims)
    t = np.arange(n) * dt
    rows["t"][:] = t
    j = np.arange(dims.nz)
    rows["zeta_d"][:] = np.sin(np.outer(t, j + 1))
    err = (j + 1) * 0.1 * np.exp(-np.outer(t, j + 1)) + 1e-3 * rng.normal(size=(n, dims.nz))
    err[:, -1] += 0.5  # the last coordinate never settles
    rows["zeta"][:] = rows["zeta_d"] + err
    rows["lambda_hd"][:] = 10.0
    rows["lambda_h"][:] = 10.0 + np.exp(-t) + 0.01 * rng.normal(size=n)
    rows["e_lambda"][:] = rows["lambda_h"] - rows["lambda_hd"]
    rows["tau"][:] = np.sin(np.outer(t, np.arange(1, dims.ntau + 1))) * np.arange(1, dims.ntau + 1)
    rows["tau"][:] += 0.01 * rng.normal(size=rows["tau"].shape)
    rows["slip"][:] = 1e-4 * rng.normal(size=n)
    rows["in_contact"][:] = True
    rows["in_contact"][n // 3 : n // 3 + 50] = False
    rows["saturated"][rng.integers(0, n, 40)] = True
    rows["c_hat"][:] = 1.0 + np.outer(t, np.arange(1, 6))
    rows["delta"][:] = 1.0 / (1.0 + t)
    rows["lambda_sensed"][:] = rows["lambda_h"]
    return rows


def _feed(sink, rows: dict, size: int, dt: float = 1e-3) -> None:
    n = len(rows["t"])
    sink.begin(dt=dt, total_steps=n)
    for s in range(0, n, size):
        sink.write({k: v[s : s + size] for k, v in rows.items()}, s)


def _as_trajectory(rows: dict, dt: float = 1e-3, events=(), status: str = "completed") -> SimpleNamespace:
    """What ``from_trajectory`` reads of a Trajectory: its columns over every row, dt, events, status."""
    return SimpleNamespace(**rows, dt=dt, events=list(events), status=status)


@ROBOTS
@pytest.mark.parametrize("size", [1, 777, 3000])
def test_streaming_metrics_of_any_robot_match_the_reference(dims, size):
    rows = synthetic_rows(dims)
    band = tuple(0.01 * (k + 1) for k in range(dims.nz))
    sink = MetricsSink(tail_start_s=1.5, settle_band=band, dims=dims)
    _feed(sink, rows, size)
    got = sink.result()
    _close(got, from_trajectory(_as_trajectory(rows), tail_start_s=1.5, settle_band=band, dims=dims))
    # keyed by the robot's names, and by hand over the whole array
    for section in ("rms", "max", "tail_rms", "tail_max", "settling_time_s"):
        assert tuple(got["tracking"][section]) == dims.zeta_names
    for d in (got["effort"]["integral_tau_sq_per_actuator"], got["effort"]["max_abs_tau"]):
        assert tuple(d) == dims.tau_names
    assert tuple(got["chattering"]["tau_total_variation_per_s"]) == dims.tau_names
    e = rows["zeta"] - rows["zeta_d"]
    tail = rows["t"] >= 1.5
    for k, name in enumerate(dims.zeta_names):
        assert got["tracking"]["rms"][name] == pytest.approx(math.sqrt(np.mean(e[:, k] ** 2)), rel=1e-12)
        assert got["tracking"]["tail_max"][name] == np.abs(e[tail, k]).max()
    assert got["tracking"]["settling_time_s"][dims.zeta_names[-1]] is None  # outside its band to the end
    assert got["tracking"]["settling_time_s"][dims.zeta_names[0]] is not None
    tau = rows["tau"]
    for k, name in enumerate(dims.tau_names):
        assert got["effort"]["max_abs_tau"][name] == np.abs(tau[:, k]).max()
        tv = np.abs(np.diff(tau[:, k])).sum() / (rows["t"][-1] - rows["t"][0])
        assert got["chattering"]["tau_total_variation_per_s"][name] == pytest.approx(tv, rel=1e-9)
    assert got["effort"]["integral_tau_sq"] == pytest.approx((tau**2).sum() * 1e-3, rel=1e-12)
    assert got["contact"]["lost_time_s"] == pytest.approx(50 * 1e-3)


@ROBOTS
def test_sinks_refuse_a_band_or_rows_of_another_robot(dims):
    other = SEVEN if dims is TWO_LINK else TWO_LINK
    with pytest.raises(InvalidParameterError, match="settle_band"):
        MetricsSink(tail_start_s=1.0, settle_band=(0.02,) * other.nz, dims=dims)
    with pytest.raises(InvalidParameterError, match="settle_band"):
        faults.FaultMetrics([], settle_band=(0.02,) * other.nz, dims=dims)
    sink = MetricsSink(tail_start_s=1.0, settle_band=(0.02,) * dims.nz, dims=dims)
    sink.begin(dt=1e-3, total_steps=10)
    with pytest.raises(InvalidParameterError, match="zeta"):
        sink.write(synthetic_rows(other, n=10), 0)


def _document(result: dict, dims: Dims, faults_list: list) -> dict:
    """A whole metrics.json around the sink's sections (the run's own fields filled in by hand)."""
    return finalize(
        {
            "schema_version": SCHEMA_VERSION, "status": "completed", "reason": "", "scenario": "synthetic",
            "controller": "pd", "plant": "mujoco", "seed": 0,
            "versions": dict.fromkeys(("mobman_mj", "mujoco", "pin", "numpy", "python"), "0"),
            "determinism": dict.fromkeys(("mujoco", "machine", "cpu_flags", "blas"), "x"),
            "provenance": {
                "scenario": {"file": None, "sha256": "0" * 64, "source": ""},
                "law": {"spec": "pd", "name": "pd", "kind": "builtin", "module": None, "file": None, "sha256": None},
                "mobman_mj": {"version": "0", "git_commit": None, "git_dirty": None},
                "versions": dict.fromkeys(("mujoco", "pin", "numpy", "numba", "rerun", "python"), "0"),
                "cpu": {"model": "x", "flags": ""}, "seed": 0,
                "command": {"entry": "library", "argv": [], "call": "run_scenario('synthetic', 'pd')"},
            },
            "run": {"duration_s": 3.0, "simulated_s": 3.0, "timestep_s": 1e-3, "steps": 3000, "tail_start_s": 1.5},
            **result,
            "faults": faults_list,
            "timing": {"wall_s": 1.0, "cpu_s": 1.0, "real_time_factor": 3.0, "us_per_step": 333.0},
        }
    )  # fmt: skip


@pytest.fixture(scope="module")
def documents():
    """A whole metrics document of each robot, with one fault."""
    out = {}
    for dims in (TWO_LINK, SEVEN):
        rows = synthetic_rows(dims)
        band = (0.02,) * dims.nz
        sink = MetricsSink(tail_start_s=1.5, settle_band=band, dims=dims)
        fsink = faults.FaultMetrics([faults.make({"kind": "force_bias", "start_s": 1.0, "bias_n": 2.0})],
                                    settle_band=band, dims=dims)  # fmt: skip
        for s in (sink, fsink):
            _feed(s, rows, 1000)
            s.end(status="completed", reason="")
        out[dims] = _document(sink.result(), dims, fsink.result())
    return out


@ROBOTS
def test_the_schema_of_each_robot_takes_its_document_and_only_it(dims, documents):
    doc = documents[dims]
    validate(doc, dims)
    assert tuple(doc["faults"][0]["peak_error"]) == dims.zeta_names
    other = SEVEN if dims is TWO_LINK else TWO_LINK
    with pytest.raises(jsonschema.ValidationError):
        validate(doc, other)
    z, a = dims.zeta_names, dims.tau_names
    sections = (("tracking.rms", z), ("tracking.settling_time_s", z), ("effort.max_abs_tau", a),
                ("chattering.tau_total_variation_per_s", a), ("faults[0].peak_error", z))  # fmt: skip
    for section, names in sections:
        for change in ("missing", "extra"):
            bad = copy.deepcopy(doc)
            node = bad
            for part in section.replace("[0]", ".0").split("."):
                node = node[int(part)] if part.isdigit() else node[part]
            if change == "missing":
                del node[names[-1]]
            else:
                node["q_extra"] = 0.0
            with pytest.raises(jsonschema.ValidationError):
                validate(bad, dims)


@ROBOTS
def test_the_schema_of_each_robot_is_a_valid_draft_2020_12_schema(dims):
    # validate() builds its validator without checking the schema (a run would pay for it): this is that check
    sch = schema(dims)
    assert jsonschema.validators.validator_for(sch) is jsonschema.Draft202012Validator
    jsonschema.Draft202012Validator.check_schema(sch)
    broken = {**sch, "properties": {**sch["properties"], "status": {"type": "no-such-type"}}}
    with pytest.raises(jsonschema.SchemaError):
        jsonschema.Draft202012Validator.check_schema(broken)


def test_schema_and_validator_are_built_once_per_robot():
    assert schema(TWO_LINK) is schema(Dims(arm=("theta1", "theta2"), dependent=1, along="y"))
    assert schema(SEVEN) is schema(Dims(arm=tuple(f"arm_{i}" for i in range(1, 8)), dependent=3, along="x"))
    assert _validator(SEVEN) is _validator(SEVEN) and _validator(TWO_LINK) is _validator(TWO_LINK)
    assert schema(SEVEN)["properties"]["tracking"]["properties"]["rms"]["required"] == list(SEVEN.zeta_names)


@ROBOTS
def test_fault_metrics_of_any_robot_match_the_reference(dims):
    rows = synthetic_rows(dims)
    fs = [faults.make({"kind": "force_bias", "start_s": 0.5, "end_s": 1.0, "bias_n": 2.0}),
          faults.make({"kind": "step_force", "start_s": 2.0, "force_n": [1.0, 0.0]})]  # fmt: skip
    band = (0.03,) * dims.nz
    sink = faults.FaultMetrics(fs, settle_band=band, dims=dims)
    _feed(sink, rows, 333)
    sink.end(status="completed", reason="")
    got = sink.result()
    assert got == faults.from_trajectory(_as_trajectory(rows), fs, settle_band=band, dims=dims)
    a = np.abs(rows["zeta"] - rows["zeta_d"])
    w = (rows["t"] >= 0.5 - 1e-9) & (rows["t"] <= 1.0 + 2.0 + 1e-9)
    assert got[0]["peak_error"] == dict(zip(dims.zeta_names, a[w].max(axis=0).tolist(), strict=True))


def test_units_note_and_zeta_names_of():
    assert units_note(TWO_LINK.zeta_names) == "y in m, theta and theta1 in rad"
    assert units_note(SEVEN.zeta_names, SEVEN.zeta_units) == (
        "x in m, theta, arm_1, arm_2, arm_3, arm_5, arm_6 and arm_7 in rad"
    )
    sink = MetricsSink(tail_start_s=0.0, settle_band=(0.02,) * SEVEN.nz, dims=SEVEN)
    assert zeta_names_of(sink.result()) == SEVEN.zeta_names
