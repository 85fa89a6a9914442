"""The reduction's sparse kernel against its plain reference: ``_phase2_sparse`` leaves out the terms that S's and
L's exact zeros make zero (mobman_mj/reduction.py says why its sums keep their bits), ``_phase2_dense`` forms every
product. One identity per test, on every robot of ``test_reduction_n.ROBOTS``:

* at random states on both manifolds both kernels write the same workspace, bit for bit;
* where a factor the sparse kernel may leave out is not finite (a NaN in Pinocchio's C in the column of the
  planar velocity S has no entry for), the sparse kernel says so, and ``_phase2`` gives the dense kernel's bits;
* ``prepare`` then ``evaluate_prepared`` (the lean loop's split of ``evaluate``) writes evaluate's bytes.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from test_reduction_n import random_state, robot  # noqa: F401 (robot: the fixture)

from mobman_mj.reduction import _phase2, _phase2_dense, _phase2_sparse, _prepare

N_RANDOM = 12


def _inputs(rb, q, zd):
    """The arguments of the phase-2 kernels at (q, zeta'), as ``Reduction.evaluate`` passes them: after an
    evaluate, Pinocchio's data still holds that state's M (upper triangle), C, G and the tip's J', and the
    workspace the phase-1 fields the kernels read (they write only their own)."""
    red = rb.red
    red.evaluate(q, zd)
    nom = red.nominal
    model, data = nom.model, nom.data
    dJtip = pin.getFrameJacobianTimeVariation(model, data, nom.tip_frame, pin.LOCAL_WORLD_ALIGNED)
    g, n = red.geometry, np.asarray(red.surface.normal, dtype=float)
    # (M copied in its own memory order, Fortran's, as evaluate passes data.M itself: the kernels' compiled
    # signatures are evaluate's, not new ones for this test)
    return (float(q[2]), g.half_axle_m, g.wheel_radius_m, n, data.M.copy(order="K"), data.C.copy(), data.g.copy(),
            dJtip, red.out.w.copy(), red.ix)  # fmt: skip


def test_sparse_kernel_writes_the_dense_kernels_bits(robot):  # noqa: F811
    rng = np.random.default_rng(31)
    for _ in range(N_RANDOM):
        q, zd = random_state(robot, rng)
        *args, w, ix = _inputs(robot, q, zd)
        w_dense, w_sparse = w.copy(), w.copy()
        _phase2_dense(*args, w_dense, ix)
        assert _phase2_sparse(*args, w_sparse, ix)
        assert w_sparse.tobytes() == w_dense.tobytes()
        assert robot.red.out.w.tobytes() == w_dense.tobytes()  # what evaluate left (through _phase2, either kernel)


def test_a_non_finite_factor_falls_back_to_the_dense_kernel(robot):  # noqa: F811
    q, zd = random_state(robot, np.random.default_rng(32))
    theta, l, r, n, M, C, G, dJtip, w, ix = _inputs(robot, q, zd)
    lateral = 1 - int(robot.red.velocity_indices()[0])  # the planar velocity across the heading: S has no entry
    C[0, lateral] = np.nan  # times W's zero row: NaN in the dense kernel's C^1, a left-out term in the sparse one
    w_dense, w_sparse, w_any = w.copy(), w.copy(), w.copy()
    _phase2_dense(theta, l, r, n, M, C, G, dJtip, w_dense, ix)
    assert not _phase2_sparse(theta, l, r, n, M, C, G, dJtip, w_sparse, ix)
    _phase2(theta, l, r, n, M, C, G, dJtip, w_any, ix)
    assert w_any.tobytes() == w_dense.tobytes()
    assert np.isnan(w_dense).any()


def test_prepare_then_evaluate_prepared_is_evaluate(robot):  # noqa: F811
    """``prepare`` (into ``prepare_buffers()``) and ``evaluate_prepared``, the lean loop's split of ``evaluate``,
    leave the workspace and Pinocchio's configuration with evaluate's bytes."""
    red = robot.red
    rng = np.random.default_rng(33)
    for _ in range(4):
        q, zd = random_state(robot, rng)
        ix, qp, w = red.prepare_buffers()
        red.evaluate(q, zd)
        whole, qp_whole = w.copy(), qp.copy()
        w[:] = np.nan
        qp[:] = np.nan
        _prepare(q, zd, ix, qp, w)
        out = red.evaluate_prepared(q)
        assert out is red.out and out.w is w
        assert w.tobytes() == whole.tobytes() and qp.tobytes() == qp_whole.tobytes()
