"""The closed loop at MuJoCo's timestep, its guards, and the rows it writes.

One step (see README): measure the plant -> sense (noise, delay) -> evaluate the
nominal reduced dynamics at the sensed state -> the controller's tau ->
clip to the actuators' ranges, add the disturbance -> ``mj_step``. Every step
writes one row into a preallocated chunk of ``chunk_rows`` rows; a full chunk
(and the last, partial one) goes to each *sink*: the Trajectory that keeps
every row (``keep_rows=True``), the streaming metrics, the Rerun recorder. With
``keep_rows=False`` and streaming sinks, memory does not grow with the run's
length. A guard that trips (the H singularity, J^1 losing rank, a lost contact
beyond a timeout, a non-finite number, a MuJoCo instability) ends the run with
status "aborted" and a reason; the rows written so far are flushed to every
sink, and every sink's ``end`` is called even if the run raises.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import mujoco
import numba
import numpy as np

from mobman_mj.controllers.base import ControlInput, Controller
from mobman_mj.errors import InvalidParameterError, MobmanError
from mobman_mj.limits import MAX_KEPT_EVENTS, MAX_STEPS
from mobman_mj.mjwarnings import Capture
from mobman_mj.plant import (
    MEASUREMENT_SIZE,
    MF_CP,
    MF_INC,
    MF_LAM,
    MF_Q,
    MF_QD,
    MF_SLIP,
    MF_TILT,
    MF_WN,
    Measurement,
    Plant,
    _apply_kernel,
    measure_flat_kernel,
)
from mobman_mj.reduction import Reduction
from mobman_mj.reference import Reference, evaluate_flat
from mobman_mj.sensors import SensorModel, Sensors
from mobman_mj.stop import StopRequest
from mobman_mj.validation import finite_tuple


@dataclass(frozen=True)
class Disturbance:
    """A world-frame force on the platform (N): f_i(t) = sin_amp_i sin(omega t) + cos_amp_i cos(omega t), i = x, y.
    The seed's (note E11): sin_amp = (0.1, 0), cos_amp = (0, 0.1), omega = 1 rad/s."""

    sin_amp: tuple[float, float] = (0.0, 0.0)
    cos_amp: tuple[float, float] = (0.0, 0.0)
    omega: float = 1.0

    def __post_init__(self) -> None:
        for name in ("sin_amp", "cos_amp"):
            object.__setattr__(self, name, finite_tuple(name, getattr(self, name), 2, "x, y in N"))
        if not math.isfinite(self.omega):
            raise InvalidParameterError("omega", self.omega, "must be a finite angular frequency in rad/s")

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


EVENT_KINDS = (
    "contact_lost", "contact_regained", "saturation_start", "saturation_end", "wheel_lift", "payload_change", "abort",
    "mujoco_warning", "interrupt",
)  # fmt: skip

#: The columns of a row and their per-row shapes. Units: t s; q, qd nominal coordinates
#: [x, y, theta, phi_R, phi_L, theta1, theta2] (m, rad) and rates; zeta, zetad, zeta_d, zeta_d1
#: [y, theta, theta1] (m, rad) and rates; lambda_h, lambda_hd, e_lambda N; tau, tau_cmd N m
#: [wheel_R, wheel_L, theta1, theta2] (applied after clipping, and as commanded); saturated bool;
#: c_hat (5,) estimates (NaN without); delta (NaN without); r (3,); slip m/s; tilt rad;
#: wheel_normal (6,) N (plant.FLOOR_CONTACTS); in_contact bool; contact_pos (3,) m (NaN without contact);
#: qpos (nq,) MuJoCo's, added per plant.
COLUMNS: dict[str, tuple[int, ...]] = {
    "t": (), "q": (7,), "qd": (7,), "zeta": (3,), "zetad": (3,), "zeta_d": (3,), "zeta_d1": (3,),
    "lambda_h": (), "lambda_hd": (), "e_lambda": (), "tau": (4,), "tau_cmd": (4,), "saturated": (),
    "c_hat": (5,), "delta": (), "r": (3,), "slip": (), "tilt": (), "wheel_normal": (6,),
    "in_contact": (), "contact_pos": (3,),
}  # fmt: skip
BOOL_COLUMNS = ("saturated", "in_contact")


