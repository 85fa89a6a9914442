"""Checks of the reduced dynamics (``reduction.py``) on a scene, without a test framework.

``reduction_checks(scene_path)`` returns ``(name, measured value, limit, ok)`` rows, ``ok``
meaning ``value <= limit``:

* the skew residual of ``M_L' - 2 C_L`` (Property 2.3), ``M_L'`` by central differences
  along an exact trajectory on both manifolds (x from the nonholonomic constraint by
  Gauss-Legendre quadrature, theta_2 from ``h = 0``);
* ``L^T J^1T`` (eq. (15)) and ``Z J^1T - 1`` at random states on the manifold;
* the lambda_h (eq. (18)) and zeta'' (eq. (17)) predictions against the MuJoCo plant, in
  open loop (a torque balanced for ``lambda_h = LAMBDA_D`` at the start, plus a sine on
  each joint in turn), at the same state and ctrl (``mj_forward``), after the contact
  transient; and how many of those samples had no tip contact (MuJoCo drops the tip
  contact when the tip's normal drift ``n . J_tip' v`` exceeds ``R lambda``; see
  tests/test_reduction.py).

Runs in well under a few seconds on the shipped scenes. A check that cannot run (the
scene has no reachable manifold state, a guard trips) is reported as a failing row with
a NaN value and the reason in its name.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from pathlib import Path

import mujoco
import numpy as np

from mobman_mj import resources
from mobman_mj.constraints import DriveGeometry, PlaneSurface
from mobman_mj.dims import mjcf_dims
from mobman_mj.errors import MobmanError
from mobman_mj.nominal import NominalModel
from mobman_mj.plant import Measurement, Plant, seed_description
from mobman_mj.reduction import Reduction, manifold_rates, predicted_lambda, predicted_zeta_ddot

Row = tuple[str, float, float, bool]

LIMITS = {
    "skew": 1e-6,  # relative, central differences (step FD_STEP)
    "LtJt": 1e-12,  # relative to max |J^1|
    "ZJt": 1e-12,
    "lambda": 5e-3,  # relative, 0.5 %
    "zeta_ddot": 1e-2,  # relative (vector norm), 1 %
    "lost": 0.0,  # samples without a tip contact
}
FD_STEP = 1e-4  # s
LAMBDA_D = 15.0  # N, the force the open-loop torque is balanced for
ZETA_D0 = np.array([0.2, 0.0, 0.0])  # initial zeta' of the MuJoCo runs (m/s, rad/s, rad/s)
ZETA_DD0 = np.array([0.1, 0.05, 0.1])  # the initial zeta'' the balanced torque asks for
SINE_AMP, SINE_HZ = 2.0, 2.0  # N m, Hz
SETTLE_S, DURATION_S = 0.2, 0.5  # contact transient, run length (s)

_GL_X, _GL_W = np.polynomial.legendre.leggauss(30)


def _row(name: str, value: float, limit: float) -> Row:
    return (name, float(value), float(limit), bool(value <= limit))


def _failed(name: str, limit: float, exc: Exception) -> Row:
    return (f"{name} (not run: {exc})", math.nan, float(limit), False)


# --- states on the manifold --------------------------------------------------------------------


def _shift_onto(red: Reduction, q: np.ndarray) -> np.ndarray:
    """Move the platform along the surface normal's horizontal part so that h = 0 at this theta_2."""
    n = np.asarray(red.surface.normal, dtype=float)
    nh = n[0] ** 2 + n[1] ** 2
    if nh > 1e-6:
        h, _ = red.constraint(q)
        q = q.copy()
        q[0] -= h * n[0] / nh
        q[1] -= h * n[1] / nh
    return q


def contact_state(red: Reduction) -> np.ndarray:
    """A state q (7,) on the manifold with the largest |dh/dtheta_2| among a few candidates."""
    best, best_lever = None, 0.0
    for theta1 in (0.0, 0.5 * math.pi, -0.5 * math.pi, math.pi):
        for theta2 in (-0.25 * math.pi, -0.5, 0.3, -1.0):
            q = _shift_onto(red, np.array([0.0, 0.0, 0.0, 0.0, 0.0, theta1, theta2]))
            try:
                q[6] = red.solve_dependent(q)
                red.evaluate(q, np.zeros(3))
            except MobmanError:
                continue
            lever = abs(red.constraint(q)[1])
            if lever > best_lever:
                best, best_lever = q, lever
    if best is None:
        raise MobmanError("no state with the tip on the surface was found")
    return best


