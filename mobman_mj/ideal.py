"""The seed's ideal world as a plant: the exact constrained reduced dynamics of the true robot, integrated.

The state is the nominal configuration ``q`` (7,) = [x, y, theta, phi_R, phi_L, theta_1, theta_2] and the
reduced velocity ``zeta'`` (3,) = [y', theta', theta_1']. Both constraints hold exactly: the wheels roll without
slipping (eq. (6): ``x' = -tan(theta) y'``, the wheel rates from ``S``), and the tip stays on the surface (eq.
(14): ``theta_2' = l(zeta) zeta'``, and after each step theta_2 is solved back onto ``h(q) = 0``). The contact
is bilateral: it pulls as well as pushes, and is never lost.

Dynamics, eq. (17) on the TRUE model (Pinocchio, with the scenario's ``[plant]`` variations: scale, body
scales, payload, payload steps)::

    M_L zeta'' + C_L zeta' + G_L + d_L = L^T u,      u = B^1 tau,   d_L = L^T S^T d

with ``d`` the base disturbance mapped as MuJoCo applies it (``xfrc_applied``: a world force at the platform
body's centre of mass), in Pinocchio's velocity coordinates ``d = -[(R^T F)_x, (R^T F)_y, (r x F)_z, 0, ...]``.
The constraint force is eq. (18), ``lambda_h = Z (C^1 zeta' + G^1 + d^1 - u)`` (``reduction.predicted_lambda``).

Integration: classical RK4 over the timestep ``dt`` of (q, zeta'), the torque and the disturbance held over
the step (as the MuJoCo loop holds them), ``q' = (x', y', theta', phi_R', phi_L', theta_1', theta_2')`` from
``zeta'`` on both manifolds. What the controller sees is what it sees on MuJoCo: the state at the step's
start and ``lambda_h`` from the previous step (MuJoCo's contact force is the one solved in the last step).
There is no floor contact: the wheels' normal forces are NaN (not modelled), tilt and slip are 0 exactly.
For the recording's 3D scene the bodies are posed through MuJoCo's kinematics of the same model.
"""

from __future__ import annotations

import dataclasses
import math

import numba
import numpy as np
import pinocchio as pin

from mobman_mj.coordinates import coords_to_mj, coords_to_pin
from mobman_mj.errors import InvalidParameterError
from mobman_mj.fixed_order import vecmat
from mobman_mj.measurement import (
    MEASUREMENT_SIZE,
    MF_CP,
    MF_INC,
    MF_LAM,
    MF_LSENS,
    MF_Q,
    MF_QD,
    MF_SLIP,
    MF_TILT,
    MF_WN,
)
from mobman_mj.nominal import NominalModel
from mobman_mj.plant import Plant
from mobman_mj.plant_interface import ENGINES
from mobman_mj.reduction import O_B1, O_CL, O_GL, O_L, O_ML, O_Z, Guards, O_h1, O_v, O_xid, Reduction
from mobman_mj.variation import InertialVariation

#: the ideal plant's own domain: wider than a controller's (reduction.Guards), so that a law's guard trips first
PLANT_GUARDS = Guards(theta_max_rad=1.55, min_lever_m=1e-3, manifold_tol_m=1.0)


@numba.njit(cache=True)
def _rates_kernel(w, theta, tau, d1, zd, qd, zdd):
    """The rates of one RK4 stage from the reduction's workspace ``w`` (reduction.O_*): with u = B^1 tau,
    zeta'' = M_L^-1 (L^T (u - d^1) - C_L zeta' - G_L) into ``zdd`` (17); q' (7,) on both manifolds into ``qd``
    (x' = -tan(theta) y', wheel rates from v, theta_2' from xi' = L zeta'); returns lambda_h of (18),
    Z (C^1 zeta' + G^1 + d^1 - u)."""
    B1 = w[O_B1 : O_B1 + 16].reshape(4, 4)
    L = w[O_L : O_L + 12].reshape(4, 3)
    ML = w[O_ML : O_ML + 9].reshape(3, 3)
    CL = w[O_CL : O_CL + 9].reshape(3, 3)
    u = np.empty(4)
    lam = 0.0
    for i in range(4):
        acc = 0.0
        for j in range(4):
            acc += B1[i, j] * tau[j]
        u[i] = acc
        lam += w[O_Z + i] * (w[O_h1 + i] + d1[i] - acc)
    rhs = np.empty(3)
    for i in range(3):
        acc = -w[O_GL + i]
        for j in range(4):
            acc += L[j, i] * (u[j] - d1[j])
        for j in range(3):
            acc -= CL[i, j] * zd[j]
        rhs[i] = acc
    # M_L is symmetric positive definite (Property 2.1): Cholesky
    c = np.zeros((3, 3))
    for j in range(3):
        dsum = ML[j, j]
        for k in range(j):
            dsum -= c[j, k] * c[j, k]
        c[j, j] = math.sqrt(dsum)
        for i in range(j + 1, 3):
            acc = ML[i, j]
            for k in range(j):
                acc -= c[i, k] * c[j, k]
            c[i, j] = acc / c[j, j]
    y = np.empty(3)
    for i in range(3):
        acc = rhs[i]
        for k in range(i):
            acc -= c[i, k] * y[k]
        y[i] = acc / c[i, i]
    for i in range(2, -1, -1):
        acc = y[i]
        for k in range(i + 1, 3):
            acc -= c[k, i] * zdd[k]
        zdd[i] = acc / c[i, i]
    xid = w[O_xid : O_xid + 4]
    qd[1], qd[2], qd[5], qd[6] = xid[0], xid[1], xid[2], xid[3]
    qd[0] = -math.tan(theta) * xid[0]
    qd[3], qd[4] = w[O_v + 3], w[O_v + 4]
    return lam


