"""A run's metrics (``metrics.json``), computed while it runs, and their JSON schema.

``MetricsSink`` is a loop sink: it folds each chunk of rows into running sums,
maxima and last values, so memory does not grow with the run. ``from_trajectory``
is the plain reference the tests compare it with. Everything sized by the robot comes from a
``dims.Dims`` (the run's robot's): the per-coordinate entries are keyed by
``dims.zeta_names`` (nz = 1 + n of them: the travel coordinate in m, then theta and the independent
arm joints in rad; ``y, theta, theta1`` on the seed's robot), the per-actuator ones by
``dims.tau_names`` (ntau = 2 + n: ``wheel_R, wheel_L`` and the arm's joints). Definitions
(e = zeta - zeta_d per zeta coordinate; "tail" is t >= the scenario's ``tail_start``, by
default the last half; dt is the plant's timestep):

- tracking.rms / max: sqrt(mean e^2) and max |e| over the run; tail_rms / tail_max: over the tail
  (null when the run ended before the tail). settling_time_s: the time after which |e| stays
  within the scenario's ``settle_band`` to the end (null if it is outside the band at the end).
- force: e_lambda = lambda_h - lambda_hd (N): tail_rms_error, tail_mean_error, tail_max_abs_error,
  max_abs_error (whole run, start-up included); sensor_rms_error, sensor_max_abs_error: of what the force
  sensor read against the contact force MuJoCo computes, lambda_sensed - lambda_h, over the run (N; 0 for the
  seed's robot, whose sensor is the contact itself; a wrist sensor's inertial term, ``plant.py``).
- slip.max_lateral_speed: max |lateral speed of the axle centre| (m/s).
- contact.losses: times the tip left the surface; lost_time_s: rows out of contact times dt.
- effort: integral_tau_sq: sum over actuators of the integral of tau^2 dt (N^2 m^2 s), also per
  actuator; max_abs_tau per actuator (N m); saturated_time_s: time with a clipped torque.
- chattering.tau_total_variation_per_s: per actuator, sum |tau[k+1] - tau[k]| over the simulated
  time (N m/s).
- adaptation: final c_hat (null for laws without estimates) and delta.
- faults: one entry per fault of the scenario (kind, window, peak error, recovery time, survival), computed by
  its own sink, ``faults.FaultMetrics`` (definitions in ``faults/metrics.py``); empty without faults.
- timing: wall_s of the loop (its sinks included), cpu_s (every thread of the process), compile_s the part of
  wall_s numba spent compiling kernels (a fresh install's first run; 0 once its cache holds them: ``mobman warmup``),
  real_time_factor = simulated s / (wall s - compile s), us_per_step = (wall s - compile s) / steps.
- provenance: what replays the run and what it ran with (the saved scenario and its hash, the law's source and
  hash, versions, git commit, CPU, seed, command line): ``PROVENANCE_SCHEMA``, gathered by ``provenance.gather``
  (whose docstring defines each field). Not a metric: the baselines ignore it.

status is "completed", "aborted" (a guard tripped, or the run raised) or "interrupted" (SIGINT, SIGTERM);
reason says which. Every number in the file is finite: a metric that came out infinite or NaN (a huge
set-point or payload can overflow a sum) is written as null, and ``nonfinite`` maps its dotted path to
the reason ("+inf", "-inf", "nan"); ``finalize`` does that, so writing never fails on a number.

The JSON schema is built per robot (``schema(dims)``, once per ``Dims``; ``GENERIC_SCHEMA`` is the shape every
robot's shares), and so is its validator (``validate(metrics, dims)``).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from mobman_mj.dims import Dims
from mobman_mj.errors import InvalidParameterError
from mobman_mj.plant_interface import ENGINES

#: a run's outcome in metrics.json
STATUSES = ("completed", "aborted", "interrupted")

#: a metric: a number, or null where it is undefined (see the module docstring) or non-finite (``nonfinite``)
_NUM = {"type": ["number", "null"]}
_NUM_OR_NULL = _NUM
_REQ = {"type": "number"}  # the run's settings and timing, always numbers


def _per(names, value=_NUM) -> dict:
    return {
        "type": "object",
        "properties": {n: value for n in names},
        "required": list(names),
        "additionalProperties": False,
    }


def _obj(props: dict, required=None) -> dict:
    return {"type": "object", "properties": props, "required": list(required or props), "additionalProperties": False}


#: metrics.json's format version: 2 added ``provenance`` (required)
SCHEMA_VERSION = 2

_STR = {"type": "string"}
_STR_OR_NULL = {"type": ["string", "null"]}
_SHA256 = {"type": "string", "pattern": "^[0-9a-f]{64}$"}
_SHA256_OR_NULL = {"anyOf": [_SHA256, {"type": "null"}]}

#: the ``provenance`` section (``provenance.py`` gathers it and documents each field)
PROVENANCE_SCHEMA: dict[str, Any] = _obj(
    {
        "scenario": _obj({"file": _STR_OR_NULL, "sha256": _SHA256, "source": _STR}),
        "law": _obj(
            {
                "spec": _STR,
                "name": _STR,
                "kind": {"enum": ["builtin", "entry_point", "module", "file"]},
                "module": _STR_OR_NULL,
                "file": _STR_OR_NULL,
                "sha256": _SHA256_OR_NULL,
            }
        ),
        "mobman_mj": _obj(
            {
                "version": _STR,
                "git_commit": {"anyOf": [{"type": "string", "pattern": "^[0-9a-f]{40}$"}, {"type": "null"}]},
                "git_dirty": {"type": ["boolean", "null"]},
            }
        ),
        "versions": _obj({k: _STR for k in ("mujoco", "pin", "numpy", "numba", "rerun", "python")}),
        "cpu": _obj({"model": _STR, "flags": _STR}),
        "seed": {"type": "integer", "minimum": 0},
        "command": _obj(
            {"entry": {"enum": ["cli", "library"]}, "argv": {"type": "array", "items": _STR}, "call": _STR}
        ),
    }
)


def schema(dims: Dims) -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of metrics.json for a robot of ``dims``: its per-coordinate objects take
    exactly ``dims.zeta_names``, its per-actuator ones exactly ``dims.tau_names``. Built once per ``dims`` (the
    same object on every call: do not modify it)."""
    return _schema(dims)


