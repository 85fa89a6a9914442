"""adaptive_robust_soft's claims (its module docstring), one identity per test: the soft start begins at the
measured state and ends on the reference, the blend's end conditions, the robust term's gain bound, and the
Lyapunov identity along an ideal-world run (as test_ideal.py checks Theorem 3.1)."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import ideal_two_link
from reference_laws import SEVEN, random_input

from mobman_mj import controllers
from mobman_mj.controllers.adaptive_robust_soft import smoothstep, startup_offset
from mobman_mj.loop import initial_state, run
from mobman_mj.reference import SEED

SOFT = "adaptive_robust_soft"


@pytest.mark.parametrize("dims", [controllers.AdaptiveRobustSoft().dims, SEVEN], ids=["two_link", "seven"])
def test_the_soft_start_begins_at_the_measured_state(dims):
    """At the first step the internal reference is the measured state: e = e' = r = 0, and the force set-point is
    the measured force (e_lambda = 0, the measured force being above startup_force_fraction x lambda_ref),
    whatever the reference there."""
    law = controllers.make(SOFT, dims=dims)
    inp = random_input(dims, np.random.default_rng(3), t=0.0)
    law.compute(inp)
    for name in ("e", "e_dot", "r"):
        np.testing.assert_array_equal(getattr(law, name), 0.0, err_msg=name)
    assert law.diag.e_lambda == 0.0


def test_after_the_soft_start_the_signals_are_the_references():
    """Once t - t0 >= startup_s (and with the filters off) the law's signals are plus's: e = zeta - zeta_ref,
    r = e' + K_zeta e, and e_lambda = lambda_h - lambda_ref."""
    dims = SEVEN
    soft = controllers.make(SOFT, dims=dims, startup_s=0.5, velocity_filter_s=0.0, force_filter_s=0.0)
    plus = controllers.make("adaptive_robust_plus", dims=dims, K_zeta=soft.gains.K_zeta)
    rng = np.random.default_rng(4)
    soft.compute(random_input(dims, rng, t=0.0))  # t0 = 0
    inp = random_input(dims, rng, t=0.5)
    soft.compute(inp)
    plus.compute(inp)
    for name in ("e", "e_dot", "zeta_r_dot", "zeta_r_ddot", "r"):
        np.testing.assert_array_equal(getattr(soft, name), getattr(plus, name), err_msg=name)
    assert soft.diag.e_lambda == inp.lambda_h - inp.lambda_ref


def test_the_blend_meets_its_end_conditions():
    """The quintic Hermite basis: H0 = H1' = H2'' = 1 and every other value and s-derivative 0 at s = 0; all 0 at
    s = 1; the derivatives are those of the values (central differences); the smoothstep goes 0 -> 1 flat."""
    np.testing.assert_allclose(startup_offset(0.0), [1, 0, 0, 0, 1, 0, 0, 0, 1], atol=0.0)
    np.testing.assert_allclose(startup_offset(1.0), np.zeros(9), atol=1e-12)
    h = 1e-6
    for s in (0.1, 0.37, 0.8):
        lo, mid, hi = (np.array(startup_offset(x)) for x in (s - h, s, s + h))
        for k in range(3):  # H_k, H_k', H_k''
            np.testing.assert_allclose((hi[3 * k] - lo[3 * k]) / (2 * h), mid[3 * k + 1], rtol=1e-7, atol=1e-7)
            np.testing.assert_allclose((hi[3 * k + 1] - lo[3 * k + 1]) / (2 * h), mid[3 * k + 2], rtol=1e-7,
                                       atol=1e-7)  # fmt: skip
    assert smoothstep(0.0) == 0.0 and smoothstep(1.0) == 1.0
    assert (smoothstep(h) - smoothstep(0.0)) / h < 1e-9


@pytest.mark.parametrize("k_max", [1.0, 50.0, 500.0])
def test_the_robust_terms_gain_never_exceeds_its_bound(k_max):
    """With K_p = K_i = 0 and no feed-forward L^T u_a = -r sum_i c_i w_i: the factor is at most robust_gain_max,
    over random inputs with large estimates and small r (where plus's gain c_i Psi_i / ||r|| is unbounded)."""
    dims = SEVEN
    # the Euclidean metric, where the robust term is -r sum_i c_i w_i (inertia_metric is on by default for arms of
    # more than two joints: the term is then along M^_L r, and the bound reads per unit of inertia)
    law = controllers.make(SOFT, dims=dims, K_p=1e-12, K_i=0.0, feedforward=False, startup_s=0.0,
                           velocity_filter_s=0.0, robust_gain_max=k_max, c0=(50.0,) * 5,
                           inertia_metric=False)  # fmt: skip
    plus = controllers.make("adaptive_robust_plus", dims=dims, K_p=1e-12, feedforward=False, c0=(50.0,) * 5,
                            inertia_metric=False)  # fmt: skip
    rng = np.random.default_rng(5)
    worst = plus_worst = 0.0
    for k in range(40):
        inp = random_input(dims, rng, t=0.01 * k)
        inp.zeta_dot[:] = inp.zeta_ref_dot + rng.uniform(-1e-3, 1e-3, dims.nz)  # r small
        inp.zeta[:] = inp.zeta_ref + rng.uniform(-1e-4, 1e-4, dims.nz)
        for ctrl in (law, plus):
            ctrl.compute(inp)
        g = -law.diag.LTua / law.r
        gp = -plus.diag.LTua / plus.r
        worst, plus_worst = max(worst, float(g.max())), max(plus_worst, float(gp.max()))
    assert worst <= k_max * (1 + 1e-9), worst
    assert plus_worst > 2 * k_max  # the bound is what holds it, not the inputs


