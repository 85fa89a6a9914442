"""The closed loop at MuJoCo's timestep, its guards, and the Trajectory it returns.

One step (see README): measure the plant -> sense (noise, delay) -> evaluate the
nominal reduced dynamics at the sensed state -> the controller's tau ->
clip to the actuators' ranges, add the disturbance -> ``mj_step``. Every step
writes one row of preallocated arrays. A guard that trips (the H singularity,
J^1 losing rank, a lost contact beyond a timeout, a non-finite number, a
MuJoCo instability) ends the run with status "aborted" and a reason; the rows
written so far are returned intact.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import ClassVar

import mujoco
import numpy as np

from controllers.base import ControlInput, Controller
from mobman_mj.errors import InvalidParameterError, MobmanError
from mobman_mj.plant import Measurement, Plant
from mobman_mj.reduction import Reduction
from mobman_mj.reference import Reference
from mobman_mj.sensors import SensorModel, Sensors


@dataclass(frozen=True)
class Disturbance:
    """A world-frame force on the platform (N): f_i(t) = sin_amp_i sin(omega t) + cos_amp_i cos(omega t), i = x, y.
    The seed's (note E11): sin_amp = (0.1, 0), cos_amp = (0, 0.1), omega = 1 rad/s."""

    sin_amp: tuple[float, float] = (0.0, 0.0)
    cos_amp: tuple[float, float] = (0.0, 0.0)
    omega: float = 1.0

    def force(self, t: float, out: np.ndarray) -> np.ndarray:
        s, c = math.sin(self.omega * t), math.cos(self.omega * t)
        out[0] = self.sin_amp[0] * s + self.cos_amp[0] * c
        out[1] = self.sin_amp[1] * s + self.cos_amp[1] * c
        out[2] = 0.0
        return out


SEED_DISTURBANCE = Disturbance(sin_amp=(0.1, 0.0), cos_amp=(0.0, 0.1))


@dataclass(frozen=True)
class Event:
    """Something that happened during a run: ``kind`` in EVENT_KINDS, at time ``t`` (s) and step."""

    t: float
    step: int
    kind: str
    message: str


EVENT_KINDS = ("contact_lost", "contact_regained", "saturation_start", "saturation_end", "wheel_lift", "abort")


@dataclass
class Trajectory:
    """The time series of a run; row k is the state at t[k] and the command applied over [t[k], t[k] + dt).

    Shapes (n = rows written, ``steps``): t (n,) s; q, qd (n, 7) nominal coordinates;
    zeta, zetad, zeta_d, zeta_d1 (n, 3); lambda_h, lambda_hd, e_lambda (n,) N;
    tau, tau_cmd (n, 4) N m (applied after clipping, and as commanded); saturated (n,) bool;
    c_hat (n, 5); delta (n,); r (n, 3); slip (n,) m/s; tilt (n,) rad;
    wheel_normal (n, 4) N; in_contact (n,) bool; contact_pos (n, 3) m; qpos (n, nq) MuJoCo's.
    """

    capacity: int
    nq: int
    dt: float
    arrays: dict[str, np.ndarray] = field(default_factory=dict)
    steps: int = 0
    status: str = "running"
    reason: str = ""
    events: list[Event] = field(default_factory=list)
    wall_s: float = 0.0

    SHAPES: ClassVar[dict[str, tuple[int, ...]]] = {
        "t": (), "q": (7,), "qd": (7,), "zeta": (3,), "zetad": (3,), "zeta_d": (3,), "zeta_d1": (3,),
        "lambda_h": (), "lambda_hd": (), "e_lambda": (), "tau": (4,), "tau_cmd": (4,), "saturated": (),
        "c_hat": (5,), "delta": (), "r": (3,), "slip": (), "tilt": (), "wheel_normal": (6,),
        "in_contact": (), "contact_pos": (3,),
    }  # fmt: skip

    def __post_init__(self) -> None:
        for name, shape in self.SHAPES.items():
            dtype = bool if name in ("saturated", "in_contact") else float
            self.arrays[name] = np.zeros((self.capacity, *shape), dtype=dtype)
        self.arrays["qpos"] = np.zeros((self.capacity, self.nq))

    def __getattr__(self, name: str) -> np.ndarray:
        arrays = self.__dict__.get("arrays", {})
        if name in arrays:
            return arrays[name][: self.__dict__["steps"]]
        raise AttributeError(name)


def initial_state(
    reduction: Reduction, *, x: float, y: float, theta: float, theta1: float, preload_m: float = 1e-7
) -> np.ndarray:
    """Nominal coordinates (7,) with the wheels at 0 and theta_2 on the constraint (note E7).

    preload_m: the tip starts this far (m) into the surface, so that the contact exists at
    t = 0 (with a force of nearly zero, lambda_h(0) = 0 as in E7) instead of a hair away.
    """
    q = np.array([x, y, theta, 0.0, 0.0, theta1, -0.5])
    q[6] = reduction.solve_theta2(q)
    _, dh = reduction.constraint(q)
    q[6] -= preload_m / dh
    return q