@functools.cache
def _schema(dims: Dims) -> dict[str, Any]:
    zeta, actuators = list(dims.zeta_names), list(dims.tau_names)
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "mobman-mj run metrics",
        **_obj(
            {
                "schema_version": {"const": SCHEMA_VERSION},
                "status": {"enum": list(STATUSES)},
                "reason": {"type": "string"},
                "scenario": {"type": "string"},
                "scenario_file": {"type": "string"},
                "controller": {"type": "string"},
                "plant": {"enum": list(ENGINES)},
                "seed": {"type": "integer", "minimum": 0},
                "versions": _obj({k: {"type": "string"} for k in ("mobman_mj", "mujoco", "pin", "numpy", "python")}),
                "determinism": _obj({k: {"type": "string"} for k in ("mujoco", "machine", "cpu_flags", "blas")}),
                "provenance": PROVENANCE_SCHEMA,
                "run": _obj(
                    {
                        "duration_s": _REQ,
                        "simulated_s": _REQ,
                        "timestep_s": _REQ,
                        "steps": {"type": "integer"},
                        "tail_start_s": _REQ,
                    }
                ),
                "tracking": _obj(
                    {
                        "rms": _per(zeta),
                        "max": _per(zeta),
                        "tail_rms": _per(zeta, _NUM_OR_NULL),
                        "tail_max": _per(zeta, _NUM_OR_NULL),
                        "settling_time_s": _per(zeta, _NUM_OR_NULL),
                    }
                ),
                "force": _obj(
                    {k: _NUM_OR_NULL for k in ("tail_rms_error", "tail_mean_error", "tail_max_abs_error")}
                    | {"max_abs_error": _NUM, "sensor_rms_error": _NUM, "sensor_max_abs_error": _NUM}
                ),
                "slip": _obj({"max_lateral_speed": _NUM}),
                "contact": _obj({"losses": {"type": "integer", "minimum": 0}, "lost_time_s": _NUM}),
                "effort": _obj(
                    {
                        "integral_tau_sq": _NUM,
                        "integral_tau_sq_per_actuator": _per(actuators),
                        "max_abs_tau": _per(actuators),
                        "saturated_time_s": _NUM,
                    }
                ),
                "chattering": _obj({"tau_total_variation_per_s": _per(actuators)}),
                "adaptation": _obj({"c_hat": {"type": ["array", "null"], "items": _NUM}, "delta": _NUM_OR_NULL}),
                "events": {"type": "object", "additionalProperties": {"type": "integer"}},
                "faults": {  # one entry per [[faults]] entry of the scenario (faults/metrics.py defines each field)
                    "type": "array",
                    "items": _obj(
                        {
                            "index": {"type": "integer", "minimum": 0},
                            "kind": {"type": "string"},
                            "start_s": _REQ,
                            "end_s": _NUM_OR_NULL,
                            "started": {"type": "boolean"},
                            "peak_error": _per(zeta, _NUM_OR_NULL),
                            "peak_force_error_n": _NUM_OR_NULL,
                            "recovery_time_s": _NUM_OR_NULL,
                            "survived": {"type": "boolean"},
                        }
                    ),
                },
                "timing": _obj(
                    {"wall_s": _REQ, "cpu_s": _REQ, "compile_s": _REQ, "real_time_factor": _REQ, "us_per_step": _REQ},
                    required=("wall_s", "cpu_s", "real_time_factor", "us_per_step"),  # compile_s since issue 23
                ),
                "nonfinite": {"type": "object", "additionalProperties": {"enum": ["+inf", "-inf", "nan"]}},
            },
            required=[
                "schema_version",
                "status",
                "reason",
                "scenario",
                "controller",
                "plant",
                "seed",
                "versions",
                "determinism",
                "provenance",
                "run",
                "tracking",
                "force",
                "slip",
                "contact",
                "effort",
                "chattering",
                "adaptation",
                "events",
                "faults",
                "timing",
            ],
        ),
    }


