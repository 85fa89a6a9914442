"""The closed loop at the plant's timestep: the data flow of one step, the disturbance, and the Trajectory.

One step (see docs/control-step.md)::

    faults.world              fault starts and ends (events); the plant faults change the world
    plant.measure_flat        the true measurement (plant_interface.PlantInterface)
    sensors, faults.sense     what the controller sees (noise, delay, the hardware's sensors, sensor faults); the
                              reference at t
    reduction.evaluate        the nominal reduced dynamics at the sensed state
    controller.compute        tau (4,) N m
    faults.actuate, hardware  what the plant receives (actuator faults, the hardware's motors)
    disturbance, actuate      the base force; tau clipped to the actuators' ranges
    row                       one row into the chunk (chunks.ChunkBuffer), flags for the guards
    guards.update             events and timeouts (guards.Guards)
    plant.advance             one timestep

A guard that trips (the H singularity, J^1 losing rank, a lost contact beyond a timeout, a non-finite number,
an unstable simulation) ends the run with status "aborted" and a reason; the rows written so far reach every
sink, and every sink's ``end`` is called even if the run raises. The loop reaches the plant only through its
public interface, so any plant (MuJoCo's, or another engine) runs under the same guards and sinks.

The step itself lives in ``stepper.ClosedLoop`` (reset, step, observe, finish), for callers that drive the loop
one step at a time; ``run`` is its driver, every step in one call.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numba
import numpy as np

from mobman_mj import measurement
from mobman_mj.chunks import BOOL_COLUMNS, COLUMN_NAMES, Sink, allocate, layout
from mobman_mj.controllers.base import Controller
from mobman_mj.dims import Dims
from mobman_mj.errors import InvalidParameterError, UserLawError
from mobman_mj.faults.base import Fault
from mobman_mj.guards import EVENT_KINDS, F_CLIPPED, F_NO_CONTACT, F_WHEEL_OFF, Event
from mobman_mj.hardware import Hardware
from mobman_mj.layout import offsets
from mobman_mj.limits import MAX_KEPT_EVENTS
from mobman_mj.measurement import MEASUREMENT_NAMES
from mobman_mj.plant import actuate_kernel
from mobman_mj.plant_interface import PlantInterface
from mobman_mj.reduction import Reduction, prepare
from mobman_mj.reference import Reference, evaluate_flat
from mobman_mj.sensors import SensorModel
from mobman_mj.stop import StopRequest
from mobman_mj.validation import finite_tuple

__all__ = [
    "BOOL_COLUMNS", "COLUMN_NAMES", "EVENT_KINDS", "SEED_DISTURBANCE", "Disturbance", "Event", "Sink", "Trajectory",
    "allocate", "initial_state", "run",
]  # fmt: skip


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


# --- the flat layouts the compiled pieces share, each from one field table -------------------------------------
#: the controller's input's fields: name and length, 1, "nz" or "nq" (``input_fields`` sizes them for a robot)
_INPUT_TABLE = (
    ("lambda_h", 1), ("lambda_ref", 1), ("zeta", "nz"), ("zeta_dot", "nz"), ("zeta_ref", "nz"),
    ("zeta_ref_dot", "nz"), ("zeta_ref_ddot", "nz"), ("q", "nq"), ("q_dot", "nq"),
)  # fmt: skip


def input_fields(dims: Dims) -> tuple[tuple[str, int], ...]:
    """The controller's input, flat, for a robot of ``dims`` (ControlInput's arrays are views into it)."""
    sizes = {"nz": dims.nz, "nq": dims.nq}
    return tuple((name, sizes.get(n, n)) for name, n in _INPUT_TABLE)


INPUT_NAMES = tuple(name for name, _ in _INPUT_TABLE)
#: the report block's entries the rows copy (``Controller.report_layout``)
REPORT_NAMES = ("r", "c_hat", "delta")
ROW_NAMES = (*COLUMN_NAMES, "qpos", "reports")
#: the compiled step's integer table (``index_table``): the measurement's offsets, the input's, the row's, the
#: report block's, the sizes; then zeta's nominal coordinates (nz,)
INDEX_NAMES = (
    *(f"m_{n}" for n in MEASUREMENT_NAMES), *(f"x_{n}" for n in INPUT_NAMES), *(f"row_{n}" for n in ROW_NAMES),
    *(f"rep_{n}" for n in REPORT_NAMES), "nq", "nz", "ntau", "n_floor",
)  # fmt: skip
LI = {name: i for i, name in enumerate(INDEX_NAMES)}
(LI_MQ, LI_MQD, LI_MWN, LI_MCP, LI_MTILT, LI_MSLIP, LI_MLAM, LI_MINC, LI_MLSENS) = (
    LI[f"m_{n}"] for n in MEASUREMENT_NAMES
)
LI_XLAM, LI_XLAMD, LI_XZETA, LI_XZETAD, LI_XZD, LI_XZD1, LI_XZD2, LI_XQ, LI_XQD = (LI[f"x_{n}"] for n in INPUT_NAMES)
LI_REP_R, LI_REP_C, LI_REP_DELTA = (LI[f"rep_{n}"] for n in REPORT_NAMES)
LI_NQ, LI_NZ, LI_NTAU, LI_NF = (LI[n] for n in ("nq", "nz", "ntau", "n_floor"))
LI_ZQ = len(INDEX_NAMES)
_ROW = {n: LI[f"row_{n}"] for n in ROW_NAMES}
(LI_T, LI_Q, LI_QD, LI_ZETA, LI_ZETAD, LI_ZD, LI_ZD1, LI_LAM, LI_LAMD, LI_EL, LI_TAU, LI_TAUC, LI_SAT, LI_C,
 LI_DELTA, LI_R, LI_SLIP, LI_TILT, LI_WN, LI_INC, LI_CP, LI_LSENS, LI_LMEAS, LI_ZMEAS, LI_ZDMEAS, LI_QMEAS,
 LI_QDMEAS, LI_QPOS, LI_REPORTS) = (
    _ROW[n] for n in ROW_NAMES
)  # fmt: skip


def index_table(dims: Dims, nq_plant: int, n_reports: int, report_layout: Mapping[str, tuple[int, int]]) -> np.ndarray:
    """The compiled step's integer table (``INDEX_NAMES``, then zeta's nominal coordinates) for a robot of ``dims``,
    a plant configuration of ``nq_plant`` and a law reporting ``n_reports`` values with ``report_layout``."""
    m = measurement.layout(dims)[0]
    x = offsets(input_fields(dims))[0]
    rows = layout(nq_plant, n_reports, dims)
    values = {
        **{f"m_{n}": m[n] for n in MEASUREMENT_NAMES}, **{f"x_{n}": x[n] for n in INPUT_NAMES},
        **{f"row_{n}": rows[n][0] for n in ROW_NAMES}, **{f"rep_{n}": report_layout[n][0] for n in REPORT_NAMES},
        "nq": dims.nq, "nz": dims.nz, "ntau": dims.ntau, "n_floor": dims.n_floor,
    }  # fmt: skip
    return np.array([*(values[n] for n in INDEX_NAMES), *dims.zeta_q], dtype=np.int64)


#: how the disturbance is computed (its parameter vector's first entry): none, from a ``Disturbance``'s
#: parameters (compiled), or given by the object's ``force`` method (a subclass)
DIST_NONE, DIST_PARAMS, DIST_GIVEN = 0.0, 1.0, 2.0


@numba.njit(cache=True)
def reference_and_input(t, refp, mb, x, fill, lx):
    """The reference at ``t`` into ``x`` (``Reference.evaluate`` on ``refp`` = ``Reference.flat``; none if refp is
    empty); if ``fill``, the controller's zeta, zeta', q, q' and lambda_h from the true measurement (ideal sensors:
    the force sensor's reading, ``lambda_sensed``). ``lx``: ``index_table``."""
    nz = lx[LI_NZ]
    if refp.shape[0] > 0:
        zd, zd1, zd2 = lx[LI_XZD], lx[LI_XZD1], lx[LI_XZD2]
        x[lx[LI_XLAMD]] = evaluate_flat(t, refp, x[zd : zd + nz], x[zd1 : zd1 + nz], x[zd2 : zd2 + nz])
    if fill:
        x[lx[LI_XLAM]] = mb[lx[LI_MLSENS]]
        mq, mqd, xz, xzd = lx[LI_MQ], lx[LI_MQD], lx[LI_XZETA], lx[LI_XZETAD]
        for i in range(nz):
            k = lx[LI_ZQ + i]
            x[xz + i] = mb[mq + k]
            x[xzd + i] = mb[mqd + k]
        xq, xqd = lx[LI_XQ], lx[LI_XQD]
        for i in range(lx[LI_NQ]):
            x[xq + i] = mb[mq + i]
            x[xqd + i] = mb[mqd + i]


