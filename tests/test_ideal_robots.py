"""The ideal world (ideal.py) on every described robot: the registered robots and the example robots under
``examples/`` (parameterised over both, no list to edit), each through its first scenario in the ideal engine
(the right-hand side's identity on the seed's 2-link robot too).

Identities, one per test, on the true Pinocchio model: the plant's right-hand side is the plain one of
``Reduction.evaluate`` (eqs. (17), (18), (14)); the tip stays on the table and the wheels roll along an
ideal run; the applied torques' power equals dE/dt (energy balance, the constraint forces do no work); the
base force's power too (its map d of eq. (17)); lambda_h of eq. (18) is the reduction's ``predicted_lambda``;
payload steps change the true model; and a short ``--plant ideal`` run of each robot's scenario completes.
"""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pinocchio as pin
import pytest
from helpers import REPO

from mobman_mj import faults, robots
from mobman_mj import scenario as scn
from mobman_mj.coordinates import coords_to_mj
from mobman_mj.ideal import IdealPlant
from mobman_mj.measurement import M_LAM, M_Q, M_QD, layout, offset_table
from mobman_mj.reduction import manifold_rates, predicted_lambda, predicted_zeta_ddot
from mobman_mj.runner import build, run_scenario, with_engine

STEPS = 150  # a TIAGo step runs its Pinocchio model's terms at each RK4 stage: keep runs short
NO_FORCE = np.zeros(0)


def _robot_scenarios(*, seed: bool = False) -> dict[str, str]:
    """Each described robot's first scenario file, by robot: the registered robots' first shipped scenario without
    faults, then the examples' scenario files (``examples/*/*.toml`` with a ``robot`` key, one per robot). With
    ``seed``, the seed's 2-link robot (a scenario without a ``robot`` key) too: its surface constrains theta_2
    alone (note E6), so its dependent joint never moves and the identities below that need it to are not for it."""
    out: dict[str, str] = {}
    registered = set(robots.registered())
    for path in scn.shipped().values():
        data = tomllib.loads(path.read_text())
        robot = data.get("robot") or (robots.SEED_ROBOT if seed else None)
        if robot in registered and "faults" not in data:
            out.setdefault(robot, str(path))
    for path in sorted((REPO / "examples").glob("*/*.toml")):
        robot = tomllib.loads(path.read_text()).get("robot")
        if robot:
            out.setdefault(str((path.parent / robot).resolve()), str(path))
    return out


def _ids(scenarios: dict[str, str]) -> list[str]:
    return [k if "/" not in k else k.rsplit("/", 2)[-2] for k in scenarios]


SCENARIOS = _robot_scenarios()
IDS = _ids(SCENARIOS)
EVERY_ROBOT = _robot_scenarios(seed=True)


def _ideal_setup(path: str):
    """(the scenario at ``path`` in the ideal engine, its ``runner.Setup``) with no base disturbance."""
    data = tomllib.loads(open(path).read())
    data["disturbance"] = {"sin_amp": [0.0, 0.0], "cos_amp": [0.0, 0.0], "omega": 1.0}
    sc = with_engine(scn.from_dict(data, source=path), "ideal")
    setup = build(sc)
    assert isinstance(setup.plant, IdealPlant)
    return sc, setup


@pytest.fixture(scope="module", params=list(SCENARIOS.values()), ids=IDS)
def ideal(request):
    """(a described robot's scenario in the ideal engine, its ``runner.Setup``) with no base disturbance."""
    return _ideal_setup(request.param)


@pytest.fixture(scope="module", params=list(EVERY_ROBOT.values()), ids=_ids(EVERY_ROBOT))
def any_robot(request):
    """As ``ideal``, for every robot, the seed's 2-link robot too."""
    return _ideal_setup(request.param)