#: JSON Schema of metrics.json for the seed's 2-link robot
#: the schema's shape that every robot's shares (which entries are lists, tables, numbers), keyed for a robot of one
#: arm joint: what reading a document needs without knowing its robot (``sweep.results.flatten``)
GENERIC_SCHEMA: dict[str, Any] = schema(Dims(arm=("a1",), dependent=0))


def _num(x: float) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


def zeta_names_of(metrics: Mapping[str, Any]) -> tuple[str, ...]:
    """The zeta coordinates a metrics document (or ``MetricsSink.result()``) is keyed by, in order: its robot's
    ``dims.zeta_names``."""
    return tuple(metrics["tracking"]["tail_rms"])


def units_note(names: Sequence[str], units: Sequence[str] | None = None) -> str:
    """ "y in m, theta and theta1 in rad": the unit of each zeta coordinate of ``names``, grouped. units: one per
    name; by default ``dims.Dims.zeta_units``' rule, the first (the platform's travel, eta_1) in m, the rest in
    rad."""
    units = list(units) if units is not None else ["m", *("rad",) * (len(names) - 1)]
    groups: dict[str, list[str]] = {}
    for n, u in zip(names, units, strict=True):
        groups.setdefault(u, []).append(n)

    def listed(ns: list[str]) -> str:
        return ns[0] if len(ns) == 1 else f"{', '.join(ns[:-1])} and {ns[-1]}"

    return ", ".join(f"{listed(ns)} in {u}" for u, ns in groups.items())


def settle_band_of(settle_band: Any, dims: Dims) -> np.ndarray:
    """``settle_band`` as a float array (nz,), one entry per zeta coordinate of ``dims`` (m, rad); an
    ``InvalidParameterError`` for another length."""
    band = np.asarray(settle_band, dtype=float)
    if band.shape != (dims.nz,):
        raise InvalidParameterError(
            "settle_band", settle_band, f"needs one entry per zeta coordinate ({', '.join(dims.zeta_names)})"
        )
    return band


