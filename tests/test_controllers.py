"""The control laws: the input split (21), the closed-loop identities they are built on, validation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from reference_laws import REFERENCES, SEVEN, random_input

from mobman_mj import controllers
from mobman_mj.controllers.base import ControlInput, Vanishing
from mobman_mj.dims import TWO_LINK
from mobman_mj.errors import ControllerLoadError, InvalidParameterError, UnknownNameError
from mobman_mj.paper import SURFACE_SCENE
from mobman_mj.reduction import Reduction, predicted_lambda, predicted_zeta_ddot
from mobman_mj.reduction_checks import seed_scene
from mobman_mj.reference import SEED


@pytest.fixture(scope="module")
def reduction() -> Reduction:
    return seed_scene(SURFACE_SCENE)[1]


def _input(reduction: Reduction, rng: np.random.Generator, t: float = 0.7, *, slip: bool = False) -> ControlInput:
    """A measured state on the constraints (the wheels rolling: q' from zeta'), or with ``slip`` the wheels'
    measured rates random (traction control acting)."""
    q = np.array([rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1), 0.3, -0.2, rng.uniform(-1, 1), -0.5])
    q[6] = reduction.solve_dependent(q)
    inp = ControlInput()
    inp.t = t
    inp.zeta[:] = q[[1, 2, 5]]
    inp.dt = 1e-3
    inp.zeta_dot[:] = rng.uniform(-1, 1, 3)
    inp.lambda_h = 9.0 + rng.uniform(-1, 1)
    inp.lambda_ref = SEED.evaluate(t, inp.zeta_ref, inp.zeta_ref_dot, inp.zeta_ref_ddot)
    inp.red = reduction.evaluate(q, inp.zeta_dot)
    inp.q[:] = q
    red = inp.red
    y_dot, theta_dot = inp.zeta_dot[0], inp.zeta_dot[1]
    inp.q_dot[:] = (-np.tan(q[2]) * y_dot, y_dot, theta_dot, *red.wheel_rates, inp.zeta_dot[2], red.xid[3])
    if slip:
        inp.q_dot[3:5] = rng.uniform(-2, 2, 2)
    return inp


@pytest.mark.parametrize("name", sorted(controllers.registered()))
def test_input_split_decouples_motion_and_force(name, reduction):
    """u = u_a - J^1T u_b: L^T u = L^T u_a (15), and the predicted lambda_h is Z (h1 - u_a) + u_b (23)."""
    rng = np.random.default_rng(1)
    for _ in range(5):
        inp = _input(reduction, rng)
        ctrl = controllers.make(name)
        tau = ctrl.compute(inp)
        red = inp.red
        u = red.B1 @ tau
        np.testing.assert_allclose(red.L.T @ u, ctrl.diag.LTua, rtol=1e-12, atol=1e-12)
        ua = red.Lpt @ ctrl.diag.LTua
        expected = float(red.Z @ (red.h1 - ua)) + ctrl.diag.u_b
        assert predicted_lambda(red, u) == pytest.approx(expected, rel=1e-12, abs=1e-12)


def test_model_based_closed_loop_is_eq_27(reduction):
    """With the exact model, (24) turns (22) into M_L r' + C_L r = -K_p r - K_i int(r) (eq. (27)-(28), E1)."""
    rng = np.random.default_rng(2)
    gains = {"K_zeta": (2.0, 1.5, 1.0), "K_p": (3.0, 4.0, 5.0), "K_i": (0.5, 0.5, 0.5)}
    for _ in range(5):
        inp = _input(reduction, rng)
        ctrl = controllers.make("model_based", **gains)
        ctrl.int_r[:] = rng.uniform(-1, 1, 3)
        int_r = ctrl.int_r.copy()
        tau = ctrl.compute(inp)
        red = inp.red
        zdd = predicted_zeta_ddot(red, red.B1 @ tau)
        r_dot = zdd - ctrl.zeta_r_ddot
        lhs = red.ML @ r_dot + red.CL @ ctrl.r
        rhs = -np.array(gains["K_p"]) * ctrl.r - np.array(gains["K_i"]) * int_r
        np.testing.assert_allclose(lhs, rhs, rtol=1e-9, atol=1e-10)


