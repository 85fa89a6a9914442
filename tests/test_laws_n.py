"""The control laws for an arm of n joints: sizes from ``dims.Dims``, per-coordinate gains, the report layout,
and the input split (21) on random reduced dynamics consistent where the identities need it (``J^1 L = 0``,
``L^T L^{+T} = I``, ``Z J^1T = 1``; ``reference_laws.random_reduced``). The kernels against their references,
bit for bit on both robots, are in test_controllers.py."""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import numpy as np
import pytest
from helpers import REPO
from reference_laws import SEVEN, random_input

from mobman_mj import controllers
from mobman_mj import scenario as scn
from mobman_mj.controllers.base import ControlInput, Controller, report_layout
from mobman_mj.dims import TWO_LINK, Dims
from mobman_mj.errors import InvalidParameterError
from mobman_mj.reduction import predicted_lambda, predicted_zeta_ddot

ROBOTS = {"two_link": TWO_LINK, "seven": SEVEN, "one": Dims(arm=("a1",), dependent=0)}
REPORT_KEYS = ("r", "e", "LTua", "c_hat", "e_lambda", "u_b", "delta")


def _ndob():
    return controllers.resolve(str(REPO / "examples" / "ndob_law.py") + ":NDOBComputedTorque")


def _per_coordinate(law: type[Controller]) -> list[str]:
    return [f.name for f in dataclasses.fields(law.Gains) if f.metadata.get("gain", {}).get("per_coordinate")]


@pytest.mark.parametrize("robot", sorted(ROBOTS))
@pytest.mark.parametrize("name", [*sorted(controllers.registered()), "ndob"])
def test_input_split_on_random_reduced_dynamics(name, robot):
    """u = u_a - J^1T u_b (21): L^T u = L^T u_a (the motion part, (22)) and the predicted lambda_h is
    Z (h1 - u_a) + u_b (23), for every law on robots of 1, 2 and 7 arm joints; tau (ntau,), the signals (nz,)."""
    dims = ROBOTS[robot]
    law = _ndob() if name == "ndob" else controllers.registered()[name]
    ctrl = law(dims=dims)
    rng = np.random.default_rng(11)
    for k in range(5):
        inp = random_input(dims, rng, t=0.1 * k)
        tau = ctrl.compute(inp)
        red = inp.red
        assert tau.shape == (dims.ntau,) and ctrl.r.shape == ctrl.diag.LTua.shape == (dims.nz,)
        u = red.B1 @ tau
        np.testing.assert_allclose(red.L.T @ u, ctrl.diag.LTua, rtol=1e-10, atol=1e-10)
        ua = red.Lpt @ ctrl.diag.LTua
        expected = float(red.Z @ (red.h1 - ua)) + ctrl.diag.u_b
        assert predicted_lambda(red, u) == pytest.approx(expected, rel=1e-10, abs=1e-10)


