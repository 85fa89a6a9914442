"""A sweep worker's reuse of compiled plants and models (mobman_mj.sweep.reuse): a rewound plant is the built one
array for array, reused runs give the bits of fresh runs, the keys follow the build's inputs, the pools' rules."""

from __future__ import annotations

import inspect
import shutil
from pathlib import Path

import mujoco
import numpy as np
import pytest

from mobman_mj import overrides, runner
from mobman_mj import scenario as scn
from mobman_mj.errors import InvalidParameterError
from mobman_mj.plant import Plant
from mobman_mj.sweep import execute, results, reuse, spec

RUN_S = 0.3  # s: every run here


#: the constraint Jacobian's sparse structure: MuJoCo fills it only for a sparse Jacobian (``mj_isSparse``); with
#: a dense one (this robot's 10 dofs, ``jacobian = auto``) the buffers keep whatever the arena held, which differs
#: between two datas in the same state (seen as a rare failure of the rewind test below)
SPARSE_J = ("efc_J_colind", "efc_J_rowadr", "efc_J_rownnz", "efc_J_rowsuper")


def _arrays(obj, model=None) -> dict[str, bytes]:
    """The bytes of every array attribute of a MuJoCo model or data. A sparse matrix's column indices
    (``<m>_colind`` beside ``<m>_rowadr`` and ``<m>_rownnz``) count only where its rows use them: MuJoCo leaves the
    rest of that buffer as the arena had it, so two datas in the same state may differ there. With the data's
    ``model`` given and its Jacobian dense, the unused sparse structure (``SPARSE_J``) is left out."""
    out = {}
    for name in dir(obj):
        if name.startswith("_"):
            continue
        try:
            v = getattr(obj, name)
        except Exception:  # (attributes MuJoCo computes on access that do not apply to this model)
            continue
        if isinstance(v, np.ndarray):
            out[name] = v.tobytes()
    for name in [n for n in out if n.endswith("_colind")]:
        stem = name[: -len("colind")]
        adr, nnz = getattr(obj, stem + "rowadr", None), getattr(obj, stem + "rownnz", None)
        if isinstance(adr, np.ndarray) and isinstance(nnz, np.ndarray):
            col = getattr(obj, name)
            pairs = zip(adr.ravel().tolist(), nnz.ravel().tolist(), strict=True)  # (Python ints: no overflow)
            out[name] = b"".join(col[a : a + n].tobytes() for a, n in pairs)
    if model is not None and not mujoco.mj_isSparse(model):
        for name in SPARSE_J:
            out.pop(name, None)
    return out


def _differing(a: dict[str, bytes], b: dict[str, bytes]) -> list[str]:
    assert a.keys() == b.keys()
    return sorted(k for k in a if a[k] != b[k])


#: the plant's buffers that each call writes before it reads them (their sizes or contents carry nothing over)
SCRATCH = {"_fn", "_arange", "_force6", "_mb"}


def _plant_arrays(p: Plant) -> dict[str, bytes]:
    return {k: v.tobytes() for k, v in vars(p).items() if isinstance(v, np.ndarray) and k not in SCRATCH}


#: what Plant's public methods do to it: change what a run leaves behind (each exercised below) or only read
CHANGES = {"set_state", "pose", "reset", "set_payload_mass", "push_platform", "set_wheel_friction", "use_surface",
           "apply", "actuate", "step", "advance", "rewind"}  # fmt: skip
READS = {"from_mjcf", "measure", "measure_flat", "actuation", "normal_forces", "wheel_positions",
         "nominal_acceleration", "joint_resistance"}  # fmt: skip


def test_every_public_method_of_the_plant_is_classified():
    """A method added to Plant must be placed in CHANGES (and exercised by the rewind test) or READS."""
    public = {n for n, f in inspect.getmembers(Plant) if not n.startswith("_") and callable(f)}
    assert public == CHANGES | READS


@pytest.fixture(scope="module")
def step_scenario() -> scn.Scenario:
    """A scene with surface tiles (a surface_step fault) and a payload, so that every method has work."""
    sc = scn.resolve("fault_step")
    return overrides.apply_to(sc, {"plant.payload_kg": 0.5})