def test_model_based_force_law_removes_the_acceleration_term(reduction):
    """(32): with the exact model and zeta'' = zeta_d'', (1 + K_f) e_lambda equals only the E5 bias term."""
    rng = np.random.default_rng(3)
    inp = _input(reduction, rng)
    ctrl = controllers.make("model_based")
    tau = ctrl.compute(inp)
    red = inp.red
    lam = predicted_lambda(red, red.B1 @ tau)
    zdd = predicted_zeta_ddot(red, red.B1 @ tau)
    # (32) with the E5 term written out: (1 + K_f) e = -Z L^+T M_L zeta'' + chi_m zeta_d'' + bias
    bias = float(red.J1 @ red.h1) / float(red.J1 @ red.J1)
    chi_m = red.Z @ red.Lpt @ red.ML
    lhs = lam - inp.lambda_ref + ctrl.gains.K_f * (inp.lambda_h - inp.lambda_ref)
    rhs = float(-chi_m @ zdd + chi_m @ inp.zeta_ref_ddot) + bias
    assert lhs == pytest.approx(rhs, rel=1e-9, abs=1e-9)


def test_adaptive_update_matches_eq_40(reduction):
    """One step of the estimates against a plain implementation of (40) with E3."""
    rng = np.random.default_rng(4)
    inp = _input(reduction, rng, t=2.0)
    ctrl = controllers.make("adaptive_robust")
    c0 = ctrl.c_hat.copy()
    dt = 1e-3
    inp.dt = dt
    ctrl.compute(inp)
    r = ctrl.r
    nr = np.linalg.norm(r)
    psi = np.array([np.linalg.norm(ctrl.zeta_r_ddot), np.linalg.norm(ctrl.zeta_r_dot),
                    np.linalg.norm(inp.zeta_dot) * np.linalg.norm(ctrl.zeta_r_dot), 1.0, 1.0])  # fmt: skip
    delta = omega = 1.0 / (1.0 + 2.0) ** 2
    drive = 2.5 * psi**2 * nr**2 / (nr * psi + delta)
    expected = (c0 + dt * drive) / (1.0 + dt * omega)
    np.testing.assert_allclose(ctrl.c_hat, expected, rtol=1e-13)
    # and the torque used the estimates before the update
    np.testing.assert_allclose(ctrl.diag.c_hat, c0)