@numba.njit(cache=True)
def reference_input_prepare(t, refp, mb, x, lx, rix, qp, rw):
    """``reference_and_input`` with ``fill`` (ideal sensors: the controller's input from the true measurement),
    then the reduction's ``prepare`` at the measured q and the input's zeta' (``Reduction.prepare_buffers``:
    rix, qp, rw), for the lean loop's ``Reduction.evaluate_prepared``: one compiled call for two."""
    reference_and_input(t, refp, mb, x, True, lx)
    mq, xzd = lx[LI_MQ], lx[LI_XZETAD]
    prepare(mb[mq : mq + lx[LI_NQ]], x[xzd : xzd + lx[LI_NZ]], rix, qp, rw)


@numba.njit(cache=True)
def command_ok(tau, dp, fdist, t):
    """False if tau is not finite; else the disturbance force into ``fdist`` (dp: DIST_* mode, then sin_amp,
    cos_amp, omega of ``Disturbance``, its ``force``'s arithmetic; DIST_GIVEN: fdist already holds it)."""
    for i in range(tau.shape[0]):
        if not math.isfinite(tau[i]):
            return False
    if dp[0] == DIST_PARAMS:
        s = math.sin(dp[5] * t)
        c = math.cos(dp[5] * t)
        fdist[0] = dp[1] * s + dp[3] * c
        fdist[1] = dp[2] * s + dp[4] * c
        fdist[2] = 0.0
    return True