def _start(setup, seed: int = 0):
    """Reset the ideal plant at the scenario's q0, moving: zeta' of 0.1 per coordinate with random signs;
    returns the holding torque at q0 (B^1^-1 G^1 of the true model, so that the arm neither falls nor flails) plus
    a random 5 % of each actuator's range."""
    plant = setup.plant
    red = plant.reduction
    rng = np.random.default_rng(seed)
    zd0 = 0.1 * rng.choice([-1.0, 1.0], size=red.dims.nz)
    plant.reset(setup.q0, manifold_rates(red, setup.q0, zd0))
    q, zd = plant.state()
    o = red.evaluate(q, zd)
    hold = o.B1inv @ o.G1
    return np.clip(hold + 0.05 * rng.uniform(-1, 1, hold.shape) * plant.tau_max, plant.tau_min, plant.tau_max)


def _run(plant, tau, steps: int, force: np.ndarray | None = None):
    """``steps`` steps with ``tau`` and ``force`` held; the measured (q, q', lambda_h) and the energy per step,
    from the state at t = 0 to the last."""
    mo = offset_table(plant.dims)
    mb = np.zeros(layout(plant.dims)[1])
    nq = plant.dims.nq
    Q, QD, LAM, E, V = [], [], [], [], []
    for k in range(steps + 1):
        plant.measure_flat(mb)
        Q.append(mb[mo[M_Q] : mo[M_Q] + nq].copy())
        QD.append(mb[mo[M_QD] : mo[M_QD] + nq].copy())
        LAM.append(mb[mo[M_LAM]])
        E.append(plant.energy())
        V.append(plant.velocity())
        if k < steps:
            plant.actuate(tau, NO_FORCE if force is None else force)
            assert plant.advance(), f"step {k}"
    return np.array(Q), np.array(QD), np.array(LAM), np.array(E), np.array(V)


def _base_force_map(plant, q, F) -> np.ndarray:
    """d (nv,) of eq. (17) for a world force ``F`` (3,) N at the platform body's centre of mass, in Pinocchio's
    velocity coordinates: minus its generalised force on the planar root (the force in the platform's frame, the
    moment about z of the centre of mass's lever)."""
    c, s = math.cos(q[2]), math.sin(q[2])
    rc = plant.scene.model.body_ipos[plant.scene.platform_body]
    rx, ry = c * rc[0] - s * rc[1], s * rc[0] + c * rc[1]
    d = np.zeros(plant.true_model.model.nv)
    d[:3] = -np.array([c * F[0] + s * F[1], -s * F[0] + c * F[1], rx * F[1] - ry * F[0]])
    return d


def test_the_right_hand_side_is_the_plain_one_of_the_reduction(any_robot):
    """What RK4 integrates (``IdealPlant.rates``: C_L zeta' + G_L from one RNEA at zero acceleration and the tip's
    drift acceleration, never the Coriolis matrix) is the plain right-hand side of ``Reduction.evaluate`` on the
    true model: zeta'' of eq. (17) (``predicted_zeta_ddot``, NumPy's solve), lambda_h of eq. (18)
    (``predicted_lambda``) and q' of eq. (14) (``manifold_rates``), to 1e-12 of each one's size, at random states
    on the surface around q0 with random torques and base forces; and it leaves the plant's state as it was."""
    _sc, setup = any_robot
    plant = setup.plant
    red = plant.reduction
    rng = np.random.default_rng(7)
    _start(setup)
    before = plant.state()
    for _ in range(5):
        q = setup.q0.copy()
        q[:3] += rng.uniform(-0.3, 0.3, 3)
        q[5:] += rng.uniform(-0.1, 0.1, q.shape[0] - 5)
        q[red.dependent_index] = red.solve_dependent(q)
        zd = rng.uniform(-0.5, 0.5, red.dims.nz)
        tau = 0.3 * rng.uniform(-1, 1, red.dims.ntau) * plant.tau_max
        F = np.array([*rng.uniform(-20, 20, 2), 0.0])
        qd, zdd, lam = plant.rates(q, zd, tau, F)
        o = red.evaluate(q, zd)
        u, d1 = o.B1 @ tau, o.S.T @ _base_force_map(plant, q, F)
        zdd_ref, lam_ref = predicted_zeta_ddot(o, u, d1), predicted_lambda(o, u, d1)
        qd_ref = manifold_rates(red, q, zd)
        assert np.abs(zdd - zdd_ref).max() <= 1e-12 * np.abs(zdd_ref).max(), (zdd, zdd_ref)
        assert abs(lam - lam_ref) <= 1e-12 * abs(lam_ref), (lam, lam_ref)
        assert np.abs(qd - qd_ref).max() <= 1e-12 * np.abs(qd_ref).max(), (qd, qd_ref)
        no_force = plant.rates(q, zd, tau)  # no base force: d = 0
        u = o.B1 @ tau
        assert np.abs(no_force[1] - predicted_zeta_ddot(o, u)).max() <= 1e-12 * np.abs(zdd_ref).max()
    after = plant.state()
    assert all(np.array_equal(a, b) for a, b in zip(before, after, strict=True))