def _layout(nq: int) -> dict[str, tuple[int, tuple[int, ...]]]:
    """Column offsets and per-row shapes of the loop's flat float chunk (COLUMNS, then qpos)."""
    out, o = {}, 0
    for name, shape in (*COLUMNS.items(), ("qpos", (nq,))):
        out[name] = (o, shape)
        o += int(np.prod(shape, dtype=int))
    return out


# offsets of the flat chunk's columns (qpos last, its width the plant's nq)
_L = _layout(0)
_R_T, _R_Q, _R_QD, _R_ZETA, _R_ZETAD = (_L[n][0] for n in ("t", "q", "qd", "zeta", "zetad"))
_R_ZD, _R_ZD1, _R_LAM, _R_LAMD, _R_EL = (_L[n][0] for n in ("zeta_d", "zeta_d1", "lambda_h", "lambda_hd", "e_lambda"))
_R_TAU, _R_TAUC, _R_SAT, _R_C, _R_DELTA = (_L[n][0] for n in ("tau", "tau_cmd", "saturated", "c_hat", "delta"))
_R_R, _R_SLIP, _R_TILT, _R_WN, _R_INC = (_L[n][0] for n in ("r", "slip", "tilt", "wheel_normal", "in_contact"))
_R_CP, _R_QPOS = _L["contact_pos"][0], _L["qpos"][0]


#: offsets of the loop's flat controller input (ControlInput's arrays are views into it)
X_LAM, X_LAMD, X_ZETA, X_ZETAD, X_ZD, X_ZD1, X_ZD2 = 0, 1, 2, 5, 8, 11, 14
X_SIZE = 17
#: flags ``_post`` returns
F_CLIPPED, F_NO_CONTACT, F_WHEEL_OFF, F_NONFINITE_TAU = 1, 2, 4, 8
#: ``_post``'s disturbance modes (dp[0]): none, a ``Disturbance`` from its parameters, a force given in fdist
D_NONE, D_PARAMS, D_GIVEN = 0.0, 1.0, 2.0


@numba.njit(cache=True, inline="always")
def _write_row(F, j, t, mb, x, tau_cmd, ctrl, act, clipped, dw, qpos):
    """Row j of the flat chunk F (see ``_layout``) from the measurement ``mb`` (plant.MF_*), the controller input
    ``x`` (X_*: the reference), the commanded and applied torques; dw: the controller's diagnostics block
    (r, e, LTua, c_hat, e_lambda, u_b, delta)."""
    row = F[j]
    row[_R_T] = t
    for i in range(7):
        row[_R_Q + i] = mb[MF_Q + i]
        row[_R_QD + i] = mb[MF_QD + i]
    row[_R_ZETA], row[_R_ZETA + 1], row[_R_ZETA + 2] = mb[MF_Q + 1], mb[MF_Q + 2], mb[MF_Q + 5]
    row[_R_ZETAD], row[_R_ZETAD + 1], row[_R_ZETAD + 2] = mb[MF_QD + 1], mb[MF_QD + 2], mb[MF_QD + 5]
    for i in range(3):
        row[_R_ZD + i] = x[X_ZD + i]
        row[_R_ZD1 + i] = x[X_ZD1 + i]
        row[_R_R + i] = dw[i]
        row[_R_CP + i] = mb[MF_CP + i]
    lam = mb[MF_LAM]
    lamd = x[X_LAMD]
    row[_R_LAM] = lam
    row[_R_LAMD] = lamd
    row[_R_EL] = lam - lamd
    for i in range(4):
        row[_R_TAUC + i] = tau_cmd[i]
        row[_R_TAU + i] = ctrl[act[i]]
    row[_R_SAT] = 1.0 if clipped else 0.0
    for i in range(5):
        row[_R_C + i] = dw[9 + i]
    row[_R_DELTA] = dw[16]
    row[_R_SLIP] = mb[MF_SLIP]
    row[_R_TILT] = mb[MF_TILT]
    for i in range(6):
        row[_R_WN + i] = mb[MF_WN + i]
    row[_R_INC] = mb[MF_INC]
    for i in range(qpos.shape[0]):
        row[_R_QPOS + i] = qpos[i]