@numba.njit(cache=True)
def actuate_and_row(tau, dp, fdist, t, force, lo, hi, act, ctrl, xfrc, applied, F, j, mb, x, rep, qpos, reports, lx,
                    q_seen, qd_seen):  # fmt: skip
    """``command_ok``, the plant's ``actuate_kernel`` and ``write_row`` in one call, for the lean loop on a plant
    that exposes its actuation (``Plant.actuation``: lo, hi, act, ctrl, xfrc, applied): -1 where tau is not
    finite (nothing actuated, no row written), else ``write_row``'s flags. ``force``: fdist, or fdist[:0] without
    a disturbance. The same arithmetic, in the same order, as the three calls."""
    if not command_ok(tau, dp, fdist, t):
        return -1
    clipped = actuate_kernel(tau, lo, hi, act, ctrl, force, xfrc, applied)
    return write_row(F, j, t, mb, x, tau, applied, clipped, rep, qpos, reports, lx, q_seen, qd_seen)


@numba.njit(cache=True)
def write_row(F, j, t, mb, x, tau_cmd, tau_applied, clipped, rep, qpos, reports, lx, q_seen, qd_seen):
    """Row j of the flat chunk F (``chunks.layout``) from the measurement ``mb`` (``measurement``), the controller
    input ``x`` (the reference; what the controller received), the commanded and applied torques, the controller's
    report block ``rep`` (``Controller.report_layout``), the plant's qpos and the law's declared reports, the
    sensors' output of every nominal coordinate ``q_seen``, ``qd_seen`` (nq,) (q_measured, qd_measured), every
    offset from ``lx`` (``index_table``); returns the guards' flags F_CLIPPED, F_NO_CONTACT, F_WHEEL_OFF (a driven
    wheel's floor force <= 0, as ``min(wn[0], wn[1]) <= 0``)."""
    row = F[j]
    nq, nz, ntau, nf = lx[LI_NQ], lx[LI_NZ], lx[LI_NTAU], lx[LI_NF]
    mq, mqd = lx[LI_MQ], lx[LI_MQD]
    row[lx[LI_T]] = t
    rq, rqd = lx[LI_Q], lx[LI_QD]
    rqm, rqdm = lx[LI_QMEAS], lx[LI_QDMEAS]
    for i in range(nq):
        row[rq + i] = mb[mq + i]
        row[rqd + i] = mb[mqd + i]
        row[rqm + i] = q_seen[i]
        row[rqdm + i] = qd_seen[i]
    rz, rzd, rd, rd1, rr = lx[LI_ZETA], lx[LI_ZETAD], lx[LI_ZD], lx[LI_ZD1], lx[LI_R]
    xd, xd1, rep_r = lx[LI_XZD], lx[LI_XZD1], lx[LI_REP_R]
    rzm, rzdm, xz, xzd = lx[LI_ZMEAS], lx[LI_ZDMEAS], lx[LI_XZETA], lx[LI_XZETAD]
    for i in range(nz):
        k = lx[LI_ZQ + i]
        row[rz + i] = mb[mq + k]
        row[rzd + i] = mb[mqd + k]
        row[rd + i] = x[xd + i]
        row[rd1 + i] = x[xd1 + i]
        row[rr + i] = rep[rep_r + i]
        row[rzm + i] = x[xz + i]  # what the controller received
        row[rzdm + i] = x[xzd + i]
    rcp, mcp = lx[LI_CP], lx[LI_MCP]
    for i in range(3):
        row[rcp + i] = mb[mcp + i]
    lam = mb[lx[LI_MLAM]]
    lamd = x[lx[LI_XLAMD]]
    row[lx[LI_LAM]] = lam
    row[lx[LI_LAMD]] = lamd
    row[lx[LI_EL]] = lam - lamd
    row[lx[LI_LSENS]] = mb[lx[LI_MLSENS]]
    row[lx[LI_LMEAS]] = x[lx[LI_XLAM]]
    rtc, rt = lx[LI_TAUC], lx[LI_TAU]
    for i in range(ntau):
        row[rtc + i] = tau_cmd[i]
        row[rt + i] = tau_applied[i]
    row[lx[LI_SAT]] = 1.0 if clipped else 0.0
    rc, rep_c = lx[LI_C], lx[LI_REP_C]
    for i in range(5):
        row[rc + i] = rep[rep_c + i]
    row[lx[LI_DELTA]] = rep[lx[LI_REP_DELTA]]
    row[lx[LI_SLIP]] = mb[lx[LI_MSLIP]]
    row[lx[LI_TILT]] = mb[lx[LI_MTILT]]
    rwn, mwn = lx[LI_WN], lx[LI_MWN]
    for i in range(nf):
        row[rwn + i] = mb[mwn + i]
    inc = mb[lx[LI_MINC]]
    row[lx[LI_INC]] = inc
    rqp = lx[LI_QPOS]
    npos = qpos.shape[0]
    for i in range(npos):
        row[rqp + i] = qpos[i]
    rrep = lx[LI_REPORTS]
    for i in range(reports.shape[0]):
        row[rrep + i] = reports[i]
    flags = F_CLIPPED if clipped else 0
    if inc == 0.0:
        flags |= F_NO_CONTACT
    a, b = mb[mwn], mb[mwn + 1]
    if (b if b < a else a) <= 0.0:
        flags |= F_WHEEL_OFF
    return flags


