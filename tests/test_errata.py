"""Every erratum of the seed (design notes E1-E12) tied to evidence: one test per note that shows the reading this
project adopts is right, or shows what the printed form does instead. Where a note's evidence lives in another
test file, the test here says which (docs/ideal-world.md: "The seed's errata, and the evidence")."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from helpers import ideal_two_link
from reference_laws import RefModelBased, force_feedforward, psi_r

from mobman_mj import controllers
from mobman_mj import scenario as scn
from mobman_mj.controllers.base import ControlInput
from mobman_mj.errors import SingularConfigurationError
from mobman_mj.loop import SEED_DISTURBANCE, initial_state, run
from mobman_mj.nominal import NominalModel, mass_matrix
from mobman_mj.paper import SURFACE_SCENE
from mobman_mj.reduction import Reduction, manifold_rates
from mobman_mj.reference import SEED
from mobman_mj.runner import run_scenario
from mobman_mj.variation import InertialVariation


def _ideal_pair():
    return ideal_two_link()


def _on_reference(red: Reduction) -> tuple[np.ndarray, np.ndarray]:
    zd, z1, z2 = np.zeros(3), np.zeros(3), np.zeros(3)
    SEED.evaluate(0.0, zd, z1, z2)
    q0 = initial_state(red, x=0.0, y=zd[0], theta=zd[1], theta1=zd[2], preload_m=0.0)
    return q0, manifold_rates(red, q0, z1)


class _PrintedSignModelBased(RefModelBased):
    """(24) as printed: L^T u_a = -Phi_m - K_p r - K_i int(r)."""

    name = "printed_sign_model_based"

    def law(self, inp):
        LTua, ub = super().law(inp)
        return LTua - 2.0 * self.Phi_m, ub


def test_E1_the_printed_feedforward_sign_doubles_the_dynamics():
    """Exact model, ideal world, started on the reference: with +Phi_m (ours) the error stays at O(dt); with the
    printed -Phi_m the law adds the dynamics instead of cancelling them and the run leaves the reference (or
    trips a guard) within 2 s. (The closed-loop identity (27) itself: test_controllers.py.)"""
    errs = {}
    for law in (RefModelBased, _PrintedSignModelBased):
        plant, red = _ideal_pair()
        q0, qd0 = _on_reference(red)
        tr = run(plant=plant, reduction=red, controller=law(K_zeta=(2.0,) * 3, K_p=(10.0,) * 3), reference=SEED,
                 q0=q0, qd0=qd0, duration_s=2.0)  # fmt: skip
        errs[law.name] = (tr.status, float(np.abs(tr.zeta - tr.zeta_d).max()))
    assert errs["ref_model_based"][0] == "completed" and errs["ref_model_based"][1] < 1e-3, errs
    printed_status, printed_err = errs["printed_sign_model_based"]
    assert printed_status == "aborted" or printed_err > 100 * errs["ref_model_based"][1], errs


def test_E2_C_L_is_linear_in_zeta_dot_so_five_bounds_cover_mu():
    """Assumption 3.2 with five constants: ||mu|| <= c1 ||zeta_r''|| + c2 ||zeta_r'|| + c3 ||zeta'|| ||zeta_r'|| + c4
    + c5 needs C_L(q, zeta') linear in zeta' (the third term); the printed six-entry Psi_r has no sixth constant
    to multiply. Checked: C_L(q, 2 zeta') = 2 C_L(q, zeta') and C_L(q, 0) = 0 at random states."""
    _, red = _ideal_pair()
    rng = np.random.default_rng(2)
    for _ in range(5):
        q = np.array([0.0, rng.uniform(-1, 1), rng.uniform(-1, 1), 0.0, 0.0, rng.uniform(-1, 1), -0.5])
        q[6] = red.solve_dependent(q)
        zd = rng.normal(size=3)
        C1 = red.evaluate(q, zd).CL.copy()
        C2 = red.evaluate(q, 2.0 * zd).CL.copy()
        C0 = red.evaluate(q, np.zeros(3)).CL.copy()
        np.testing.assert_allclose(C2, 2.0 * C1, rtol=1e-10, atol=1e-12)
        assert np.abs(C0).max() < 1e-12


def test_E3_the_adaptation_law_is_per_component():
    """(40) read per component (no stray sum): c_i' = -omega_i c_i + gamma_i Psi_i^2 ||r||^2 / (||r|| Psi_i +
    delta_i). The update of the compiled law equals it entry by entry: test_controllers.py's
    test_adaptive_update_matches_eq_40 checks it; here the estimates of a step move independently."""
    ctrl = controllers.make("adaptive_robust", gamma=(1.0, 2.0, 3.0, 4.0, 5.0))
    _, red = _ideal_pair()
    q = initial_state(red, x=0.0, y=0.4, theta=0.785, theta1=0.1)
    inp = ControlInput(dt=1e-3)
    inp.zeta[:] = q[[1, 2, 5]]
    inp.zeta_dot[:] = (0.3, -0.2, 0.1)
    inp.lambda_ref = SEED.evaluate(0.0, inp.zeta_ref, inp.zeta_ref_dot, inp.zeta_ref_ddot)
    inp.red = red.evaluate(q, inp.zeta_dot)
    c0 = ctrl.c_hat.copy()
    ctrl.compute(inp)
    growth = (ctrl.c_hat * (1.0 + inp.dt * ctrl.omega(0.0)) - c0) / np.array([1.0, 2.0, 3.0, 4.0, 5.0])
    # each entry's drive is gamma_i Psi_i^2 ||r||^2 / (||r|| Psi_i + delta_i), its own Psi_i only
    psi = psi_r(ctrl.zeta_r_ddot, ctrl.zeta_r_dot, inp.zeta_dot, np.zeros(5))
    nr = float(np.linalg.norm(ctrl.r))
    np.testing.assert_allclose(growth, inp.dt * psi**2 * nr**2 / (nr * psi + ctrl.delta(0.0)), rtol=1e-10)


def test_E4_the_force_feedforward_never_exceeds_the_printed_magnitude():
    """(34)/(39) add a scalar times zeta_d'' (3,) to lambda_hd (1,): the dimensions do not match. Our reading,
    c_1 chi/(chi + delta) Z L^+T zeta_d'', is a scalar whose magnitude never exceeds the printed
    chi^2/(chi + delta) ||zeta_d''|| (Cauchy-Schwarz), at random states and bounds."""
    _, red = _ideal_pair()
    rng = np.random.default_rng(4)
    for _ in range(20):
        q = np.array([0.0, rng.uniform(-1, 1), rng.uniform(-1, 1), 0.0, 0.0, rng.uniform(-1, 1), -0.5])
        q[6] = red.solve_dependent(q)
        inp = ControlInput()
        inp.red = red.evaluate(q, rng.normal(size=3))
        inp.zeta_ref_ddot[:] = rng.normal(size=3)
        c1, delta = rng.uniform(0.1, 10.0), rng.uniform(0.01, 1.0)
        ours = force_feedforward(inp, c1, delta)
        chi = c1 * np.linalg.norm(inp.red.Z @ inp.red.Lpt)
        printed = chi**2 / (chi + delta) * np.linalg.norm(inp.zeta_ref_ddot)
        assert abs(ours) <= printed * (1 + 1e-12)


def test_E5_the_printed_force_laws_settle_on_the_bias():
    """The printed force laws settle near (J^1 J^1T)^-1 J^1 (C^1 zeta' + G^1) / (1 + K_f), not at zero:
    test_loop.py's test_adaptive_robust_force_error_is_the_e5_bias and test_chain_sanity_force_error_is_the_e5_bias
    measure it in closed loop, test_reduction.py's test_force_bias_at_rest_is_half_the_arm_weight at rest. Here:
    in the ideal world too, model_based's force error settles on the bias within 2 %."""
    plant, red = _ideal_pair()
    q0, qd0 = _on_reference(red)
    ctrl = controllers.make("model_based", K_zeta=(2.0,) * 3, K_p=(10.0,) * 3)
    tr = run(plant=plant, reduction=red, controller=ctrl, reference=SEED, q0=q0, qd0=qd0, duration_s=3.0)
    from mobman_mj.reduction import force_bias

    k = np.flatnonzero(tr.t >= 1.0)[::100]
    expected = np.mean([force_bias(red.evaluate(tr.q[i], tr.zetad[i], check_manifold=False)) for i in k]) / 1.5
    assert np.mean(tr.e_lambda[k]) == pytest.approx(expected, rel=0.02)
    assert expected > 2.0


def test_E6_the_printed_constraint_has_no_solution():
    """l_1 + l_2 sin(theta_2) = 0 with 2 l_1 = 1.0 m, 2 l_2 = 0.6 m needs sin(theta_2) = -5/3. The model keeps the
    structure with a horizontal plane where the tip touches at theta_2* = -30 deg (J^1 = [0 0 0 *])."""
    m = mujoco.MjModel.from_xml_path(str(SURFACE_SCENE))
    two_l1 = float(m.geom("link1").size[1] * 2)
    two_l2 = float(m.geom("link2").size[1] * 2)
    assert (two_l1, two_l2) == pytest.approx((1.0, 0.6))
    assert abs(-(two_l1 / 2) / (two_l2 / 2)) > 1.0  # |sin(theta_2)| = 5/3: no solution
    _, red = _ideal_pair()
    q = initial_state(red, x=0.0, y=0.4, theta=0.785, theta1=0.1, preload_m=0.0)
    assert math.degrees(q[6]) == pytest.approx(-30.0, abs=1e-6)
    o = red.evaluate(q, np.zeros(3))
    assert np.abs(o.J1[:3]).max() < 1e-12 and abs(o.J1[3]) > 0.1


def test_E7_the_initial_state():
    """q(0) = [0, 4, 0.785, 0.1] has four numbers for five coordinates: x = 0, y = 0.4 m, theta = 0.785 rad,
    theta_1 = 0.1 rad, theta_2 on the constraint, at rest, lambda_h(0) = 0 (the paper scenario's [initial])."""
    ini = scn.resolve("paper").initial
    assert (ini.x, ini.y, ini.theta, ini.theta1) == (0.0, 0.4, 0.785, 0.1)
    plant, red = _ideal_pair()
    q0 = initial_state(red, x=ini.x, y=ini.y, theta=ini.theta, theta1=ini.theta1)
    assert abs(red.constraint(q0)[0]) <= 1.1e-7  # on the surface, 0.1 um preload
    plant.reset(q0, np.zeros(7))
    from helpers import MEASUREMENT_SIZE, MF_LAM

    assert plant.measure_flat(np.zeros(MEASUREMENT_SIZE))[MF_LAM] == 0.0


def test_E8_the_wheels_are_joints_of_the_nominal_model():
    """The nominal model keeps the wheels as joints (q_v = [x, y, theta, phi_R, phi_L]); with exact rolling
    S^T M S folds their inertia into the platform's terms: test_reduction.py's
    test_wheel_inertia_folds_into_platform_terms. Here: the nominal model has the two wheel joints."""
    nom = NominalModel.from_mjcf(SURFACE_SCENE)
    names = [nom.model.names[j] for j in range(1, nom.model.njoints)]
    assert sum("wheel" in n for n in names) == 2 and nom.model.nv == 7


def test_E9_the_nominal_model_is_the_full_rigid_body_model():
    """The seed's example M is simplified (the arm a point mass at its mount, M_a diagonal, no configuration
    coupling). Ours is Pinocchio's full model of the same MJCF: M depends on the arm's configuration and has
    platform-arm coupling; '30 % uncertainty' scales every inertial parameter to 0.7."""
    nom = NominalModel.from_mjcf(SURFACE_SCENE)
    q_a = np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, -0.5])
    q_b = q_a.copy()
    q_b[6] = 1.0  # theta_1 moved
    Ma, Mb = mass_matrix(nom.model, nom.data, q_a), mass_matrix(nom.model, nom.data, q_b)
    assert np.abs(Ma - Mb).max() > 1e-2  # configuration-dependent
    assert np.abs(Ma[:3, 5:]).max() > 1e-2  # platform-arm coupling
    scaled = NominalModel.from_mjcf(SURFACE_SCENE, variation=InertialVariation(scale=0.7))
    np.testing.assert_allclose(mass_matrix(scaled.model, scaled.data, q_a), 0.7 * Ma, rtol=1e-12, atol=1e-12)