def _urdf_scenarios() -> dict[str, scn.Scenario | str]:
    """A scenario of every registered robot read from a URDF (the first shipped scenario naming it) and of the
    example robot (examples/rover), by robot; a registered robot without one maps to the reason."""
    import tomllib

    from mobman_mj import robots

    shipped = {n: tomllib.loads(p.read_text()).get("robot", "") for n, p in scn.shipped().items()}
    out: dict[str, scn.Scenario | str] = {}
    for name in robots.registered():
        if robots.written_in_mjcf(name):
            continue
        names = [n for n, r in shipped.items() if r == name]
        out[name] = scn.resolve(names[0]) if names else f"no shipped scenario names robot {name}"
    out["rover"] = scn.resolve(ROVER)
    return out


ROVER = str(Path(__file__).parents[1] / "examples" / "rover" / "rover_press.toml")


@pytest.fixture(scope="module")
def urdf_scenarios() -> dict[str, scn.Scenario | str]:
    return _urdf_scenarios()


def _urdf_scenario(urdf_scenarios, robot: str) -> scn.Scenario:
    sc = urdf_scenarios[robot]
    assert not isinstance(sc, str), sc
    return sc


def _payload_scenario(which: str, urdf_scenarios) -> scn.Scenario:
    """The rewind test's scenario: the scene's (``step_scenario``) or a URDF robot's with a payload at its tip."""
    if which == "fault_step":
        return overrides.apply_to(scn.resolve("fault_step"), {"plant.payload_kg": 0.5})
    return overrides.apply_to(_urdf_scenario(urdf_scenarios, which), {"plant.payload_kg": 0.5})


@pytest.mark.parametrize("which", ["fault_step", "rover"])
def test_a_rewound_plant_is_the_built_plant_array_for_array(which, urdf_scenarios):
    """After every method that changes a plant, ``rewind`` gives the model, the data (from the run's initial
    state on, over 200 steps) and the plant's own arrays of a plant built afresh, to the bit: a scene's plant with
    surface tiles and a payload, and a URDF robot's with a payload body at its tip."""
    sc = _payload_scenario(which, urdf_scenarios)
    fresh, used = runner.compile_models(sc), runner.compile_models(sc)
    a, b = fresh.scene, used.scene
    setup = runner.build(sc, models=fresh)
    q0, ntau = setup.q0, setup.reduction.dims.ntau
    qd0 = np.zeros(q0.shape[0])
    tau = np.array([3.0, -2.0, 5.0, -1.0, 2.0, -3.0, 1.0, 0.5, -0.5, 1.5][:ntau])
    assert tau.shape == (ntau,)
    b.pose(q0, qd0)
    b.set_state(q0, qd0, height_m=b.rest_height + 0.01)
    b.reset(q0, qd0)
    for _ in range(50):
        b.actuate(tau, np.array([1.0, 2.0, 0.0]))
        b.advance()
    b.apply(-tau, force_world=np.array([0.0, 5.0, 0.0]))
    b.step()
    b.set_payload_mass(3.0)
    b.set_wheel_friction(0, 0.1)
    b.set_wheel_friction(1, 0.2)
    if b.surface_parts:  # (a URDF robot's table has no tiles)
        b.use_surface(next(iter(b.surface_parts)))
    b.push_platform(np.array([4.0, 0.0, 0.0]))
    assert _differing(_arrays(a.model), _arrays(b.model))  # (the changes show)
    b.rewind()
    assert _differing(_arrays(a.model), _arrays(b.model)) == []
    assert _differing(_plant_arrays(a), _plant_arrays(b)) == []
    a.reset(q0, qd0)
    b.reset(q0, qd0)
    assert _differing(_arrays(a.data, a.model), _arrays(b.data, b.model)) == []
    for _ in range(200):
        for p in (a, b):
            p.actuate(tau, np.zeros(0))
            p.advance()
    assert _differing(_arrays(a.data, a.model), _arrays(b.data, b.model)) == []


