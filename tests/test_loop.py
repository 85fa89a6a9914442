"""The closed loop on the paper scenario: the seed's claims and the guards, in MuJoCo physics.

These runs are full length (20 s simulated, a few seconds each) and marked slow.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from reference_laws import psi_r

from mobman_mj import controllers
from mobman_mj import scenario as scn
from mobman_mj.loop import SEED_DISTURBANCE, initial_state, run
from mobman_mj.paper import SURFACE_SCENE, run_paper
from mobman_mj.plant import Plant
from mobman_mj.reduction import Reduction, force_bias, manifold_rates
from mobman_mj.reduction_checks import seed_scene
from mobman_mj.reference import SEED

pytestmark = pytest.mark.slow


def tail_rms(tr) -> np.ndarray:
    tail = tr.t >= 10.0
    e = tr.zeta[tail] - tr.zeta_d[tail]
    return np.sqrt((e**2).mean(axis=0))


@pytest.fixture(scope="module")
def paper_runs():
    return {name: run_paper(name)[0] for name in ("adaptive_robust", "model_based", "robust")}


def test_every_seed_law_completes_the_paper_run(paper_runs):
    for name, tr in paper_runs.items():
        assert tr.status == "completed", (name, tr.reason)
        assert tr.steps == 20000
        for key in ("zeta", "tau", "lambda_h", "slip"):
            assert np.isfinite(tr.arrays[key][: tr.steps]).all(), (name, key)


def test_adaptive_robust_tracks_better_than_model_based_on_every_coordinate(paper_runs):
    """The seed's claim (Section IV), under 30 % model error and the disturbance."""
    ar, mb = tail_rms(paper_runs["adaptive_robust"]), tail_rms(paper_runs["model_based"])
    assert (ar < mb).all(), (ar, mb)


def _exact_reduction() -> Reduction:
    return seed_scene(SURFACE_SCENE)[1]


def _expected_bias(tr, K_f: float) -> float:
    """Mean over the tail of the E5 term of the true (exact) model at the run's states, over (1 + K_f)."""
    red = _exact_reduction()
    idx = np.flatnonzero(tr.t >= 10.0)[::50]
    vals = [force_bias(red.evaluate(tr.q[k], tr.zetad[k], check_manifold=False)) for k in idx]
    return float(np.mean(vals)) / (1.0 + K_f)


def test_adaptive_robust_with_the_seed_gains_misses_the_y_target_and_lifts_a_wheel(paper_runs):
    """Issue 4's targets for the seed's law are tail RMS <= 0.02 on each coordinate, no lost contact, no wheel lift.
    Measured instead: y misses (0.0406 m), theta and theta1 meet them (0.0084, 0.0044 rad), a wheel lifts at
    2.91 s with tip-contact losses around it. The seed's K_p = 1 and Gamma = 2.5 against M_L[0,0] = 12-44 kg
    (the ballast) make the start-up error decay slowly (10 s windows: 0.041, 0.019, 0.011 m), and the bound falls
    short of mu near |theta| = 1 (next test); adaptive_robust_plus meets the targets. A change that makes the
    seed's law meet them fails this test, which then has to be rewritten as the target itself."""
    tr = paper_runs["adaptive_robust"]
    rms = tail_rms(tr)
    kinds = {e.kind for e in tr.events}
    assert 0.03 < rms[0] < 0.05, rms
    assert (rms[1:] <= 0.02).all(), rms
    assert {"contact_lost", "wheel_lift"} <= kinds, kinds
    lift = next(e.t for e in tr.events if e.kind == "wheel_lift")
    assert 2.5 < lift < 3.5, lift