@pytest.mark.parametrize("robot", sorted(ROBOTS))
def test_model_based_closed_loop_is_eq_27_for_any_arm(robot):
    """With the exact model, (24) turns (22) into M_L r' + C_L r = -K_p r - K_i int(r) (eqs. (27)-(28), E1)."""
    dims = ROBOTS[robot]
    nz = dims.nz
    rng = np.random.default_rng(12)
    gains = {"K_zeta": tuple(rng.uniform(1, 2, nz)), "K_p": tuple(rng.uniform(2, 5, nz)), "K_i": 0.5}
    for _ in range(3):
        inp = random_input(dims, rng)
        ctrl = controllers.make("model_based", dims=dims, **gains)
        ctrl.int_r[:] = rng.uniform(-1, 1, nz)
        int_r = ctrl.int_r.copy()
        tau = ctrl.compute(inp)
        red = inp.red
        r_dot = predicted_zeta_ddot(red, red.B1 @ tau) - ctrl.zeta_r_ddot
        lhs = red.ML @ r_dot + red.CL @ ctrl.r
        rhs = -np.array(gains["K_p"]) * ctrl.r - 0.5 * int_r
        np.testing.assert_allclose(lhs, rhs, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("name", [*sorted(controllers.registered()), "ndob"])
def test_a_gain_list_of_the_wrong_length_is_named(name):
    """A per-coordinate gain is a number (every coordinate) or a list of nz: another length is refused when the
    law is built for the robot, naming the gain and the length expected; a number is broadcast."""
    law = _ndob() if name == "ndob" else controllers.registered()[name]
    keys = _per_coordinate(law)
    assert keys, f"{name} has no per-coordinate gain"
    for key in keys:
        with pytest.raises(InvalidParameterError, match=rf"{key}.*must have 8 entries, one per zeta coordinate"):
            law(dims=SEVEN, **{key: [1.0, 2.0, 3.0]})
        with pytest.raises(InvalidParameterError, match=rf"{key}.*must have 3 entries.*\(y, theta, theta1\)"):
            law(dims=TWO_LINK, **{key: [1.0] * 8})
        assert getattr(law(dims=SEVEN, **{key: 2.5}).gains, key) == (2.5,) * 8
        assert getattr(law(dims=SEVEN, **{key: [2.5] * 8}).gains, key) == (2.5,) * 8
    if name in controllers.registered():
        with pytest.raises(InvalidParameterError, match=keys[0]):
            controllers.make(name, dims=SEVEN, **{keys[0]: (1.0, 1.0)})


def test_a_scenarios_gain_list_of_the_wrong_length_names_its_key():
    data = scn.to_dict(scn.resolve("paper"))
    data["gains"] = {"adaptive_robust": {"K_p": [3.0, 4.0, 5.0]}}
    sc = scn.from_dict(data)
    assert scn.make_controller(sc, "adaptive_robust").gains.K_p == (3.0, 4.0, 5.0)
    with pytest.raises(scn.ScenarioError, match=r"gains\.adaptive_robust\.K_p.*8 entries"):
        scn.make_controller(sc, "adaptive_robust", SEVEN)
    data["gains"] = {"adaptive_robust": {"K_p": 3.0}}
    assert scn.make_controller(scn.from_dict(data), "adaptive_robust", SEVEN).gains.K_p == (3.0,) * 8


def test_per_coordinate_gains_hold_what_was_given_until_sized():
    g = controllers.MotionForceGains()
    assert g.K_p == 1.0 and g.for_robot(SEVEN).K_p == (1.0,) * 8 and g.for_robot(TWO_LINK).K_zeta == (1.0,) * 3
    sized = g.for_robot(SEVEN)
    assert sized.for_robot(SEVEN) == sized
    with pytest.raises(InvalidParameterError, match=r"K_i.*one entry per zeta coordinate, not none"):
        controllers.MotionForceGains(K_i=[])
    with pytest.raises(InvalidParameterError, match=r"K_zeta.*every entry must be finite and > 0"):
        controllers.MotionForceGains(K_zeta=[1.0, 0.0])
    with pytest.raises(ValueError, match="per_coordinate or of a fixed length"):
        controllers.gain(1.0, unit="1", doc="x", length=3, per_coordinate=True)
    assert "K_p = 1  [N s/m, N m s/rad, > 0, each zeta coordinate, or { scale_by_inertia = k } in 1/s]" in (
        controllers.format_gains(g.__class__)
    )
    assert controllers.PD.Gains.size("K_pd", SEVEN) == 8 and controllers.Robust.Gains.size("bounds", SEVEN) == 5


@pytest.mark.parametrize("robot", sorted(ROBOTS))
def test_the_report_block_and_its_layout(robot):
    """``report_block`` is the state's first block, laid out as ``report_layout`` (r, e, LTua (nz,), c_hat (5,),
    e_lambda, u_b, delta); ``diag``'s views read the same numbers."""
    dims = ROBOTS[robot]
    nz = dims.nz
    ctrl = controllers.make("adaptive_robust", dims=dims)
    lay = ctrl.report_layout
    assert lay == report_layout(dims) and tuple(lay) == REPORT_KEYS
    assert [n for _, n in lay.values()] == [nz, nz, nz, 5, 1, 1, 1]
    ends = [0] + [o + n for o, n in lay.values()]
    assert [o for o, _ in lay.values()] == ends[:-1]  # contiguous from the state's start
    assert ctrl.report_block.shape == (ends[-1],) and np.shares_memory(ctrl.report_block, ctrl._s)
    assert ctrl.report_block.__array_interface__["data"][0] == ctrl._s.__array_interface__["data"][0]
    ctrl.compute(random_input(dims, np.random.default_rng(3)))
    b = ctrl.report_block
    for key in ("r", "e", "LTua", "c_hat"):
        o, n = lay[key]
        np.testing.assert_array_equal(b[o : o + n], getattr(ctrl.diag, key))
    for key in ("e_lambda", "u_b", "delta"):
        assert b[lay[key][0]] == getattr(ctrl.diag, key)
    np.testing.assert_array_equal(b[lay["r"][0] : lay["r"][0] + nz], ctrl.r)


def test_a_law_and_an_input_for_different_robots_are_refused():
    """The kernels check the sizes (a mismatch is an error, not a read past an array)."""
    rng = np.random.default_rng(4)
    for name in sorted(n for n, c in controllers.registered().items() if issubclass(c, controllers.CompiledLaw)):
        with pytest.raises(ValueError, match="sized for different robots"):
            controllers.make(name, dims=SEVEN).compute(random_input(TWO_LINK, rng))
        inp = random_input(SEVEN, rng)
        inp.red = random_input(TWO_LINK, rng).red
        with pytest.raises(ValueError, match="sized for different robots"):
            controllers.make(name, dims=SEVEN).compute(inp)
    with pytest.raises(InvalidParameterError, match="dims"):
        controllers.make("pd", dims=7)


def test_a_users_reports_are_sized_by_the_robot():
    class Probe(Controller):
        name = "probe"
        reports: ClassVar[dict[str, int | str]] = {"r_copy": "nz", "flag": 1}

        def law(self, inp):
            self.report("r_copy")[:] = self.r
            self.report("flag")[:] = 1.0
            return inp.red.GL.copy(), inp.lambda_ref

    c = Probe(dims=SEVEN)
    assert c.reports == {"r_copy": 8, "flag": 1} and Probe.reports["r_copy"] == "nz"
    c.compute(random_input(SEVEN, np.random.default_rng(5)))
    np.testing.assert_array_equal(c.report_values[:8], c.r)
    assert Probe(dims=TWO_LINK).report_values.shape == (4,)
    ndob = _ndob()(dims=SEVEN)
    assert ndob.reports == {"d_hat": 8} and ndob.z.shape == (8,)

    class Bad(Probe):
        reports: ClassVar[dict[str, int | str]] = {"x": "n"}

    with pytest.raises(InvalidParameterError, match=r"reports\.x"):
        Bad()


def test_control_input_zeros():
    inp = ControlInput.zeros(SEVEN)
    assert all(a.shape == (8,) for a in (inp.zeta, inp.zeta_dot, inp.zeta_ref, inp.zeta_ref_dot, inp.zeta_ref_ddot))
    assert ControlInput().zeta.shape == (3,)