@numba.njit(cache=True)
def _pre(qpos, qvel, addr, roles, geom, adr, force, cpos, mb, t, refp, x, fill):
    """A step's start: the measurement into ``mb`` (``Plant.measure_flat``); the reference at ``t`` into ``x``
    (``Reference.evaluate`` on ``refp``, ``Reference.flat``; none if refp is empty); if ``fill``, the controller's
    zeta, zeta' and lambda_h from the measurement (ideal sensors)."""
    measure_flat_kernel(qpos, qvel, addr, roles, geom, adr, force, cpos, mb)
    if refp.shape[0] > 0:
        x[X_LAMD] = evaluate_flat(t, refp, x[X_ZD : X_ZD + 3], x[X_ZD1 : X_ZD1 + 3], x[X_ZD2 : X_ZD2 + 3])
    if fill:
        x[X_LAM] = mb[MF_LAM]
        x[X_ZETA], x[X_ZETA + 1], x[X_ZETA + 2] = mb[MF_Q + 1], mb[MF_Q + 2], mb[MF_Q + 5]
        x[X_ZETAD], x[X_ZETAD + 1], x[X_ZETAD + 2] = mb[MF_QD + 1], mb[MF_QD + 2], mb[MF_QD + 5]


@numba.njit(cache=True)
def _post(tau, lo, hi, act, ctrl, xfrc, dp, fdist, t, F, j, mb, x, dw, qpos):
    """A step's end before mj_step: F_NONFINITE_TAU (and nothing else) if tau is not finite; otherwise the
    disturbance (dp: D_* mode, then sin_amp, cos_amp, omega of ``Disturbance``; D_GIVEN: fdist holds it),
    ``Plant.apply`` (clip into ctrl, the force into xfrc), row j of F, and the flags F_CLIPPED, F_NO_CONTACT,
    F_WHEEL_OFF (a driven wheel's floor force <= 0, as ``min(wn[0], wn[1]) <= 0``)."""
    for i in range(tau.shape[0]):
        if not math.isfinite(tau[i]):
            return F_NONFINITE_TAU
    mode = dp[0]
    if mode == D_PARAMS:
        # Disturbance.force's arithmetic
        s = math.sin(dp[5] * t)
        c = math.cos(dp[5] * t)
        fdist[0] = dp[1] * s + dp[3] * c
        fdist[1] = dp[2] * s + dp[4] * c
        fdist[2] = 0.0
    clipped = _apply_kernel(tau, lo, hi, act, ctrl, fdist if mode != D_NONE else fdist[:0], xfrc)
    _write_row(F, j, t, mb, x, tau, ctrl, act, clipped, dw, qpos)
    flags = F_CLIPPED if clipped else 0
    if mb[MF_INC] == 0.0:
        flags |= F_NO_CONTACT
    a, b = mb[MF_WN], mb[MF_WN + 1]
    if (b if b < a else a) <= 0.0:
        flags |= F_WHEEL_OFF
    return flags


@numba.njit(cache=True)
def _stepped_ok(qacc, warnings, bad):
    """After mj_step: every acceleration finite and no ``bad`` (mjWARN_BADQACC) warning counted."""
    for i in range(qacc.shape[0]):
        if not math.isfinite(qacc[i]):
            return False
    return warnings[bad] == 0


@numba.njit(cache=True)
def _all_finite(x):
    for i in range(x.shape[0]):
        if not math.isfinite(x[i]):
            return False
    return True