def test_adaptive_robust_bound_falls_short_of_mu_where_theta_nears_1(paper_runs):
    """The cause of the seed law's e_y peaks (issue 4): its bound c^T Psi_r stays below ||mu|| of the true model
    where |theta| > 0.95 rad (M_L[0, 0] ~ sec^2 theta), and holds it easily where |theta| < 0.5 rad."""
    tr = paper_runs["adaptive_robust"]
    red = _exact_reduction()
    zd, z1, z2, psi = np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(5)
    ratio, theta = [], []
    for k in np.flatnonzero(tr.t >= 10.0)[::50]:
        SEED.evaluate(tr.t[k], zd, z1, z2)
        e, ed = tr.zeta[k] - zd, tr.zetad[k] - z1  # seed K_zeta = 1
        zr1, zr2 = z1 - e, z2 - ed
        o = red.evaluate(tr.q[k], tr.zetad[k], check_manifold=False)
        mu = o.ML @ zr2 + o.CL @ zr1 + o.GL
        ratio.append(np.linalg.norm(mu) / float(tr.c_hat[k] @ psi_r(zr2, zr1, tr.zetad[k], psi)))
        theta.append(abs(tr.q[k, 2]))
    ratio, theta = np.array(ratio), np.array(theta)
    assert ratio[theta > 0.95].max() > 1.2, ratio[theta > 0.95].max()
    assert ratio[theta < 0.5].max() < 0.3, ratio[theta < 0.5].max()


def test_adaptive_robust_plus_meets_the_paper_targets():
    """Issue 4's targets for the project's law on the paper scenario: tail RMS of each coordinate <= 0.01,
    total variation of each torque <= 100 N m/s, tail RMS force error <= 0.2 N, no tip or wheel event."""
    tr, _red = run_paper("adaptive_robust_plus")
    assert tr.status == "completed", tr.reason
    assert (tail_rms(tr) <= 0.01).all(), tail_rms(tr)
    tv = np.abs(np.diff(tr.tau, axis=0)).sum(axis=0) / (tr.t[-1] - tr.t[0])
    assert (tv <= 100.0).all(), tv
    el = tr.e_lambda[tr.t >= 10.0]
    assert np.sqrt((el**2).mean()) <= 0.2
    assert not [e for e in tr.events if e.kind in ("contact_lost", "wheel_lift", "saturation_start")], tr.events


def test_adaptive_robust_force_error_is_the_e5_bias(paper_runs):
    """The printed force law settles near the dropped term of note E5 over (1 + K_f), not at zero."""
    tr = paper_runs["adaptive_robust"]
    expected = _expected_bias(tr, 0.5)
    mean = tr.e_lambda[tr.t >= 10.0].mean()
    assert expected > 2.0  # the bias is real: about m_2 g / 2 / 1.5 = 3.3 N here
    assert mean == pytest.approx(expected, rel=0.10)


@pytest.fixture(scope="module")
def sanity_run():
    """Exact nominal model, no disturbance, K_p = 10, K_zeta = 2, started on the reference: zeta(0) = zeta_d(0) and
    zeta'(0) = zeta_d'(0) (from rest, the 1.5 m/s start-up error in y is still ~5e-3 m at t = 10 s: r_y decays as
    K_p / M_L[0, 0], with M_L[0, 0] between 12 and 44 kg along the path)."""
    gains = {"K_zeta": (2.0, 2.0, 2.0), "K_p": (10.0, 10.0, 10.0)}
    red = _exact_reduction()
    plant = Plant.from_mjcf(SURFACE_SCENE)
    zd, z1, z2 = np.zeros(3), np.zeros(3), np.zeros(3)
    SEED.evaluate(0.0, zd, z1, z2)
    q0 = initial_state(red, x=0.0, y=zd[0], theta=zd[1], theta1=zd[2])
    qd0 = manifold_rates(red, q0, z1)
    tr = run(plant=plant, reduction=red, controller=controllers.make("model_based", **gains), reference=SEED,
             q0=q0, qd0=qd0, duration_s=20.0)  # fmt: skip
    assert tr.status == "completed", tr.reason
    return tr


def test_chain_sanity_tracking(sanity_run):
    """With the exact model the chain should track within 1e-3 on every coordinate."""
    assert (tail_rms(sanity_run) <= 1e-3).all(), tail_rms(sanity_run)