class MetricsSink:
    """Streaming metrics of one run (a loop sink). ``result()`` gives the numeric sections of metrics.json.

    tail_start_s: the tail's start (s). settle_band: (nz,) the band of |e| per zeta coordinate (m, rad) within
    which it counts as settled. dims: the robot's sizes and names (the rows' zeta columns are (m, nz), tau
    (m, ntau)); the seed's 2-link robot by default.
    """

    def __init__(self, *, tail_start_s: float, settle_band: Any, dims: Dims):
        nz, nt = dims.nz, dims.ntau
        self.dims = dims
        self._widths = (("zeta", dims.zeta_names), ("zeta_d", dims.zeta_names), ("tau", dims.tau_names))
        self.tail_start = float(tail_start_s)
        self.band = settle_band_of(settle_band, dims)
        self.dt = 0.0
        self.n = 0
        self.n_tail = 0
        self.sum_e2 = np.zeros(nz)
        self.max_e = np.zeros(nz)
        self.sum_e2_tail = np.zeros(nz)
        self.max_e_tail = np.zeros(nz)
        self.last_out = np.full(nz, -np.inf)  # last time |e| was outside the band
        self.sum_el_tail = 0.0
        self.sum_el2_tail = 0.0
        self.max_el_tail = 0.0
        self.max_el = 0.0
        self.sum_sensor2 = 0.0  # of lambda_sensed - lambda_h
        self.max_sensor = 0.0
        self.max_slip = 0.0
        self.losses = 0
        self.lost_rows = 0
        self.sum_tau2 = np.zeros(nt)
        self.max_tau = np.zeros(nt)
        self.sat_rows = 0
        self.tv = np.zeros(nt)
        self.prev_tau: np.ndarray | None = None
        self.t_first = math.nan
        self.t_last = math.nan
        self.c_hat = np.full(5, np.nan)
        self.delta = math.nan
        self.events: dict[str, int] = {}
        self.status, self.reason = "running", ""  # as the loop ended the run

    def begin(self, *, dt: float, total_steps: int) -> None:
        self.dt = dt

    def write(self, rows: Mapping[str, np.ndarray], start: int) -> None:
        """Fold rows ``start ..`` in: ``rows[c]`` (m, *chunks.columns(dims)[c]) of t, zeta, zeta_d, e_lambda, slip,
        in_contact, tau, saturated, c_hat, delta."""
        for c, names in self._widths:
            if np.shape(rows[c])[1:] != (len(names),):
                raise InvalidParameterError(
                    f"rows[{c!r}] shape", np.shape(rows[c]), f"must be (rows, {len(names)}): {', '.join(names)}"
                )
        with np.errstate(over="ignore", invalid="ignore"):  # an overflow is a metric of inf (finalize: null)
            self._fold(rows)

    def _fold(self, rows: Mapping[str, np.ndarray]) -> None:
        t = rows["t"]
        m = t.shape[0]
        if m == 0:
            return
        if self.n == 0:
            self.t_first = float(t[0])
        e = rows["zeta"] - rows["zeta_d"]
        a = np.abs(e)
        self.sum_e2 += (e * e).sum(axis=0)
        np.maximum(self.max_e, a.max(axis=0), out=self.max_e)
        tail = t >= self.tail_start
        if tail.any():
            et, at = e[tail], a[tail]
            self.n_tail += et.shape[0]
            self.sum_e2_tail += (et * et).sum(axis=0)
            np.maximum(self.max_e_tail, at.max(axis=0), out=self.max_e_tail)
            el = rows["e_lambda"][tail]
            self.sum_el_tail += float(el.sum())
            self.sum_el2_tail += float((el * el).sum())
            self.max_el_tail = max(self.max_el_tail, float(np.abs(el).max()))
        out = a > self.band
        for i in range(out.shape[1]):
            idx = np.flatnonzero(out[:, i])
            if idx.size:
                self.last_out[i] = t[idx[-1]]
        self.max_el = max(self.max_el, float(np.abs(rows["e_lambda"]).max()))
        es = rows["lambda_sensed"] - rows["lambda_h"]
        self.sum_sensor2 += float((es * es).sum())
        self.max_sensor = max(self.max_sensor, float(np.abs(es).max()))
        self.max_slip = max(self.max_slip, float(np.abs(rows["slip"]).max()))
        self.lost_rows += int(m - np.count_nonzero(rows["in_contact"]))
        tau = rows["tau"]
        self.sum_tau2 += (tau * tau).sum(axis=0)
        np.maximum(self.max_tau, np.abs(tau).max(axis=0), out=self.max_tau)
        self.sat_rows += int(np.count_nonzero(rows["saturated"]))
        if self.prev_tau is not None:
            self.tv += np.abs(tau[0] - self.prev_tau)
        self.tv += np.abs(np.diff(tau, axis=0)).sum(axis=0)
        self.prev_tau = tau[-1].copy()
        self.c_hat = rows["c_hat"][-1].copy()
        self.delta = float(rows["delta"][-1])
        self.t_last = float(t[-1])
        self.n += m

    def event(self, event) -> None:
        self.events[event.kind] = self.events.get(event.kind, 0) + 1
        if event.kind == "contact_lost":
            self.losses += 1

    def end(self, *, status: str, reason: str) -> None:
        self.status, self.reason = status, reason

    def result(self) -> dict[str, Any]:
        """The sections tracking, force, slip, contact, effort, chattering, adaptation, events."""
        n, nt, dt = max(self.n, 1), self.n_tail, self.dt
        zeta, actuators = self.dims.zeta_names, self.dims.tau_names
        has_tail = nt > 0
        rms = np.sqrt(self.sum_e2 / n)
        trms = np.sqrt(self.sum_e2_tail / nt) if has_tail else np.full(len(zeta), np.nan)
        tmax = self.max_e_tail if has_tail else np.full(len(zeta), np.nan)
        settle = []
        for i in range(len(zeta)):
            if self.n == 0:
                settle.append(None)
            elif self.last_out[i] == -np.inf:
                settle.append(0.0)
            elif self.last_out[i] >= self.t_last:
                settle.append(None)
            else:
                settle.append(float(self.last_out[i] + dt))
        span = (self.t_last - self.t_first) if self.n > 1 else math.nan
        tv = self.tv / span if self.n > 1 and span > 0 else np.zeros(len(actuators))
        c_final = None if np.isnan(self.c_hat).all() else [float(x) for x in self.c_hat]
        return {
            "tracking": {
                "rms": dict(zip(zeta, map(float, rms), strict=True)),
                "max": dict(zip(zeta, map(float, self.max_e), strict=True)),
                "tail_rms": dict(zip(zeta, map(_num, trms), strict=True)),
                "tail_max": dict(zip(zeta, map(_num, tmax), strict=True)),
                "settling_time_s": dict(zip(zeta, settle, strict=True)),
            },
            "force": {
                "tail_rms_error": math.sqrt(self.sum_el2_tail / nt) if has_tail else None,
                "tail_mean_error": self.sum_el_tail / nt if has_tail else None,
                "tail_max_abs_error": self.max_el_tail if has_tail else None,
                "max_abs_error": self.max_el,
                "sensor_rms_error": math.sqrt(self.sum_sensor2 / self.n) if self.n else 0.0,
                "sensor_max_abs_error": self.max_sensor,
            },
            "slip": {"max_lateral_speed": self.max_slip},
            "contact": {"losses": self.losses, "lost_time_s": self.lost_rows * dt},
            "effort": {
                "integral_tau_sq": float(self.sum_tau2.sum() * dt),
                "integral_tau_sq_per_actuator": dict(zip(actuators, map(float, self.sum_tau2 * dt), strict=True)),
                "max_abs_tau": dict(zip(actuators, map(float, self.max_tau), strict=True)),
                "saturated_time_s": self.sat_rows * dt,
            },
            "chattering": {"tau_total_variation_per_s": dict(zip(actuators, map(float, tv), strict=True))},
            "adaptation": {"c_hat": c_final, "delta": _num(self.delta)},
            "events": dict(sorted(self.events.items())),
        }


