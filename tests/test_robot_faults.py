"""Faults on every described robot (parameterised over the robot registry and the fault kinds, no list to edit).

Each kind's identity, as tests/test_faults.py has them on the 2-link robot, on a short run of each registered
robot's shipped scenario: the same commanded torques replayed open loop with and without the fault, so that what
differs is the fault's doing alone.
"""

from __future__ import annotations

import tomllib

import numpy as np
import pytest
from helpers import replay_law

from mobman_mj import faults, robots
from mobman_mj import scenario as scn
from mobman_mj.loop import run
from mobman_mj.runner import build, run_scenario

START, END, DURATION = 0.03, 0.06, 0.1
ROBOTS = sorted(robots.registered())
#: the robots read from a URDF: the kinds that edit the seed's scenes are refused on them
URDF_ROBOTS = [r for r in ROBOTS if not robots.written_in_mjcf(r)]
ON_ROBOTS = sorted(k for k, c in faults.KINDS.items() if c.on_described_robots)
NOT_ON_ROBOTS = sorted(k for k, c in faults.KINDS.items() if not c.on_described_robots)


def robot_scenario(robot: str) -> dict:
    """The first shipped scenario of ``robot``, as data, shortened, without its base disturbance, with a 0.2 kg
    payload at the tip that the nominal model knows (so that a payload can drop)."""
    for path in scn.shipped().values():
        data = tomllib.loads(path.read_text())
        if data.get("robot", robots.SEED_ROBOT) == robot and not data.get("faults"):
            data.update(duration_s=DURATION, tail_start_s=0.0, controllers=["pd"])
            data["disturbance"] = {"sin_amp": [0.0, 0.0], "cos_amp": [0.0, 0.0], "omega": 1.0}
            data["nominal"] = {**data.get("nominal", {}), "payload_kg": 0.2}
            data["plant"] = {**data.get("plant", {}), "payload_kg": 0.2}
            return data
    pytest.skip(f"no shipped scenario for robot {robot}")


def table(kind: str, actuators: tuple[str, ...], taus: np.ndarray | None = None) -> dict:
    """Kind ``kind``'s example in the window [START, END); an actuator fault on the arm's first joint (a torque
    limit at half what ``taus`` (steps, 2 + n) commands it at most in the window, so that it cuts)."""
    cls = faults.KINDS[kind]
    t = {"kind": kind, "start_s": START, **cls.example}
    if "end_s" in cls.keys():
        t["end_s"] = END
    if cls.category == faults.ACTUATOR:
        t["actuator"] = actuators[2]
    if "limit_nm" in t and taus is not None:  # half the most it commands in the fault's window
        k0, k1 = (round(len(taus) * s / DURATION) for s in (START, END))
        t["limit_nm"] = 0.5 * float(np.max(np.abs(taus[k0:k1, 2])))
    return t


def _run(sc: scn.Scenario, taus: np.ndarray):
    setup = build(sc)
    law = replay_law(taus, scn.scenario_dims(sc))
    tr = run(plant=setup.plant, reduction=setup.reduction, controller=law, reference=sc.reference.build(),
             q0=setup.q0, duration_s=sc.duration_s, faults=sc.faults or None)  # fmt: skip
    return tr, np.array(law.seen), setup


@pytest.fixture(scope="module", params=ROBOTS)
def clean(request):
    """(robot, its scenario data, the torques of its fault-free closed-loop run with PD, their open-loop replay)."""
    data = robot_scenario(request.param)
    sc = scn.from_dict(data, source=str(scn.shipped()[data["name"]]))
    closed = run_scenario(sc, "pd", record=False, figures=False)
    assert closed.traj.status == "completed", closed.traj.status
    taus = closed.traj.tau_cmd.copy()
    tr, seen, setup = _run(sc, taus)
    assert tr.status == "completed" and tr.steps == closed.traj.steps
    return request.param, data, taus, tr, seen, setup


def _with(clean, kind: str):
    """The scenario with one fault of ``kind``, and the replay of the clean run's torques under it."""
    _robot, data, taus, _tr, _seen, _setup = clean
    source = str(scn.shipped()[data["name"]])
    actuators = scn.scenario_dims(scn.from_dict(data, source=source)).tau_names
    sc = scn.from_dict({**data, "faults": [table(kind, actuators, taus)]}, source=source)
    return sc, *_run(sc, taus)


@pytest.mark.parametrize("kind", [k for k in ON_ROBOTS if faults.KINDS[k].category == faults.ACTUATOR])
def test_an_actuator_fault_changes_only_its_motor_on_a_robot(clean, kind):
    _robot, _data, _taus, tr0, _seen0, setup = clean
    sc, tr, _seen, _ = _with(clean, kind)
    f = sc.faults[0]
    first, stop = f.window_steps(tr.dt)
    j = scn.scenario_dims(sc).tau_names.index(f.actuator)
    lo, hi = setup.plant.tau_min, setup.plant.tau_max
    np.testing.assert_array_equal(tr.tau_cmd, tr0.tau_cmd)  # the rows keep the command
    others = [i for i in range(tr.tau.shape[1]) if i != j]
    np.testing.assert_array_equal(tr.tau[:, others], np.clip(tr.tau_cmd, lo, hi)[:, others])
    assert not np.array_equal(tr.tau[first:stop, j], np.clip(tr.tau_cmd[first:stop, j], lo[j], hi[j]))
    np.testing.assert_array_equal(tr.tau[:first], tr0.tau[:first])


