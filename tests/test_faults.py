"""Faults: the registry's kinds, their validation, where each acts, the events, the metrics, the figures.

Most tests run over the registry (``faults.KINDS``), each kind with its own ``example`` parameters, so that a new
kind is covered with no list to edit. The runs are short (0.5 s: the fault from 0.15 s to 0.3 s).
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from helpers import replay_law, shipped_case, shipped_run

from mobman_mj import controllers, faults
from mobman_mj import scenario as scn
from mobman_mj.cli import main
from mobman_mj.controllers.adaptive_robust_plus import AdaptiveRobustPlus
from mobman_mj.dims import TWO_LINK
from mobman_mj.errors import InvalidParameterError
from mobman_mj.faults.base import ACTUATORS
from mobman_mj.guards import EVENT_KINDS
from mobman_mj.loop import run
from mobman_mj.metrics import validate
from mobman_mj.runner import build, run_scenario

KINDS = sorted(faults.KINDS)
START, END, DURATION = 0.15, 0.3, 0.5
LAW = "adaptive_robust_plus"


def base_data() -> dict:
    """The paper's reference and start from E7, the exact nominal model, no base disturbance, a 0.2 kg payload
    that the nominal model knows (so that a payload can drop), 0.5 s."""
    d = scn.to_dict(scn.resolve("paper"))
    d.update(name="faulty", duration_s=DURATION, tail_start_s=-1.0, faults=[])
    d["nominal"] = {"scale": 1.0, "body_scales": {}, "payload_kg": 0.2}
    d["plant"]["payload_kg"] = 0.2
    d["disturbance"] = {"sin_amp": [0.0, 0.0], "cos_amp": [0.0, 0.0], "omega": 1.0}
    return d


def table(kind: str, **extra) -> dict:
    cls = faults.KINDS[kind]
    t = {"kind": kind, "start_s": START, **cls.example}
    if "end_s" in cls.keys():
        t["end_s"] = END
    return {**t, **extra}


def scenario_with(*tables: dict) -> scn.Scenario:
    return scn.from_dict({**base_data(), "faults": list(tables)})


@pytest.fixture(scope="module")
def nominal():
    """The run without faults (every row kept)."""
    return run_scenario(scenario_with(), LAW, record=False, figures=False)


# --- the registry and the parameters ---------------------------------------------------------------------------
def test_the_kinds_span_actuator_sensor_and_plant_faults_and_the_issue_list():
    cats = {cls.category for cls in faults.KINDS.values()}
    assert cats == {faults.ACTUATOR, faults.SENSOR, faults.PLANT}
    asked = {
        "torque_bias", "loss_of_effectiveness", "dead_motor", "stuck_motor", "torque_limit",  # actuator
        "force_bias", "force_dropout", "encoder_quantisation", "velocity_noise_burst", "delay_jump",  # sensor
        "impulse", "step_force", "friction_patch", "surface_step", "surface_gap", "payload_drop",  # plant
    }  # fmt: skip
    assert asked <= set(faults.KINDS)
    assert {"fault_start", "fault_end"} <= set(EVENT_KINDS)


@pytest.mark.parametrize("kind", KINDS)
def test_each_kind_is_one_described_class_whose_table_round_trips(kind):
    cls = faults.KINDS[kind]
    assert cls.kind == kind and cls.summary and cls.category in (faults.ACTUATOR, faults.SENSOR, faults.PLANT)
    f = faults.make(table(kind))
    assert faults.make(f.to_table()) == f
    lines = cls.describe()
    for p in cls.params():
        assert any(line.startswith(f"{p.name}  [") for line in lines), (p.name, lines)
        assert p.metadata["param"]["doc"]


@pytest.mark.parametrize("kind", KINDS)
def test_every_parameter_refuses_a_wrong_type_naming_itself(kind):
    for p in faults.KINDS[kind].params():
        m = p.metadata["param"]
        bad = 1.0 if m["choices"] or m["names"] else "a string"
        with pytest.raises(InvalidParameterError) as exc:
            faults.make(table(kind, **{p.name: bad}))
        assert exc.value.name == p.name, (p.name, str(exc.value))


@pytest.mark.parametrize("kind", KINDS)
def test_numbers_must_be_finite_and_required_keys_present(kind):
    cls = faults.KINDS[kind]
    for p in cls.params():
        m = p.metadata["param"]
        if m["choices"] or m["names"] or isinstance(p.default, bool):
            continue
        value = [math.nan] * m["length"] if m["length"] else math.inf
        with pytest.raises(InvalidParameterError, match="finite") as exc:
            faults.make(table(kind, **{p.name: value}))
        assert exc.value.name == p.name
    for p in (*cls.params(), *(f for f in dataclasses.fields(cls) if f.name == "start_s")):
        if p.default is dataclasses.MISSING:
            t = table(kind)
            del t[p.name]
            with pytest.raises(InvalidParameterError, match="missing") as exc:
                faults.make(t)
            assert exc.value.name == p.name
    with pytest.raises(InvalidParameterError, match="valid keys") as exc:
        faults.make(table(kind, colour="red"))
    assert exc.value.name == "colour"


def test_an_integer_too_large_for_a_float_is_not_finite():
    for key, value in (("start_s", 10**400), ("extra_steps", -(10**400))):
        with pytest.raises(InvalidParameterError, match="finite") as exc:
            faults.make({**table("delay_jump"), key: value})
        assert exc.value.name == key


def test_windows_end_after_they_start_and_instantaneous_kinds_refuse_end_s():
    with pytest.raises(InvalidParameterError, match=r"> 0\.15") as exc:
        faults.make(table("torque_bias", end_s=0.1))
    assert exc.value.name == "end_s"
    for kind in ("impulse", "payload_drop"):
        with pytest.raises(InvalidParameterError, match="no end_s"):
            faults.make({**table(kind), "end_s": 1.0})
    with pytest.raises(InvalidParameterError, match=">= 0"):
        faults.make(table("torque_bias", start_s=-1.0))
    f = faults.make(table("impulse", duration_s=0.0105))
    assert f.window_steps(0.001) == (150, 161)  # at least the whole steps of the duration
    assert faults.make(table("payload_drop")).window_steps(0.001) == (150, 151)
    assert faults.make({"kind": "dead_motor", "start_s": 1.0, "actuator": "theta1"}).window_steps(0.001) == (1000, None)


def test_an_unknown_kind_names_the_entry_and_lists_the_kinds(tmp_path, capsys):
    with pytest.raises(scn.ScenarioError) as exc:
        scenario_with(table("dead_motor"), {"kind": "gremlin", "start_s": 1.0})
    assert exc.value.field == "faults[1].kind"
    assert all(k in str(exc.value) for k in faults.KINDS)
    path = tmp_path / "bad.toml"
    path.write_text('name = "bad"\ncontrollers = ["pd"]\n[[faults]]\nkind = "gremlin"\nstart_s = 1.0\n')
    assert main(["run", str(path), "--no-record"]) == 2
    err = capsys.readouterr().err
    assert "faults[0].kind" in err and "valid kinds" in err and "Traceback" not in err


def test_scenario_errors_name_the_fault_field():
    cases = [
        (table("loss_of_effectiveness", gain=1.0), "faults[0].gain"),
        (table("torque_bias", actuator="wheel_X"), "faults[0].actuator"),
        ({**table("dead_motor"), "start_s": "soon"}, "faults[0].start_s"),
    ]
    for t, field in cases:
        with pytest.raises(scn.ScenarioError) as exc:
            scenario_with(t)
        assert exc.value.field == field, str(exc.value)
    with pytest.raises(scn.ScenarioError) as exc:
        scn.from_dict({**base_data(), "faults": {"kind": "dead_motor"}})
    assert exc.value.field == "faults"
    with pytest.raises(scn.ScenarioError) as exc:
        scn.from_dict({**base_data(), "plant": {"payload_kg": 0.0}, "faults": [table("payload_drop")]})
    assert exc.value.field == "faults[0].remaining_kg"
    with pytest.raises(scn.ScenarioError) as exc:
        scenario_with(table("surface_step"), table("surface_gap"))
    assert exc.value.field == "faults[1].kind"
    with pytest.raises(scn.ScenarioError, match="surface plane") as exc:
        build(scenario_with(table("surface_step", edge_axis="z")))
    assert exc.value.field == "faults[0].edge_axis"
    ideal = {**base_data(), "plant": {**base_data()["plant"], "engine": "ideal"}}
    with pytest.raises(scn.ScenarioError, match="mujoco") as exc:
        scn.from_dict({**ideal, "faults": [table("dead_motor"), table("friction_patch")]})
    assert exc.value.field == "faults[1].kind"
    assert scn.from_dict({**ideal, "faults": [table("payload_drop")]}).faults[0].kind == "payload_drop"


def test_a_scenario_with_faults_round_trips():
    sc = scenario_with(*(table(k) for k in KINDS if not faults.KINDS[k].replaces_surface))
    assert scn.from_dict(scn.to_dict(sc), source=sc.source) == sc
    assert len(sc.faults) == len(KINDS) - 2


# --- where each fault acts --------------------------------------------------------------------------------------
@pytest.mark.parametrize("kind", KINDS)
def test_a_fault_acts_from_its_start_with_events_and_streamed_metrics(kind, nominal):
    sc = scenario_with(table(kind))
    setup = build(sc)
    sink = faults.FaultMetrics(sc.faults, settle_band=sc.settle_band, dims=TWO_LINK)
    tr = run(
        plant=setup.plant, reduction=setup.reduction, controller=scn.make_controller(sc, LAW),
        reference=sc.reference.build(), q0=setup.q0, duration_s=sc.duration_s, sensors=sc.sensors.build(),
        faults=sc.faults, sinks=[sink], chunk_rows=37,
    )  # fmt: skip
    first, stop = sc.faults[0].window_steps(tr.dt)
    # before the start, the run is the run without faults, bit for bit
    for name, arr in tr.arrays.items():
        np.testing.assert_array_equal(arr[:first], nominal.traj.arrays[name][:first], err_msg=name)
    # from it, the fault changes something
    after = slice(first, tr.steps)
    ref = nominal.traj.arrays
    assert any(not np.array_equal(a[after], ref[n][after], equal_nan=True) for n, a in tr.arrays.items())
    # its start and end are events at the window's steps
    evs = [(e.kind, e.step) for e in tr.events if e.kind.startswith("fault")]
    expected = [("fault_start", first)] + ([("fault_end", stop)] if stop is not None and stop < tr.steps else [])
    if tr.status == "completed":
        assert evs == expected
    else:
        assert evs == expected[: len(evs)] and evs[0] == expected[0], (evs, tr.reason)
    assert all(e.message.startswith(f"faults[0] {kind}") for e in tr.events if e.kind.startswith("fault"))
    # the streamed metrics equal the plain reference and follow the schema
    got = sink.result()
    assert got == faults.from_trajectory(tr, sc.faults, settle_band=sc.settle_band, dims=TWO_LINK)
    assert got[0]["kind"] == kind and got[0]["started"] and got[0]["survived"] == (tr.status == "completed")
    assert got[0]["start_s"] == pytest.approx(START)


def replay(nominal, *tables: dict):
    sc = scenario_with(*tables)
    setup = build(sc)
    law = replay_law(nominal.traj.tau_cmd.copy(), setup.reduction.dims)
    tr = run(
        plant=setup.plant, reduction=setup.reduction, controller=law, reference=sc.reference.build(),
        q0=setup.q0, duration_s=sc.duration_s, faults=sc.faults or None,
    )  # fmt: skip
    return tr, np.array(law.seen), sc


def true_view(tr) -> np.ndarray:
    return np.column_stack([tr.zeta, tr.zetad, tr.lambda_h])


PLANT_COLUMNS = ("q", "qd", "lambda_h", "wheel_normal", "slip", "qpos")


@pytest.mark.parametrize("kind", [k for k in KINDS if faults.KINDS[k].category == faults.SENSOR])
def test_a_sensor_fault_changes_what_the_law_sees_and_nothing_of_the_plant(kind, nominal):
    clean, seen0, _ = replay(nominal)
    tr, seen, sc = replay(nominal, table(kind))
    first, stop = sc.faults[0].window_steps(tr.dt)
    for name in PLANT_COLUMNS:  # the same torques: the same plant, bit for bit, and the same true rows
        np.testing.assert_array_equal(tr.arrays[name], clean.arrays[name], err_msg=name)
    np.testing.assert_array_equal(seen0, true_view(clean))  # without faults the law sees the true state
    np.testing.assert_array_equal(seen[:first], seen0[:first])
    assert not np.array_equal(seen[first:stop], seen0[first:stop]), "the fault changed nothing the law sees"


@pytest.mark.parametrize("kind", [k for k in KINDS if faults.KINDS[k].category == faults.ACTUATOR])
def test_an_actuator_fault_changes_what_one_motor_receives_and_keeps_the_command(kind, nominal):
    clean, _, _ = replay(nominal)
    tr, _, sc = replay(nominal, table(kind))
    f = sc.faults[0]
    first, stop = f.window_steps(tr.dt)
    j = ACTUATORS.index(f.actuator)
    np.testing.assert_array_equal(tr.tau_cmd, clean.tau_cmd)  # the rows keep the command
    np.testing.assert_array_equal(tr.tau[:first], clean.tau[:first])
    others = [i for i in range(4) if i != j]
    lo, hi = build(sc).plant.tau_min, build(sc).plant.tau_max
    inside = slice(first, stop)
    assert not np.array_equal(tr.tau[inside, j], np.clip(tr.tau_cmd[inside, j], lo[j], hi[j]))
    np.testing.assert_array_equal(tr.tau[:, others], np.clip(tr.tau_cmd, lo, hi)[:, others])
    np.testing.assert_array_equal(tr.tau[stop:, j], np.clip(tr.tau_cmd[stop:, j], lo[j], hi[j]))


@pytest.mark.parametrize("kind", [k for k in KINDS if faults.KINDS[k].category == faults.PLANT])
def test_a_plant_fault_changes_the_world_and_the_law_sees_it_truly(kind, nominal):
    clean, _, _ = replay(nominal)
    tr, seen, sc = replay(nominal, table(kind))
    first, _ = sc.faults[0].window_steps(tr.dt)
    np.testing.assert_array_equal(tr.q[:first], clean.q[:first])
    assert not np.array_equal(tr.q[first:], clean.q[first : tr.steps])  # the same torques, another motion
    np.testing.assert_array_equal(seen, true_view(tr)[: len(seen)])  # the law sees the true measurement


def test_actuator_rules():
    def out(kind: str, tau, **p) -> tuple[np.ndarray, bool]:
        f = faults.make({"kind": kind, "start_s": 0.0, "actuator": "theta1", **p})
        st = faults.FaultState(0, 0.001, 0, ACTUATORS)
        plant = type("P", (), {"tau_applied": np.array([1.0, 2.0, 3.5, 4.0])})()
        f.begin(st, plant)
        x = np.array(tau, dtype=float)
        return x, f.actuate(st, 0.0, x)

    tau = [10.0, -10.0, 8.0, -3.0]
    cases = [
        ("torque_bias", {"bias_nm": -2.0}, [10, -10, 6, -3], False),
        ("loss_of_effectiveness", {"gain": 0.25}, [10, -10, 2, -3], False),
        ("dead_motor", {}, [10, -10, 0, -3], False),
        ("stuck_motor", {}, [10, -10, 3.5, -3], False),  # the torque applied before the start
        ("torque_limit", {"limit_nm": 5.0}, [10, -10, 5, -3], True),
        ("torque_limit", {"limit_nm": 9.0}, [10, -10, 8, -3], False),
    ]
    for kind, p, expected, limited in cases:
        x, cut = out(kind, tau, **p)
        assert x.tolist() == expected and cut is limited, kind


def test_a_limited_torque_counts_as_saturated(nominal):
    res = run_scenario(scenario_with(table("torque_limit", actuator="theta1", limit_nm=0.5)), LAW, record=False,
                       figures=False)  # fmt: skip
    tr = res.traj
    first, stop = res.scenario.faults[0].window_steps(tr.dt)
    cut = np.abs(tr.tau_cmd[first:stop, 2]) > 0.5
    assert cut.any()
    assert tr.saturated[first:stop][cut].all()
    np.testing.assert_array_equal(np.abs(tr.tau[first:stop, 2]) <= 0.5, True)


# --- non-finite sensors -----------------------------------------------------------------------------------------
def test_a_nan_from_a_sensor_aborts_naming_the_fault_unless_the_law_handles_it():
    sc = scenario_with(table("force_dropout", mode="nan"))
    res = run_scenario(sc, LAW, record=False, figures=False)
    m = res.metrics
    assert m["status"] == "aborted"
    assert "faults[0] force_dropout" in m["reason"] and "lambda_h" in m["reason"]
    assert "handles_nonfinite" in m["reason"]
    assert m["run"]["simulated_s"] == pytest.approx(START)
    assert m["faults"][0]["survived"] is False and m["faults"][0]["recovery_time_s"] is None

    class Tolerant(AdaptiveRobustPlus):
        """Reads a missing force as the set-point."""

        name = "tolerant"
        handles_nonfinite = True

        def compute(self, inp):
            if not math.isfinite(inp.lambda_h):
                inp.lambda_h = inp.lambda_ref
            return super().compute(inp)

    setup = build(sc)
    tr = run(
        plant=setup.plant, reduction=setup.reduction, controller=Tolerant(), reference=sc.reference.build(),
        q0=setup.q0, duration_s=sc.duration_s, faults=sc.faults,
    )  # fmt: skip
    assert tr.status == "completed", tr.reason
    assert np.isfinite(tr.tau).all()


# --- metrics, recording, figures --------------------------------------------------------------------------------
def test_fault_metrics_on_a_hand_made_error():
    """dt = 0.1 s; the error leaves the 0.02 band on theta at t = 1.0 .. 1.3 s with a peak 0.5 at 1.2 s, and a
    0.03 blip on y at 4.0 s, after the peak window (1.0 to 1.5 + 2 s) but before the end."""
    f = faults.make({"kind": "torque_bias", "start_s": 1.0, "end_s": 1.5, "actuator": "theta1", "bias_nm": 1.0})
    n = 60
    t = np.arange(n) * 0.1
    zeta = np.zeros((n, 3))
    zeta[10:14, 1] = [0.1, 0.2, 0.5, 0.05]
    zeta[40, 0] = 0.03
    zeta[5, 2] = 0.9  # before the start: no part of the fault's peak
    el = np.zeros(n)
    el[12] = -4.0
    rows = {"t": t, "zeta": zeta, "zeta_d": np.zeros((n, 3)), "e_lambda": el}
    sink = faults.FaultMetrics([f], settle_band=(0.02, 0.02, 0.02), dims=TWO_LINK)
    sink.begin(dt=0.1, total_steps=n)
    for s in range(0, n, 7):
        sink.write({k: v[s : s + 7] for k, v in rows.items()}, s)
    sink.end(status="completed", reason="")
    (got,) = sink.result()
    assert got["peak_error"] == {"y": 0.0, "theta": 0.5, "theta1": 0.0}
    assert got["peak_force_error_n"] == 4.0
    assert got["recovery_time_s"] == pytest.approx(4.0 + 0.1 - 1.0)
    assert (got["start_s"], got["end_s"], got["started"], got["survived"]) == (1.0, 1.5, True, True)
    sink.end(status="aborted", reason="x")
    assert sink.result()[0]["recovery_time_s"] is None and sink.result()[0]["survived"] is False


def test_a_fault_after_the_end_is_refused_naming_it_and_the_duration():
    """A fault the scenario's own run never reaches would act on nothing: refused (it was accepted silently)."""
    late = {**table("dead_motor"), "start_s": 5.0, "end_s": 6.0}
    with pytest.raises(scn.ScenarioError, match=r"faults\[0\]\.start_s: dead_motor starts at 5 s.*duration_s = 0\.5 s"):
        run_scenario(scenario_with(late), LAW, record=False, figures=False)