def run(
    *,
    plant: Plant,
    reduction: Reduction,
    controller: Controller,
    reference: Reference,
    q0: np.ndarray,
    duration_s: float,
    disturbance: Disturbance | None = None,
    sensors: SensorModel | None = None,
    seed: int = 0,
    decimation: int = 1,
    lost_contact_timeout_s: float = 0.05,
    events_at: Callable[[float], None] | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> Trajectory:
    """Run the closed loop from nominal state ``q0`` (7,) at rest for ``duration_s`` (s).

    decimation: control every this many plant steps (the torque is held between).
    lost_contact_timeout_s: a tip contact lost for longer than this aborts the run (s).
    events_at: called with the time at every step before the measurement (for mid-run
        plant changes such as a payload jump).
    progress: called as ``progress(step, total)`` every 1000 steps.
    """
    if not (math.isfinite(duration_s) and duration_s > 0):
        raise InvalidParameterError("duration_s", duration_s, "must be a positive number of seconds")
    if not (isinstance(decimation, int) and decimation >= 1):
        raise InvalidParameterError("decimation", decimation, "must be a whole number >= 1")
    if not lost_contact_timeout_s >= 0:
        raise InvalidParameterError("lost_contact_timeout_s", lost_contact_timeout_s, "must be >= 0 s")
    q0 = np.asarray(q0, dtype=float)
    if q0.shape != (7,) or not np.isfinite(q0).all():
        raise InvalidParameterError("q0", q0, "must be 7 finite nominal coordinates")
    dt = plant.timestep
    n = round(duration_s / dt)
    traj = Trajectory(capacity=n, nq=plant.model.nq, dt=dt)
    A = traj.arrays
    # the platform 1 um into the floor, so that every wheel and caster touches at t = 0
    plant.set_state(q0, np.zeros(7), height_m=plant.rest_height - 1e-6)
    controller.reset()
    sens = Sensors(sensors or SensorModel(), seed)
    true_m, seen = Measurement(), Measurement()
    inp = ControlInput()
    f_dist = np.zeros(3)
    tau = np.zeros(4)
    dctrl = decimation * dt
    lost_since = None
    saturating = False
    wheel_lifted = False
    d = plant.data
    events = traj.events
    t0 = time.perf_counter()

    def abort(k: int, t: float, reason: str) -> None:
        traj.status, traj.reason = "aborted", reason
        events.append(Event(t, k, "abort", reason))

    for k in range(n):
        t = d.time
        if events_at is not None:
            events_at(t)
        plant.measure(true_m)
        sens.sense(true_m, seen)
        lam_d = reference.evaluate(t, inp.zeta_d, inp.zeta_d1, inp.zeta_d2)
        if k % decimation == 0:
            inp.t = t
            inp.zeta[:] = seen.q[[1, 2, 5]]
            inp.zetad[:] = seen.qd[[1, 2, 5]]
            inp.lambda_h = seen.lambda_h
            inp.lambda_hd = lam_d
            try:
                inp.red = reduction.evaluate(seen.q, inp.zetad)
                tau = controller.compute(inp, dctrl)
            except MobmanError as exc:
                abort(k, t, str(exc))
                break
            if not np.isfinite(tau).all():
                abort(k, t, f"non-finite torque {tau.tolist()} from {controller.name} at t = {t:.4f} s")
                break
        clipped = plant.apply(tau, force_world=None if disturbance is None else disturbance.force(t, f_dist))
        # --- the row --------------------------------------------------------------------
        A["t"][k] = t
        A["q"][k] = true_m.q
        A["qd"][k] = true_m.qd
        A["zeta"][k] = true_m.q[[1, 2, 5]]
        A["zetad"][k] = true_m.qd[[1, 2, 5]]
        A["zeta_d"][k] = inp.zeta_d
        A["zeta_d1"][k] = inp.zeta_d1
        A["lambda_h"][k] = true_m.lambda_h
        A["lambda_hd"][k] = lam_d
        A["e_lambda"][k] = true_m.lambda_h - lam_d
        A["tau_cmd"][k] = tau
        A["tau"][k] = d.ctrl[plant.actuators]
        A["saturated"][k] = clipped
        A["c_hat"][k] = controller.diag.c_hat
        A["delta"][k] = controller.diag.delta
        A["r"][k] = controller.diag.r
        A["slip"][k] = true_m.slip
        A["tilt"][k] = true_m.tilt
        A["wheel_normal"][k] = true_m.wheel_normal
        A["in_contact"][k] = true_m.in_contact
        A["contact_pos"][k] = true_m.contact_pos
        A["qpos"][k] = d.qpos
        traj.steps = k + 1
        # --- events and guards ------------------------------------------------------------
        if clipped != saturating:
            saturating = clipped
            kind = "saturation_start" if clipped else "saturation_end"
            events.append(Event(t, k, kind, f"torque {'clipped to' if clipped else 'back within'} actuator range"))
        if not true_m.in_contact:
            if lost_since is None:
                lost_since = t
                events.append(Event(t, k, "contact_lost", "the tip left the surface"))
            elif t - lost_since > lost_contact_timeout_s:
                abort(k, t, f"contact lost for {t - lost_since:.3f} s (since t = {lost_since:.3f} s)")
                break
        elif lost_since is not None:
            events.append(Event(t, k, "contact_regained", f"after {t - lost_since:.3f} s"))
            lost_since = None
        if not wheel_lifted and min(true_m.wheel_normal[0], true_m.wheel_normal[1]) <= 0.0:
            # a driven wheel off the floor (the passive casters may unload; their forces are in the rows)
            wheel_lifted = True
            off = [n for n, f in zip(("wheel_R", "wheel_L"), true_m.wheel_normal[:2], strict=True) if f <= 0.0]
            events.append(Event(t, k, "wheel_lift", f"no floor contact on {', '.join(off)}"))
        plant.step()
        if not (np.isfinite(d.qacc).all() and d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number == 0):
            abort(k, t, f"the simulation diverged at t = {t:.4f} s (non-finite or unstable acceleration)")
            break
        if progress is not None and k % 1000 == 0:
            progress(k, n)
    else:
        traj.status = "completed"
    traj.wall_s = time.perf_counter() - t0
    return traj