def test_models_get_a_fresh_pinocchio_data_when_rewound(step_scenario):
    models = runner.compile_models(step_scenario, engine="ideal")
    before = (models.nominal.data, models.true_model.data)
    models.rewind()
    assert models.nominal.data is not before[0] and models.true_model.data is not before[1]


# --- reused runs against fresh ones -------------------------------------------------------------------------------
def _sequence() -> list[tuple[scn.Scenario, str, int]]:
    """Runs of several scenarios interleaved, each a key that an earlier run of the sequence left changed."""
    paper, payload, noisy = scn.resolve("paper"), scn.resolve("payload"), scn.resolve("noisy")
    ideal = scn.resolve("paper_ideal")
    step_at = {"plant.payload_steps": [{"time_s": 0.1, "mass_kg": 1.5}]}
    payload_step = overrides.apply_to(payload, step_at)
    payload_none = overrides.apply_to(payload, {"plant.payload_steps": []})
    tilted = overrides.apply_to(paper, {"initial.theta": 1.29})  # model_based aborts at 0.18 s
    drop = overrides.apply_to(scn.resolve("fault_payload_drop"), {"faults[0].start_s": 0.1})
    carried = overrides.apply_to(drop, {"faults": []})  # the plant drop's scenario without the drop
    slippery = overrides.apply_to(scn.resolve("fault_slippery"), {"faults[0].start_s": 0.05, "faults[0].end_s": 0.2})
    step = overrides.apply_to(scn.resolve("fault_step"), {"faults[0].start_s": 0.05})
    push = overrides.apply_to(scn.resolve("fault_push"), {"faults[0].start_s": 0.1})
    ideal_step = overrides.apply_to(ideal, step_at)
    return [
        (paper, "adaptive_robust", 0), (payload_step, "model_based", 0), (paper, "adaptive_robust_plus", 0),
        (payload_none, "adaptive_robust", 0), (payload_step, "model_based", 0), (noisy, "adaptive_robust", 0),
        (noisy, "adaptive_robust", 1), (tilted, "model_based", 0), (paper, "model_based", 0),
        (drop, "adaptive_robust", 0), (carried, "adaptive_robust", 0), (drop, "adaptive_robust", 0),
        (slippery, "model_based", 0), (slippery, "adaptive_robust", 0), (step, "adaptive_robust", 0),
        (step, "model_based", 0), (push, "adaptive_robust", 0), (paper, "adaptive_robust", 0),
        (ideal, "adaptive_robust", 0), (ideal_step, "model_based", 0), (ideal, "model_based", 0),
        (ideal_step, "adaptive_robust_plus", 0), (paper, "adaptive_robust", 0),
    ]  # fmt: skip


def _no_timing(metrics: dict) -> dict:
    return {k: v for k, v in results.flatten(metrics).items() if not k.startswith("timing.")}


def test_reused_runs_give_the_bits_of_fresh_runs():
    """Each run of the sequence on one cache (its plants and models reused from the runs before, rewound) has the
    metrics and every row of the same run built afresh; the cache was hit for every key it had seen."""
    cache = reuse.BuildCache(size=16)  # (room for every key: no eviction)
    runs = _sequence()
    kw = {"duration_s": RUN_S, "record": False, "figures": False, "keep_rows": True}
    statuses = set()
    for sc, law, seed in runs:
        fresh = runner.run_scenario(sc, law, seed=seed, **kw)
        with cache.checkout(sc) as models:
            reused = runner.run_scenario(sc, law, seed=seed, models=models, **kw)
        what = f"{sc.name} {law} seed {seed}"
        assert _no_timing(reused.metrics) == _no_timing(fresh.metrics), what
        assert reused.traj.arrays.keys() == fresh.traj.arrays.keys()
        for col, arr in fresh.traj.arrays.items():
            assert np.array_equal(reused.traj.arrays[col], arr, equal_nan=True), f"{what}: {col}"
        statuses.add(fresh.metrics["status"])
    assert statuses == {"completed", "aborted"}
    plants = {reuse.plant_key(sc) for sc, _, _ in runs}
    models = {reuse.model_key(sc, "nominal") for sc, _, _ in runs}
    models |= {reuse.model_key(sc, "plant") for sc, _, _ in runs if sc.plant.engine == "ideal"}
    n_models = len(runs) + sum(sc.plant.engine == "ideal" for sc, _, _ in runs)
    st = cache.stats
    assert (st["plant_misses"], st["plant_hits"]) == (len(plants), len(runs) - len(plants))
    assert (st["model_misses"], st["model_hits"]) == (len(models), n_models - len(models))