def random_states(red: Reduction, q0: np.ndarray, n: int, seed: int = 0) -> list[tuple[np.ndarray, np.ndarray]]:
    """n states on the manifold near ``q0`` (5 + n,): the driven coordinate +-1 m, theta +-0.3 rad, the wheels
    anywhere, the independent arm joints +-0.2 rad, the dependent one solved from +-0.1 rad; and zeta' (1 + n,)."""
    d = red.dims
    k = red.dependent_index
    along = d.xi_q[0]
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        q = q0.copy()
        q[along] += rng.uniform(-1.0, 1.0)
        q[2] += rng.uniform(-0.3, 0.3)
        q[3:5] = rng.uniform(-math.pi, math.pi, 2)
        for i in range(5, d.nq):
            q[i] += rng.uniform(-0.1, 0.1) if i == k else rng.uniform(-0.2, 0.2)
        q = _shift_onto(red, q)
        try:
            q[k] = red.solve_dependent(q)
            red.evaluate(q, np.zeros(d.nz))
        except MobmanError:
            continue
        out.append((q, rng.uniform(-0.5, 0.5, d.nz)))
    return out


# --- the checks --------------------------------------------------------------------------------


def trajectory_state(red: Reduction, q0: np.ndarray, zd: np.ndarray, t: float) -> np.ndarray:
    """q(t) (5 + n,) for zeta(t) = zeta(0) + zd t: the other planar coordinate from the nonholonomic constraint
    (x' = -tan(theta) y' facing +y, y' = tan(theta) x' facing +x), the wheels from rolling, the dependent
    coordinate from h = 0."""
    d = red.dims
    l, r = red.geometry.half_axle_m, red.geometry.wheel_radius_m
    s = 0.5 * t * (_GL_X + 1.0)
    theta = q0[2] + zd[1] * s
    fwd = zd[0] / np.cos(theta)
    other, sign = (0, -1.0) if d.along == "y" else (1, 1.0)
    q = q0.copy()
    q[other] += 0.5 * t * float(np.dot(sign * np.tan(theta) * zd[0], _GL_W))
    q[3] += 0.5 * t * float(np.dot((fwd + l * zd[1]) / r, _GL_W))
    q[4] += 0.5 * t * float(np.dot((fwd - l * zd[1]) / r, _GL_W))
    q[d.zeta_q] = q0[d.zeta_q] + zd * t
    q[red.dependent_index] = red.solve_dependent(q)
    return q


def skew_residual(red: Reduction, q0: np.ndarray) -> float:
    """max |N + N^T| / max(|M_L'|, |2 C_L|), N = M_L' - 2 C_L, along two trajectories through q0."""
    worst = 0.0
    nz = red.dims.nz
    for zd in (np.resize([0.3, 0.2, 0.4], nz), np.resize([-0.2, -0.1, 0.3], nz)):
        t = 0.1
        ml = [red.evaluate(trajectory_state(red, q0, zd, t + s), zd).ML.copy() for s in (FD_STEP, -FD_STEP)]
        dML = (ml[0] - ml[1]) / (2.0 * FD_STEP)
        CL = red.evaluate(trajectory_state(red, q0, zd, t), zd).CL.copy()
        N = dML - 2.0 * CL
        scale = max(float(np.max(np.abs(dML))), float(np.max(np.abs(2.0 * CL))), 1e-300)
        worst = max(worst, float(np.max(np.abs(N + N.T))) / scale)
    return worst


def identity_residuals(red: Reduction, q0: np.ndarray, n: int = 10) -> tuple[float, float]:
    """(max |L^T J^1T| / max |J^1|, max |Z J^1T - 1|) over n random states on the manifold."""
    lt = zt = 0.0
    for q, zd in random_states(red, q0, n):
        o = red.evaluate(q, zd)
        lt = max(lt, float(np.max(np.abs(o.L.T @ o.J1))) / float(np.max(np.abs(o.J1))))
        zt = max(zt, abs(float(o.Z @ o.J1) - 1.0))
    return lt, zt


def _tip_force(plant: Plant, f6: np.ndarray) -> tuple[float, int]:
    m, d = plant.model, plant.data
    lam, k = 0.0, 0
    pair = {plant.tip_geom, plant.surface_geom}
    for i in range(d.ncon):
        g = d.contact[i].geom
        if {int(g[0]), int(g[1])} == pair:
            mujoco.mj_contactForce(m, d, i, f6)
            lam += float(f6[0])
            k += 1
    return lam, k