def test_E10_the_desired_path_and_the_tan_theta_guard():
    """x' = -tan(theta) y' along the desired path integrates to x(t) = 1.5 ln cos(sin t) (within [-0.92, 0] m):
    the ideal world, exact model, started on the reference, follows it. And the reduction stops with a typed
    error before the singularity of H at theta = +-pi/2 (test_loop.py: a run aborts naming theta)."""
    plant, red = _ideal_pair()
    q0, qd0 = _on_reference(red)
    ctrl = controllers.make("model_based", K_zeta=(2.0,) * 3, K_p=(10.0,) * 3)
    tr = run(plant=plant, reduction=red, controller=ctrl, reference=SEED, q0=q0, qd0=qd0, duration_s=3.0)
    x_path = 1.5 * np.log(np.cos(np.sin(tr.t)))
    assert np.abs(tr.q[:, 0] - x_path).max() < 2e-3
    q = q0.copy()
    q[2] = 1.31
    with pytest.raises(SingularConfigurationError, match="theta"):
        red.evaluate(q, np.zeros(3), check_manifold=False)


def test_E11_the_base_disturbance_is_a_world_force_on_the_platform():
    """'0.1 sin(t) and 0.1 cos(t)': a world-frame force [0.1 sin t, 0.1 cos t, 0] N on the platform body, as
    MuJoCo's xfrc_applied receives it in the paper scenario."""
    sc = scn.resolve("paper")
    d = sc.disturbance.build()
    assert d == SEED_DISTURBANCE
    f = np.zeros(3)
    for t in (0.0, 0.7, 2.0):
        np.testing.assert_allclose(d.force(t, f), [0.1 * math.sin(t), 0.1 * math.cos(t), 0.0], atol=1e-15)


@pytest.mark.slow
@pytest.mark.parametrize("plant", ["mujoco", "ideal"])
def test_E12_chattering_grows_as_delta_vanishes(plant):
    """delta = omega = 1/(1+t)^2 as printed: the boundary layer vanishes and the robust term becomes a switch.
    Measured on both plants: the torque's total variation per second over 10 s is at least 10 times that with a
    floor delta >= 0.05, in MuJoCo and in the ideal world alike (so it is the law, not the physics)."""
    sc = scn.resolve("paper").with_overrides(duration_s=10.0, tail_start_s=-1.0)
    floored = sc.with_overrides(gains={"adaptive_robust": {"delta_floor": 0.05, "omega_floor": 0.01}})
    tv = {}
    for name, s in (("printed", sc), ("floored", floored)):
        m = run_scenario(s, "adaptive_robust", record=False, figures=False, keep_rows=False, plant=plant).metrics
        tv[name] = sum(m["chattering"]["tau_total_variation_per_s"].values())
    assert tv["printed"] > 10 * tv["floored"], tv
