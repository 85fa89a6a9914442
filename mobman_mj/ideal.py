"""The seed's ideal world as a plant: the exact constrained reduced dynamics of the true robot, integrated.

For any robot of ``dims.Dims`` (the seed's 2-link robot, a described robot: TIAGo, a user's URDF), n arm joints.
The state is the nominal configuration ``q`` (5 + n,) = [x, y, theta, phi_R, phi_L, q_a1 .. q_an] and the
reduced velocity ``zeta'`` (1 + n,). Both constraints hold exactly: the wheels roll without slipping (eq. (6):
the platform moves along its heading only, ``x' = -tan(theta) y'`` facing +y, ``y' = tan(theta) x'`` facing +x,
the wheel rates from ``S``), and the tip stays on the surface (eq. (14): the dependent coordinate's rate is
``l(zeta) zeta'``, and after each step the dependent coordinate is solved back onto ``h(q) = 0``,
``Reduction.solve_dependent``). The contact is bilateral: it pulls as well as pushes, and is never lost.

Dynamics, eq. (17) on the TRUE model (Pinocchio, with the scenario's ``[plant]`` variations: scale, body scales
(the 2-link robot), payload, payload steps)::

    M_L zeta'' + C_L zeta' + G_L + d_L = L^T u,      u = B^1 tau,   d_L = L^T S^T d

with ``d`` the base disturbance mapped as MuJoCo applies it (``xfrc_applied``: a world force F at the platform
body's centre of mass r, in the platform's frame), in Pinocchio's velocity coordinates (the planar root's
velocity [v_x, v_y, omega] in the platform's frame, first): ``d = -[(R^T F)_x, (R^T F)_y, (R r x F)_z, 0, ...]``.
The constraint force is eq. (18), ``lambda_h = Z (C^1 zeta' + G^1 + d^1 - u)`` (``reduction.predicted_lambda``).

Integration: classical RK4 over the timestep ``dt`` of (q, zeta'), the torque and the disturbance held over the
step (as the MuJoCo loop holds them), ``q'`` from ``zeta'`` on both manifolds. One compiled kernel per RK4 stage
(``_rates_kernel``) reads the reduction's workspace through its offsets (``Reduction.ix``, ``reduced_fields``),
sized by the robot; the stages' sums run in compiled loops too (``_rk4_stage``, ``_rk4_finish``), each in a fixed
order. What the controller sees is what it sees on MuJoCo: the state at the step's start and ``lambda_h`` from
the previous step (MuJoCo's contact force is the one solved in the last step); a push (``push_platform``, the
faults ``impulse`` and ``step_force``) adds to the base force; ``lambda_sensed`` is ``lambda_h``
(an ideal force sensor; a described robot's wrist sensor is not modelled). There is no floor contact: the floor
contacts' normal forces are NaN (not modelled), tilt and slip are 0 exactly. After each step the MuJoCo model of
the same robot is posed at the nominal state (``_pose``: ``coordinates.coords_to_mj``, the platform level at its
rest height, then ``mj_kinematics``, the bodies' and geoms' placements a viewer draws; no collision detection or
dynamics, which the ideal world does not use); the rows keep its ``qpos``, the recording draws its 3D scene from
them.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any

import mujoco
import numba
import numpy as np
import pinocchio as pin

from mobman_mj import measurement
from mobman_mj.constraints import DriveGeometry, PlaneSurface
from mobman_mj.coordinates import coords_to_mj
from mobman_mj.dims import Dims
from mobman_mj.errors import InvalidParameterError
from mobman_mj.nominal import NominalModel
from mobman_mj.plant_interface import ENGINES
from mobman_mj.reduction import (
    R_B1,
    R_CL,
    R_GL,
    R_L,
    R_ML,
    R_S,
    R_Z,
    Guards,
    R_dJh,
    R_h1,
    R_Jh,
    R_v,
    R_xid,
    Reduction,
    field_mat,
    field_vec,
    index_maps,
)
from mobman_mj.variation import InertialVariation

#: the ideal plant's own domain: wider than a controller's (reduction.Guards), so that a law's guard trips first
PLANT_GUARDS = Guards(theta_max_rad=1.55, min_lever_m=1e-3, manifold_tol_m=1.0)

# the measurement's fields, by the index of measurement.offset_table
_MQ, _MQD, _MWN, _MCP, _MTILT, _MSLIP, _MLAM, _MINC, _MLS = (
    measurement.M_Q, measurement.M_QD, measurement.M_WN, measurement.M_CP, measurement.M_TILT, measurement.M_SLIP,
    measurement.M_LAM, measurement.M_INC, measurement.M_LSENS,
)  # fmt: skip


@numba.njit(cache=True, inline="always")
def _manifold_rates(w, ix, theta, qd):
    """q' (5 + n,) on both manifolds from the workspace's xi' = L zeta' and v = S xi' (eqs. (6), (14)): xi's
    coordinates (eta_1, theta, the arm), the other planar coordinate from the heading (x' = -tan(theta) y' when
    eta_1 is y, y' = tan(theta) x' when it is x), the wheel rates from v."""
    _dep, vidx, _xz, _qadr, _qnq = index_maps(ix)
    nxi = vidx.shape[0] - 1
    nv = ix[R_dJh] - ix[R_Jh]
    xid = field_vec(w, ix, R_xid, nxi)
    v = field_vec(w, ix, R_v, nv)
    qd[vidx[0]] = xid[0]  # vidx[0]: Pinocchio's forward velocity entry, 0 (v_x) or 1 (v_y), also eta_1's index in q
    qd[2] = xid[1]
    for i in range(nxi - 2):
        qd[5 + i] = xid[2 + i]
    if vidx[0] == 1:
        qd[0] = -math.tan(theta) * xid[0]
    else:
        qd[1] = math.tan(theta) * xid[0]
    qd[3], qd[4] = v[vidx[1]], v[vidx[2]]


@numba.njit(cache=True)
def _rates_kernel(w, ix, q, zd, tau, has_force, force, r_com, qd, zdd):
    """The rates of one RK4 stage at (q, zeta') from the reduction's workspace ``w`` (offsets and maps ``ix``,
    ``Reduction.ix``): with d^1 = S^T d of the held platform force ``force`` (3,) N at the platform's centre of
    mass ``r_com`` (2,) m (its frame; d = 0 unless ``has_force``) and u = B^1 tau, zeta'' = M_L^-1 (L^T (u - d^1)
    - C_L zeta' - G_L) into ``zdd`` (nz,) (17); q' (5 + n,) on both manifolds into ``qd`` (``_manifold_rates``);
    returns lambda_h of (18), Z (C^1 zeta' + G^1 + d^1 - u). Every sum runs in a fixed order."""
    _dep, vidx, xz, _qadr, _qnq = index_maps(ix)
    nxi = vidx.shape[0] - 1
    nz = xz.shape[0]
    ntau = nxi
    nv = ix[R_dJh] - ix[R_Jh]
    theta = q[2]
    S = field_mat(w, ix, R_S, nv, nxi)
    B1 = field_mat(w, ix, R_B1, nxi, ntau)
    L = field_mat(w, ix, R_L, nxi, nz)
    ML = field_mat(w, ix, R_ML, nz, nz)
    CL = field_mat(w, ix, R_CL, nz, nz)
    GL = field_vec(w, ix, R_GL, nz)
    h1 = field_vec(w, ix, R_h1, nxi)
    Z = field_vec(w, ix, R_Z, nxi)
    # d in Pinocchio's velocity coordinates: minus the generalised force of a world force at the centre of mass
    d = np.zeros(nv)
    if has_force:
        c, s = math.cos(theta), math.sin(theta)
        rx = c * r_com[0] - s * r_com[1]
        ry = s * r_com[0] + c * r_com[1]
        d[0] = -(c * force[0] + s * force[1])
        d[1] = -(-s * force[0] + c * force[1])
        d[2] = -(rx * force[1] - ry * force[0])
    d1 = np.empty(nxi)
    for j in range(nxi):  # d^1 = S^T d
        acc = 0.0
        for i in range(nv):
            acc += d[i] * S[i, j]
        d1[j] = acc
    u = np.empty(nxi)
    lam = 0.0
    for i in range(nxi):
        acc = 0.0
        for j in range(ntau):
            acc += B1[i, j] * tau[j]
        u[i] = acc
        lam += Z[i] * (h1[i] + d1[i] - acc)
    rhs = np.empty(nz)
    for i in range(nz):
        acc = -GL[i]
        for j in range(nxi):
            acc += L[j, i] * (u[j] - d1[j])
        for j in range(nz):
            acc -= CL[i, j] * zd[j]
        rhs[i] = acc
    # M_L is symmetric positive definite (Property 2.1): Cholesky
    c = np.zeros((nz, nz))
    for j in range(nz):
        dsum = ML[j, j]
        for k in range(j):
            dsum -= c[j, k] * c[j, k]
        c[j, j] = math.sqrt(dsum)
        for i in range(j + 1, nz):
            acc = ML[i, j]
            for k in range(j):
                acc -= c[i, k] * c[j, k]
            c[i, j] = acc / c[j, j]
    y = np.empty(nz)
    for i in range(nz):
        acc = rhs[i]
        for k in range(i):
            acc -= c[i, k] * y[k]
        y[i] = acc / c[i, i]
    for i in range(nz - 1, -1, -1):
        acc = y[i]
        for k in range(i + 1, nz):
            acc -= c[k, i] * zdd[k]
        zdd[i] = acc / c[i, i]
    _manifold_rates(w, ix, theta, qd)
    return lam


@numba.njit(cache=True)
def _rk4_stage(q0, z0, kq, kz, h, q, z):
    """An RK4 stage's state: q = q0 + h kq, z = z0 + h kz."""
    for i in range(q0.shape[0]):
        q[i] = q0[i] + h * kq[i]
    for i in range(z0.shape[0]):
        z[i] = z0[i] + h * kz[i]


@numba.njit(cache=True)
def _rk4_finish(q0, z0, kq, kz, dt, q, z):
    """RK4's step: q = q0 + dt/6 (k1 + 2 k2 + 2 k3 + k4) for the stages' rates ``kq`` (4, nq), ``kz`` (4, nz);
    returns whether the new state is finite."""
    c = dt / 6.0
    ok = True
    for i in range(q0.shape[0]):
        q[i] = q0[i] + c * (kq[0, i] + 2.0 * kq[1, i] + 2.0 * kq[2, i] + kq[3, i])
        ok = ok and math.isfinite(q[i])
    for i in range(z0.shape[0]):
        z[i] = z0[i] + c * (kz[0, i] + 2.0 * kz[1, i] + 2.0 * kz[2, i] + kz[3, i])
        ok = ok and math.isfinite(z[i])
    return ok


@numba.njit(cache=True)
def _actuate_kernel(tau, lo, hi, applied, force_world, force):
    """``applied`` = ``tau`` clipped to [lo, hi] (as ``np.clip``: NaN passes); ``force`` = ``force_world`` where it
    has 3 entries. Returns (whether a torque was clipped, whether a force is held)."""
    clipped = False
    for i in range(tau.shape[0]):
        v = tau[i]
        if v < lo[i]:
            v = lo[i]
        if v > hi[i]:
            v = hi[i]
        applied[i] = v
        clipped = clipped or v != tau[i]
    has_force = force_world.shape[0] == 3
    if has_force:
        for i in range(3):
            force[i] = force_world[i]
    return clipped, has_force


@numba.njit(cache=True)
def _measure_kernel(q, qd, tip, lam, mo, mb):
    """The ideal world's measurement into ``mb`` (offsets ``mo``, ``measurement.offset_table``): q, q', the tip
    position as the contact point, lambda_h as the truth and the sensed force, in contact; the floor contacts'
    normal forces NaN (not modelled), tilt and slip 0."""
    for i in range(q.shape[0]):
        mb[mo[_MQ] + i] = q[i]
        mb[mo[_MQD] + i] = qd[i]
    for k in range(mo[_MWN], mo[_MCP]):
        mb[k] = math.nan
    for i in range(3):
        mb[mo[_MCP] + i] = tip[i]
    mb[mo[_MTILT]] = 0.0
    mb[mo[_MSLIP]] = 0.0
    mb[mo[_MLAM]] = lam
    mb[mo[_MLS]] = lam
    mb[mo[_MINC]] = 1.0


def mjcf_payload_step(true_model: NominalModel, mass_kg: float) -> NominalModel:
    """The 2-link robot's true model with its payload (on link 2) of ``mass_kg`` (kg): rebuilt from its MJCF
    with the same variation but the payload's mass (its inertia a solid sphere)."""
    v = true_model.variation
    variation = InertialVariation(
        scale=v.scale, body_scales=v.body_scales, payload=dataclasses.replace(v.payload, mass_kg=mass_kg)
    )
    return NominalModel.from_mjcf(true_model.source, variation=variation)


class IdealPlant:
    """The ideal-constraint plant (see the module docstring); implements ``plant_interface.PlantInterface``.

    scene: the MuJoCo plant of the same robot (it provides ``model``, ``data`` (the model a viewer draws),
    ``tau_min``/``tau_max``, ``timestep``, ``nq``, ``qpos``, ``platform_body``, ``set_payload_mass``, and ``layout``,
    ``rest_height`` to pose it); true_model: the true robot's Pinocchio model (``model``, ``data``, ``tip_frame``:
    the ``[plant]`` variation's); geometry, surface: the drive and the constraint's plane; dims, joints: the robot's
    sizes and its actuated joints (wheel_R, wheel_L, the arm's) as the nominal reduction has them;
    payload_step: ``(true_model, mass_kg) -> true_model`` with the payload's new mass, for payload steps
    (``mjcf_payload_step``; ``runner.true_payload_step`` gives a scenario's), or None where the robot carries no
    payload.
    """

    engine = "ideal"

    def __init__(
        self,
        scene: Any,
        true_model: Any,
        *,
        geometry: DriveGeometry,
        surface: PlaneSurface,
        dims: Dims,
        joints: tuple[str, ...],
        payload_step: Callable[[Any, float], Any] | None = None,
    ):
        self.scene = scene
        self.model, self.data = scene.model, scene.data  # what a viewer draws
        self.tau_min, self.tau_max = scene.tau_min, scene.tau_max
        self.dims, self.joints = dims, tuple(joints)
        self._geometry, self._surface = geometry, surface
        self._payload_step = payload_step
        self._set_true_model(true_model)
        # the platform body's centre of mass in its frame (MuJoCo applies xfrc_applied there), m
        self._r_com = np.array(scene.model.body_ipos[scene.platform_body][:2], dtype=float)
        nq, nz = dims.nq, dims.nz
        self._mo = measurement.offset_table(dims)
        self._q, self._zd, self._qd = np.zeros(nq), np.zeros(nz), np.zeros(nq)
        self._q0, self._z0, self._qs, self._zs = np.zeros(nq), np.zeros(nz), np.zeros(nq), np.zeros(nz)
        self._kq, self._kz = np.zeros((4, nq)), np.zeros((4, nz))
        self._v = np.zeros(true_model.model.nv)
        self._t = 0.0
        self._lam = 0.0
        self._tau_applied = np.zeros(dims.ntau)
        self._force = np.zeros(3)
        self._has_force = False
        self._push = np.zeros(3)
        self._has_push = False
        self._tip = np.zeros(3)

    def _set_true_model(self, true_model: Any) -> None:
        self._fresh = False  # a new model: the next step evaluates anew
        self.true_model = true_model
        # the controller's reduction trips its guards (|theta| 1.3 rad, ...) before the plant's looser ones
        self.reduction = Reduction(true_model, self._geometry, self._surface, guards=PLANT_GUARDS, dims=self.dims,
                                   joints=self.joints)  # fmt: skip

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
        """Start at nominal ``q`` (5 + n,) with zeta' the rates ``qd`` (5 + n,) of zeta's coordinates (the other rates
        follow from the constraints); the dependent coordinate is solved onto the surface; ``lambda_h(0) = 0``
        (note E7)."""
        self._q[:] = q
        self._q[self.reduction.dependent_index] = self.reduction.solve_dependent(self._q)
        self._zd[:] = np.asarray(qd, dtype=float)[self.dims.zeta_q]
        self._t = 0.0
        self._lam = 0.0
        self._tau_applied[:] = 0.0
        self._has_force = self._has_push = False
        self._update_outputs()

    def measure_flat(self, mb: np.ndarray) -> np.ndarray:
        """The state at the step's start into ``mb`` (``measurement.layout(dims)``): q, q' on both manifolds,
        lambda_h of the last step, the tip position as the contact point; floor forces NaN (not modelled)."""
        _measure_kernel(self._q, self._qd, self._tip, self._lam, self._mo, mb)
        return mb

    def actuate(self, tau: np.ndarray, force_world: np.ndarray) -> bool:
        """Hold ``tau`` (ntau,) N m, clipped to the actuators' ranges (as MuJoCo's ctrlrange), and the platform
        force ``force_world`` (3,) N or none (0,) over the next step; returns whether a torque was clipped."""
        clipped, self._has_force = _actuate_kernel(tau, self.tau_min, self.tau_max, self._tau_applied, force_world,
                                                   self._force)  # fmt: skip
        if self._has_push:  # a push (push_platform) on top: one world force at the centre of mass
            if self._has_force:
                self._force += self._push
            else:
                self._force[:] = self._push
                self._has_force = True
        return clipped

    def push_platform(self, force_world: np.ndarray | None) -> None:
        """A world-frame force (3,) (N) on the platform's centre of mass from the next step on, on top of the
        disturbance (``actuate``'s force), as MuJoCo's plant applies it (``plant.TorquePlant.push_platform``); None
        removes it. The plant faults ``impulse`` and ``step_force`` push through it."""
        if force_world is None:
            self._has_push = False
            return
        f = np.asarray(force_world, dtype=float)
        if f.shape != (3,) or not np.isfinite(f).all():
            raise InvalidParameterError("force_world", force_world, "must be 3 finite numbers (N)")
        self._push[:] = f
        self._has_push = True

    def advance(self) -> bool:
        """One RK4 step of (q, zeta'); lambda_h of eq. (18) at the step's start for the next measurement.
        False if the state became non-finite or left the reduction's domain."""
        dt = self.timestep
        q0, z0, qs, zs, kq, kz = self._q0, self._z0, self._qs, self._zs, self._kq, self._kz
        q0[:] = self._q
        z0[:] = self._zd
        red, ix = self.reduction, self.reduction.ix
        w = red.out.w
        tau, hf, F, r = self._tau_applied, self._has_force, self._force, self._r_com
        try:
            if not self._fresh:  # else the workspace holds (q0, z0) from _update_outputs
                red.evaluate(q0, z0, check_manifold=False)
            lam = _rates_kernel(w, ix, q0, z0, tau, hf, F, r, kq[0], kz[0])
            _rk4_stage(q0, z0, kq[0], kz[0], 0.5 * dt, qs, zs)
            red.evaluate(qs, zs, check_manifold=False)
            _rates_kernel(w, ix, qs, zs, tau, hf, F, r, kq[1], kz[1])
            _rk4_stage(q0, z0, kq[1], kz[1], 0.5 * dt, qs, zs)
            red.evaluate(qs, zs, check_manifold=False)
            _rates_kernel(w, ix, qs, zs, tau, hf, F, r, kq[2], kz[2])
            _rk4_stage(q0, z0, kq[2], kz[2], dt, qs, zs)
            red.evaluate(qs, zs, check_manifold=False)
            _rates_kernel(w, ix, qs, zs, tau, hf, F, r, kq[3], kz[3])
        except ArithmeticError:
            return False
        self._fresh = False
        finite = _rk4_finish(q0, z0, kq, kz, dt, self._q, self._zd)
        self._lam = lam
        self._t += dt
        if not finite:
            return False
        try:
            k = red.dependent_index
            self._q[k] = red.solve_dependent(self._q)  # back onto h(q) = 0 (RK4 leaves O(dt^5))
            self._update_outputs()
        except ArithmeticError:
            return False
        return True

    def set_payload_mass(self, mass_kg: float) -> None:
        """A payload step: the true model's payload (and the scene's) becomes ``mass_kg`` (kg) (a solid sphere)."""
        if not (math.isfinite(mass_kg) and mass_kg >= 0):
            raise InvalidParameterError("payload mass_kg", mass_kg, "must be a finite number >= 0")
        if self._payload_step is None:
            raise InvalidParameterError("payload mass_kg", mass_kg, "this ideal plant was built without a payload")
        self.scene.set_payload_mass(mass_kg)
        self._set_true_model(self._payload_step(self.true_model, mass_kg))

    def _update_outputs(self) -> None:
        """q' and Pinocchio's v at the current state (for the measurement and the energy), the tip position, and
        the scene posed for the drawing."""
        red = self.reduction
        o = red.evaluate(self._q, self._zd, check_manifold=False)
        self._fresh = True  # the next step's first RK4 stage is at this state
        _manifold_rates(o.w, red.ix, self._q[2], self._qd)
        self._v[:] = o.v
        self._tip[:] = red.tip_position
        self._pose()

    def _pose(self) -> None:
        """The scene's MuJoCo data at the current state: qpos and qvel (the platform level at its rest height),
        then the bodies' and geoms' placements (``mj_kinematics``; ``Plant.pose`` would run a full ``mj_forward``,
        collisions and dynamics included, which nothing reads in the ideal world)."""
        sc = self.scene
        d = sc.data
        coords_to_mj(sc.layout, self._q, self._qd, d.qpos, d.qvel, height_m=sc.rest_height)
        mujoco.mj_kinematics(sc.model, d)

    # --- checks ---------------------------------------------------------------------------------------------
    def energy(self) -> float:
        """Kinetic plus gravitational energy of the true model at the current state (J)."""
        tm = self.true_model
        qp = self.reduction.pinocchio_configuration(self._q)
        return float(pin.computeKineticEnergy(tm.model, tm.data, qp, self._v) + pin.computePotentialEnergy(
            tm.model, tm.data, qp))  # fmt: skip

    def kinetic_energy(self) -> float:
        """Kinetic energy of the true model at the current state (J)."""
        tm = self.true_model
        return float(pin.computeKineticEnergy(tm.model, tm.data, self.reduction.pinocchio_configuration(self._q),
                                              self._v))  # fmt: skip

    def velocity(self) -> np.ndarray:
        """Pinocchio's velocity v (nv,) of the true model at the current state, on both manifolds (a copy)."""
        return self._v.copy()

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """Copies of (q (5 + n,), zeta' (1 + n,))."""
        return self._q.copy(), self._zd.copy()


__all__ = ["ENGINES", "PLANT_GUARDS", "IdealPlant", "mjcf_payload_step"]