@pytest.mark.parametrize("kind", [k for k in ON_ROBOTS if faults.KINDS[k].category == faults.SENSOR])
def test_a_sensor_fault_changes_what_the_law_sees_and_nothing_of_a_robot(clean, kind):
    _robot, _data, _taus, tr0, seen0, _setup = clean
    sc, tr, seen, _ = _with(clean, kind)
    first, stop = sc.faults[0].window_steps(tr.dt)
    for name in ("q", "qd", "lambda_h", "qpos"):
        np.testing.assert_array_equal(tr.arrays[name], tr0.arrays[name], err_msg=name)
    np.testing.assert_array_equal(seen[:first], seen0[:first])
    assert not np.array_equal(seen[first:stop], seen0[first:stop]), "the fault changed nothing the law sees"


@pytest.mark.parametrize("kind", [k for k in ON_ROBOTS if faults.KINDS[k].category == faults.PLANT])
def test_a_plant_fault_moves_a_robot(clean, kind):
    _robot, _data, _taus, tr0, _seen0, _setup = clean
    sc, tr, _seen, _ = _with(clean, kind)
    first, _ = sc.faults[0].window_steps(tr.dt)
    np.testing.assert_array_equal(tr.q[:first], tr0.q[:first])
    assert not np.array_equal(tr.q[first:], tr0.q[first:])


@pytest.mark.parametrize("robot", URDF_ROBOTS)
@pytest.mark.parametrize("kind", NOT_ON_ROBOTS)
def test_a_kind_a_robot_cannot_take_is_refused_naming_it(robot, kind):
    data = robot_scenario(robot)
    with pytest.raises(scn.ScenarioError) as info:
        scn.from_dict({**data, "faults": [table(kind, ())]}, source="robot.toml")
    assert info.value.field == "faults[0].kind" and "not available on a described robot" in str(info.value)


@pytest.mark.parametrize("robot", ROBOTS)
def test_an_actuator_fault_naming_no_motor_of_the_robot_lists_its_motors(robot):
    data = robot_scenario(robot)
    bad = {"kind": "torque_bias", "start_s": START, "actuator": "no_such_joint", "bias_nm": 1.0}
    with pytest.raises(scn.ScenarioError) as info:
        scn.from_dict({**data, "faults": [bad]}, source="robot.toml")
    names = scn.scenario_dims(scn.from_dict(data, source="robot.toml")).tau_names
    assert info.value.field == "faults[0].actuator" and all(n in str(info.value) for n in names)


# -- a payload at the tip: the plant's (its steps, its drop) and the one the nominal model assumes ---------------------
@pytest.mark.parametrize("robot", ROBOTS)
def test_a_payload_at_the_tip_weighs_on_both_engines(robot):
    import pinocchio as pin

    data = robot_scenario(robot)
    unloaded = {**data, "nominal": {**data["nominal"], "payload_kg": 0.0},
                "plant": {**data["plant"], "payload_kg": 0.0}}  # fmt: skip
    bare = build(scn.from_dict(unloaded, source="robot.toml"))
    loaded = build(scn.from_dict(data, source="robot.toml"))
    mass = [pin.computeTotalMass(s.reduction.nominal.model) for s in (bare, loaded)]
    assert mass[1] - mass[0] == pytest.approx(0.2, abs=1e-12)
    if robots.written_in_mjcf(robot):
        return  # (no wrist sensor: it senses the contact itself)
    sensor = [s.plant.model.site_bodyid[s.plant.model.site("wrist_ft").id] for s in (bare, loaded)]
    beyond = [s.plant.model.body_subtreemass[b] for s, b in zip((bare, loaded), sensor, strict=True)]
    assert beyond[1] - beyond[0] == pytest.approx(0.2, abs=1e-12)


@pytest.mark.parametrize("robot", ROBOTS)
def test_a_payload_step_on_a_robot_changes_its_motion_from_the_step_on(robot):
    data = robot_scenario(robot)
    steps = {**data, "plant": {**data["plant"], "payload_steps": [{"time_s": START, "mass_kg": 2.0}]}}
    runs = {name: run_scenario(scn.from_dict(d, source="robot.toml"), "pd", record=False, figures=False)
            for name, d in (("clean", data), ("steps", steps))}  # fmt: skip
    k = round(START / runs["clean"].traj.dt)
    assert all(r.traj.status == "completed" for r in runs.values())
    q0, q1 = runs["clean"].traj.q, runs["steps"].traj.q
    np.testing.assert_array_equal(q1[: k - 1], q0[: k - 1])  # the same plant until the step
    assert not np.array_equal(q1[k + 1 :], q0[k + 1 :])
    assert any("payload on" in e.message for e in runs["steps"].traj.events)