def test_a_fault_after_the_end_of_a_shortened_run_changes_nothing_and_says_so(nominal):
    """A run shortened by duration_s (--duration) ends before the fault: the rows are the nominal run's, the fault
    never started, and a warning event says it does not act."""
    late = {**table("dead_motor"), "start_s": 5.0, "end_s": 6.0}
    sc = scn.from_dict({**base_data(), "duration_s": 10.0, "faults": [late]})
    res = run_scenario(sc, LAW, record=False, figures=False, duration_s=nominal.scenario.duration_s)
    assert res.warnings == ["faults[0] dead_motor starts at 5 s, after the end of this run shortened to 0.5 s: it does "
                            "not act"]  # fmt: skip
    assert res.metrics["events"]["warning"] == 1
    for name, arr in res.traj.arrays.items():
        np.testing.assert_array_equal(arr, nominal.traj.arrays[name], err_msg=name)
    (entry,) = res.metrics["faults"]
    assert entry["started"] is False and entry["recovery_time_s"] is None and entry["peak_error"]["y"] is None
    assert nominal.metrics["faults"] == []


def test_metrics_json_has_the_faults_list_and_the_recording_its_events(tmp_path):
    from rerun.chunk import RrdReader

    res = run_scenario(scenario_with(table("impulse")), LAW, out_dir=tmp_path, figures=False)
    m = json.loads((tmp_path / "metrics.json").read_text())
    validate(m, TWO_LINK)
    assert [f["kind"] for f in m["faults"]] == ["impulse"] and m["events"]["fault_start"] == 1
    texts = []
    for chunk in RrdReader(res.files["recording"]).stream().collect().stream():
        if chunk.entity_path.lstrip("/") == "events" and not chunk.is_static:
            texts += [x[0] for x in chunk.to_record_batch().column("TextLog:text").to_pylist()]
    assert any(x.startswith("fault_start: faults[0] impulse: impulse_ns = [5, 0] N s") for x in texts), texts
    assert "fault_end: faults[0] impulse ended" in texts