@dataclass
class Trajectory:
    """A run's outcome (status, reason, events, timing) and, if kept, its time series.

    ``traj.<column>`` is the array of that column trimmed to the rows written (see ``chunks.columns`` for shapes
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
    n_reports: int = 0
    arrays: dict[str, np.ndarray] = field(default_factory=dict)
    steps: int = 0
    status: str = "running"
    reason: str = ""
    events: list[Event] = field(default_factory=list)
    wall_s: float = 0.0
    cpu_s: float = 0.0
    events_dropped: int = 0
    grow: bool = False
    #: the robot the rows are sized by (required, keyword only)
    dims: Dims = field(kw_only=True)
    #: the part of ``wall_s`` (s) numba spent compiling kernels during the run (its first call of each; 0 when its
    #: cache held them all), measured by numba's compile events (``stepper.ClosedLoop``)
    compile_s: float = 0.0
    #: what ended the run if a user's law failed (``controllers.user``; its ``__cause__`` is the law's exception)
    law_error: UserLawError | None = None

    def __post_init__(self) -> None:
        if self.keep_rows:
            rows = min(self.capacity, 1 << 16) if self.grow else self.capacity
            self.arrays = allocate(rows, self.nq, self.n_reports, self.dims)

    def __getattr__(self, name: str) -> np.ndarray:
        arrays = self.__dict__.get("arrays", {})
        if name in arrays:
            return arrays[name][: self.__dict__["steps"]]
        if name in COLUMN_NAMES or name in ("qpos", "reports"):
            raise AttributeError(f"{name}: this run did not keep its rows (keep_rows=False)")
        raise AttributeError(name)

    # --- the sink interface -----------------------------------------------------------------
    def begin(self, *, dt: float, total_steps: int) -> None:
        pass

    def write(self, rows: Mapping[str, np.ndarray], start: int) -> None:
        m = len(rows["t"])
        if self.keep_rows:
            if start + m > len(self.arrays["t"]):
                size = min(max(start + m, 2 * len(self.arrays["t"])), self.capacity)
                grown = allocate(size, self.nq, self.n_reports, self.dims)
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


def seed_arm(theta1: float) -> tuple[float, float]:
    """The seed's robot's arm (2,) rad at the start, from its first joint ``theta1``: theta_2 (the dependent
    coordinate) at -0.5 rad, only Newton's start (``initial_state`` solves it onto the surface)."""
    return (theta1, -0.5)