def mujoco_prediction_errors(plant: Plant, red: Reduction, q0: np.ndarray) -> tuple[float, float, int]:
    """(max lambda_h relative error, max zeta'' relative error, samples without tip contact) in open loop."""
    m, d = plant.model, plant.data
    o = red.evaluate(q0, np.zeros(3))
    base = o.B1inv @ (o.M1 @ o.L @ ZETA_DD0 + o.h1 - o.J1 * LAMBDA_D)
    w = 2.0 * math.pi * SINE_HZ
    profiles = [lambda t: base] + [lambda t, e=e: base + SINE_AMP * e * math.sin(w * t) for e in np.eye(4)]
    meas = Measurement.zeros(plant.nq_nominal, plant.n_floor)
    f6 = np.zeros(6)
    qa, wa = plant.layout.root_qpos + 3, plant.layout.root_qvel + 3
    th1 = int(plant.layout.hinge_qvel[2])
    lam_err = zdd_err = 0.0
    lost = 0
    for tau_fn in profiles:
        mujoco.mj_resetData(m, d)
        plant.set_state(q0, manifold_rates(red, q0, ZETA_D0))
        for _ in range(round(DURATION_S / m.opt.timestep)):
            tau = tau_fn(d.time)
            plant.apply(tau)
            if d.time >= SETTLE_S - 1e-9:
                mujoco.mj_forward(m, d)
                lam, k = _tip_force(plant, f6)
                plant.measure(meas)
                o = red.evaluate(meas.q, meas.qd[[1, 2, 5]])
                u = o.B1 @ tau
                if k == 0 or lam <= 0.0:
                    lost += 1
                else:
                    lam_err = max(lam_err, abs(predicted_lambda(o, u) - lam) / lam)
                qw, qx, qy, qz = d.qpos[qa : qa + 4]
                r3 = np.array([2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy)])
                zdd = np.array([d.qacc[1], r3 @ d.qacc[wa : wa + 3], d.qacc[th1]])
                zdd_err = max(zdd_err, float(np.linalg.norm(predicted_zeta_ddot(o, u) - zdd) / np.linalg.norm(zdd)))
            plant.step()
    return lam_err, zdd_err, lost


#: the rows' names, by LIMITS key
NAMES = {
    "skew": "skew residual of M_L' - 2 C_L (relative)",
    "LtJt": "max |L^T J^1T| (relative to |J^1|)",
    "ZJt": "max |Z J^1T - 1|",
    "lambda": "lambda_h prediction error vs MuJoCo (relative, max)",
    "zeta_ddot": "zeta'' prediction error vs MuJoCo (relative, max)",
    "lost": "MuJoCo samples without tip contact",
}


def checks_at(
    red: Reduction,
    q0: np.ndarray,
    predictions: Callable[[], tuple[float, float, int]],
    names: Mapping[str, str] = NAMES,
) -> list[Row]:
    """The rows of every check around the manifold state ``q0``; ``predictions()`` runs the MuJoCo comparison
    and returns (max lambda_h relative error, max zeta'' relative error, samples without tip contact); ``names``
    the rows' names by LIMITS key."""
    rows: list[Row] = []
    try:
        rows.append(_row(names["skew"], skew_residual(red, q0), LIMITS["skew"]))
    except MobmanError as exc:
        rows.append(_failed(names["skew"], LIMITS["skew"], exc))
    try:
        lt, zt = identity_residuals(red, q0)
        rows += [_row(names["LtJt"], lt, LIMITS["LtJt"]), _row(names["ZJt"], zt, LIMITS["ZJt"])]
    except MobmanError as exc:
        rows += [_failed(names[k], LIMITS[k], exc) for k in ("LtJt", "ZJt")]
    try:
        lam, zdd, lost = predictions()
        rows += [
            _row(names["lambda"], lam, LIMITS["lambda"]),
            _row(names["zeta_ddot"], zdd, LIMITS["zeta_ddot"]),
            _row(names["lost"], lost, LIMITS["lost"]),
        ]
    except MobmanError as exc:
        rows += [_failed(names[k], LIMITS[k], exc) for k in ("lambda", "zeta_ddot", "lost")]
    return rows


def seed_scene(scene_path: str | Path, nominal: NominalModel | None = None) -> tuple[Plant, Reduction]:
    """The MuJoCo plant of a scene of the seed's 2-link robot (an MJCF file, ``scene_surface.xml`` and the like)
    and the seed robot's ``Reduction`` on it: the wheels' geometry and the surface read from that model.

    nominal: the controllers' model (default: the scene's own, exact: ``NominalModel.from_mjcf(scene_path)``).
    """
    plant = Plant.from_mjcf(scene_path)
    seed = seed_description()
    red = Reduction(
        nominal or NominalModel.from_mjcf(scene_path),
        DriveGeometry.from_model(plant.model),
        PlaneSurface.from_model(plant.model),
        dims=mjcf_dims(seed),
        joints=seed.actuated_joints,
    )
    return plant, red


def reduction_checks(scene_path: str | Path, nominal: NominalModel | None = None) -> list[Row]:
    """Run the reduction's checks on the scene ``scene_path``; rows ``(name, value, limit, ok)``.

    nominal: the nominal model to check (default: the scene's own, exact); with a wrong one the
    identities still hold and the predictions against MuJoCo fail.
    """
    plant, red = seed_scene(scene_path, nominal)
    try:
        q0 = contact_state(red)
    except MobmanError as exc:
        return [_failed(NAMES[k], LIMITS[k], exc) for k in NAMES]
    return checks_at(red, q0, lambda: mujoco_prediction_errors(plant, red, q0))


if __name__ == "__main__":  # python -m mobman_mj.reduction_checks [scene.xml ...]
    import sys

    paths = sys.argv[1:] or [str(resources.scene_file("scene_surface.xml"))]
    for p in paths:
        print(p)
        for name, value, limit, ok in reduction_checks(p):
            print(f"  {'ok  ' if ok else 'FAIL'} {name}: {value:.3g} (limit {limit:.3g})")
