"""The ideal-constraint plant (ideal.py): conservation, convergence in dt, the Lyapunov identity of Theorem 3.1,
and its agreement with MuJoCo where the seed's idealisations hold."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import MEASUREMENT_SIZE, MF_LAM, MF_Q, MF_QD, ideal_two_link, shipped_group, shipped_run

from mobman_mj import controllers
from mobman_mj import scenario as scn
from mobman_mj.ideal import IdealPlant
from mobman_mj.loop import initial_state, run
from mobman_mj.plant_interface import PlantInterface
from mobman_mj.reduction import Reduction, manifold_rates
from mobman_mj.reference import SEED


def _ideal(timestep: float = 1e-3) -> tuple[IdealPlant, Reduction]:
    """The ideal plant of the surface scene with the exact model, and an exact nominal reduction."""
    return ideal_two_link(timestep)


def test_the_ideal_plant_implements_the_loop_interface():
    plant, _ = _ideal()
    assert isinstance(plant, PlantInterface) and isinstance(plant.scene, PlantInterface)


def test_energy_is_conserved_without_torque():
    """Zero torque, no disturbance, 10 s from a moving start: the platform drives and turns, the arm sweeps along
    the surface, energy moves between the coordinates (M_L depends on theta); kinetic plus potential energy
    drifts by at most 1e-9 of the initial kinetic energy."""
    plant, red = _ideal()
    q0 = initial_state(red, x=0.0, y=0.4, theta=0.0, theta1=0.4, preload_m=0.0)
    plant.reset(q0, manifold_rates(red, q0, np.array([0.5, 0.05, 0.3])))
    e0 = plant.energy()
    kinetic0 = plant.kinetic_energy()
    zero, none = np.zeros(4), np.zeros(0)
    for _ in range(10_000):
        plant.actuate(zero, none)
        assert plant.advance()
    _, zd = plant.state()
    assert not np.allclose(zd, [0.5, 0.05, 0.3], rtol=0.05), "the coupling moved energy between the coordinates"
    mb = plant.measure_flat(np.zeros(MEASUREMENT_SIZE))
    assert abs(red.constraint(mb[MF_Q : MF_Q + 7])[0]) < 1e-12  # still on the surface
    drift = abs(plant.energy() - e0) / kinetic0
    assert drift <= 1e-9, drift


def _tracking_error(timestep: float) -> float:
    """model_based with the exact model on the ideal plant, started on the reference, no disturbance: the RMS of e
    over 2 s (all coordinates)."""
    plant, red = _ideal(timestep)
    zd, z1, z2 = np.zeros(3), np.zeros(3), np.zeros(3)
    SEED.evaluate(0.0, zd, z1, z2)
    q0 = initial_state(red, x=0.0, y=zd[0], theta=zd[1], theta1=zd[2], preload_m=0.0)
    qd0 = manifold_rates(red, q0, z1)
    ctrl = controllers.make("model_based", K_zeta=(2.0, 2.0, 2.0), K_p=(10.0, 10.0, 10.0))
    tr = run(plant=plant, reduction=red, controller=ctrl, reference=SEED, q0=q0, qd0=qd0, duration_s=2.0)
    assert tr.status == "completed", tr.reason
    return float(np.sqrt(np.mean((tr.zeta - tr.zeta_d) ** 2)))


def test_model_based_with_the_exact_model_tracks_to_order_dt():
    """What is left with the exact model is the zero-order hold of the torque: halving dt about halves it."""
    e1, e2 = _tracking_error(1e-3), _tracking_error(5e-4)
    assert e1 < 1e-3
    assert 1.7 < e1 / e2 < 2.3, (e1, e2)


def _lyapunov_residual(timestep: float) -> tuple[float, float]:
    """Theorem 3.1 (model-based law, exact model, K_i = 0): V = r^T M_L r / 2 with
    V(t) - V(0) + int r^T K_p r dt = 0. Returns (max |residual| over the run, int r^T K_p r)."""
    plant, red = _ideal(timestep)
    K_p = np.array([3.0, 4.0, 5.0])
    ctrl = controllers.make("model_based", K_zeta=(2.0, 2.0, 2.0), K_p=tuple(K_p))
    q0 = initial_state(red, x=0.0, y=0.4, theta=0.785, theta1=0.1, preload_m=0.0)
    tr = run(plant=plant, reduction=red, controller=ctrl, reference=SEED, q0=q0, duration_s=1.0)
    assert tr.status == "completed", tr.reason
    V = np.empty(tr.steps)
    for k in range(tr.steps):
        o = red.evaluate(tr.q[k], tr.zetad[k], check_manifold=False)
        V[k] = 0.5 * tr.r[k] @ o.ML @ tr.r[k]
    p = np.einsum("ki,i,ki->k", tr.r, K_p, tr.r)
    dissipated = np.concatenate([[0.0], np.cumsum(0.5 * (p[1:] + p[:-1]) * tr.dt)])  # trapezoid
    residual = V - V[0] + dissipated
    return float(np.abs(residual).max()), float(dissipated[-1])


def test_the_lyapunov_identity_of_theorem_3_1_holds_to_order_dt():
    r1, total = _lyapunov_residual(1e-3)
    r2, _ = _lyapunov_residual(5e-4)
    assert total > 1.0  # the start-up error dissipates a real amount
    assert r1 / total < 0.02, (r1, total)
    assert 1.6 < r1 / r2 < 2.4, (r1, r2)


def test_lambda_is_the_previous_steps_constraint_force():
    """What the controller sees at step k is lambda_h of eq. (18) at step k-1 (as MuJoCo's contact force)."""
    plant, red = _ideal()
    q0 = initial_state(red, x=0.0, y=0.4, theta=0.785, theta1=0.1, preload_m=0.0)
    plant.reset(q0, np.zeros(7))
    mb = np.zeros(MEASUREMENT_SIZE)
    assert plant.measure_flat(mb)[MF_LAM] == 0.0  # E7: lambda_h(0) = 0
    tau = np.array([1.0, -1.0, 2.0, -3.0])
    q, zd = plant.state()
    o = red.evaluate(q, zd)
    from mobman_mj.reduction import predicted_lambda

    expected = predicted_lambda(o, o.B1 @ tau)
    plant.actuate(tau, np.zeros(0))
    plant.advance()
    assert plant.measure_flat(mb)[MF_LAM] == pytest.approx(expected, rel=1e-12)
    assert np.isfinite(mb[MF_QD : MF_QD + 7]).all()


@pytest.mark.slow
@pytest.mark.parametrize("law", [pytest.param(c, marks=shipped_group("paper", c)) for c in ("model_based", "robust")])
def test_the_two_worlds_agree_on_the_smooth_laws(law):
    """On the paper scenario the ideal world and MuJoCo agree for the smooth laws: each coordinate's tail RMS
    within 2 %, the force error's tail mean within 0.5 %."""
    assert scn.resolve("paper").plant.engine == "mujoco"  # the regression's run of paper is the MuJoCo world's
    m = {"mujoco": shipped_run("paper", law).metrics, "ideal": shipped_run("paper", law, "ideal").metrics}
    for p in m.values():
        assert p["status"] == "completed"
    for z, v in m["ideal"]["tracking"]["tail_rms"].items():
        assert m["mujoco"]["tracking"]["tail_rms"][z] == pytest.approx(v, rel=0.02), z
    assert m["mujoco"]["force"]["tail_mean_error"] == pytest.approx(m["ideal"]["force"]["tail_mean_error"], rel=5e-3)
    assert m["ideal"]["plant"] == "ideal" and m["mujoco"]["plant"] == "mujoco"


@pytest.mark.parametrize("arg", ["q", "zeta_dot", "tau", "force_world"])
def test_rates_refuses_an_argument_of_the_wrong_size_naming_it(arg):
    """``IdealPlant.rates`` with one argument one entry short: an InvalidParameterError naming it."""
    from mobman_mj.errors import InvalidParameterError

    plant, red = _ideal()
    q0 = initial_state(red, x=0.0, y=0.4, theta=0.785, theta1=0.1, preload_m=0.0)
    args = {"q": q0, "zeta_dot": np.zeros(3), "tau": np.zeros(4), "force_world": np.zeros(3)}
    args[arg] = args[arg][:-1]
    with pytest.raises(InvalidParameterError, match=arg):
        plant.rates(**args)