class IdealPlant:
    """The ideal-constraint plant (see the module docstring); implements ``plant_interface.PlantInterface``.

    scene: the MuJoCo plant of the same scene (its actuator ranges, timestep, and the model the recording draws);
    true_model: the true robot's Pinocchio model (``NominalModel`` built with the ``[plant]`` variation).
    """

    engine = "ideal"

    def __init__(self, scene: Plant, true_model: NominalModel, *, geometry, surface):
        self.scene = scene
        self.model, self.data = scene.model, scene.data  # what the recorder draws
        self.tau_min, self.tau_max = scene.tau_min, scene.tau_max
        self.variation = true_model.variation
        self._geometry, self._surface = geometry, surface
        self._set_true_model(true_model)
        # the platform body's centre of mass in its frame (MuJoCo applies xfrc_applied there), m
        self._r_com = np.array(scene.model.body_ipos[scene.platform_body][:2], dtype=float)
        self._q = np.zeros(7)
        self._zd = np.zeros(3)
        self._t = 0.0
        self._lam = 0.0
        self._tau = np.zeros(4)
        self._tau_applied = np.zeros(4)
        self._force = np.zeros(3)
        self._has_force = False
        self._qd = np.zeros(7)
        self._tip = np.zeros(3)

    def _set_true_model(self, true_model: NominalModel) -> None:
        self._fresh = False  # a new model: the next step evaluates anew
        self.true_model = true_model
        # the controller's reduction trips its guards (|theta| 1.3 rad, ...) before the plant's looser ones
        self.reduction = Reduction(true_model, self._geometry, self._surface, guards=PLANT_GUARDS)

    # --- the loop's interface --------------------------------------------------------------------------------
    @property
    def timestep(self) -> float:
        return self.scene.timestep

    @property
    def time(self) -> float:
        return self._t

    @property
    def nq(self) -> int:
        return self.scene.nq

    @property
    def qpos(self) -> np.ndarray:
        return self.scene.qpos

    @property
    def tau_applied(self) -> np.ndarray:
        return self._tau_applied

    def reset(self, q: np.ndarray, qd: np.ndarray) -> None:
        """Start at nominal ``q`` (7,) with ``zeta' = qd[[1, 2, 5]]`` (the other rates follow from the constraints);
        theta_2 is solved onto the surface; ``lambda_h(0) = 0`` (note E7)."""
        self._q[:] = q
        self._q[6] = self.reduction.solve_dependent(self._q)
        self._zd[:] = (qd[1], qd[2], qd[5])
        self._t = 0.0
        self._lam = 0.0
        self._tau[:] = 0.0
        self._tau_applied[:] = 0.0
        self._update_outputs()

    def measure_flat(self, mb: np.ndarray) -> np.ndarray:
        """The state at the step's start into ``mb`` (measurement.MF_*): q, q' on both manifolds, lambda_h of the last
        step, the tip position as the contact point; wheel forces NaN (no floor contact is modelled)."""
        mb[MF_Q : MF_Q + 7] = self._q
        mb[MF_QD : MF_QD + 7] = self._qd
        mb[MF_WN : MF_WN + 6] = math.nan
        mb[MF_CP : MF_CP + 3] = self._tip
        mb[MF_TILT] = 0.0
        mb[MF_SLIP] = 0.0
        mb[MF_LAM] = self._lam
        mb[MF_LSENS] = self._lam
        mb[MF_INC] = 1.0
        return mb

    def actuate(self, tau: np.ndarray, force_world: np.ndarray) -> bool:
        """Hold ``tau`` (4,) N m, clipped to the actuators' ranges (as MuJoCo's ctrlrange), and the platform
        force ``force_world`` (3,) N or none (0,) over the next step; returns whether a torque was clipped."""
        np.clip(tau, self.tau_min, self.tau_max, out=self._tau_applied)
        self._has_force = force_world.shape[0] == 3
        if self._has_force:
            self._force[:] = force_world
        return bool(np.any(self._tau_applied != tau))

    def advance(self) -> bool:
        """One RK4 step of (q, zeta'); lambda_h of eq. (18) at the step's start for the next measurement.
        False if the state became non-finite or left the reduction's domain."""
        dt = self.timestep
        q0, z0 = self._q.copy(), self._zd.copy()
        try:
            k1q, k1z, lam = self._rates(q0, z0, evaluated=self._fresh)
            k2q, k2z, _ = self._rates(q0 + 0.5 * dt * k1q, z0 + 0.5 * dt * k1z)
            k3q, k3z, _ = self._rates(q0 + 0.5 * dt * k2q, z0 + 0.5 * dt * k2z)
            k4q, k4z, _ = self._rates(q0 + dt * k3q, z0 + dt * k3z)
        except ArithmeticError:
            return False
        self._fresh = False
        self._q[:] = q0 + dt / 6.0 * (k1q + 2.0 * k2q + 2.0 * k3q + k4q)
        self._zd[:] = z0 + dt / 6.0 * (k1z + 2.0 * k2z + 2.0 * k3z + k4z)
        self._lam = lam
        self._t += dt
        if not (np.isfinite(self._q).all() and np.isfinite(self._zd).all()):
            return False
        try:
            self._q[6] = self.reduction.solve_dependent(self._q)  # back onto h(q) = 0 (RK4 leaves O(dt^5))
            self._update_outputs()
        except ArithmeticError:
            return False
        return True

    def set_payload_mass(self, mass_kg: float) -> None:
        """A payload step: the true model's payload becomes ``mass_kg`` (kg) (its inertia a solid sphere)."""
        if not (math.isfinite(mass_kg) and mass_kg >= 0):
            raise InvalidParameterError("payload mass_kg", mass_kg, "must be a finite number >= 0")
        v = self.variation
        variation = InertialVariation(
            scale=v.scale, body_scales=v.body_scales, payload=dataclasses.replace(v.payload, mass_kg=mass_kg)
        )
        self.variation = variation
        self._set_true_model(NominalModel.from_mjcf(self.true_model.source, variation=variation))
        self.scene.set_payload_mass(mass_kg)

    # --- the dynamics ------------------------------------------------------------------------------------------
    def disturbance_d1(self, theta: float, S: np.ndarray) -> np.ndarray:
        """The held platform force as ``d^1 = S^T d`` (4,) (N, N m): ``d`` in Pinocchio's velocity coordinates is
        minus the generalised force of a world force F at the platform's centre of mass."""
        d = np.zeros(7)
        if self._has_force:
            F = self._force
            c, s = math.cos(theta), math.sin(theta)
            rx = c * self._r_com[0] - s * self._r_com[1]
            ry = s * self._r_com[0] + c * self._r_com[1]
            d[0] = -(c * F[0] + s * F[1])
            d[1] = -(-s * F[0] + c * F[1])
            d[2] = -(rx * F[1] - ry * F[0])
        d1 = np.empty(S.shape[1])
        vecmat(d, np.ascontiguousarray(S), d1)  # S^T d in a fixed order (fixed_order)
        return d1

    def _rates(self, q: np.ndarray, zd: np.ndarray, *, evaluated: bool = False):
        """(q' (7,), zeta'' (3,), lambda_h) at (q, zeta') with the held torque and force (eqs. (6), (14), (17),
        (18) on the true model); ``evaluated``: the reduction's workspace already holds (q, zeta')."""
        red = self._red_out if evaluated else self.reduction.evaluate(q, zd, check_manifold=False)
        d1 = self.disturbance_d1(float(q[2]), red.S)
        qd, zdd = np.empty(7), np.empty(3)
        lam = _rates_kernel(red.w, float(q[2]), self._tau_applied, d1, zd, qd, zdd)
        return qd, zdd, lam

    def _update_outputs(self) -> None:
        """q' at the current state (for the measurement), the tip position, and MuJoCo's qpos for the scene."""
        red = self.reduction.evaluate(self._q, self._zd, check_manifold=False)
        self._red_out, self._fresh = red, True  # the next step's first RK4 stage is at this state
        qd = self._qd
        qd[1], qd[2], qd[5], qd[6] = red.xid
        qd[0] = -math.tan(self._q[2]) * qd[1]
        qd[3], qd[4] = red.v[3], red.v[4]
        self._tip[:] = self.reduction.tip_position
        sc = self.scene
        coords_to_mj(sc.layout, self._q, qd, sc.data.qpos, sc.data.qvel, height_m=sc.rest_height)

    # --- checks ---------------------------------------------------------------------------------------------
    def energy(self) -> float:
        """Kinetic plus gravitational energy of the true model at the current state (J)."""
        tm = self.true_model
        qp, vp = coords_to_pin(self._q, self._qd)
        return float(pin.computeKineticEnergy(tm.model, tm.data, qp, vp) + pin.computePotentialEnergy(
            tm.model, tm.data, qp))  # fmt: skip

    def kinetic_energy(self) -> float:
        """Kinetic energy of the true model at the current state (J)."""
        tm = self.true_model
        qp, vp = coords_to_pin(self._q, self._qd)
        return float(pin.computeKineticEnergy(tm.model, tm.data, qp, vp))

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """Copies of (q (7,), zeta' (3,))."""
        return self._q.copy(), self._zd.copy()


__all__ = ["ENGINES", "MEASUREMENT_SIZE", "IdealPlant"]