def test_a_step_is_classical_rk4_of_the_right_hand_side(any_robot):
    """``advance`` is classical RK4 over dt of ``rates`` (the applied torque and the base force held), then the
    dependent coordinate solved back onto h(q) = 0 (``Reduction.solve_dependent``): the same state to 1e-14 of its
    size, and the reported lambda_h is the first stage's."""
    _sc, setup = any_robot
    plant = setup.plant
    tau = _start(setup, 8)
    F = np.array([5.0, -3.0, 0.0])
    for _ in range(3):
        plant.actuate(tau, F)
        tau_applied = plant.tau_applied.copy()
        q0, z0 = plant.state()
        dt = plant.timestep
        kq, kz, lams = [], [], []
        for h in (0.0, 0.5 * dt, 0.5 * dt, dt):
            qd, zdd, lam = plant.rates(q0 + h * kq[-1] if kq else q0, z0 + h * kz[-1] if kz else z0, tau_applied, F)
            kq.append(qd)
            kz.append(zdd)
            lams.append(lam)
        q = q0 + dt / 6.0 * (kq[0] + 2.0 * kq[1] + 2.0 * kq[2] + kq[3])
        z = z0 + dt / 6.0 * (kz[0] + 2.0 * kz[1] + 2.0 * kz[2] + kz[3])
        q[plant.reduction.dependent_index] = plant.reduction.solve_dependent(q)
        assert plant.advance()
        q1, z1 = plant.state()
        assert np.abs(q1 - q).max() <= 1e-14 * np.abs(q).max(), np.abs(q1 - q).max()
        assert np.abs(z1 - z).max() <= 1e-14 * np.abs(z).max(), np.abs(z1 - z).max()
        mo = offset_table(plant.dims)
        assert plant.measure_flat(np.zeros(layout(plant.dims)[1]))[mo[M_LAM]] == pytest.approx(lams[0], rel=1e-14)


def test_the_tip_stays_on_the_table_and_moves_as_eq_14_says(ideal):
    """h(q) of the true model stays at 0 to 1e-10 m along the run, while the dependent coordinate really moves,
    and its rate is the one eq. (14) gives (its central difference matches the measured rate to O(dt^2))."""
    _sc, setup = ideal
    plant = setup.plant
    red = plant.reduction
    Q, QD, *_ = _run(plant, _start(setup), STEPS)
    h = np.array([red.constraint(q)[0] for q in Q])
    assert np.abs(h).max() < 1e-10, np.abs(h).max()
    k = red.dependent_index
    dt = plant.timestep
    assert np.ptp(Q[:, k]) > 1e-3  # the dependent coordinate moved
    fd = (Q[2:, k] - Q[:-2, k]) / (2 * dt)
    err = np.abs(fd - QD[1:-1, k]).max()
    assert err < 1e-3 * np.abs(QD[:, k]).max() + 1e-9, err