def from_trajectory(traj, *, tail_start_s: float, settle_band, dims: Dims) -> dict[str, Any]:
    """The same sections from a whole Trajectory (its columns over every row, shapes of ``chunks.columns(dims)``),
    written plainly (the reference for the tests)."""
    zeta, actuators = dims.zeta_names, dims.tau_names
    t, dt = traj.t, traj.dt
    e = traj.zeta - traj.zeta_d
    a = np.abs(e)
    tail = t >= tail_start_s
    el = traj.e_lambda
    band = settle_band_of(settle_band, dims)
    settle = []
    for i in range(len(zeta)):
        out = np.flatnonzero(a[:, i] > band[i])
        if out.size == 0:
            settle.append(0.0)
        elif out[-1] == len(t) - 1:
            settle.append(None)
        else:
            settle.append(float(t[out[-1]] + dt))
    tau = traj.tau
    span = t[-1] - t[0]
    has_tail = bool(tail.any())
    nan3 = [None] * len(zeta)
    c = traj.c_hat[-1]
    events: dict[str, int] = {}
    for ev in traj.events:
        events[ev.kind] = events.get(ev.kind, 0) + 1
    return {
        "tracking": {
            "rms": dict(zip(zeta, np.sqrt((e**2).mean(axis=0)).tolist(), strict=True)),
            "max": dict(zip(zeta, a.max(axis=0).tolist(), strict=True)),
            "tail_rms": dict(
                zip(zeta, np.sqrt((e[tail] ** 2).mean(axis=0)).tolist() if has_tail else nan3, strict=True)
            ),
            "tail_max": dict(zip(zeta, a[tail].max(axis=0).tolist() if has_tail else nan3, strict=True)),
            "settling_time_s": dict(zip(zeta, settle, strict=True)),
        },
        "force": {
            "tail_rms_error": float(np.sqrt((el[tail] ** 2).mean())) if has_tail else None,
            "tail_mean_error": float(el[tail].mean()) if has_tail else None,
            "tail_max_abs_error": float(np.abs(el[tail]).max()) if has_tail else None,
            "max_abs_error": float(np.abs(el).max()),
            "sensor_rms_error": float(np.sqrt(((traj.lambda_sensed - traj.lambda_h) ** 2).mean())),
            "sensor_max_abs_error": float(np.abs(traj.lambda_sensed - traj.lambda_h).max()),
        },
        "slip": {"max_lateral_speed": float(np.abs(traj.slip).max())},
        "contact": {
            "losses": sum(ev.kind == "contact_lost" for ev in traj.events),
            "lost_time_s": float((~traj.in_contact).sum() * dt),
        },
        "effort": {
            "integral_tau_sq": float((tau**2).sum() * dt),
            "integral_tau_sq_per_actuator": dict(zip(actuators, ((tau**2).sum(axis=0) * dt).tolist(), strict=True)),
            "max_abs_tau": dict(zip(actuators, np.abs(tau).max(axis=0).tolist(), strict=True)),
            "saturated_time_s": float(traj.saturated.sum() * dt),
        },
        "chattering": {
            "tau_total_variation_per_s": dict(
                zip(actuators, (np.abs(np.diff(tau, axis=0)).sum(axis=0) / span).tolist(), strict=True)
            )
        },
        "adaptation": {
            "c_hat": None if np.isnan(c).all() else c.tolist(),
            "delta": None if np.isnan(traj.delta[-1]) else float(traj.delta[-1]),
        },
        "events": dict(sorted(events.items())),
    }