def test_the_error_figure_shades_the_fault_windows(nominal):
    from mobman_mj.figures import build_figures

    res = run_scenario(scenario_with(table("torque_bias"), table("impulse", start_s=0.4)), LAW, record=False,
                       figures=False)  # fmt: skip
    fig = build_figures([(LAW, res.traj)])["tracking_error.png"]
    for ax in fig.axes:
        spans = sorted(p.get_x() for p in ax.patches)
        widths = sorted(p.get_width() for p in ax.patches)
        assert spans == pytest.approx([START, 0.4]) and widths == pytest.approx([0.02, END - START])
    assert not build_figures([(LAW, nominal.traj)])["tracking_error.png"].axes[0].patches


# --- the shipped fault scenarios --------------------------------------------------------------------------------
FAULT_SCENARIOS = [n for n in scn.shipped() if n.startswith("fault_")]


def test_the_shipped_fault_scenarios_cover_five_kinds_of_every_category():
    assert len(FAULT_SCENARIOS) >= 5
    kinds = {f.kind for n in FAULT_SCENARIOS for f in scn.resolve(n).faults}
    assert len(kinds) >= 5
    assert {faults.KINDS[k].category for k in kinds} == {faults.ACTUATOR, faults.SENSOR, faults.PLANT}
    for n in FAULT_SCENARIOS:
        sc = scn.resolve(n)
        assert sc.faults, n
        assert all(f.start_s < sc.duration_s for f in sc.faults), n