def test_the_wheels_roll_without_slipping(ideal):
    """Eq. (6) at position level: the heading turned by r/(2l) times the wheels' angle difference, the path's
    length r/2 times their sum (to 1e-9); and the platform never moves along its axle (the lateral speed from
    the positions' central differences at the mid heading is O(dt^2) of the speed)."""
    _sc, setup = ideal
    plant = setup.plant
    geo = plant.reduction.geometry
    r, l = geo.wheel_radius_m, geo.half_axle_m
    Q, _QD, *_ = _run(plant, _start(setup, 1), STEPS)
    dR, dL = Q[:, 3] - Q[0, 3], Q[:, 4] - Q[0, 4]
    assert np.abs(Q[-1, 2] - Q[0, 2]) > 1e-3  # it turned
    assert np.abs(Q[:, 2] - Q[0, 2] - r / (2 * l) * (dR - dL)).max() < 1e-9
    step = np.hypot(np.diff(Q[:, 0]), np.diff(Q[:, 1]))
    assert np.abs(np.cumsum(step) - np.abs(r / 2 * (dR + dL))[1:]).max() < 1e-9
    dt = plant.timestep
    vx, vy = (Q[2:, 0] - Q[:-2, 0]) / (2 * dt), (Q[2:, 1] - Q[:-2, 1]) / (2 * dt)
    th = Q[1:-1, 2]
    # the axle: the platform's y axis when it faces +x, its x axis when it faces +y
    ax, ay = (-np.sin(th), np.cos(th)) if plant.dims.along == "x" else (np.cos(th), np.sin(th))
    lateral = np.abs(vx * ax + vy * ay).max()
    assert lateral < 1e-4 * np.hypot(vx, vy).max(), lateral


def _work(plant, V, power_of) -> np.ndarray:
    """The trapezoid integral over the run of ``power_of(v)`` (W) at each step's velocity ``V[k]`` (J)."""
    p = np.array([power_of(v) for v in V])
    return np.concatenate([[0.0], np.cumsum(0.5 * (p[1:] + p[:-1]) * plant.timestep)])


def test_the_torques_power_is_the_energys_rate(ideal):
    """Energy balance on the true model: E(t) - E(0) = int tau^T (B^T v) dt, the torques' work (the rolling and
    the table's constraint forces do no work), to 1e-4 of the work done; torques held over each step, so the
    trapezoid leaves O(dt^2)."""
    _sc, setup = ideal
    plant = setup.plant
    tau = _start(setup, 2)
    *_, E, V = _run(plant, tau, STEPS)
    act = plant.reduction.velocity_indices()[1:]  # the actuated joints' velocities
    W = _work(plant, V, lambda v: float(np.dot(tau, v[act])))
    assert np.abs(W).max() > 1e-3  # the torques did work
    residual = np.abs(E - E[0] - W).max()
    assert residual < 1e-4 * np.abs(W).max(), (residual, np.abs(W).max())


def test_the_base_forces_power_is_the_energys_rate(ideal):
    """The base force F (world, at the platform body's centre of mass, as MuJoCo applies it) does the work
    int F . p_com' dt, with p_com' from Pinocchio's root joint Jacobian: the map d of eq. (17) is the right one.
    Zero torque but the holding torque; the torques' own work is subtracted."""
    _sc, setup = ideal
    plant = setup.plant
    tau = _start(setup, 3)
    F = np.array([30.0, -20.0, 0.0])
    tm = plant.true_model
    r_com = np.array([*plant.scene.model.body_ipos[plant.scene.platform_body][:2], 0.0])
    Q, _QD, _L, E, V = _run(plant, tau, STEPS, force=F)
    act = plant.reduction.velocity_indices()[1:]
    red = plant.reduction

    def com_velocity(q, v):
        qp = red.pinocchio_configuration(q)
        pin.computeJointJacobians(tm.model, tm.data, qp)
        J = pin.getJointJacobian(tm.model, tm.data, 1, pin.LOCAL_WORLD_ALIGNED)  # the planar root's
        c, s = math.cos(q[2]), math.sin(q[2])
        arm = np.array([c * r_com[0] - s * r_com[1], s * r_com[0] + c * r_com[1], 0.0])
        return J[:3] @ v + np.cross(J[3:] @ v, arm)

    p = np.array([float(np.dot(tau, v[act]) + F @ com_velocity(q, v)) for q, v in zip(Q, V, strict=True)])
    W = np.concatenate([[0.0], np.cumsum(0.5 * (p[1:] + p[:-1]) * plant.timestep)])
    W_force = W - _work(plant, V, lambda v: float(np.dot(tau, v[act])))
    assert np.abs(W_force).max() > 1e-3  # the force did work
    residual = np.abs(E - E[0] - W).max()
    assert residual < 1e-4 * np.abs(W_force).max(), (residual, np.abs(W_force).max())