def finalize(metrics: dict[str, Any]) -> dict[str, Any]:
    """``metrics`` with every non-finite number (a float, or a NumPy scalar) replaced by null, its dotted path and
    why in ``metrics["nonfinite"]`` (set only when there is one); NumPy scalars become Python numbers."""
    reasons: dict[str, str] = {}

    def clean(x: Any, path: str) -> Any:
        if isinstance(x, Mapping):
            return {k: clean(v, f"{path}.{k}" if path else str(k)) for k, v in x.items()}
        if isinstance(x, (list, tuple)):
            return [clean(v, f"{path}[{i}]") for i, v in enumerate(x)]
        if isinstance(x, (bool, np.bool_)):
            return bool(x)
        if isinstance(x, (int, np.integer)):
            return int(x)
        if isinstance(x, (float, np.floating)):
            if math.isfinite(x):
                return float(x)
            reasons[path] = "nan" if math.isnan(x) else ("+inf" if x > 0 else "-inf")
            return None
        return x

    out = clean({k: v for k, v in metrics.items() if k != "nonfinite"}, "")
    if reasons:
        out["nonfinite"] = dict(sorted({**metrics.get("nonfinite", {}), **reasons}.items()))
    return out


@functools.cache
def _validator(dims: Dims) -> Any:
    """``schema(dims)``'s validator, built once per robot. The schema itself is not checked here: it is this
    module's code, not input, and checking it against the draft's metaschema (``check_schema``, 70 ms, more than a
    short run's loop, every process) is what ``tests/test_metrics.py`` does for each robot instead."""
    import jsonschema

    sch = schema(dims)
    return jsonschema.validators.validator_for(sch)(sch)


def validate(metrics: Mapping[str, Any], dims: Dims) -> None:
    """Raise ``jsonschema.ValidationError`` if ``metrics`` does not follow ``schema(dims)`` (the robot's zeta and
    actuator names, exactly; numbers must be finite, and each path in ``nonfinite`` must hold null)."""
    import jsonschema

    error = jsonschema.exceptions.best_match(_validator(dims).iter_errors(metrics))
    if error is not None:
        raise error
    for path in metrics.get("nonfinite", {}):
        node: Any = metrics
        try:
            for part in path.replace("[", ".[").split("."):
                node = node[int(part[1:-1])] if part.startswith("[") else node[part]
        except (KeyError, IndexError, TypeError, ValueError):
            raise jsonschema.ValidationError(f"nonfinite names {path!r}, which is not in the metrics") from None
        if node is not None:
            raise jsonschema.ValidationError(f"nonfinite names {path!r}, which holds {node!r}, not null")

    def finite(x, path="") -> None:
        if isinstance(x, float) and not math.isfinite(x):
            raise jsonschema.ValidationError(f"{path}: non-finite number {x}")
        if isinstance(x, Mapping):
            for k, v in x.items():
                finite(v, f"{path}.{k}")
        elif isinstance(x, list):
            for i, v in enumerate(x):
                finite(v, f"{path}[{i}]")

    finite(metrics)
