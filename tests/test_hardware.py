"""The hardware models measured, not restated: each is driven open loop by a sine, a ramp or a saturating command
and its response measured (the force sensor's -3 dB frequency and delay, the encoders' error, the DC motor's stall
torque and no-load speed on a MuJoCo joint); then the closed loop: a run's rows.parquet fitted independently, and
every model at its default (or written as its default) running bit for bit as without."""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
import pyarrow.parquet as pq
import pytest
from helpers import REPO

from mobman_mj import scenario as scn
from mobman_mj.errors import InvalidParameterError
from mobman_mj.hardware import Hardware, MotorSpec
from mobman_mj.hardware.config import EncoderSpec, ForceSensorSpec
from mobman_mj.hardware.encoder import Encoders
from mobman_mj.hardware.force_sensor import ForceSensor
from mobman_mj.hardware.motor import Motors, apply_to_model, joint_dofs, restore
from mobman_mj.loop import run as loop_run
from mobman_mj.overrides import apply_to
from mobman_mj.runner import build, run_scenario

DT = 1e-3
ROVER_PRESS = REPO / "examples" / "rover" / "rover_press.toml"


# --- the force/torque sensor ---------------------------------------------------------------------------------------
def _response(spec: ForceSensorSpec, f_hz: float, seconds: float = 2.0) -> complex:
    """The sensor's measured response to a unit sine of f_hz: the complex amplitude (gain, phase) of a least-squares
    fit of sin, cos and a constant to its output's second half (the transient gone)."""
    s = ForceSensor(spec, DT, seed=0)
    n = int(seconds / DT)
    t = np.arange(n) * DT
    u = np.sin(2 * math.pi * f_hz * t)
    y = np.array([s.sense(k, t[k], float(u[k])) for k in range(n)])
    h = slice(n // 2, n)
    A = np.column_stack([np.sin(2 * math.pi * f_hz * t[h]), np.cos(2 * math.pi * f_hz * t[h]), np.ones(n // 2)])
    a, b, _ = np.linalg.lstsq(A, y[h], rcond=None)[0]
    return complex(a, b)  # y = a sin + b cos = Im((a + i b) e^{i w t}): gain |.|, phase angle(.)


def _minus_3db(spec: ForceSensorSpec, lo: float, hi: float) -> float:
    """The frequency (Hz) where the measured gain crosses 1/sqrt(2), by bisection of measured gains."""
    for _ in range(25):
        mid = math.sqrt(lo * hi)
        if abs(_response(spec, mid)) > 1 / math.sqrt(2):
            lo = mid
        else:
            hi = mid
    return math.sqrt(lo * hi)


@pytest.mark.parametrize("order", [1, 2])
@pytest.mark.parametrize("cutoff_hz", [5.0, 20.0, 100.0])
def test_force_sensor_minus_3db_frequency_is_its_cutoff(cutoff_hz, order):
    measured = _minus_3db(ForceSensorSpec(cutoff_hz=cutoff_hz, order=order), cutoff_hz / 4, min(4 * cutoff_hz, 490))
    assert abs(measured / cutoff_hz - 1) < 0.05, measured


@pytest.mark.parametrize("delay_s", [0.005, 0.0025, 0.02])
def test_force_sensor_delay_from_the_phase_of_sines(delay_s):
    """The phase lag of sines of 1 to 10 Hz grows as 2 pi f d: d from the slope of a line through the origin."""
    spec = ForceSensorSpec(delay_s=delay_s)
    f = np.array([1.0, 2.0, 5.0, 10.0])
    lag = np.array([-np.angle(_response(spec, fi)) for fi in f])
    d = float((f * lag).sum() / (2 * math.pi * (f * f).sum()))
    assert abs(d / delay_s - 1) < 0.05, d


def test_force_sensor_sample_and_hold_steps_at_its_rate():
    s = ForceSensor(ForceSensorSpec(rate_hz=100.0), DT, seed=0)
    y = [s.sense(k, k * DT, float(k)) for k in range(100)]
    changes = [k for k in range(1, 100) if y[k] != y[k - 1]]
    assert changes == list(range(10, 100, 10)) and y[25] == 20.0


def test_force_sensor_noise_rms_and_drift():
    s = ForceSensor(ForceSensorSpec(noise_n=0.5, bias_drift_n_per_s=2.0), DT, seed=3)
    n = 20000
    e = np.array([s.sense(k, k * DT, 10.0) - 10.0 - 2.0 * k * DT for k in range(n)])
    assert abs(e.std() / 0.5 - 1) < 0.03 and abs(e.mean()) < 0.02


# --- the encoders --------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("counts", [64, 1000, 4096])
def test_encoder_error_within_half_a_count(counts):
    r = 2 * math.pi / counts
    enc = Encoders([3], [counts], DT)
    t = np.arange(5000) * DT
    q_true = 0.3 + 2.0 * np.sin(2 * math.pi * 0.7 * t) + 0.5 * t  # a slow swing and a drift: every count's phase
    err = []
    for k in range(t.shape[0]):
        q, qd = np.zeros(7), np.zeros(7)
        q[3] = q_true[k]
        enc.sense(q, qd)
        err.append(q[3] - q_true[k])
    err = np.abs(np.array(err))
    assert err.max() <= r / 2 * (1 + 1e-9) and err.max() > 0.45 * r  # within half a count, and it does quantise


@pytest.mark.parametrize("window", [1, 5, 20])
def test_encoder_difference_velocity_on_a_ramp(window):
    """At constant speed w the N-step difference of counts is w within one count over N dt."""
    counts, w = 2048, 1.3
    r = 2 * math.pi / counts
    enc = Encoders([3], [counts], DT, velocity="difference", window=window)
    est = []
    for k in range(2000):
        q, qd = np.zeros(7), np.zeros(7)
        q[3] = 0.1 + w * k * DT
        enc.sense(q, qd)
        est.append(qd[3])
    est = np.array(est[window:])
    assert np.abs(est - w).max() <= r / (window * DT) * (1 + 1e-9)
    assert abs(est.mean() / w - 1) < 0.01


def test_encoder_filter_velocity_time_constant():
    """A speed step through the filter estimator reaches 1 - 1/e of its final value after 1 / (2 pi f_c)."""
    fc = 10.0
    enc = Encoders([3], [1 << 20], DT, velocity="filter", cutoff_hz=fc)
    qs, est, q = 0.0, [], 0.0
    for k in range(1000):
        q += (2.0 if k >= 100 else 0.0) * DT
        qq, qd = np.zeros(7), np.zeros(7)
        qq[3] = q + qs
        enc.sense(qq, qd)
        est.append(qd[3])
    est = np.array(est)
    target = 2.0 * (1 - math.exp(-1))
    k = int(np.argmax(est >= target))
    crossing = k - 1 + (target - est[k - 1]) / (est[k] - est[k - 1])  # between the samples, linearly
    tau = (crossing - 99) * DT  # the step is in the difference of step 100: the filter's first update (k = 99 + 1)
    assert abs(tau * 2 * math.pi * fc - 1) < 0.05, tau


# --- the DC motor on a MuJoCo joint --------------------------------------------------------------------------------
MOTOR = MotorSpec(
    model="dc_motor", torque_constant_nm_per_a=0.05, resistance_ohm=2.0, supply_v=24.0, gear_ratio=20.0,
    rotor_inertia_kgm2=1e-5, driver_time_constant_s=0.002,
)  # fmt: skip

ONE_JOINT = """
<mujoco><option timestep="0.001" gravity="0 0 0"/>
  <worldbody><body><joint name="j" type="hinge" axis="0 0 1" {limit}/>
    <geom type="cylinder" size="0.05 0.01" mass="0.2"/></body></worldbody>
  <actuator><motor joint="j"/></actuator>
</mujoco>"""


def _drive(limit: str, command_nm: float, seconds: float) -> tuple[mujoco.MjModel, mujoco.MjData, Motors]:
    """A single hinge driven by MOTOR (its rotor as the joint's armature) at a saturating command, open loop."""
    m = mujoco.MjModel.from_xml_string(ONE_JOINT.format(limit=limit))
    d = mujoco.MjData(m)
    apply_to_model(m, joint_dofs(m, [0]), [MOTOR])
    motors = Motors([MOTOR], float(m.opt.timestep))
    cmd, qd = np.array([command_nm]), np.zeros(1)
    for _ in range(int(seconds / m.opt.timestep)):
        qd[0] = d.qvel[0]
        d.ctrl[0] = motors.actuate(cmd, qd)[0]
        mujoco.mj_step(m, d)
    return m, d, motors


def test_dc_motor_no_load_speed_is_v_over_kt_through_the_gear():
    _, d, _ = _drive("", 100.0, 3.0)
    expected = MOTOR.supply_v / (MOTOR.torque_constant_nm_per_a * MOTOR.gear_ratio)
    assert abs(d.qvel[0] / expected - 1) < 0.02, (d.qvel[0], expected)


def test_dc_motor_stall_torque_is_kt_v_over_r_through_the_gear():
    """Against the joint's limit the joint stops; the limit's constraint force holds the motor's stall torque."""
    _, d, motors = _drive('limited="true" range="-0.01 0.01"', 100.0, 1.0)
    expected = MOTOR.gear_ratio * MOTOR.torque_constant_nm_per_a * MOTOR.supply_v / MOTOR.resistance_ohm
    assert abs(d.qvel[0]) < 1e-3
    assert abs(-d.qfrc_constraint[0] / expected - 1) < 0.02, (d.qfrc_constraint[0], expected)
    assert motors.limited


def test_dc_motor_that_rings_on_its_joint_is_refused():
    """Without its rotor the bare hinge (2.5e-4 kg m^2) gives the back-EMF loop a gain of 2: driven, its speed
    alternates between 0 and twice the no-load speed instead of settling; the check refuses it, and passes the
    hinge with its rotor."""
    bare = dataclasses.replace(MOTOR, rotor_inertia_kgm2=0.0)
    m = mujoco.MjModel.from_xml_string(ONE_JOINT.format(limit=""))
    d = mujoco.MjData(m)
    motors = Motors([bare], float(m.opt.timestep))
    speeds = []
    for _ in range(200):
        d.ctrl[0] = motors.actuate(np.array([100.0]), np.array([d.qvel[0]]))[0]
        mujoco.mj_step(m, d)
        speeds.append(float(d.qvel[0]))
    assert max(speeds[-20:]) - min(speeds[-20:]) > bare.no_load_speed_rad_s  # it rings
    with pytest.raises(InvalidParameterError, match=r"actuators\.j"):
        motors.check_timestep(["j"], m.dof_M0)
    apply_to_model(m, [0], [MOTOR])
    Motors([MOTOR], float(m.opt.timestep)).check_timestep(["j"], m.dof_M0)


def _inertia(m: mujoco.MjModel) -> float:
    """The joint's inertia as MuJoCo's dynamics see it: torque over the acceleration it gives (kg m^2)."""
    d = mujoco.MjData(m)
    d.ctrl[0] = 1.0
    mujoco.mj_forward(m, d)
    return 1.0 / float(d.qacc[0])


def test_dc_motor_rotor_inertia_is_in_the_joints_dynamics_and_restored():
    """The rotor's G^2 J adds to the inertia the dynamics see (not only to the model's field), and goes away."""
    m = mujoco.MjModel.from_xml_string(ONE_JOINT.format(limit=""))
    link = _inertia(m)
    before = apply_to_model(m, [0], [MOTOR])
    assert _inertia(m) - link == pytest.approx(MOTOR.gear_ratio**2 * MOTOR.rotor_inertia_kgm2, rel=1e-9)
    restore(m, [0], before)
    assert _inertia(m) == link


# --- the closed loop -----------------------------------------------------------------------------------------------
def _run(tmp_path, name, sets, duration=0.6, rows=True):
    sc = apply_to(scn.resolve("paper"), {"duration_s": duration, **sets})
    out = tmp_path / name
    run_scenario(sc, "adaptive_robust", out_dir=out, record=False, figures=False, rows=rows)
    return pq.read_table(out / "rows.parquet").to_pydict()


def _foh_lowpass(u: np.ndarray, fc: float, dt: float) -> np.ndarray:
    """The continuous first-order low-pass's exact response to u linearly interpolated between samples (not the
    sensor's bilinear discretisation)."""
    a = 2 * math.pi * fc * dt
    e = math.exp(-a)
    g = 1 - (1 - e) / a
    y = np.empty_like(u)
    y[0] = u[0]
    for k in range(u.shape[0] - 1):
        y[k + 1] = e * y[k] + (1 - e) * u[k] + g * (u[k + 1] - u[k])
    return y


def test_rows_show_the_force_delayed_and_low_passed(tmp_path):
    """Done-when: [sensors.force] cutoff_hz = 20, delay_s = 0.005; lambda_h_measured fitted from rows.parquet as
    lambda_h through a continuous first-order low-pass and a delay finds both within 5 %."""
    sets = {"sensors.force.cutoff_hz": 20.0, "sensors.force.delay_s": 0.005, "reference.lambda_step_n": 5.0,
            "reference.lambda_step_time_s": 0.3}  # fmt: skip
    r = _run(tmp_path, "ft", sets, duration=0.8)
    t, u, y = (np.array(r[c]) for c in ("t", "lambda_h", "lambda_h_measured"))

    def residual(fc, d):
        model = np.interp(t - d, t, _foh_lowpass(u, fc, DT), left=u[0])
        return float(((model - y)[100:] ** 2).mean())

    grid = [(residual(fc, d), fc, d) for fc in np.geomspace(5, 80, 41) for d in np.arange(0, 0.0151, 0.0005)]
    _, fc, d = min(grid)
    for _ in range(40):  # coordinate refinement around the grid's best
        for step in (0.98, 1.02):
            if residual(fc * step, d) < residual(fc, d):
                fc *= step
        for step in (-2e-5, 2e-5):
            if residual(fc, d + step) < residual(fc, d):
                d += step
    assert abs(fc / 20 - 1) < 0.05 and abs(d / 0.005 - 1) < 0.05, (fc, d)


def test_defaults_written_out_run_bit_for_bit(tmp_path):
    """[actuators] model = "ideal" and [sensors.force] order = 1 (the defaults, written) give the rows of a run
    without them, bit for bit."""
    plain = _run(tmp_path, "plain", {}, duration=0.3)
    written = _run(tmp_path, "written", {"actuators.model": "ideal", "sensors.force.order": 1,
                                         "sensors.encoder.velocity": "difference"}, duration=0.3)  # fmt: skip
    assert plain.keys() == written.keys()
    for c in plain:
        assert np.array_equal(np.array(plain[c]), np.array(written[c]), equal_nan=True), c


def test_rows_carry_the_encoders_measured_joints(tmp_path):
    r = _run(tmp_path, "enc", {"sensors.encoder.counts_per_rev": 1024}, duration=0.3)
    res = 2 * math.pi / 1024
    for j in ("phi_R", "phi_L", "theta1", "theta2"):
        q, qm = np.array(r[f"q/{j}"]), np.array(r[f"q_measured/{j}"])
        assert np.abs(qm - q).max() <= res / 2 * (1 + 1e-9)
        assert np.allclose(qm / res, np.round(qm / res), atol=1e-6)  # whole counts
    assert np.array_equal(np.array(r["q/x"]), np.array(r["q_measured/x"]))  # the platform's pose: no encoder


def test_dc_motor_in_the_loop_limits_the_torque_and_restores_the_plant(tmp_path):
    sets = {"actuators.model": "dc_motor", "actuators.torque_constant_nm_per_a": 0.05,
            "actuators.resistance_ohm": 2.0, "actuators.supply_v": 12.0, "actuators.gear_ratio": 10.0}  # fmt: skip
    r = _run(tmp_path, "dc", sets, duration=0.3)
    stall = 10.0 * 0.05 * 12.0 / 2.0
    for j in ("wheel_R", "wheel_L", "theta1", "theta2"):
        assert np.abs(np.array(r[f"tau/{j}"])).max() <= stall * (1 + 1e-12)
    assert np.abs(np.array(r["tau/theta1"]) - np.array(r["tau_cmd/theta1"])).max() > 0  # the motor is in the loop


#: a scenario of each kind of robot: the seed's 2-link robot, TIAGo (its wrist sensor), a described robot's file
ROBOT_SCENARIOS = {"two_link": "paper", "tiago": "tiago_table", "rover": str(ROVER_PRESS)}


@pytest.mark.parametrize("robot", sorted(ROBOT_SCENARIOS))
def test_every_robot_runs_its_hardware_and_gets_its_model_back(robot):
    """A dc_motor on every joint, encoders and the force sensor on any robot: the encoders' readings within half a
    count of each actuated joint, the torques within the motors' stall torque, the force measured apart from the
    truth, and the plant's armature as built after the run."""
    sets = {"duration_s": 0.1, "actuators.model": "dc_motor", "actuators.torque_constant_nm_per_a": 0.05,
            "actuators.resistance_ohm": 1.0, "actuators.supply_v": 24.0, "actuators.gear_ratio": 50.0,
            "actuators.rotor_inertia_kgm2": 1e-5, "sensors.encoder.counts_per_rev": 4096,
            "sensors.force.cutoff_hz": 30.0, "sensors.force.delay_s": 0.002}  # fmt: skip
    sc = apply_to(scn.resolve(ROBOT_SCENARIOS[robot]), sets)
    setup = build(sc)
    model = setup.plant.model
    armature = model.dof_armature.copy()
    dims = setup.reduction.dims
    ctrl = scn.make_controller(sc, "pd", dims, inertia=(1.0,) * dims.nz)
    traj = loop_run(
        plant=setup.plant, reduction=setup.reduction, controller=ctrl, reference=sc.reference.build(), q0=setup.q0,
        duration_s=sc.duration_s, sensors=sc.sensors.build(), hardware=sc.hardware,
    )  # fmt: skip
    assert traj.status == "completed", traj.reason
    assert np.array_equal(model.dof_armature, armature)
    r = 2 * math.pi / 4096
    joints = np.arange(3, 3 + dims.ntau)
    assert np.abs(traj.q_measured[:, joints] - traj.q[:, joints]).max() <= r / 2 * (1 + 1e-9)
    assert np.abs(traj.tau).max() <= 50 * 0.05 * 24.0 * (1 + 1e-12)
    assert not np.array_equal(traj.lambda_h_measured, traj.lambda_sensed)


def test_hardware_defaults_are_ideal():
    assert Hardware().is_ideal and scn.resolve("paper").hardware.is_ideal
    assert EncoderSpec().is_ideal and ForceSensorSpec().is_ideal and MotorSpec().is_ideal


@pytest.mark.parametrize(
    ("sets", "field"),
    [
        ({"actuators.model": "servo"}, "actuators.model"),
        ({"actuators.supply_v": 24.0}, "actuators.supply_v"),  # a dc_motor's key on an ideal motor
        ({"actuators.model": "dc_motor"}, "actuators.torque_constant_nm_per_a"),
        ({"actuators.elbow.model": "dc_motor"}, "actuators.elbow"),
        ({"actuators.theta1.gear": 3.0}, "actuators.theta1.gear"),
        ({"sensors.force.cutoff_hz": 500.0}, "sensors.force.cutoff_hz"),  # Nyquist at 1 ms
        ({"sensors.force.order": 3, "sensors.force.cutoff_hz": 10.0}, "sensors.force.order"),
        ({"sensors.force.delay_s": -0.001}, "sensors.force.delay_s"),
        ({"sensors.encoder.counts_per_rev": 1024, "sensors.encoder.cutoff_hz": 5.0}, "sensors.encoder.cutoff_hz"),
        ({"sensors.encoder.per_joint": {"elbow": 100}}, "sensors.encoder.per_joint.elbow"),
        ({"sensors.encoder.velocity": "kalman"}, "sensors.encoder.velocity"),
        ({"plant.engine": "ideal", "actuators.model": "dc_motor", "actuators.torque_constant_nm_per_a": 0.1,
          "actuators.resistance_ohm": 1.0, "actuators.supply_v": 24.0}, "actuators.model"),
    ],
)  # fmt: skip
def test_a_bad_hardware_key_is_refused_naming_it(sets, field):
    with pytest.raises(scn.ScenarioError) as err:
        apply_to(scn.resolve("paper"), sets)
    assert err.value.field == field, str(err.value)