def test_chain_sanity_force_error_is_the_e5_bias(sanity_run):
    """With the exact model the force error is the E5 bias over (1 + K_f), within 1 %."""
    tr = sanity_run
    expected = _expected_bias(tr, 0.5)
    assert tr.e_lambda[tr.t >= 10.0].mean() == pytest.approx(expected, rel=0.01)


def test_singularity_guard_aborts_with_theta_named():
    """Exact model, seed gains, from E7's state: theta is driven toward pi/2 and the run must stop cleanly."""
    tr, _red = run_paper("model_based", model_scale=1.0, disturbance=SEED_DISTURBANCE)
    assert tr.status == "aborted"
    assert "theta" in tr.reason and "singularity" in tr.reason
    assert abs(tr.q[-1, 2]) > 1.25
    assert tr.events[-1].kind == "abort"
    for key in ("zeta", "tau", "lambda_h"):
        assert np.isfinite(tr.arrays[key][: tr.steps]).all()


class _PlainReference(type(SEED)):
    """A Reference the loop does not recognise as plain: it calls evaluate instead of its compiled copy."""


class _PlainDisturbance(type(SEED_DISTURBANCE)):
    """A Disturbance the loop does not recognise as plain: it calls force instead of its compiled copy."""


@pytest.mark.parametrize("name", ["paper", "noisy"])
def test_compiled_reference_and_disturbance_give_the_same_bits_as_their_methods(name):
    """The loop evaluates a plain Reference and Disturbance inside its compiled step; subclasses go through their
    Python methods. Both must give the same trajectory bit for bit (the chattering seed law amplifies any
    last-bit difference), also with sensor noise and delay (noisy) and with decimation."""
    from mobman_mj import scenario as scn
    from mobman_mj.runner import build

    def fields(obj) -> dict:
        return {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)}

    sc = scn.resolve(name)
    ref = sc.reference.build()
    dist = sc.disturbance.build()
    ref2, dist2 = _PlainReference(**fields(ref)), _PlainDisturbance(**fields(dist))
    out = []
    for r, d, dec in ((ref, dist, 1), (ref2, dist2, 1), (ref, dist, 2), (ref2, dist2, 2)):
        setup = build(sc)
        tr = run(plant=setup.plant, reduction=setup.reduction, controller=scn.make_controller(sc, "adaptive_robust"),
                 reference=r, q0=setup.q0, duration_s=0.3, disturbance=d, sensors=sc.sensors.build(), seed=sc.seed,
                 decimation=dec)  # fmt: skip
        assert tr.status == "completed", tr.reason
        out.append(tr.arrays)
    for a, b in ((out[0], out[1]), (out[2], out[3])):
        for key in a:
            assert a[key].tobytes() == b[key].tobytes(), key
    assert out[0]["tau"].tobytes() != out[2]["tau"].tobytes()  # decimation changed the run


def test_mujoco_warnings_become_events_and_leave_no_log_file(tmp_path, monkeypatch):
    """A run that makes MuJoCo warn (here a velocity blown up mid-run) gets a ``mujoco_warning`` event with
    MuJoCo's text, and no MUJOCO_LOG.TXT appears in the current folder."""
    from mobman_mj.runner import build

    monkeypatch.chdir(tmp_path)
    setup = build(scn.resolve("paper"))

    def blow_up(t: float) -> str | None:
        if 0.0095 < t < 0.0105:
            setup.plant.data.qvel[0] = 1e300
        return None

    tr = run(
        plant=setup.plant, reduction=setup.reduction, controller=controllers.make("model_based"),
        reference=scn.resolve("paper").reference.build(), q0=setup.q0, duration_s=0.05, events_at=blow_up,
    )  # fmt: skip
    warned = [e for e in tr.events if e.kind == "mujoco_warning"]
    assert warned and "QVEL" in warned[0].message, tr.events
    assert abs(warned[0].t - 0.01) < 2e-3
    assert tr.status == "aborted"
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()
    assert list(tmp_path.iterdir()) == []