def test_lambda_is_eq_18_of_the_true_model(ideal):
    """What the plant reports after a step is lambda_h of eq. (18) at the step's start, the reduction's NumPy
    ``predicted_lambda`` with u = B^1 tau and d^1 = S^T d of the base force (to 1e-9 relative)."""
    _sc, setup = ideal
    plant = setup.plant
    tau = _start(setup, 4)
    F = np.array([10.0, 5.0, 0.0])
    q, zd = plant.state()
    o = plant.reduction.evaluate(q, zd)
    expected = predicted_lambda(o, o.B1 @ tau, o.S.T @ _base_force_map(plant, q, F))
    mo = offset_table(plant.dims)
    mb = np.zeros(layout(plant.dims)[1])
    plant.actuate(tau, F)
    assert plant.advance()
    assert abs(expected) > 1.0  # the table really pushes (or pulls)
    assert plant.measure_flat(mb)[mo[M_LAM]] == pytest.approx(expected, rel=1e-9)


def test_a_push_is_a_base_force_on_top_of_the_disturbance(ideal):
    """``push_platform`` (the faults impulse and step_force) adds its force to the held base force: a step with
    F held and a push P ends where a step with F + P held does, and removing the push restores F alone."""
    _sc, setup = ideal
    plant = setup.plant
    tau = _start(setup, 5)
    F, P = np.array([10.0, -4.0, 0.0]), np.array([-3.0, 7.0, 0.0])
    start = plant.state()
    ends = []
    for held, push in ((F, P), (F + P, None), (F, None)):
        plant.reset(start[0], _rates_of(plant, *start))
        plant.push_platform(P)
        plant.push_platform(push)
        plant.actuate(tau, held)
        assert plant.advance()
        ends.append(np.concatenate(plant.state()))
    assert np.allclose(ends[0], ends[1], rtol=0, atol=1e-12)
    assert np.abs(ends[0] - ends[2]).max() > 1e-9  # the push moved it


def _rates_of(plant, q, zd):
    """Nominal rates (5 + n,) whose zeta' is ``zd`` (for ``reset``)."""
    qd = np.zeros(plant.dims.nq)
    qd[plant.dims.zeta_q] = zd
    return qd


def test_a_payload_step_changes_the_true_model(ideal):
    """A payload step of the scenario (``[[plant.payload_steps]]``) adds its mass to the true model the ideal world
    integrates (Pinocchio's total mass), at the tip."""
    sc, _setup = ideal
    data = tomllib.loads(open(sc.source).read())
    data["plant"] = {**data.get("plant", {}), "engine": "ideal", "payload_kg": 0.0,
                     "payload_steps": [{"time_s": 0.0, "mass_kg": 1.5}]}  # fmt: skip
    setup = build(scn.from_dict(data, source=sc.source))
    m0 = pin.computeTotalMass(setup.plant.true_model.model)
    assert setup.events_at is not None and "1.5 kg" in setup.events_at(0.0)
    assert pin.computeTotalMass(setup.plant.true_model.model) - m0 == pytest.approx(1.5, rel=1e-12)


@pytest.mark.parametrize("path", list(SCENARIOS.values()), ids=IDS)
def test_a_short_ideal_run_of_each_robots_scenario_completes(path):
    """``mobman run SCENARIO --plant ideal`` for 0.5 s with the scenario's first law: completed, every step, in
    the ideal world, with the table's force reported at every step (the contact is never lost)."""
    sc = scn.resolve(path)
    res = run_scenario(sc, sc.controllers[0], duration_s=0.5, plant="ideal", record=False, figures=False)
    assert res.metrics["status"] == "completed", res.metrics.get("abort")
    assert res.metrics["plant"] == "ideal"
    assert res.traj.steps == round(0.5 / res.traj.dt)
    assert res.metrics["contact"]["losses"] == 0