def _urdf_sequence(sc: scn.Scenario) -> list[scn.Scenario]:
    """Runs of a URDF robot's scenario interleaved, each a key an earlier run left changed: a payload with steps
    and a nominal payload, a payload dropped (a fault) and the same payload carried, the ideal engine with and
    without a payload step, another plant scale."""
    pay = {"plant.payload_kg": 0.5}
    payload = overrides.apply_to(sc, {**pay, "nominal.payload_kg": 0.3,
                                      "plant.payload_steps": [{"time_s": 0.1, "mass_kg": 1.0}]})  # fmt: skip
    drop = overrides.apply_to(sc, {**pay, "faults": [{"kind": "payload_drop", "start_s": 0.1}]})
    carried = overrides.apply_to(sc, pay)
    ideal = overrides.apply_to(sc, {"plant.engine": "ideal"})
    ideal_step = overrides.apply_to(ideal, {"plant.payload_steps": [{"time_s": 0.1, "mass_kg": 1.0}]})
    heavier = overrides.apply_to(sc, {"plant.scale": 1.1})
    return [sc, payload, sc, drop, carried, drop, ideal, ideal_step, ideal, ideal_step, heavier, payload, sc]


@pytest.mark.parametrize("robot", sorted(_urdf_scenarios()))
def test_a_urdf_robots_reused_runs_give_the_bits_of_fresh_runs(robot, urdf_scenarios):
    """A URDF robot's compiled plant and models, reused by a sweep's cache across runs of its scenario (payload
    steps, a payload drop, the ideal engine), give each run the metrics and every row of the same run built
    afresh; the cache was hit for every key it had seen."""
    base = _urdf_scenario(urdf_scenarios, robot)
    runs = _urdf_sequence(base)
    cache = reuse.BuildCache(size=16)
    law = base.controllers[0]
    kw = {"duration_s": RUN_S, "record": False, "figures": False, "keep_rows": True}
    for i, sc in enumerate(runs):
        fresh = runner.run_scenario(sc, law, **kw)
        with cache.checkout(sc) as models:
            reused = runner.run_scenario(sc, law, models=models, **kw)
        what = f"{robot} run {i}"
        assert _no_timing(reused.metrics) == _no_timing(fresh.metrics), what
        for col, arr in fresh.traj.arrays.items():
            assert np.array_equal(reused.traj.arrays[col], arr, equal_nan=True), f"{what}: {col}"
    plants = {reuse.plant_key(sc) for sc in runs}
    models = {reuse.model_key(sc, "nominal") for sc in runs}
    models |= {reuse.model_key(sc, "plant") for sc in runs if sc.plant.engine == "ideal"}
    n_models = len(runs) + sum(sc.plant.engine == "ideal" for sc in runs)
    st = cache.stats
    assert st["plant_hits"] > 0 and st["model_hits"] > 0
    assert (st["plant_misses"], st["plant_hits"]) == (len(plants), len(runs) - len(plants))
    assert (st["model_misses"], st["model_hits"]) == (len(models), n_models - len(models))


URDF_PLANT_INPUTS = [{"timestep_s": 0.0005}, {"plant.scale": 0.9}, {"plant.payload_kg": 0.2},
                     {"plant.force_sensor": "contact"}]  # fmt: skip
URDF_MODEL_INPUTS = [{"nominal.scale": 0.9}, {"nominal.payload_kg": 0.3}]
URDF_OTHER_INPUTS = [{"seed": 3}, {"initial.x": 0.1}, {"plant.engine": "ideal"}, {"sensors.delay_steps": 2},
                     {"faults": [{"kind": "torque_bias", "start_s": 1.0, "actuator": "shoulder_lift_joint",
                                  "bias_nm": 1.0}]}]  # fmt: skip


