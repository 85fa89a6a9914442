"""A described robot (TIAGo) as a scenario's plant: its measurement, its wrist sensor, its sizes, its errors.

* ``Plant.reset`` then ``measure_flat`` gives back the nominal state it was given;
* pressing still on the table, the wrist sensor's reading (gravity of the parts beyond it removed) equals MuJoCo's
  contact force (the inertial term vanishes at rest), and the reduction's eq. (18) predicts both;
* the dependent coordinate is the arm joint with the largest |dh/dq| at the start, or the one declared;
* a robot scenario's bad keys are ScenarioErrors naming them.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mobman_mj import measurement
from mobman_mj import scenario as scn
from mobman_mj.overrides import apply_to
from mobman_mj.reduction import manifold_rates, predicted_lambda
from mobman_mj.robots import get
from mobman_mj.robots.setup import build_robot, constraint_levers

TIAGO = get("tiago")


@pytest.fixture(scope="module")
def setup():
    return build_robot(TIAGO)


def _measure(plant, dims):
    mo, size = measurement.layout(dims)
    mb = np.zeros(size)
    plant.measure_flat(mb)
    return mb, mo


def test_reset_then_measure_gives_the_nominal_state_back(setup):
    d = setup.dims
    qd = manifold_rates(setup.reduction, setup.q0, np.linspace(0.1, 0.3, d.nz))
    setup.plant.reset(setup.q0, qd)
    mb, mo = _measure(setup.plant, d)
    np.testing.assert_allclose(mb[mo["q"] : mo["q"] + d.nq], setup.q0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(mb[mo["qd"] : mo["qd"] + d.nq], qd, rtol=0, atol=1e-12)


def test_the_wrist_sensor_reads_the_contact_force_at_rest_and_eq_18_predicts_it(setup):
    plant, red, d = setup.plant, setup.reduction, setup.dims
    o = red.evaluate(setup.q0, np.zeros(d.nz))
    u_a = o.Lpt @ o.GL  # hold still: L^T u_a = G_L
    u = u_a - o.J1 * (10.0 - float(o.Z @ (o.h1 - u_a)))  # and press 10 N (eq. (18))
    assert predicted_lambda(o, u) == pytest.approx(10.0, abs=1e-9)
    tau = o.B1inv @ u
    plant.reset(setup.q0, np.zeros(d.nq))
    for _ in range(1500):
        plant.actuate(tau, np.zeros(0))
        plant.advance()
    mb, mo = _measure(plant, d)
    assert mb[mo["in_contact"]] == 1.0
    assert mb[mo["lambda_h"]] == pytest.approx(10.0, abs=1e-3)
    assert mb[mo["lambda_sensed"]] == pytest.approx(mb[mo["lambda_h"]], abs=1e-6)
    assert plant.mass_beyond_sensor_kg > 0.1  # the weight removed is real: without it the reading is 2 N short


def test_the_dependent_coordinate_has_the_largest_lever_unless_declared():
    levers = np.abs(constraint_levers(build_robot(TIAGO).nominal, TIAGO, TIAGO.press_configuration))
    auto = build_robot(TIAGO).dims
    assert auto.dependent == int(np.argmax(levers)) and auto.dependent_name == "arm_2"
    declared = build_robot(TIAGO, dependent="arm_4").dims
    assert declared.dependent_name == "arm_4" and "arm_2" in declared.zeta_names


def _tiago(**changes) -> dict:
    data = scn.to_dict(scn.resolve("tiago_table"))
    data.update(changes)
    return data


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"robot": "wall-e"}, "robot"),
        ({"dependent": "arm_9"}, "dependent"),
        (
            {
                "faults": [
                    {
                        "kind": "surface_gap",
                        "start_s": 1.0,
                        "end_s": 2.0,
                        "edge_axis": "y",
                        "edge_m": 1.5,
                        "width_m": 0.02,
                    }
                ]
            },
            "faults[0].kind",
        ),
        ({"plant": {"engine": "warp"}}, "plant.engine"),
        ({"plant": {"body_scales": {"arm_1_link": 0.9}}}, "plant.body_scales"),
        ({"plant": {"force_sensor": "knee"}}, "plant.force_sensor"),
        ({"settle_band": [0.02, 0.02, 0.02]}, "settle_band"),
        ({"initial": {"arm": [0.1, 0.2]}}, "initial.arm"),
    ],
)
def test_a_robot_scenarios_bad_key_is_named(change, field):
    with pytest.raises(scn.ScenarioError) as err:
        scn.from_dict(_tiago(**change))
    assert err.value.field == field


def test_a_reference_of_the_wrong_length_names_the_vector():
    sc = scn.resolve("tiago_table")
    with pytest.raises(scn.ScenarioError) as err:
        apply_to(sc, {"reference.offset": [0.0, 0.0, 0.0]})
    assert err.value.field == "reference.offset" and "8 entries" in str(err.value)


def test_the_2_link_robot_has_no_wrist_sensor():
    data = scn.to_dict(scn.resolve("paper"))
    data["plant"] = {**data["plant"], "force_sensor": "wrist"}
    with pytest.raises(scn.ScenarioError) as err:
        scn.from_dict(data)
    assert err.value.field == "plant.force_sensor"


def test_per_coordinate_vectors_left_out_are_sized_to_the_robot():
    data = _tiago()
    data["reference"] = {"lambda_hd_n": 5.0}
    data.pop("settle_band")
    sc = scn.from_dict(data)
    assert len(sc.reference.offset) == len(sc.reference.omega) == len(sc.settle_band) == 8
    assert sc.reference.omega == (1.0,) * 8 and dataclasses.asdict(sc.reference)["rate"] == (0.0,) * 8


def test_a_robot_scenario_without_the_robots_extra_is_exit_2_saying_how_to_install(monkeypatch, capsys, tmp_path):
    import importlib.metadata as md

    from mobman_mj.cli import main
    from mobman_mj.robots import urdf

    real = md.distribution

    def missing(name):
        if name == TIAGO.package:
            raise md.PackageNotFoundError(name)
        return real(name)

    monkeypatch.setattr(urdf.metadata, "distribution", missing)
    scn._robot_dims.cache_clear()  # the sizes of a robot are cached per process
    try:
        assert main(["run", "tiago_table", "--duration", "0.1", "--out", str(tmp_path)]) == 2
    finally:
        scn._robot_dims.cache_clear()
    err = capsys.readouterr().err
    assert "pip install 'mobman-mj[robots]'" in err and "Traceback" not in err