def initial_state(
    reduction: Reduction,
    *,
    x: float,
    y: float,
    theta: float,
    theta1: float | None = None,
    arm: Sequence[float] | None = None,
    preload_m: float = 1e-7,
) -> np.ndarray:
    """Nominal coordinates (5 + n,) with the wheels at 0 and the dependent coordinate on the constraint (note E7).

    arm: the arm's n joint values (rad); the dependent coordinate's is only Newton's start. theta1: the seed's
    robot's shorthand, ``arm = seed_arm(theta1)``.
    preload_m: the tip starts this far (m) into the surface, so that the contact exists at
    t = 0 (with a force of nearly zero, lambda_h(0) = 0 as in E7) instead of a hair away.
    """
    dims = reduction.dims
    if (theta1 is None) == (arm is None):
        raise InvalidParameterError("initial", (theta1, arm), "give the arm's joints, or theta1 for the 2-link robot")
    if arm is None:
        arm = seed_arm(theta1)
    arm = np.asarray(arm, dtype=float)
    if arm.shape != (dims.n_arm,) or not np.isfinite(arm).all():
        raise InvalidParameterError("initial.arm", arm.tolist(), f"must be {dims.n_arm} finite joint values (rad)")
    q = np.array([x, y, theta, 0.0, 0.0, *arm])
    k = reduction.dependent_index
    q[k] = reduction.solve_dependent(q)
    _, dh = reduction.constraint(q)
    q[k] -= preload_m / dh
    return q


def check_arguments(duration_s, decimation, lost_contact_timeout_s, chunk_rows, q0, qd0, nq) -> tuple[np.ndarray, ...]:
    """``run``'s arguments checked (``InvalidParameterError`` naming the first bad one); (q0, qd0) as float arrays
    (nq,), qd0 zeros if None."""
    if not (math.isfinite(duration_s) and duration_s > 0):
        raise InvalidParameterError("duration_s", duration_s, "must be a positive number of seconds")
    if not (isinstance(decimation, int) and decimation >= 1):
        raise InvalidParameterError("decimation", decimation, "must be a whole number >= 1")
    if not lost_contact_timeout_s >= 0:
        raise InvalidParameterError("lost_contact_timeout_s", lost_contact_timeout_s, "must be >= 0 s")
    if not (isinstance(chunk_rows, int) and chunk_rows >= 1):
        raise InvalidParameterError("chunk_rows", chunk_rows, "must be a whole number >= 1")
    q0 = np.asarray(q0, dtype=float)
    if q0.shape != (nq,) or not np.isfinite(q0).all():
        raise InvalidParameterError("q0", q0, f"must be {nq} finite nominal coordinates")
    qd0 = np.zeros(nq) if qd0 is None else np.asarray(qd0, dtype=float)
    if qd0.shape != (nq,) or not np.isfinite(qd0).all():
        raise InvalidParameterError("qd0", qd0, f"must be {nq} finite nominal rates")
    return q0, qd0


