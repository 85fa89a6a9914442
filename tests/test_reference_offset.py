"""A reference's offset left out is the start configuration's zeta (``scenario.start_zeta``), so that a scenario
writes only the amplitudes and frequencies of the coordinates it moves; one written is kept as written."""

from __future__ import annotations

import numpy as np
import pytest

from mobman_mj import overrides, runner
from mobman_mj import scenario as scn

SHIPPED = sorted(scn.shipped())


def _without_offset(name: str) -> dict:
    data = scn.to_dict(scn.resolve(name))
    data["reference"]["offset"] = []
    return data


@pytest.mark.parametrize("name", SHIPPED)
def test_the_start_zeta_is_the_runs_start(name):
    """``start_zeta`` is, bit for bit, zeta of the state the run starts from (``runner.build``'s q0)."""
    sc = scn.resolve(name)
    setup = runner.build(sc)
    dims = setup.reduction.dims
    assert scn.start_zeta(sc, dims) == tuple(float(x) for x in setup.q0[dims.zeta_q])


@pytest.mark.parametrize("name", ["paper", "tiago_table"])
def test_an_offset_left_out_holds_the_start(name):
    """zeta_d(0) = start + cos_amp, per coordinate, with the rest of the reference as written."""
    sc = scn.from_dict(_without_offset(name))
    setup = runner.build(sc)
    dims = setup.reduction.dims
    nz = dims.nz
    zd, zd1, zd2 = np.zeros(nz), np.zeros(nz), np.zeros(nz)
    sc.reference.build().evaluate(0.0, zd, zd1, zd2)
    start = setup.q0[dims.zeta_q]
    np.testing.assert_array_equal(zd, start + np.array(sc.reference.cos_amp))


def test_an_offset_written_is_kept():
    sc = scn.resolve("paper")
    assert sc.initial.y != 0.0  # (the start is not the written offset's y)
    assert sc.reference.offset == (0.0, 0.0, 0.7853981633974483)
    assert scn.from_dict(scn.to_dict(sc)).reference.offset == sc.reference.offset


def test_an_offset_from_the_start_follows_a_changed_start():
    """A defaulted offset is left out of ``to_dict`` again: an override of ``[initial]`` (``--set``, a sweep's
    point) moves it, and the round trip gives the same scenario."""
    sc = scn.from_dict(_without_offset("paper"))
    assert scn.to_dict(sc)["reference"]["offset"] == []
    assert scn.from_dict(scn.to_dict(sc)) == sc
    moved = overrides.apply(scn.to_dict(sc), {"initial.y": 0.55, "initial.theta1": 0.2})
    assert moved.reference.offset == (0.55, sc.initial.theta, 0.2)