def test_adaptive_feedforward_adds_the_nominal_phi_m(reduction):
    """With feedforward and zero estimates, L^T u_a is the model-based law's Phi_m - K_p r - K_i int(r) (24);
    with estimates it is the seed's (38) plus that Phi_m."""
    rng = np.random.default_rng(5)
    gains = {"K_zeta": (2.0, 1.5, 1.0), "K_p": (3.0, 4.0, 5.0), "K_i": (0.5, 0.5, 0.5)}
    for _ in range(3):
        inp = _input(reduction, rng, t=1.5)
        int_r = rng.uniform(-1, 1, 3)
        mb = controllers.make("model_based", **gains)
        ff0 = controllers.make("adaptive_robust", **gains, c0=(0.0,) * 5, feedforward=True)
        ff = controllers.make("adaptive_robust", **gains, feedforward=True)
        seed = controllers.make("adaptive_robust", **gains)
        for c in (mb, ff0, ff, seed):
            c.int_r[:] = int_r
            c.compute(inp)
        np.testing.assert_allclose(ff0.diag.LTua, mb.diag.LTua, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(ff.diag.LTua - seed.diag.LTua, mb.Phi_m, rtol=1e-12, atol=1e-12)
        assert np.linalg.norm(mb.Phi_m) > 1.0  # the term is not negligible at these states


def test_plus_law_uses_the_feedforward():
    c = controllers.make("adaptive_robust_plus")
    assert c.gains.feedforward and not controllers.make("adaptive_robust").gains.feedforward
    with pytest.raises(InvalidParameterError, match="feedforward"):
        controllers.make("adaptive_robust", feedforward=1)


def test_vanishing_schedule_and_floor():
    v = Vanishing()
    assert v(0.0) == 1.0 and v(1.0) == 0.25
    assert Vanishing(floor=0.1)(100.0) == 0.1
    with pytest.raises(InvalidParameterError, match="floor"):
        Vanishing(floor=-1.0)


def test_bad_gains_and_names_are_named():
    with pytest.raises(InvalidParameterError, match="K_p"):
        controllers.make("model_based", K_p=(1.0, -1.0, 1.0))
    with pytest.raises(InvalidParameterError, match="K_zeta"):
        controllers.make("model_based", K_zeta=(1.0, 1.0))
    with pytest.raises(InvalidParameterError, match="K_f"):
        controllers.make("model_based", K_f=math.nan)
    with pytest.raises(InvalidParameterError, match=r"K_f.*not a string"):
        controllers.make("model_based", K_f="2.0")
    with pytest.raises(InvalidParameterError, match=r"gamma.*not a string, a boolean"):
        controllers.make("adaptive_robust", gamma=True)
    with pytest.raises(InvalidParameterError, match=r"compensate_bias.*true or false"):
        controllers.make("model_based", compensate_bias=1)
    with pytest.raises(InvalidParameterError, match="unknown gain"):
        controllers.make("model_based", K_x=1.0)
    with pytest.raises(UnknownNameError, match="adaptive_robust") as err:
        controllers.make("adaptive")
    assert "model_based" in str(err.value)


COMPILED = sorted(n for n, law in controllers.registered().items() if issubclass(law, controllers.CompiledLaw))
#: gains by law; "ramp" stands for a per-coordinate list 1.0 .. 3.0 sized by the robot
VARIANTS = [
    *((name, {}) for name in COMPILED),
    *((name, {"K_fi": 3.0, "compensate_bias": True}) for name in ("model_based", "robust", "adaptive_robust")),
    ("pd", {"K_f": 0.2, "K_fi": 1.0, "K_pd": "ramp", "K_dd": "ramp"}),
    ("adaptive_robust", {"feedforward": True, "delta_floor": 0.05}),
    *((name, {"K_zeta": "ramp", "K_p": "ramp", "K_i": "ramp"}) for name in ("model_based", "adaptive_robust_plus")),
    ("adaptive_robust", {"inertia_metric": True}),
    ("adaptive_robust_plus", {"inertia_metric": True, "K_p": "ramp", "K_i": "ramp"}),
    # the soft start reaches past the 30 steps (t up to 1.45 s) and ends inside them; the filter off; the gain
    # bound tight (the per-estimate boundary layers active); the printed force feed-forward; the metric
    (
        "adaptive_robust_soft",
        {"startup_s": 2.0, "velocity_filter_s": 0.0, "robust_gain_max": 1.0, "force_filter_s": 0.0},
    ),
    ("adaptive_robust_soft", {"startup_s": 0.5, "compensate_bias": False, "inertia_metric": True, "K_i": "ramp"}),
    ("adaptive_robust_soft", {"startup_s": 0.0, "velocity_filter_s": 0.02, "K_zeta": "ramp"}),
    # the force error clipped on both sides (|e_lambda| up to 2 N against a 0.5 N band), the force's integral
    # clamped (at +-0.01 N of K_fi int(e_lambda))
    ("adaptive_robust_soft", {"force_error_max": 0.05, "force_integral_max": 0.001, "startup_s": 0.3}),
    # the model's scale theta^ adapted: projected on a narrow range (its edges reached); from 1.3, in the metric
    ("adaptive_robust_soft", {"inertia_adapt_gain": 50.0, "inertia_scale_range": (0.9, 1.2), "startup_s": 0.2}),
    ("adaptive_robust_soft", {"inertia_adapt_gain": 0.5, "inertia_scale_0": 1.3, "inertia_metric": True}),
    # traction control on the raw slip rates with a narrow deadband (every step slips), and off
    ("adaptive_robust_soft", {"traction_filter_s": 0.0, "traction_deadband": 0.1, "traction_gain": 7.0}),
    ("adaptive_robust_soft", {"traction_gain": 0.0}),
]
#: the robots the kernels are checked on: the seed's, with its nominal model's reduction or random numbers, and
#: a 7-joint arm with random numbers (``reference_laws.random_reduced``)
ROBOTS = ("two_link", "two_link_random", "seven_random")


def test_every_compiled_law_has_a_plain_reference():
    assert set(COMPILED) <= set(REFERENCES), "add the law's NumPy reference to tests/reference_laws.py"


def _sized(gains: dict, nz: int) -> dict:
    return {k: tuple(np.linspace(1.0, 3.0, nz)) if v == "ramp" else v for k, v in gains.items()}


@pytest.mark.parametrize("robot", ROBOTS)
@pytest.mark.parametrize(("name", "gains"), VARIANTS, ids=[f"{n}-{i}" for i, (n, _) in enumerate(VARIANTS)])
def test_compiled_law_matches_its_plain_reference_bit_for_bit(name, gains, robot, reduction):
    """``compute`` runs each built-in law's numba kernel; ``tests/reference_laws.py`` has the plain NumPy form
    (signals, law, (21)) through the public interface. Over a sequence of steps (integrators and estimates
    evolving) the torques, the report, the signals and the estimates must be identical, not merely close: the
    closed loop amplifies last-bit differences. On the seed's robot with its reduction and with random numbers,
    and on a 7-joint arm with random numbers: the kernels must equal the references whatever the numbers."""
    dims = SEVEN if robot == "seven_random" else TWO_LINK
    gains = _sized(gains, dims.nz)
    fast, ref = controllers.make(name, dims=dims, **gains), REFERENCES[name](dims=dims, **gains)
    assert isinstance(fast, controllers.CompiledLaw) and not isinstance(ref, controllers.CompiledLaw)
    rng = np.random.default_rng(6)
    for k in range(30):
        t = 0.05 * k
        if robot == "two_link":
            inp = _input(reduction, rng, t=t, slip=True)
        else:
            inp = random_input(dims, rng, t=t, slip=True)
        tf = fast.compute(inp).copy()
        tr = ref.compute(inp).copy()
        assert tf.shape == (dims.ntau,) and np.isfinite(tf).all()
        np.testing.assert_array_equal(tf, tr)
        for attr in ("e", "e_dot", "zeta_r_dot", "zeta_r_ddot", "r", "int_r", "u"):
            np.testing.assert_array_equal(getattr(fast, attr), getattr(ref, attr), err_msg=attr)
        np.testing.assert_array_equal(fast.diag.w, ref.diag.w)  # r, e, LTua, c_hat, e_lambda, u_b, delta
        np.testing.assert_array_equal(fast.report_block, ref.report_block)
        assert fast.int_e_lambda == ref.int_e_lambda
        if hasattr(fast, "c_hat"):
            np.testing.assert_array_equal(fast.c_hat, ref.c_hat)


@pytest.mark.parametrize("name", sorted(controllers.registered()))
def test_gains_are_declared_once(name):
    """Every registered law's gains: the keys are the dataclass fields, each with a unit and a doc; the defaults
    validate; each key can be set alone through ``make`` (the law keeps its gains sized for its robot)."""
    law = controllers.registered()[name]
    described = law.Gains.describe()
    assert [d["key"] for d in described] == list(law.Gains.keys()) and described
    assert all(d["doc"] for d in described)
    g = law.Gains()
    sized = g.for_robot(TWO_LINK)
    for key in law.Gains.keys():
        assert getattr(law(**{key: getattr(g, key)}).gains, key) == getattr(sized, key)


def test_a_law_from_a_file_and_from_a_module(tmp_path):
    (tmp_path / "mylaw.py").write_text(
        "import numpy as np\nfrom mobman_mj import Controller\n\n"
        "class Hold(Controller):\n    name = 'hold'\n    summary = 'gravity only'\n\n"
        "    def law(self, inp):\n        return inp.red.GL.copy(), inp.lambda_ref\n"
    )
    law = controllers.resolve("mylaw.py:Hold", base_dir=tmp_path)
    assert law.name == "hold" and issubclass(law, controllers.Controller)
    assert controllers.resolve(str(tmp_path / "mylaw.py") + ":Hold") is law  # absolute path, loaded once
    assert controllers.resolve("mobman_mj.controllers.pd:PD") is controllers.PD
    with pytest.raises(ControllerLoadError, match="no such file"):
        controllers.resolve("nothere.py:Hold", base_dir=tmp_path)
    with pytest.raises(ControllerLoadError, match="has no 'Nope'"):
        controllers.resolve("mylaw.py:Nope", base_dir=tmp_path)
    with pytest.raises(ControllerLoadError, match="not a subclass"):
        controllers.resolve("mobman_mj.controllers.pd:PDGains")
    with pytest.raises(ControllerLoadError, match="cannot import module"):
        controllers.resolve("no_such_package_xyz.laws:Law")


def test_an_entry_point_law_is_registered(tmp_path, monkeypatch):
    """An installed package adds a law through the ``mobman_mj.controllers`` entry-point group (a fake
    distribution on sys.path, as pip would install it)."""
    pkg = tmp_path / "extlaws"
    pkg.mkdir()
    (pkg / "__init__.py").write_text(
        "from mobman_mj import Controller\n\n"
        "class Ext(Controller):\n    name = 'ext_law'\n    summary = 'from an entry point'\n\n"
        "    def law(self, inp):\n        return inp.red.GL.copy(), inp.lambda_ref\n"
    )
    dist = tmp_path / "extlaws-1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: extlaws\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text("[mobman_mj.controllers]\next_law = extlaws:Ext\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    controllers.registry.entry_point_laws.cache_clear()
    try:
        assert controllers.registered()["ext_law"].summary == "from an entry point"
        assert controllers.resolve("ext_law").name == "ext_law"
    finally:
        controllers.registry.entry_point_laws.cache_clear()


def test_kernels_compile_into_this_sessions_cache():
    """numba's cache for this test session is a fresh folder (tests/conftest.py), not the package's __pycache__,
    so a kernel that inlines a changed helper is recompiled rather than loaded stale."""
    import os

    from numba.core import config

    assert config.CACHE_DIR == os.environ["NUMBA_CACHE_DIR"]
    assert "mobman-numba-cache-" in config.CACHE_DIR
