"""The closed loop, steppable: ``ClosedLoop`` owns one run's state, and a caller (``loop.run``, a Gymnasium
environment, a notebook) drives it one plant step, or ``n``, at a time.

::

    cl = ClosedLoop(plant=..., reduction=..., controller=..., reference=..., q0=q0, duration_s=2.0)
    cl.reset()                       # everything loop.run does before its first step
    while cl.step().running:         # one plant step (loop.py's data flow), or cl.step(n)
        obs = cl.observe()           # the last row's signals (copies)
    traj = cl.finish()               # the sinks' end, the faults closed, the Trajectory

``loop.run`` is this driver with one ``step(n)`` of every step: the same bits. Stepping one step at a time, or
in chunks of any size, gives the same rows and metrics as one call (the step counter, not the call, decides the
control steps). One object runs once: ``reset`` builds the run's state (the plant to q0, the controller, sensors,
faults, guards, chunk buffer, the sinks' begin) and cannot be called again; build another loop, on a freshly
built plant (``runner.build``), for another run.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba.core import event as numba_event

from mobman_mj import measurement
from mobman_mj.chunks import ChunkBuffer, Sink
from mobman_mj.controllers.base import ControlInput, Controller
from mobman_mj.controllers.user import guarded_compute, guarded_reset, is_builtin
from mobman_mj.errors import InvalidParameterError, LoopStateError, MobmanError, UserLawError
from mobman_mj.faults.base import Fault
from mobman_mj.faults.schedule import FaultSchedule
from mobman_mj.guards import Event, Guards
from mobman_mj.hardware import Hardware
from mobman_mj.layout import offsets
from mobman_mj.limits import MAX_STEPS
from mobman_mj.loop import (
    DIST_GIVEN,
    DIST_NONE,
    Disturbance,
    Trajectory,
    actuate_and_row,
    check_arguments,
    command_ok,
    disturbance_params,
    index_table,
    input_fields,
    reference_and_input,
    reference_input_prepare,
    write_row,
)  # fmt: skip
from mobman_mj.mjwarnings import Capture
from mobman_mj.plant import Measurement, Plant
from mobman_mj.plant_interface import PlantInterface
from mobman_mj.reduction import Reduction
from mobman_mj.reference import Reference
from mobman_mj.sensors import SensorModel, Sensors
from mobman_mj.stop import StopRequest

__all__ = ["ClosedLoop", "Observation", "StepResult"]

# the loop's states: built; reset and stepping; ended (its status decided, the sinks not yet ended); finished
_NEW, _RUNNING, _ENDED, _FINISHED = "not reset", "running", "ended", "finished"
#: whether ``step`` takes the lean loop where it applies (``_lean_steps``); the tests turn it off to compare it with
#: the full loop, its plain reference
LEAN_LOOP = True
_DIVERGED = "the simulation diverged at t = {t:.4f} s (non-finite or unstable acceleration)"


class StepResult(NamedTuple):
    """What ``ClosedLoop.step`` returns: ``running`` whether the run goes on; ``status`` "running", "completed"
    (after the last step), "aborted" (a guard tripped, the law failed, or the step raised) or "interrupted"
    (``stop`` was requested); ``reason`` why it ended ("" while running or completed); ``steps`` the plant steps
    taken so far."""

    running: bool
    status: str
    reason: str
    steps: int


@dataclass(frozen=True)
class Observation:
    """The loop's signals at the last row written (``ClosedLoop.observe``; copies, sized by the robot's
    ``reduction.dims``: nz = 1 + n, ntau = 2 + n). Before the first step: t, zeta and zeta_dot of the initial
    state, the rest NaN.

    t s: the row's time (the state at t; tau acts over [t, t + dt)). steps: rows written.
    zeta, zeta_dot (nz,) m, rad and rates: the true reduced coordinates (``dims.zeta_names``).
    zeta_ref, zeta_ref_dot (nz,): the reference at t. lambda_h N: the true contact force (the engine's);
    lambda_h_measured N: the force the controller received (after the sensor model and faults; held between
    control steps); lambda_ref N: the desired force. tau_cmd (ntau,) N m [wheel_R, wheel_L, arm ...]: as
    commanded (the law's, plus the step's residual); tau (ntau,) N m: as applied (after the actuator faults and
    clipping). status: as ``StepResult.status``.
    """

    t: float
    steps: int
    status: str
    zeta: np.ndarray
    zeta_dot: np.ndarray
    zeta_ref: np.ndarray
    zeta_ref_dot: np.ndarray
    lambda_h: float
    lambda_h_measured: float
    lambda_ref: float
    tau_cmd: np.ndarray
    tau: np.ndarray


#: Observation's fields from the row's columns (``chunks.columns``)
_OBSERVED = {
    "zeta": "zeta", "zeta_dot": "zetad", "zeta_ref": "zeta_d", "zeta_ref_dot": "zeta_d1", "lambda_h": "lambda_h",
    "lambda_h_measured": "lambda_h_measured", "lambda_ref": "lambda_hd", "tau_cmd": "tau_cmd", "tau": "tau",
}  # fmt: skip


class ClosedLoop:
    """One run of the closed loop, driven step by step. The arguments are ``loop.run``'s (see there); they are
    checked here, and nothing else happens until ``reset``.

    ``step(n, residual)`` takes n plant steps as ``loop.run``'s loop does; ``observe()`` the signals of the last
    row; ``finish()`` ends the run (idempotent) and returns the Trajectory. Ending early: ``finish()`` before the
    run ended gives status "interrupted" with the reason "stopped by the caller ..." (an "interrupt" event), as a
    ``stop`` request would at the next step.

    An exception inside ``reset``'s first events or a step ends the run there as ``loop.run`` does: status
    "interrupted" (KeyboardInterrupt) or "aborted", reason ``Type: message``; the faults are closed and every
    sink's ``end`` is called; then it re-raises. ``finish()`` afterwards returns the Trajectory.
    Wall and CPU time (``Trajectory.wall_s``, ``cpu_s``) run from ``reset`` to ``finish``: a caller's own time
    between steps counts.
    """

    def __init__(
        self,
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
    ):
        dims = reduction.dims
        q0, qd0 = check_arguments(duration_s, decimation, lost_contact_timeout_s, chunk_rows, q0, qd0, dims.nq)
        dt = plant.timestep
        n = round(duration_s / dt)
        if not 1 <= n <= MAX_STEPS:
            raise InvalidParameterError("duration_s", duration_s, f"must be 1 to {MAX_STEPS:.0e} steps of {dt:g} s")
        self.plant, self.reduction, self.controller, self.reference = plant, reduction, controller, reference
        self.q0, self.qd0, self.dt, self.total_steps = q0, qd0, dt, n
        self._args = dict(
            disturbance=disturbance, sensors=sensors, seed=seed, decimation=decimation,
            lost_contact_timeout_s=lost_contact_timeout_s, events_at=events_at, progress=progress,
            sinks=tuple(sinks), keep_rows=keep_rows, chunk_rows=chunk_rows, saturation_hold_s=saturation_hold_s,
            faults=faults, warnings=tuple(warnings), hardware=hardware,
        )  # fmt: skip
        self.stop = stop if stop is not None else StopRequest()
        self._state = _NEW
        self._status, self._reason = "running", ""
        self._k = 0  # the next step
        self._law_error: UserLawError | None = None

    # --- what the caller reads ---------------------------------------------------------------------------------
    @property
    def running(self) -> bool:
        """Whether ``step`` may be called: reset, and the run not ended."""
        return self._state == _RUNNING

    @property
    def status(self) -> str:
        """The run's status: "running" until it ends, then "completed", "aborted" or "interrupted"."""
        return self._status

    @property
    def reason(self) -> str:
        """Why the run ended ("" while running or completed)."""
        return self._reason

    @property
    def steps(self) -> int:
        """Plant steps taken (rows written)."""
        return self._chunks.start + self._chunks.j if self._state != _NEW else 0

    def _result(self) -> StepResult:
        return StepResult(self._state == _RUNNING, self._status, self._reason, self.steps)

    # --- the run -----------------------------------------------------------------------------------------------
    def reset(self) -> StepResult:
        """Everything ``loop.run`` does before its first step: the Trajectory and the chunk buffer, the guards, the
        plant to (q0, qd0), the controller's reset, the sensors and the fault schedule, every sink's ``begin``, the
        clocks; then the warnings as "warning" events. A user's law whose ``reset`` failed ends the run here
        (status aborted, ``running`` false). Once per object (``LoopStateError`` after)."""
        if self._state != _NEW:
            raise LoopStateError("reset", self._state, "a ClosedLoop runs once: build another for another run")
        a = self._args
        plant, reduction, controller, reference = self.plant, self.reduction, self.controller, self.reference
        dims, dt, n, decimation = reduction.dims, self.dt, self.total_steps, a["decimation"]
        n_reports = controller.report_values.shape[0]
        traj = Trajectory(capacity=n, nq=plant.nq, dt=dt, keep_rows=a["keep_rows"], n_reports=n_reports, grow=True,
                          dims=dims)  # fmt: skip
        chunks = ChunkBuffer(
            nq=plant.nq, rows=min(a["chunk_rows"], n), sinks=(traj, *a["sinks"]), total_steps=n,
            progress=a["progress"], n_reports=n_reports, dims=dims,
        )  # fmt: skip
        lx = index_table(dims, plant.nq, n_reports, controller.report_layout)
        guards = Guards(lost_contact_timeout_s=a["lost_contact_timeout_s"], saturation_hold_s=a["saturation_hold_s"])
        plant.reset(self.q0, self.qd0)
        law_error: UserLawError | None = None
        if is_builtin(type(controller)):
            compute = controller.compute
            controller.reset()
        else:
            compute = guarded_compute(controller)
            try:
                guarded_reset(controller)
            except UserLawError as exc:
                law_error = exc

        # the step's flat arrays: the true measurement (``measurement``), the controller's input, the disturbance
        mo, m_size = measurement.layout(dims)
        mb = np.zeros(m_size)
        nq, nf = dims.nq, dims.n_floor
        true_m = Measurement(
            q=mb[mo["q"] : mo["q"] + nq], qd=mb[mo["qd"] : mo["qd"] + nq],
            wheel_normal=mb[mo["wheel_normal"] : mo["wheel_normal"] + nf],
            contact_pos=mb[mo["contact_pos"] : mo["contact_pos"] + 3],
        )  # fmt: skip
        m_inc, m_tilt, m_slip, m_sensed = (mo[k] for k in ("in_contact", "tilt", "slip", "lambda_sensed"))
        seed, faults = a["seed"], a["faults"]
        sens = Sensors(a["sensors"] or SensorModel(), seed, nq)
        fx = None
        if faults:
            fx = FaultSchedule(faults, plant=plant, dt=dt, actuators=dims.tau_names, seed=seed, law=controller)
        # the motors, encoders and force sensor (``hardware``), started below; with every model at its default none
        hardware = a["hardware"]
        hw_on = hardware is not None and not hardware.is_ideal
        self._hw = None
        ideal = sens.model.is_ideal and not (fx is not None and fx.senses) and not (hw_on and hardware.senses)
        # ideal sensors: the controller reads the measurement itself
        seen = true_m if ideal else Measurement(q=np.zeros(nq), qd=np.zeros(nq), wheel_normal=np.zeros(nf))
        x_fields = input_fields(dims)
        xo, x_size = offsets(x_fields)
        x = np.zeros(x_size)
        X_LAM, X_LAMD = xo["lambda_h"], xo["lambda_ref"]
        inp = ControlInput(**{name: x[xo[name] : xo[name] + n] for name, n in x_fields[2:]}, dt=decimation * dt)
        zq = dims.zeta_q
        # a plain Reference is evaluated inside the compiled step; a subclass through its evaluate method
        refp = reference.flat if type(reference) is Reference else np.zeros(0)
        disturbance = a["disturbance"]
        dp = disturbance_params(disturbance)
        f_dist = np.zeros(3)
        force = f_dist if dp[0] != DIST_NONE else f_dist[:0]
        self._tau = np.zeros(dims.ntau)  # the law's torque, held between control steps
        self._tau_cmd = np.zeros(dims.ntau)  # the law's plus a residual (``step``)
        rep, reports = controller.diag.w, controller.report_values
        F, tau_applied, qpos = chunks.F, plant.tau_applied, plant.qpos
        evaluate, emit = reduction.evaluate, chunks.emit
        mj_warnings = Capture()  # MuJoCo's warnings become events (mjwarnings), never MUJOCO_LOG.TXT
        # the locals ``step`` binds once per call
        self._bound = (
            plant, self.stop, a["events_at"], fx, decimation, mb, x, lx, refp, ideal, reference, inp, true_m, sens,
            seen, m_sensed, m_inc, m_tilt, m_slip, zq, X_LAM, X_LAMD, evaluate, compute, dp, disturbance, f_dist,
            force, controller, tau_applied, qpos, F, rep, reports, chunks, guards, emit, mj_warnings,
        )  # fmt: skip
        self._which = (plant, a["events_at"], fx, decimation, refp, ideal, emit, mj_warnings)  # what ``step`` reads
        self._traj, self._chunks, self._fx, self._lx, self._zq = traj, chunks, fx, lx, zq
        self._law_error = law_error

        chunks.begin(dt)
        # numba's compiles of the kernels' first calls, timed apart (a fresh cache's first run: seconds)
        self._compiling = numba_event.TimingListener()
        numba_event.register("numba:compile", self._compiling)
        self._t0, self._c0 = time.perf_counter(), time.process_time()  # CPU of every thread (a recorder's too)
        self._state = _RUNNING
        try:
            if hw_on:  # (inside: an exception from here on ends the run, finish() giving the plant's model back)
                self._hw = hardware.start(plant=plant, dims=dims, dt=dt, seed=seed, qd_offset=mo["qd"])
            for msg in a["warnings"]:
                emit(Event(plant.time, 0, "warning", msg))
            if law_error is not None:  # its reset failed: the run ends before its first step
                self._status, self._reason = "aborted", str(law_error)
                emit(Event(plant.time, 0, "abort", str(law_error)))
                self._state = _ENDED
        except BaseException as exc:
            self._raised(exc)
            raise
        return self._result()

    def step(self, n: int = 1, residual: np.ndarray | None = None) -> StepResult:
        """Take ``n`` plant steps (fewer if the run ends first), each as ``loop.run``'s loop body: the stop request,
        ``events_at``, the world faults, the measurement, the reference and the controller's input, the sensors,
        the law at control steps, the disturbance, the command's check, the actuator faults, the actuators, the
        row, the guards, the plant's advance, MuJoCo's warnings.

        residual (ntau,) N m [wheel_R, wheel_L, arm ...], or None: added at each of these n steps (control steps
        and the held ones between) to the law's torque, tau_cmd = tau_law + residual, before the command's
        finiteness check (a non-finite sum aborts the run), the actuator faults and the clipping to the actuators'
        ranges; the rows' ``tau_cmd`` is the sum. The law's own torque is not changed. None: bit for bit the
        loop without a residual.

        Returns the ``StepResult``; the run ended when ``running`` is false (then ``finish``). Raises
        ``LoopStateError`` before ``reset`` or after the run ended.
        """
        if self._state != _RUNNING:
            raise LoopStateError("step", self._state, "reset() it first" if self._state == _NEW else
                                 f"the run ended ({self._status}{': ' + self._reason if self._reason else ''}); "
                                 "call finish() for its Trajectory")  # fmt: skip
        if not (isinstance(n, int) and not isinstance(n, bool) and n >= 1):
            raise InvalidParameterError("n", n, "must be a whole number of plant steps >= 1")
        tau_cmd, res = self._tau_cmd, None
        if residual is not None:
            res = np.asarray(residual, dtype=float)
            if res.shape != tau_cmd.shape:
                raise InvalidParameterError("residual", residual, f"must be {tau_cmd.shape[0]} torques (N m)")
        plant, events_at, fx, decimation, refp, ideal, emit, mj_warnings = self._which
        tau, law_error, why = self._tau, None, None
        hw = self._hw
        k0 = self._k
        end = min(k0 + n, self.total_steps)
        k, t = k0, plant.time
        # the lean loop: the same data flow with every branch that cannot fire in this run taken out (no faults,
        # ideal sensors, no mid-run events, no residual, control at every step); its bits are the full loop's
        # (tests/test_stepper.py compares them)
        lean = LEAN_LOOP and fx is None and ideal and events_at is None and res is None
        lean = lean and decimation == 1 and refp.shape[0] > 0 and hw is None
        try:
            with mj_warnings:
                if lean:
                    k, t, tau, why, law_error = self._lean_steps(k0, end, tau)
                else:
                    k, t, tau, why, law_error = self._full_steps(k0, end, tau, res)
                if why is None and k == end:
                    if end == self.total_steps and self._status == "running":
                        self._status = "completed"
                elif why is not None:
                    self._status, self._reason = "aborted", why
                    emit(Event(t, k, "abort", why))
                    self._law_error = law_error
        except BaseException as exc:
            self._raised(exc)
            raise
        self._tau, self._k = tau, k
        if self._status != "running":
            self._state = _ENDED
        return self._result()

    def _lean_steps(self, k0: int, end: int, tau: np.ndarray):
        """Steps k0 .. end - 1 of a run without faults, sensor model, events, residual or decimation (see ``step``):
        ``_full_steps``'s body without its branches, each call's bound method and array looked up once. Returns
        (the next step, its time, the law's torque, an abort reason or None, the user law's error or None); a
        stop request sets the status itself."""
        (
            plant, stop, _, _, _, mb, x, lx, refp, _, _, inp, true_m, _, seen, _, _, _, _, _, X_LAM, X_LAMD, _,
            compute, dp, disturbance, f_dist, force, controller, tau_applied, qpos, F, rep, reports, chunks, guards,
            emit, mj_warnings,
        ) = self._bound  # fmt: skip
        measure_flat, actuate, advance = plant.measure_flat, plant.actuate, plant.advance
        # the reduction's first step inside the reference and input's call (``loop.reference_input_prepare``)
        evaluate_prepared = self.reduction.evaluate_prepared
        rix, qp, rw = self.reduction.prepare_buffers()
        q_seen, wheel_normal, item = seen.q, true_m.wheel_normal, x.item
        qd_seen = seen.qd
        dist_given = dp[0] == DIST_GIVEN
        # MuJoCo's plant, its actuate not overridden: the command's check, the actuators (``Plant.actuation``'s
        # arrays) and the row in one compiled call (``loop.actuate_and_row``); another plant: the three calls
        fused = isinstance(plant, Plant) and type(plant).actuate is Plant.actuate
        lo, hi, act, ctrl, xfrc, applied = plant.actuation() if fused else (None,) * 6
        k, t = k0, plant.time
        for k in range(k0, end):
            t = plant.time
            if stop.requested:
                self._status, self._reason = "interrupted", stop.reason
                emit(Event(t, k, "interrupt", stop.reason))
                return k, t, tau, None, None
            measure_flat(mb)
            reference_input_prepare(t, refp, mb, x, lx, rix, qp, rw)
            inp.t, inp.lambda_h, inp.lambda_ref = t, item(X_LAM), item(X_LAMD)
            try:
                inp.red = evaluate_prepared(q_seen)
                tau = compute(inp)
            except (MobmanError, ArithmeticError) as exc:  # a guard, or arithmetic on a wild state
                why = str(exc) if isinstance(exc, MobmanError) else f"{exc!r} at t = {t:g} s"
                return k, t, tau, why, exc if isinstance(exc, UserLawError) else None
            if dist_given:
                disturbance.force(t, f_dist)
            if fused:
                flags = actuate_and_row(tau, dp, f_dist, t, force, lo, hi, act, ctrl, xfrc, applied, F, chunks.j, mb,
                                        x, rep, qpos, reports, lx, q_seen, qd_seen)  # fmt: skip
            elif command_ok(tau, dp, f_dist, t):
                clipped = actuate(tau, force)
                flags = write_row(F, chunks.j, t, mb, x, tau, tau_applied, clipped, rep, qpos, reports, lx, q_seen,
                                  qd_seen)  # fmt: skip
            else:
                flags = -1
            if flags < 0:
                return k, t, tau, f"non-finite torque {tau.tolist()} from {controller.name} at t = {t:.4f} s", None
            if flags or not guards.quiet:
                events, tripped = guards.update(t, k, flags, wheel_normal)
                for ev in events:
                    emit(ev)
                if tripped is not None:
                    chunks.advance()  # this step's row is written
                    return k, t, tau, tripped, None
            ok = advance()
            if mj_warnings.messages:
                for msg in mj_warnings.drain():
                    emit(Event(t, k, "mujoco_warning", msg))
            chunks.advance()
            if not ok:
                return k, t, tau, _DIVERGED.format(t=t), None
        return end, t, tau, None, None

    def _full_steps(self, k0: int, end: int, tau: np.ndarray, res: np.ndarray | None):
        """Steps k0 .. end - 1, every branch of the loop's data flow (see ``step``); returns as ``_lean_steps``."""
        (
            plant, stop, events_at, fx, decimation, mb, x, lx, refp, ideal, reference, inp, true_m, sens, seen,
            m_sensed, m_inc, m_tilt, m_slip, zq, X_LAM, X_LAMD, evaluate, compute, dp, disturbance, f_dist, force,
            controller, tau_applied, qpos, F, rep, reports, chunks, guards, emit, mj_warnings,
        ) = self._bound  # fmt: skip
        tau_cmd, hw = self._tau_cmd, self._hw
        k, t = k0, plant.time
        for k in range(k0, end):
            t = plant.time
            if stop.requested:
                self._status, self._reason = "interrupted", stop.reason
                emit(Event(t, k, "interrupt", stop.reason))
                return k, t, tau, None, None
            if events_at is not None and (msg := events_at(t)):
                emit(Event(t, k, "payload_change", msg))
            if fx is not None:
                for ev in fx.world(t, k):
                    emit(ev)
            control = k % decimation == 0
            # measure; what the controller sees; the reference
            plant.measure_flat(mb)
            reference_and_input(t, refp, mb, x, ideal and control, lx)
            if not refp.shape[0]:
                x[X_LAMD] = reference.evaluate(t, inp.zeta_ref, inp.zeta_ref_dot, inp.zeta_ref_ddot)
            if not ideal:  # the sensors see the force sensor's reading
                true_m.lambda_h, true_m.in_contact = float(mb[m_sensed]), bool(mb[m_inc])
                true_m.tilt, true_m.slip = float(mb[m_tilt]), float(mb[m_slip])
                sens.sense(true_m, seen)
                if hw is not None and hw.senses:
                    hw.sense(k, t, seen)
                if fx is not None and (msg := fx.sense(t, seen)):
                    return k, t, tau, msg, None
                if control:
                    inp.zeta[:] = seen.q[zq]
                    inp.zeta_dot[:] = seen.qd[zq]
                    inp.q[:] = seen.q
                    inp.q_dot[:] = seen.qd
                    x[X_LAM] = seen.lambda_h
            # the law, on the nominal reduced dynamics at the sensed state
            if control:
                inp.t, inp.lambda_h, inp.lambda_ref = t, float(x[X_LAM]), float(x[X_LAMD])
                try:
                    inp.red = evaluate(seen.q, inp.zeta_dot)
                    tau = compute(inp)
                except (MobmanError, ArithmeticError) as exc:  # a guard, or arithmetic on a wild state
                    why = str(exc) if isinstance(exc, MobmanError) else f"{exc!r} at t = {t:g} s"
                    return k, t, tau, why, exc if isinstance(exc, UserLawError) else None
            # the disturbance and the actuators (the law's torque, plus the residual); the row
            if dp[0] == DIST_GIVEN:
                disturbance.force(t, f_dist)
            cmd = tau if res is None else np.add(tau, res, out=tau_cmd)
            if not command_ok(cmd, dp, f_dist, t):
                plus = "" if res is None else " plus the residual"
                why = f"non-finite torque {cmd.tolist()} from {controller.name}{plus} at t = {t:.4f} s"
                return k, t, tau, why, None
            tau_plant = cmd if fx is None else fx.actuate(t, cmd)  # the actuator faults
            if hw is not None:  # the motors (``hardware.motor``)
                tau_plant = hw.actuate(tau_plant, mb)
            clipped = (plant.actuate(tau_plant, force) or (fx is not None and fx.limited)
                       or (hw is not None and hw.limited))  # fmt: skip
            flags = write_row(F, chunks.j, t, mb, x, cmd, tau_applied, clipped, rep, qpos, reports, lx, seen.q,
                              seen.qd)  # fmt: skip
            # events and guards (nothing to do while all is quiet: nothing clipped, in contact, wheels down)
            if flags or not guards.quiet:
                events, tripped = guards.update(t, k, flags, true_m.wheel_normal)
                for ev in events:
                    emit(ev)
                if tripped is not None:
                    chunks.advance()  # this step's row is written
                    return k, t, tau, tripped, None
            ok = plant.advance()
            if mj_warnings.messages:
                for msg in mj_warnings.drain():
                    emit(Event(t, k, "mujoco_warning", msg))
            chunks.advance()
            if not ok:
                return k, t, tau, _DIVERGED.format(t=t), None
        return end, t, tau, None, None

    def _raised(self, exc: BaseException) -> None:
        """An exception inside the run: it ends as ``loop.run``'s did, the sinks ended (the caller re-raises)."""
        self._status = "interrupted" if isinstance(exc, KeyboardInterrupt) else "aborted"
        self._reason = f"{type(exc).__name__}: {exc}"
        self._state = _ENDED
        self.finish()

    def observe(self) -> Observation:
        """The signals of the last row written (``Observation``: copies, sized by the robot)."""
        if self._state == _NEW:
            raise LoopStateError("observe", self._state, "reset() it first")
        chunks, status = self._chunks, self._status
        written = chunks.start + chunks.j
        if written == 0:
            dims, zq = self.reduction.dims, self._zq
            nz, ntau = dims.nz, dims.ntau
            nan = np.full(nz, np.nan)
            return Observation(
                t=self.plant.time, steps=0, status=status, zeta=self.q0[zq].copy(), zeta_dot=self.qd0[zq].copy(),
                zeta_ref=nan, zeta_ref_dot=nan.copy(), lambda_h=np.nan, lambda_h_measured=np.nan,
                lambda_ref=np.nan, tau_cmd=np.full(ntau, np.nan), tau=np.full(ntau, np.nan),
            )  # fmt: skip
        # every chunk before the last is full: the last row is at (written - 1) mod rows of the flat chunk
        row = chunks.F[(written - 1) % chunks.rows]
        values = {}
        for name, col in _OBSERVED.items():
            o, shape = chunks.layout[col]
            values[name] = float(row[o]) if not shape else row[o : o + shape[0]].copy()
        return Observation(t=float(row[chunks.layout["t"][0]]), steps=written, status=status, **values)

    def finish(self) -> Trajectory:
        """End the run as ``loop.run`` does and return its Trajectory: the faults closed, every sink's ``end``
        called (``ChunkBuffer.end``: all of them even if one raises; the first exception is raised after), the
        wall and CPU time. Before the run ended: status "interrupted", reason "stopped by the caller ...", and an
        "interrupt" event first. Idempotent: a second call returns the same Trajectory and ends nothing again."""
        if self._state == _NEW:
            raise LoopStateError("finish", self._state, "reset() it first")
        traj = self._traj
        if self._state == _FINISHED:
            return traj
        was, self._state = self._state, _FINISHED
        try:
            if was == _RUNNING:
                self._status = "interrupted"
                self._reason = f"stopped by the caller after {self.steps} of {self.total_steps} steps"
                self._chunks.emit(Event(self.plant.time, self._k, "interrupt", self._reason))
        finally:
            if self._fx is not None:
                self._fx.close()
            if self._hw is not None:
                self._hw.close()
            self._chunks.end(self._status, self._reason)
            # the sinks' last writes and ends (a recorder's final send) are part of the run's cost
            traj.wall_s = time.perf_counter() - self._t0
            traj.cpu_s = time.process_time() - self._c0
            numba_event.unregister("numba:compile", self._compiling)
            traj.compile_s = self._compiling.duration if self._compiling.done else 0.0
            traj.law_error = self._law_error
        return traj