class _RecordingTheta(controllers.AdaptiveRobustSoft):
    """The soft law, recording theta^ as each step used it (``theta_used[k]``: step k's)."""

    name = "recording_theta"

    def __init__(self, gains=None, **overrides):
        super().__init__(gains, **overrides)
        self.theta_used = []

    def reset(self):
        super().reset()
        self.theta_used = []

    def compute(self, inp):
        self.theta_used.append(self.theta_hat)
        return super().compute(inp)


def _lyapunov_residual(timestep: float, startup_s: float, inertia_adapt_gain: float) -> tuple[float, float, float]:
    """The module docstring's identity with the exact model (c* = 0, theta* = 1), K_i = 0, the filter off, theta^
    from 0.9 when it is adapted:
    V = r^T M_L r / 2 + sum_i c_i^2 / (2 gamma_i) + (theta^ - 1)^2 / (2 gamma_theta),
    V(t) - V(0) + int (r^T K_p r + omega sum_i c_i^2 / gamma_i) dt = 0, in the ideal world, from E7's state (the
    torques unclipped: the identity is the law's, not the actuators'). Returns (max |residual|, the integral,
    max of the theta^ term)."""
    plant, red = ideal_two_link(timestep)
    ctrl = _RecordingTheta(velocity_filter_s=0.0, startup_s=startup_s, gamma=2.5, c0=(1.0,) * 5,
                           inertia_adapt_gain=inertia_adapt_gain,
                           inertia_scale_0=0.9 if inertia_adapt_gain > 0.0 else 1.0)  # fmt: skip
    q0 = initial_state(red, x=0.0, y=0.4, theta=0.785, theta1=0.1, preload_m=0.0)
    tr = run(plant=plant, reduction=red, controller=ctrl, reference=SEED, q0=q0, duration_s=1.5)
    assert tr.status == "completed", tr.reason
    assert not tr.saturated.any()
    theta = np.array(ctrl.theta_used[-tr.steps :])
    lo, hi = ctrl.gains.inertia_scale_range
    assert lo < theta.min() and theta.max() < hi  # the projection never acts: the identity is the unprojected law's
    K_p, gamma = np.array(ctrl.gains.K_p), np.array(ctrl.gains.gamma)
    theta_term = 0.5 * (theta - 1.0) ** 2 / inertia_adapt_gain if inertia_adapt_gain > 0.0 else 0.0 * theta
    V = np.empty(tr.steps)
    for k in range(tr.steps):
        o = red.evaluate(tr.q[k], tr.zetad[k], check_manifold=False)
        V[k] = 0.5 * tr.r[k] @ o.ML @ tr.r[k] + 0.5 * np.sum(tr.c_hat[k] ** 2 / gamma) + theta_term[k]
    omega = np.array([ctrl.omega(t) for t in tr.t])
    p = np.einsum("ki,i,ki->k", tr.r, K_p, tr.r) + omega * np.sum(tr.c_hat**2 / gamma, axis=1)
    dissipated = np.concatenate([[0.0], np.cumsum(0.5 * (p[1:] + p[:-1]) * tr.dt)])  # trapezoid
    residual = V - V[0] + dissipated
    return float(np.abs(residual).max()), float(dissipated[-1]), float(np.max(theta_term))


@pytest.mark.parametrize(("startup_s", "inertia_adapt_gain"), [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0)],
                         ids=["from_the_error", "soft_start", "soft_start_theta_adapted"])  # fmt: skip
def test_the_lyapunov_identity_holds_to_order_dt(startup_s, inertia_adapt_gain):
    """Without the soft start r(0) = -0.7 m/s on y: the identity holds through the robust term and the
    adaptation at large r; with it r stays near 0 and the identity holds along the internal reference. With
    theta^ adapted (from 0.9) its term (theta^ - 1)^2 / (2 gamma_theta) is in V, and it is no rounding error: it
    exceeds the residual many times over. (From the error with theta^ = 0.9 the first step's torque clips.)"""
    r1, total, th1 = _lyapunov_residual(1e-3, startup_s, inertia_adapt_gain)
    r2, _, _ = _lyapunov_residual(5e-4, startup_s, inertia_adapt_gain)
    assert total > 0.5  # the estimates' leakage and the tracking dissipate a real amount
    assert r1 / total < 0.02, (r1, total)
    assert 1.6 < r1 / r2 < 2.4, (r1, r2)
    if inertia_adapt_gain > 0.0:
        assert th1 > 5 * r1, (th1, r1)