@pytest.mark.parametrize("change", URDF_PLANT_INPUTS + URDF_MODEL_INPUTS + URDF_OTHER_INPUTS,
                         ids=lambda c: next(iter(c)))  # fmt: skip
def test_a_urdf_robots_keys_change_with_what_their_part_is_compiled_from_and_nothing_else(change, urdf_scenarios):
    """As for a scene: the plant key follows the timestep, the plant's scale, its payload and its force sensor;
    the nominal model's key the nominal scale and payload; the true model's key the plant's scale and payload."""
    sc = _urdf_scenario(urdf_scenarios, "rover")
    base, other = _keys(sc), _keys(overrides.apply_to(sc, change))
    key = next(iter(change))
    assert (base[0] != other[0]) == (change in URDF_PLANT_INPUTS)
    assert (base[1] != other[1]) == (change in URDF_MODEL_INPUTS)
    assert (base[2] != other[2]) == (key in ("plant.scale", "plant.payload_kg"))


def test_a_urdf_robots_nominal_model_serves_as_a_true_model_where_their_inputs_match(urdf_scenarios):
    """One pool of Pinocchio models: a URDF robot's nominal model at [nominal] scale s and no payload is its true
    model at [plant] scale s without a payload; a payload body of 0 kg is another model (its frame and inertia
    sum differ)."""
    sc = overrides.apply_to(_urdf_scenario(urdf_scenarios, "rover"), {"nominal.scale": 0.9, "plant.scale": 0.9})
    assert reuse.model_key(sc, "nominal") == reuse.model_key(sc, "plant")
    steps = overrides.apply_to(sc, {"plant.payload_steps": [{"time_s": 1.0, "mass_kg": 1.0}]})
    assert reuse.model_key(steps, "nominal") != reuse.model_key(steps, "plant")


def test_a_task_runs_on_the_workers_cache_and_gives_the_same_row_again():
    sweep = spec.from_dict(
        {
            "name": "t",
            "scenario": "payload",
            "controllers": ["model_based"],
            "seeds": 1,
            "set": {"duration_s": RUN_S, "plant.payload_steps": [{"time_s": 0.1, "mass_kg": 2.0}]},
        }
    )
    task = sweep.runs[0].task()
    first = execute.run_task(task)
    hits = execute.worker_cache().stats["plant_hits"]
    again = execute.run_task(task)
    assert execute.worker_cache().stats["plant_hits"] == hits + 1
    assert first["status"] == "completed" and again["metrics"] and first["metrics"].keys() == again["metrics"].keys()
    assert {k: v for k, v in again["metrics"].items() if not k.startswith("timing.")} == {
        k: v for k, v in first["metrics"].items() if not k.startswith("timing.")}  # fmt: skip


# --- the keys ----------------------------------------------------------------------------------------------------
PLANT_INPUTS = [
    {"timestep_s": 0.0005}, {"plant.scale": 0.9}, {"plant.body_scales": {"link1": 1.2}}, {"plant.payload_kg": 0.2},
    {"plant.tip_friction": 0.3}, {"scene": "wall"},
    {"faults": [{"kind": "surface_step", "start_s": 1.0, "edge_axis": "y", "edge_m": 1.0, "height_m": 0.002}]},
    {"faults": [{"kind": "friction_patch", "start_s": 1.0, "x_m": [0, 1], "y_m": [0, 1], "friction": 0.1}]},
]  # fmt: skip
MODEL_INPUTS = [{"nominal.scale": 0.9}, {"nominal.body_scales": {"link2": 0.8}}, {"nominal.payload_kg": 0.3},
                {"scene": "wall"}]  # fmt: skip