@pytest.mark.slow
@pytest.mark.parametrize(
    ("scenario", "law"), [shipped_case(s, c) for s in FAULT_SCENARIOS for c in controllers.registered()]
)  # fmt: skip
def test_every_fault_scenario_with_every_law_writes_its_faults_list(scenario, law):
    res = shipped_run(scenario, law)  # the regression test's run, simulated once (helpers.shipped_run)
    m = res.metrics
    validate(m, TWO_LINK)
    assert [f["kind"] for f in m["faults"]] == [f.kind for f in res.scenario.faults]
    assert all(f["survived"] == (m["status"] == "completed") for f in m["faults"])


def test_a_sweep_row_has_each_fault_entry_as_columns(nominal):
    from mobman_mj.sweep.results import flatten

    res = run_scenario(scenario_with(table("torque_bias"), table("impulse", start_s=0.4)), LAW, record=False,
                       figures=False)  # fmt: skip
    row = flatten(res.metrics)
    for i, entry in enumerate(res.metrics["faults"]):
        assert row[f"faults[{i}].kind"] == entry["kind"]
        assert row[f"faults[{i}].recovery_time_s"] == entry["recovery_time_s"]
        assert row[f"faults[{i}].peak_error.theta"] == entry["peak_error"]["theta"]
    assert not any(k.startswith("faults") for k in flatten(nominal.metrics))