def disturbance_params(disturbance: Disturbance | None) -> np.ndarray:
    """The compiled disturbance's parameters (``command_ok``): a plain Disturbance is computed from them; a subclass
    through its own ``force`` method."""
    if disturbance is None:
        return np.array([DIST_NONE, 0, 0, 0, 0, 0], dtype=float)
    if type(disturbance) is Disturbance:
        return np.array([DIST_PARAMS, *disturbance.sin_amp, *disturbance.cos_amp, disturbance.omega], dtype=float)
    return np.array([DIST_GIVEN, 0, 0, 0, 0, 0], dtype=float)


def run(
    *,
    plant: PlantInterface,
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
    faults: Sequence[Fault] | None = None,
    stop: StopRequest | None = None,
    warnings: Sequence[str] = (),
    hardware: Hardware | None = None,
) -> Trajectory:
    """Run the closed loop from nominal state ``q0`` (5 + n,) for ``duration_s`` (s); the robot's sizes are the
    reduction's (``reduction.dims``).

    qd0: the nominal rates (5 + n,) at t = 0 (for instance ``reduction.manifold_rates``); None: at rest.
    decimation: control every this many plant steps (the torque is held between).
    lost_contact_timeout_s: a tip contact lost for longer than this aborts the run (s).
    events_at: called with the time at every step before the measurement (for mid-run
        plant changes such as a payload jump); a string it returns is logged as a "payload_change" event.
    progress: called as ``progress(step, total)`` every ``chunk_rows`` steps and at the end.
    sinks: receive the rows in chunks (``chunks.Sink``), the events, and the end of the run.
    keep_rows: whether the returned Trajectory keeps every row (memory grows with the run).
    chunk_rows: rows per chunk handed to the sinks.
    saturation_hold_s: a saturation period ends (event "saturation_end") once no torque has been
        clipped for this long (s); the row column ``saturated`` is exact at every step.
    faults: ``faults.Fault`` objects acting in their windows (``faults.schedule`` says where each hooks in);
        None: the loop as without faults, bit for bit.
    stop: once ``stop.requested`` is true, the run ends before the next step with status "interrupted"
        (``stop.StopRequest``; read once per step).
    warnings: messages logged as "warning" events at the first step (what the run accepted but a user should
        know: ``runner.run_scenario``'s).
    hardware: the motors, encoders and force/torque sensor (``hardware.Hardware``, a scenario's ``hardware``);
        None, or every model at its default: the loop as without, bit for bit.

    A user's law (``controllers.user``: not built in) is called through a guard: an exception in its ``reset``
    or ``law``, ``SystemExit`` included, or a ``law`` output of the wrong kind, ends the run as aborted with a
    reason naming the law's file and line (``traj.law_error``); a built-in law runs bare.
    """
    from mobman_mj.stepper import ClosedLoop  # the steppable loop, built on this module's pieces

    loop = ClosedLoop(
        plant=plant, reduction=reduction, controller=controller, reference=reference, q0=q0, duration_s=duration_s,
        qd0=qd0, disturbance=disturbance, sensors=sensors, seed=seed, decimation=decimation,
        lost_contact_timeout_s=lost_contact_timeout_s, events_at=events_at, progress=progress, sinks=sinks,
        keep_rows=keep_rows, chunk_rows=chunk_rows, saturation_hold_s=saturation_hold_s, faults=faults, stop=stop,
        warnings=warnings, hardware=hardware,
    )  # fmt: skip
    if loop.reset().running:
        loop.step(loop.total_steps)  # every step in one call: its locals bound once
    return loop.finish()