def allocate(rows: int, nq: int) -> dict[str, np.ndarray]:
    """Arrays for ``rows`` rows of every column (COLUMNS plus qpos (nq,))."""
    out = {
        name: np.zeros((rows, *shape), dtype=bool if name in BOOL_COLUMNS else float) for name, shape in COLUMNS.items()
    }
    out["qpos"] = np.zeros((rows, nq))
    return out


class Sink(Protocol):
    """Receives a run's rows in chunks. ``rows[name]`` has shape (m, *COLUMNS[name]) for steps
    ``start .. start + m - 1``; the arrays are views valid only during the call."""

    def begin(self, *, dt: float, total_steps: int) -> None: ...
    def write(self, rows: Mapping[str, np.ndarray], start: int) -> None: ...
    def event(self, event: Event) -> None: ...
    def end(self, *, status: str, reason: str) -> None: ...


@dataclass
class Trajectory:
    """A run's outcome (status, reason, events, timing) and, if kept, its time series.

    ``traj.<column>`` is the array of that column trimmed to the rows written (see COLUMNS for shapes
    and units); row k is the state at t[k] and the command applied over [t[k], t[k] + dt).
    The Trajectory is a sink: the loop copies each chunk into its arrays. With ``grow`` (the loop's) they
    grow (doubling, up to ``capacity``) as rows arrive, so memory follows the rows written, not the duration
    asked for; without, all ``capacity`` rows are allocated at once. It keeps the first
    ``limits.MAX_KEPT_EVENTS`` events (``events_dropped`` counts the rest).
    """

    capacity: int
    nq: int
    dt: float
    keep_rows: bool = True
    arrays: dict[str, np.ndarray] = field(default_factory=dict)
    steps: int = 0
    status: str = "running"
    reason: str = ""
    events: list[Event] = field(default_factory=list)
    wall_s: float = 0.0
    cpu_s: float = 0.0
    events_dropped: int = 0
    grow: bool = False

    def __post_init__(self) -> None:
        if self.keep_rows:
            self.arrays = allocate(min(self.capacity, 1 << 16) if self.grow else self.capacity, self.nq)

    def __getattr__(self, name: str) -> np.ndarray:
        arrays = self.__dict__.get("arrays", {})
        if name in arrays:
            return arrays[name][: self.__dict__["steps"]]
        if name in COLUMNS or name == "qpos":
            raise AttributeError(f"{name}: this run did not keep its rows (keep_rows=False)")
        raise AttributeError(name)

    # --- the sink interface -----------------------------------------------------------------
    def begin(self, *, dt: float, total_steps: int) -> None:
        pass

    def write(self, rows: Mapping[str, np.ndarray], start: int) -> None:
        m = len(rows["t"])
        if self.keep_rows:
            if start + m > len(self.arrays["t"]):
                grown = allocate(min(max(start + m, 2 * len(self.arrays["t"])), self.capacity), self.nq)
                for name, arr in self.arrays.items():
                    grown[name][:start] = arr[:start]
                self.arrays = grown
            for name, arr in self.arrays.items():
                arr[start : start + m] = rows[name]
        self.steps = start + m

    def event(self, event: Event) -> None:
        if len(self.events) < MAX_KEPT_EVENTS:
            self.events.append(event)
        else:
            self.events_dropped += 1

    def end(self, *, status: str, reason: str) -> None:
        self.status, self.reason = status, reason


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
    qd0: np.ndarray | None = None,
    disturbance: Disturbance | None = None,
    sensors: SensorModel | None = None,
    seed: int = 0,
    decimation: int = 1,
    lost_contact_timeout_s: float = 0.05,
    events_at: Callable[[float], str | None] | None = None,
    progress: Callable[[int, int], None] | None = None,
    sinks: Sequence[Sink] = (),
    keep_rows: bool = True,
    chunk_rows: int = 1000,
    saturation_hold_s: float = 0.1,
    stop: StopRequest | None = None,
) -> Trajectory:
    """Run the closed loop from nominal state ``q0`` (7,) for ``duration_s`` (s).

    qd0: the nominal rates (7,) at t = 0 (for instance ``reduction.manifold_rates``); None: at rest.

    decimation: control every this many plant steps (the torque is held between).
    lost_contact_timeout_s: a tip contact lost for longer than this aborts the run (s).
    events_at: called with the time at every step before the measurement (for mid-run
        plant changes such as a payload jump); a string it returns is logged as a
        "payload_change" event.
    progress: called as ``progress(step, total)`` every ``chunk_rows`` steps and at the end.
    sinks: receive the rows in chunks (``Sink``), the events, and the end of the run.
    keep_rows: whether the returned Trajectory keeps every row (memory grows with the run).
    chunk_rows: rows per chunk handed to the sinks.
    saturation_hold_s: a saturation period ends (event "saturation_end") once no torque has been
        clipped for this long (s); the row column ``saturated`` is exact at every step.
    stop: once ``stop.requested`` is true, the run ends before the next step with status "interrupted"
        (``stop.StopRequest``; read once per step).
    """
    if not (math.isfinite(duration_s) and duration_s > 0):
        raise InvalidParameterError("duration_s", duration_s, "must be a positive number of seconds")
    if not (isinstance(decimation, int) and decimation >= 1):
        raise InvalidParameterError("decimation", decimation, "must be a whole number >= 1")
    if not lost_contact_timeout_s >= 0:
        raise InvalidParameterError("lost_contact_timeout_s", lost_contact_timeout_s, "must be >= 0 s")
    if not (isinstance(chunk_rows, int) and chunk_rows >= 1):
        raise InvalidParameterError("chunk_rows", chunk_rows, "must be a whole number >= 1")
    q0 = np.asarray(q0, dtype=float)
    if q0.shape != (7,) or not np.isfinite(q0).all():
        raise InvalidParameterError("q0", q0, "must be 7 finite nominal coordinates")
    qd0 = np.zeros(7) if qd0 is None else np.asarray(qd0, dtype=float)
    if qd0.shape != (7,) or not np.isfinite(qd0).all():
        raise InvalidParameterError("qd0", qd0, "must be 7 finite nominal rates")
    dt = plant.timestep
    n = round(duration_s / dt)
    if not 1 <= n <= MAX_STEPS:
        raise InvalidParameterError("duration_s", duration_s, f"must be 1 to {MAX_STEPS:.0e} steps of {dt:g} s")
    stop = stop if stop is not None else StopRequest()
    traj = Trajectory(capacity=n, nq=plant.model.nq, dt=dt, keep_rows=keep_rows, grow=True)
    all_sinks: tuple[Sink, ...] = (traj, *sinks)
    C = min(chunk_rows, n)
    layout = _layout(plant.model.nq)
    o_last, shape_last = layout["qpos"]
    F = np.zeros((C, o_last + shape_last[0]))  # the chunk, one flat row per step (see _layout)
    # the platform 1 um into the floor, so that every wheel and caster touches at t = 0
    plant.set_state(q0, qd0, height_m=plant.rest_height - 1e-6)
    controller.reset()
    sens = Sensors(sensors or SensorModel(), seed)
    ideal = sens.model.is_ideal
    mb = np.zeros(MEASUREMENT_SIZE)  # the true measurement, flat (plant.MF_*)
    true_m = Measurement(
        q=mb[MF_Q : MF_Q + 7], qd=mb[MF_QD : MF_QD + 7], wheel_normal=mb[MF_WN : MF_WN + 6],
        contact_pos=mb[MF_CP : MF_CP + 3],
    )  # fmt: skip
    seen = true_m if ideal else Measurement()  # ideal sensors: the controller reads the measurement itself
    x = np.zeros(X_SIZE)  # the controller's input, flat (X_*)
    inp = ControlInput(
        zeta=x[X_ZETA : X_ZETA + 3], zetad=x[X_ZETAD : X_ZETAD + 3], zeta_d=x[X_ZD : X_ZD + 3],
        zeta_d1=x[X_ZD1 : X_ZD1 + 3], zeta_d2=x[X_ZD2 : X_ZD2 + 3],
    )  # fmt: skip
    zeta_in, zetad_in, zd_in, zd1_in, zd2_in = inp.zeta, inp.zetad, inp.zeta_d, inp.zeta_d1, inp.zeta_d2
    # the reference compiled into _pre when it is a plain Reference (else its evaluate, here)
    fused_ref = type(reference) is Reference
    refp = reference.flat if fused_ref else np.zeros(0)
    # the disturbance computed in _post from its parameters when it is a plain Disturbance (else its force, here)
    f_dist = np.zeros(3)
    if disturbance is None:
        dp = np.array([D_NONE, 0, 0, 0, 0, 0], dtype=float)
    elif type(disturbance) is Disturbance:
        dp = np.array([D_PARAMS, *disturbance.sin_amp, *disturbance.cos_amp, disturbance.omega], dtype=float)
    else:
        dp = np.array([D_GIVEN, 0, 0, 0, 0, 0], dtype=float)
    given_force = dp[0] == D_GIVEN
    tau = np.zeros(4)
    dctrl = decimation * dt
    lost_since = None
    saturating = False
    sat_since = last_clip = 0.0
    wheel_lifted = False
    m, d = plant.model, plant.data
    mj_step = mujoco.mj_step
    act, lo, hi = plant.actuators, plant.tau_min, plant.tau_max
    addr, roles, normal_forces, elliptic = plant._addr, plant._roles, plant.normal_forces, plant._elliptic
    xfrc = plant._xfrc_platform
    diag_w = controller.diag.w
    ctrl, qpos, qvel, qacc = d.ctrl, d.qpos, d.qvel, d.qacc  # views into MjData (fixed for its lifetime)
    warnings, bad_qacc = d.warning.number, int(mujoco.mjtWarning.mjWARN_BADQACC)
    sq = seen.q
    evaluate, compute = reduction.evaluate, controller.compute
    status, reason = "running", ""
    start = 0  # step of the chunk's first row
    j = 0  # rows in the chunk

    def emit(ev: Event) -> None:
        for s in all_sinks:
            s.event(ev)

    def flush() -> None:
        nonlocal start, j
        if j:
            view = {}
            for name, (o, shape) in layout.items():
                w = int(np.prod(shape, dtype=int))
                col = F[:j, o : o + w].reshape(j, *shape)
                view[name] = col.astype(bool) if name in BOOL_COLUMNS else np.ascontiguousarray(col)
            for s in all_sinks:
                s.write(view, start)
            start += j
            j = 0
        if progress is not None:
            progress(start, n)

    for s in all_sinks:
        s.begin(dt=dt, total_steps=n)
    t0 = time.perf_counter()
    c0 = time.process_time()  # CPU of every thread of the process (a recorder's writer threads too)
    mj_warnings = Capture().__enter__()  # MuJoCo's warnings become events (mjwarnings), not MUJOCO_LOG.TXT
    mj_messages = mj_warnings.messages
    try:
        for k in range(n):
            t = d.time
            if stop.requested:
                status, reason = "interrupted", stop.reason
                emit(Event(t, k, "interrupt", reason))
                break
            if events_at is not None:
                msg = events_at(t)
                if msg:
                    emit(Event(t, k, "payload_change", msg))
            control = k % decimation == 0
            con = d.contact
            if elliptic:
                force, adr = d.efc_force, con.efc_address
            else:
                force, adr = normal_forces(con)
            _pre(qpos, qvel, addr, roles, con.geom, adr, force, con.pos, mb, t, refp, x, ideal and control)
            if not fused_ref:
                x[X_LAMD] = reference.evaluate(t, zd_in, zd1_in, zd2_in)
            if not ideal:
                true_m.lambda_h, true_m.in_contact = float(mb[MF_LAM]), bool(mb[MF_INC])
                true_m.tilt, true_m.slip = float(mb[MF_TILT]), float(mb[MF_SLIP])
                sens.sense(true_m, seen)
                if control:
                    sqd = seen.qd
                    zeta_in[0], zeta_in[1], zeta_in[2] = sq[1], sq[2], sq[5]
                    zetad_in[0], zetad_in[1], zetad_in[2] = sqd[1], sqd[2], sqd[5]
                    x[X_LAM] = seen.lambda_h
            if control:
                inp.t = t
                inp.lambda_h = float(x[X_LAM])
                inp.lambda_hd = float(x[X_LAMD])
                try:
                    inp.red = evaluate(sq, zetad_in)
                    tau = compute(inp, dctrl)
                except (MobmanError, ArithmeticError) as exc:  # a guard, or arithmetic failing on a wild state
                    status, reason = "aborted", str(exc) if isinstance(exc, MobmanError) else f"{exc!r} at t = {t:g} s"
                    emit(Event(t, k, "abort", reason))
                    break
            if given_force:
                f_dist[:] = disturbance.force(t, f_dist)
            flags = _post(tau, lo, hi, act, ctrl, xfrc, dp, f_dist, t, F, j, mb, x, diag_w, qpos)
            if flags & F_NONFINITE_TAU:
                status = "aborted"
                reason = f"non-finite torque {tau.tolist()} from {controller.name} at t = {t:.4f} s"
                emit(Event(t, k, "abort", reason))
                break
            j += 1
            # --- events and guards (all quiet: nothing clipped, the tip on the surface, both wheels down) ------
            if flags or saturating or lost_since is not None:
                clipped = flags & F_CLIPPED
                # saturation events with hysteresis: a period ends after saturation_hold_s unclipped
                if clipped:
                    if not saturating:
                        saturating, sat_since = True, t
                        emit(Event(t, k, "saturation_start", "torque clipped to the actuator range"))
                    last_clip = t
                elif saturating and t - last_clip >= saturation_hold_s:
                    saturating = False
                    emit(
                        Event(t, k, "saturation_end", f"torques within range again after {last_clip - sat_since:.3f} s")
                    )
                if flags & F_NO_CONTACT:
                    if lost_since is None:
                        lost_since = t
                        emit(Event(t, k, "contact_lost", "the tip left the surface"))
                    elif t - lost_since > lost_contact_timeout_s:
                        status, reason = (
                            "aborted",
                            f"contact lost for {t - lost_since:.3f} s (since t = {lost_since:.3f} s)",
                        )
                        emit(Event(t, k, "abort", reason))
                        break
                elif lost_since is not None:
                    emit(Event(t, k, "contact_regained", f"after {t - lost_since:.3f} s"))
                    lost_since = None
                if not wheel_lifted and flags & F_WHEEL_OFF:
                    # a driven wheel off the floor (the passive casters may unload; their forces are in the rows)
                    wheel_lifted = True
                    wn = true_m.wheel_normal
                    off = [n for n, f in zip(("wheel_R", "wheel_L"), wn[:2], strict=True) if f <= 0.0]
                    emit(Event(t, k, "wheel_lift", f"no floor contact on {', '.join(off)}"))
            mj_step(m, d)
            if mj_messages:
                for msg in mj_warnings.drain():
                    emit(Event(t, k, "mujoco_warning", msg))
                mj_messages = mj_warnings.messages
            if not _stepped_ok(qacc, warnings, bad_qacc):
                status, reason = (
                    "aborted",
                    f"the simulation diverged at t = {t:.4f} s (non-finite or unstable acceleration)",
                )
                emit(Event(t, k, "abort", reason))
                break
            if j == C:
                flush()
        else:
            status = "completed"
    except BaseException as exc:
        status = "interrupted" if isinstance(exc, KeyboardInterrupt) else "aborted"
        reason = f"{type(exc).__name__}: {exc}"
        raise
    finally:
        mj_warnings.__exit__(None, None, None)
        try:
            flush()
        finally:
            for s in all_sinks:
                s.end(status=status, reason=reason)
            # the sinks' last writes and ends (a recorder's final send) are part of the run's cost
            traj.wall_s = time.perf_counter() - t0
            traj.cpu_s = time.process_time() - c0
    return traj