@pytest.mark.parametrize("kind", sorted(k for k, c in faults.KINDS.items() if c.on_described_robots))
def test_a_robots_ideal_world_takes_the_faults_the_2_link_ideal_world_takes(kind):
    """A fault kind that acts through MuJoCo's contacts and geometry (``needs_mujoco``: friction patch, surface
    step ...) is refused in the ideal world, naming ``faults[0].kind``, on a described robot as on the 2-link
    robot; every other (actuator, sensor faults, impulse, step force, payload drop) is accepted."""
    path = next(iter(SCENARIOS.values()))
    data = tomllib.loads(open(path).read())
    cls = faults.KINDS[kind]
    table = {"kind": kind, "start_s": 0.1, **cls.example}
    if "end_s" in cls.keys():
        table["end_s"] = 0.2
    if cls.category == faults.ACTUATOR:
        table["actuator"] = scn.scenario_dims(scn.from_dict(data, source=path)).tau_names[2]
    data["plant"] = {**data.get("plant", {}), "engine": "ideal", "payload_kg": 1.0}
    data["faults"] = [table]
    if getattr(cls, "needs_mujoco", False):
        with pytest.raises(scn.ScenarioError, match=r"faults\[0\]\.kind.*needs plant.engine"):
            scn.from_dict(data, source=path)
    else:
        assert scn.from_dict(data, source=path).plant.engine == "ideal"


def test_the_scene_is_posed_at_the_ideal_state(ideal):
    """After each step the MuJoCo scene the recording draws (the rows' qpos) holds the ideal state: the platform's
    x, y and heading, each actuated joint's angle; and its kinematics ran there (the platform body's world position
    is the state's x, y)."""
    _sc, setup = ideal
    plant = setup.plant
    tau = _start(setup, 6)
    for _ in range(5):
        plant.actuate(tau, NO_FORCE)
        assert plant.advance()
    q, _zd = plant.state()
    m, qpos = plant.scene.model, plant.qpos
    root = m.jnt_qposadr[m.body_jntadr[plant.scene.platform_body]]
    assert qpos[root : root + 2] == pytest.approx(q[:2], abs=1e-15)
    w, z = qpos[root + 3], qpos[root + 6]
    assert 2.0 * math.atan2(z, w) == pytest.approx(q[2], abs=1e-14)
    assert plant.data.xpos[plant.scene.platform_body][:2] == pytest.approx(q[:2], abs=1e-15)
    for i, name in enumerate(plant.joints):
        assert qpos[m.jnt_qposadr[m.joint(name).id]] == q[3 + i], name


def test_the_scenes_state_is_what_coords_to_mj_writes(ideal):
    """The compiled pose writes the scene's qpos and qvel as the plain ``coordinates.coords_to_mj`` does (the
    platform level at its rest height), bit for bit, after steps."""
    _sc, setup = ideal
    plant = setup.plant
    tau = _start(setup, 7)
    for _ in range(5):
        plant.actuate(tau, NO_FORCE)
        assert plant.advance()
    mo = offset_table(plant.dims)
    mb = plant.measure_flat(np.zeros(layout(plant.dims)[1]))
    nq = plant.dims.nq
    d = plant.scene.data
    qpos, qvel = d.qpos.copy(), d.qvel.copy()
    coords_to_mj(plant.scene.layout, mb[mo[M_Q] : mo[M_Q] + nq], mb[mo[M_QD] : mo[M_QD] + nq], qpos, qvel,
                 height_m=plant.scene.rest_height)  # fmt: skip
    assert np.array_equal(qpos, d.qpos) and np.array_equal(qvel, d.qvel)
    assert np.abs(qvel).max() > 1e-6  # it moves


def test_the_plant_works_on_its_own_true_model(ideal):
    """The ideal plant's Pinocchio model and data are the true model's own, not the controller's nominal model's:
    its stages never overwrite what the law reads (the nominal model's data)."""
    _sc, setup = ideal
    plant = setup.plant
    assert plant.true_model is not setup.reduction.nominal
    assert plant.true_model.data is not setup.reduction.nominal.data
    assert plant.true_model.model is not setup.reduction.nominal.model