OTHER_INPUTS = [
    {"seed": 3}, {"duration_s": 1.0}, {"initial.theta": 0.5}, {"disturbance.sin_amp": [1.0, 0.0]},
    {"sensors.delay_steps": 2}, {"gains.adaptive_robust.gamma": 2.0}, {"controllers": ["model_based"]},
    {"plant.payload_steps": [{"time_s": 1.0, "mass_kg": 1.0}]}, {"plant.engine": "ideal"},
    {"faults": [{"kind": "impulse", "start_s": 1.0, "impulse_ns": [0.0, 1.0], "duration_s": 0.02}]},
    {"faults": [{"kind": "torque_bias", "start_s": 1.0, "actuator": "wheel_R", "bias_nm": 1.0}]},
]  # fmt: skip


@pytest.fixture(scope="module")
def paper() -> scn.Scenario:
    return scn.resolve("paper")


def _keys(sc: scn.Scenario) -> tuple[str, str, str]:
    return reuse.plant_key(sc), reuse.model_key(sc, "nominal"), reuse.model_key(sc, "plant")


@pytest.mark.parametrize("change", PLANT_INPUTS + MODEL_INPUTS + OTHER_INPUTS, ids=lambda c: next(iter(c)))
def test_the_keys_change_with_what_their_part_is_compiled_from_and_nothing_else(paper, change):
    base, other = _keys(paper), _keys(overrides.apply_to(paper, change))
    key = next(iter(change))
    plant_input = change in PLANT_INPUTS
    true_input = plant_input and key not in ("timestep_s", "plant.tip_friction", "faults")
    assert (base[0] != other[0]) == plant_input
    assert (base[1] != other[1]) == (change in MODEL_INPUTS)
    assert (base[2] != other[2]) == (true_input or key == "scene")


def test_a_scene_or_an_include_edited_on_disk_is_compiled_anew(tmp_path, paper):
    models = scn.SCENES["surface"].parent
    for name in ("scene_surface.xml", "robot.xml"):
        shutil.copy(models / name, tmp_path / name)
    sc = overrides.apply_to(paper, {"scene": str(tmp_path / "scene_surface.xml")})
    cache = reuse.BuildCache()
    keys = [_keys(sc)]
    with cache.checkout(sc):
        pass
    robot = tmp_path / "robot.xml"
    robot.write_text(robot.read_text() + "\n<!-- edited -->\n")
    keys.append(_keys(sc))
    with cache.checkout(sc):
        pass
    assert all(a != b for a, b in zip(*keys, strict=True))
    assert cache.stats["plant_misses"] == 2 and cache.stats["plant_hits"] == 0
    assert [f for f, _ in reuse.scene_fingerprint(sc.scene_path)] == [str(sc.scene_path), str(robot)]


# --- the pools ---------------------------------------------------------------------------------------------------
def test_a_pool_holds_its_size_and_gives_up_the_least_recently_used_first():
    pool = reuse._Pool(2)
    made = []

    def make(name):
        return lambda: made.append(name) or name

    for k in ("a", "b", "c"):
        pool.give(k, pool.take(k, make(k)))
    assert len(pool) == 2 and made == ["a", "b", "c"]
    assert pool.take("c", make("c2")) == "c" and pool.take("b", make("b2")) == "b"  # kept
    assert pool.take("a", make("a2")) == "a2"  # given up
    assert (pool.hits, pool.misses) == (2, 4)


def test_a_run_that_raises_gives_nothing_back_and_two_at_once_get_their_own(paper):
    cache = reuse.BuildCache()
    with pytest.raises(RuntimeError), cache.checkout(paper):
        raise RuntimeError("the run failed")
    assert cache.stats["plants"] == cache.stats["models"] == 0
    with cache.checkout(paper) as one, cache.checkout(paper) as two:
        assert one.scene is not two.scene and one.nominal is not two.nominal
    assert cache.stats["plants"] == cache.stats["models"] == 2
    with pytest.raises(InvalidParameterError):
        reuse.BuildCache(size=0)


def test_models_of_another_engine_are_refused(paper):
    models = runner.compile_models(paper, engine="mujoco")
    with pytest.raises(InvalidParameterError, match="mujoco engine, not ideal"):
        runner.build(paper, engine="ideal", models=models)