@pytest.mark.parametrize("spike", [25.0, 900.0])
def test_the_force_loop_sees_the_error_clipped_to_its_band(spike):
    """A sensed force above lambda_s (1 + force_error_max) gives the torques, u_b and e_lambda of a force exactly
    at that bound: an impact's spike (fault_step's edge: 900 N) winds the force integral no further than the
    band's edge. With the band off the two differ."""
    dims = controllers.AdaptiveRobustSoft().dims
    rng = np.random.default_rng(7)
    inp = random_input(dims, rng, t=0.3)
    inp.lambda_ref = 10.0
    taus, reports = {}, {}
    for band in (1.0, 0.0):
        for lam in (spike, 20.0):
            law = controllers.make(SOFT, dims=dims, startup_s=0.0, force_error_max=band)
            inp.lambda_h = lam
            for _ in range(3):  # the integral of e_lambda enters from the second step on
                tau = law.compute(inp).copy()
            taus[band, lam], reports[band, lam] = tau, (law.diag.e_lambda, law.diag.u_b, law.int_e_lambda)
    np.testing.assert_array_equal(taus[1.0, spike], taus[1.0, 20.0])
    assert reports[1.0, spike] == reports[1.0, 20.0]
    assert reports[1.0, spike][0] == 10.0  # e_lambda at the band's edge, force_error_max x lambda_ref
    assert not np.array_equal(taus[0.0, spike], taus[0.0, 20.0])


@pytest.mark.parametrize("lam", [0.0, 900.0])
def test_the_force_integral_stays_in_its_band(lam):
    """Anti-windup: however long the contact is lost (lambda_h = 0) or an impact lasts, K_fi int(e_lambda) stays
    within +-force_integral_max x the set-point, and reaches that edge; with the clamp off it passes it."""
    dims = controllers.AdaptiveRobustSoft().dims
    inp = random_input(dims, np.random.default_rng(8), t=0.3)
    inp.lambda_ref, inp.lambda_h = 10.0, lam
    ends = {}
    for band in (0.5, 0.0):
        law = controllers.make(SOFT, dims=dims, startup_s=0.0, force_integral_max=band, force_error_max=1.0)
        k_fi = law.gains.K_fi
        worst = 0.0
        for _ in range(200):  # 0.2 s: unclamped, K_fi int reaches 20 x 10 N x 0.2 s = 40 N
            law.compute(inp)
            worst = max(worst, abs(k_fi * law.int_e_lambda))
        ends[band] = worst
    assert ends[0.5] <= 0.5 * 10.0 * (1 + 1e-12)
    assert ends[0.5] >= 0.5 * 10.0 * (1 - 1e-12)
    assert ends[0.0] > 2 * 0.5 * 10.0


@pytest.mark.parametrize("dims", [controllers.AdaptiveRobustSoft().dims, SEVEN], ids=["two_link", "seven"])
def test_traction_control_leaves_rolling_wheels_alone(dims):
    """Wheels whose measured rates stay within traction_deadband of the rolling ones (Reduced.wheel_rates): the
    torques are those of the law without traction control, bit for bit, over a run of steps."""
    on, off = controllers.make(SOFT, dims=dims), controllers.make(SOFT, dims=dims, traction_gain=0.0)
    s0 = on.gains.traction_deadband
    rng = np.random.default_rng(8)
    for k in range(20):
        inp = random_input(dims, rng, t=0.01 * k)
        inp.q_dot[3:5] = inp.red.wheel_rates + rng.uniform(-0.99 * s0, 0.99 * s0, 2)
        np.testing.assert_array_equal(on.compute(inp), off.compute(inp))


@pytest.mark.parametrize("dims", [controllers.AdaptiveRobustSoft().dims, SEVEN], ids=["two_link", "seven"])
def test_traction_control_takes_the_excess_slip_off_the_wheels(dims):
    """Beyond the deadband each wheel's torque falls by traction_gain (|s| - s0) sign(s), s the (filtered) slip
    rate; the arm's torques are untouched. The filter: sf_k = sf_(k-1) + dt / (tau + dt) (s_k - sf_(k-1)) from the
    first step's s."""
    k_tr, s0, tf = 30.0, 0.5, 0.05
    on = controllers.make(SOFT, dims=dims, traction_gain=k_tr, traction_deadband=s0, traction_filter_s=tf)
    off = controllers.make(SOFT, dims=dims, traction_gain=0.0)
    rng = np.random.default_rng(9)
    sf = None
    for k in range(10):
        inp = random_input(dims, rng, t=0.01 * k)
        slip = np.array([3.0, -2.0]) + rng.uniform(-0.5, 0.5, 2)
        inp.q_dot[3:5] = inp.red.wheel_rates + slip
        sf = slip if sf is None else sf + inp.dt / (tf + inp.dt) * (slip - sf)
        d = on.compute(inp) - off.compute(inp)
        np.testing.assert_allclose(d[:2], -k_tr * (np.abs(sf) - s0) * np.sign(sf), rtol=1e-9, atol=1e-9)
        np.testing.assert_array_equal(d[2:], 0.0)
