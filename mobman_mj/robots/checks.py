"""``mobman check --scenario NAME`` for a described robot: both engines, and the reduction against MuJoCo.

* the engines' agreement (``engines.RobotPair``: M, bias, gravity, the tip's position and Jacobian, Pinocchio's
  Coriolis matrix at random states), each at most 1e-9;
* the reduction's identities (``reduction_checks``: Property 2.3 by central differences along an exact
  trajectory, eq. (15) ``L^T J^1T = 0``, ``Z J^1T = 1``) at the scenario's start and near it;
* its predictions against MuJoCo's plant in open loop: the torque balanced for ``lambda_h = LAMBDA_D`` and a
  zeta'' at the start, plus a sine on each arm joint in turn (the joint's inertia times SINE_ACCEL); at each
  sample after the contact transient, eq. (18)'s lambda_h against MuJoCo's contact force and eq. (17)'s zeta''
  against MuJoCo's acceleration (as the generalised force it takes, ``|M_L (zeta''_pred - zeta''_mj)| /
  |M_L zeta''_mj|``: the arm's inertias span four orders of magnitude), at the same state
  and ctrl (``mj_forward``), with the exact nominal model (the scenario's model error is the controllers' and is
  left out here) and MuJoCo's joint damping and dry friction of the URDF as the known disturbance d^1 = S^T d
  (the nominal model has neither).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from mobman_mj import measurement
from mobman_mj.plant import Plant
from mobman_mj.reduction import Reduction, manifold_rates, predicted_lambda, predicted_zeta_ddot
from mobman_mj.reduction_checks import LAMBDA_D, NAMES, SETTLE_S, SINE_AMP, SINE_HZ, Row, checks_at
from mobman_mj.robots.description import RobotDescription
from mobman_mj.robots.setup import build_robot

DURATION_S = 0.4  # s of each open-loop run
SINE_ACCEL = 2.0  # rad/s^2: each joint's sine torque is this times its inertia, at most reduction_checks.SINE_AMP
ZETA_DD0 = 0.05  # the initial zeta'' of the balanced torque, each coordinate (m/s^2, rad/s^2)
ZETA_D0 = 0.05  # the initial zeta', each coordinate (m/s, rad/s)


def resistance(plant: Plant, red: Reduction) -> np.ndarray:
    """The plant's joint damping and friction (``Plant.joint_resistance``) in Pinocchio's velocity
    coordinates (nv,): the known part of d in eq. (16), d^1 = S^T d."""
    d_nominal = plant.joint_resistance()
    out = np.zeros(red.nominal.model.nv)
    vidx = red.velocity_indices()
    out[vidx[1:]] = d_nominal[3:]
    return out


def prediction_errors(plant: Plant, red: Reduction, q0: np.ndarray) -> tuple[float, float, int]:
    """(max lambda_h relative error, max zeta'' relative error, samples without tip contact) in open loop."""
    m, d, dims = plant.model, plant.data, red.dims
    nz = dims.nz
    zd0 = np.full(nz, ZETA_D0)
    o = red.evaluate(q0, zd0)
    base = o.B1inv @ (o.M1 @ o.L @ np.full(nz, ZETA_DD0) + o.h1 - o.J1 * LAMBDA_D)
    # each joint's sine drives it at about SINE_ACCEL (its inertia M^1_jj spans four orders of magnitude on an arm)
    amp = np.minimum(SINE_AMP, SINE_ACCEL * np.diag(o.M1))
    w = 2.0 * math.pi * SINE_HZ
    profiles = [lambda t: base] + [
        lambda t, e=e: base + amp * e * math.sin(w * t) for e in np.eye(dims.ntau)[2:]
    ]  # the arm's joints in turn (a wheel's sine only spins the platform)
    mo, size = measurement.layout(dims)
    mb = np.zeros(size)
    f0 = np.zeros(0)
    lam_err = zdd_err = 0.0
    lost = 0
    for tau_fn in profiles:
        plant.reset(q0, manifold_rates(red, q0, zd0))
        for _ in range(round(DURATION_S / m.opt.timestep)):
            tau = tau_fn(d.time)
            plant.actuate(tau, f0)
            if d.time >= SETTLE_S - 1e-9:
                mujoco.mj_forward(m, d)
                plant.measure_flat(mb)
                q, qd = mb[mo["q"] : mo["q"] + dims.nq], mb[mo["qd"] : mo["qd"] + dims.nq]
                o = red.evaluate(q, qd[dims.zeta_q])
                u = o.B1 @ plant.tau_applied
                d1 = o.S.T @ resistance(plant, red)
                lam = float(mb[mo["lambda_h"]])
                if mb[mo["in_contact"]] == 0.0 or lam <= 0.0:
                    lost += 1
                else:
                    lam_err = max(lam_err, abs(predicted_lambda(o, u, d1) - lam) / lam)
                zdd = plant.nominal_acceleration()[dims.zeta_q]
                err = np.linalg.norm(o.ML @ (predicted_zeta_ddot(o, u, d1) - zdd)) / np.linalg.norm(o.ML @ zdd)
                zdd_err = max(zdd_err, float(err))
            plant.advance()
    return lam_err, zdd_err, lost


def robot_reduction_checks(desc: RobotDescription, **build) -> tuple[str, list[Row]]:
    """(a line naming what was checked, the rows) of the described robot ``desc`` at the start ``build`` gives
    (``robots.setup.build_robot``'s x, y, theta, arm, dependent), with the exact nominal model."""
    s = build_robot(desc, force_sensor="contact", **build)
    d = s.dims
    line = (f"{desc.name}: zeta = [{', '.join(d.zeta_names)}], dependent {d.dependent_name} "
            f"(|dh/d{d.dependent_name}| = {abs(s.reduction.constraint(s.q0)[1]):.3f} m/rad)")  # fmt: skip
    names = {**NAMES, "zeta_ddot": "zeta'' prediction error vs MuJoCo (M_L-weighted relative, max)"}
    return line, checks_at(s.reduction, s.q0, lambda: prediction_errors(s.plant, s.reduction, s.q0), names)
