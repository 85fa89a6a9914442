"""What every fault is: a frozen dataclass of parameters declared once (unit, range, meaning), a time window,
and a category that says where it acts.

A fault kind is one class: a subclass of ``ActuatorFault``, ``SensorFault`` or ``PlantFault`` with a ``kind``
name, a one-line ``summary`` and its parameters as ``param(...)`` fields; the registry (``registry.BUILTIN``)
lists it. Its parameters are validated on construction (type, length, range, finite; strings from a fixed set),
each error an ``InvalidParameterError`` naming the parameter, so that a scenario can say ``faults[2].gain``.

Every fault has ``start_s`` (s, >= 0, required) and ``end_s`` (s, > start_s; none: to the end of the run), except
the instantaneous kinds (``duration_param``: the window is ``start_s`` to ``start_s`` plus that parameter; a
payload drop: a single step), which refuse ``end_s``. The loop sees a fault only through its window in whole
plant steps (``window_steps``) and the category's hook:

- ``ActuatorFault.actuate(st, t, tau)``: what the plant receives, in place on ``tau`` (4,) N m (the rows keep
  the commanded torque as ``tau_cmd``); returns whether it limited a torque (counted as saturation);
- ``SensorFault.sense(st, t, seen)``: what the controller sees, in place on the sensed ``Measurement`` (the
  plant and the rows' true measurement are untouched);
- ``PlantFault.act(st, t, plant)``: the world, through the plant's public methods, every step of the window.

``begin``/``finish`` are called at the window's first step and after its last. A fault keeps its run-time state
in ``st`` (a ``FaultState``, one per fault and run), never in itself, so one scenario's faults run any number of
times.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from mobman_mj import limits
from mobman_mj.errors import InvalidParameterError

ACTUATOR, SENSOR, PLANT = "actuator", "sensor", "plant"
#: the latest a fault's window may start or end (s): the longest run there can be
MAX_TIME_S = limits.MAX_STEPS * limits.MAX_TIMESTEP_S
#: the seed's 2-link robot's actuated joints, in the order of tau (N m); a described robot's are its
#: ``dims.Dims.tau_names`` (the wheels, then its arm's coordinates), given to each fault as ``FaultState.actuators``
ACTUATORS = ("wheel_R", "wheel_L", "theta1", "theta2")


def param(
    default: Any = dataclasses.MISSING,
    *,
    unit: str,
    doc: str,
    minimum: float | None = None,
    maximum: float | None = None,
    strict: bool = False,
    strict_max: bool = False,
    length: int | None = None,
    choices: tuple[str, ...] | None = None,
    names: str = "",
    whole: bool = False,
) -> Any:
    """A fault parameter: its ``default`` (none: required), ``unit``, a one-line ``doc``; for numbers a range
    (``minimum``/``maximum``, ``strict``/``strict_max`` exclude the bound itself), ``whole`` for a count,
    ``length`` for a vector of that many; ``choices`` for a string from a fixed set; ``names`` for a string naming one
    of the robot's parts of that kind ("actuator": checked against the robot in ``check_robot``); a bool default: a
    switch."""
    meta = {
        "unit": unit, "doc": doc, "minimum": minimum, "maximum": maximum, "strict": strict, "strict_max": strict_max,
        "length": length, "choices": choices, "names": names, "whole": whole,
    }  # fmt: skip
    return field(default=default, metadata={"param": meta})


def _is_number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _number(name: str, value: Any, x: Any, m: dict[str, Any]) -> float | int:
    if not _is_number(x):
        raise InvalidParameterError(name, value, "must be a number (not a string or a boolean)")
    try:
        finite = math.isfinite(x)
    except OverflowError:  # an integer too large for a float
        finite = False
    if not finite:
        raise InvalidParameterError(name, value, "must be finite")
    if m["whole"] and not (isinstance(x, int) or float(x).is_integer()):
        raise InvalidParameterError(name, value, "must be a whole number")
    lo, hi = m["minimum"], m["maximum"]
    if lo is not None and (x < lo or (m["strict"] and x == lo)):
        op = ">" if m["strict"] else ">="
        raise InvalidParameterError(name, value, f"must be {op} {lo:g} {m['unit']}".rstrip())
    if hi is not None and (x > hi or (m["strict_max"] and x == hi)):
        op = "<" if m["strict_max"] else "<="
        raise InvalidParameterError(name, value, f"must be {op} {hi:g} {m['unit']}".rstrip())
    return int(x) if m["whole"] else float(x)


def _convert(name: str, value: Any, f: dataclasses.Field) -> Any:
    m = f.metadata["param"]
    if m["choices"] is not None:
        if not isinstance(value, str) or value not in m["choices"]:
            raise InvalidParameterError(name, value, f"must be one of {', '.join(m['choices'])}")
        return value
    if m["names"]:
        if not isinstance(value, str) or not value:
            raise InvalidParameterError(name, value, f"must name one of the robot's {m['names']}s (a string)")
        return value
    if isinstance(f.default, bool):
        if not isinstance(value, bool):
            raise InvalidParameterError(name, value, "must be true or false")
        return value
    n = m["length"]
    if n is None:
        return _number(name, value, value, m)
    if not isinstance(value, (list, tuple)) or len(value) != n:
        raise InvalidParameterError(name, value, f"must be a list of {n} numbers ({m['unit']})")
    return tuple(_number(name, value, x, m) for x in value)


def tag(index: int) -> str:
    """The name part that the scene geometry of fault ``index`` carries (``PlantFault.edit_spec``)."""
    return f"f{index}"


class FaultState:
    """One fault's run-time state in one run: its index in the scenario's list, the plant step ``dt`` (s), the
    names of the robot's actuators in the order of tau (``dims.Dims.tau_names``), its own random generator (seeded
    from the run's seed and the index), and whatever the fault keeps (attributes)."""

    def __init__(self, index: int, dt: float, seed: int, actuators: tuple[str, ...]):
        self.index, self.dt, self.actuators = index, dt, tuple(actuators)
        self.tag = tag(index)
        self.rng = np.random.Generator(np.random.PCG64([seed, index]))
        self.start_t = 0.0


@dataclass(frozen=True, kw_only=True)
class Fault:
    """A fault's window (the parameters every kind has); see the module docstring."""

    kind: ClassVar[str] = ""
    category: ClassVar[str] = ""
    summary: ClassVar[str] = ""
    #: the parameters of a small instance (besides start_s, end_s): for the tests and ``mobman list --faults``
    example: ClassVar[dict[str, Any]] = {}
    #: the name of the parameter that sets an instantaneous kind's window (the kind refuses end_s); None: end_s
    duration_param: ClassVar[str | None] = None
    #: an instantaneous kind without duration (one step, such as a payload drop)
    one_step: ClassVar[bool] = False
    #: the fault swaps the surface's geometry in (``Plant.use_surface``): one such fault per scenario
    replaces_surface: ClassVar[bool] = False
    #: whether a described robot's plant (``plant.Plant``) has what this kind acts through
    on_described_robots: ClassVar[bool] = True

    start_s: float = param(unit="s", doc="when the fault starts", minimum=0.0, maximum=MAX_TIME_S)
    end_s: float | None = field(default=None, metadata={"param": None})

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            if f.metadata.get("param"):
                object.__setattr__(self, f.name, _convert(f.name, getattr(self, f.name), f))
        if self.end_s is not None:
            if self.duration_param is not None or self.one_step:
                why = f"the window is set by {self.duration_param}" if self.duration_param else "it acts at one step"
                raise InvalidParameterError("end_s", self.end_s, f"{self.kind} has no end_s: {why}")
            end = _number("end_s", self.end_s, self.end_s, {**_END_META, "minimum": self.start_s})
            object.__setattr__(self, "end_s", end)

    # --- the table of a scenario file ------------------------------------------------------------------------
    @classmethod
    def params(cls) -> tuple[dataclasses.Field, ...]:
        """The kind's parameters after start_s and end_s (the keys of its ``[[faults]]`` table)."""
        return tuple(f for f in dataclasses.fields(cls) if f.metadata.get("param") and f.name != "start_s")

    @classmethod
    def keys(cls) -> tuple[str, ...]:
        extra = () if (cls.duration_param or cls.one_step) else ("end_s",)
        return ("kind", "start_s", *extra, *(f.name for f in cls.params()))

    @classmethod
    def describe(cls) -> list[str]:
        """One line per parameter: ``key = default  [unit, range]  doc`` (``mobman list --faults``)."""
        lines = [f"start_s  [s, >= 0, <= {MAX_TIME_S:g}, required]  when the fault starts"]
        if "end_s" in cls.keys():
            lines.append(f"end_s  [s, > start_s, <= {MAX_TIME_S:g}; default: to the end of the run]  when it ends")
        for f in cls.params():
            m = f.metadata["param"]
            rng = []
            if m["choices"]:
                rng.append(" | ".join(m["choices"]))
            if m["names"]:
                rng.append(f"one of the robot's {m['names']}s: {' | '.join(ACTUATORS)} on the 2-link robot")
            if m["minimum"] is not None:
                rng.append(f"{'>' if m['strict'] else '>='} {m['minimum']:g}")
            if m["maximum"] is not None:
                rng.append(f"{'<' if m['strict_max'] else '<='} {m['maximum']:g}")
            default = "required" if f.default is dataclasses.MISSING else f"default {format_value(f.default)}"
            extra = ", ".join(x for x in (m["unit"], *rng, default) if x)
            lines.append(f"{f.name}  [{extra}]  {m['doc']}")
        return lines

    def to_table(self) -> dict[str, Any]:
        """The ``[[faults]]`` table that gives this fault back (``registry.make(table)``)."""
        out: dict[str, Any] = {"kind": self.kind, "start_s": self.start_s}
        if self.end_s is not None:
            out["end_s"] = self.end_s
        for f in self.params():
            v = getattr(self, f.name)
            out[f.name] = list(v) if isinstance(v, tuple) else v
        return out

    # --- the window -------------------------------------------------------------------------------------------
    def window_s(self) -> tuple[float, float]:
        """(start, end) in s; end = inf for a fault that lasts to the end of the run."""
        if self.one_step:
            return self.start_s, self.start_s
        if self.duration_param is not None:
            return self.start_s, self.start_s + getattr(self, self.duration_param)
        return self.start_s, math.inf if self.end_s is None else self.end_s

    def window_steps(self, dt: float) -> tuple[int, int | None]:
        """The steps k the fault acts at, ``first <= k < stop`` (stop None: to the end): the first step at or
        after start_s, and the first at or after the end (an instantaneous kind acts at least one step)."""
        start, end = self.window_s()
        first = math.ceil(start / dt - 1e-9)
        if math.isinf(end):
            return first, None
        return first, max(math.ceil(end / dt - 1e-9), first + 1)

    def describe_instance(self) -> str:
        """The fault's parameters in one line, for its fault_start event."""
        return ", ".join(f"{f.name} = {format_value(getattr(self, f.name))}{_unit(f)}" for f in self.params())

    # --- the hooks (see the module docstring) -----------------------------------------------------------------
    def begin(self, st: FaultState, plant: Any) -> None:
        """At the window's first step (before the measurement)."""

    def finish(self, st: FaultState, plant: Any) -> None:
        """At the first step after the window."""

    def check_scenario(self, scenario: Any) -> tuple[str, str] | None:
        """Cross-checks against the scenario (e.g. a payload to drop): ``(parameter, message)`` or None."""
        return None

    def check_robot(self, actuators: tuple[str, ...], described: bool) -> tuple[str, str] | None:
        """Cross-checks against the scenario's robot: its actuators' names (``dims.Dims.tau_names``) and whether it
        is a described robot (``robot = ...``) rather than the 2-link robot of the scenes: ``(parameter, message)``
        or None."""
        if described and not self.on_described_robots:
            return "kind", f"{self.kind} is not available on a described robot yet (only on the 2-link robot's scenes)"
        return None


_END_META = {"unit": "s", "minimum": 0.0, "maximum": MAX_TIME_S, "strict": True, "strict_max": False, "whole": False}


def format_value(v: Any) -> str:
    """A parameter's value as a scenario file writes it (true/false, [a, b], %g)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, tuple):
        return "[" + ", ".join(f"{x:g}" for x in v) + "]"
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)


def _unit(f: dataclasses.Field) -> str:
    u = f.metadata["param"]["unit"]
    return f" {u}" if u and u != "1" else ""


@dataclass(frozen=True, kw_only=True)
class ActuatorFault(Fault):
    """Changes what the plant receives: ``actuate`` edits the torques (2 + n,) N m after ``controller.compute``, on
    the motor its ``actuator`` names (one of ``FaultState.actuators``: the robot's ``dims.Dims.tau_names``)."""

    category: ClassVar[str] = ACTUATOR

    def actuate(self, st: FaultState, t: float, tau: np.ndarray) -> bool:
        """Edit ``tau`` (2 + n,) in place; return True if a torque was limited (counted as saturated)."""
        raise NotImplementedError

    def motor(self, st: FaultState) -> int:
        """The index in tau of the motor this fault acts on."""
        return st.actuators.index(self.actuator)  # type: ignore[attr-defined] (every kind declares it)

    def check_robot(self, actuators: tuple[str, ...], described: bool) -> tuple[str, str] | None:
        bad = super().check_robot(actuators, described)
        if bad is not None:
            return bad
        name = self.actuator  # type: ignore[attr-defined]
        if name not in actuators:
            return "actuator", f"must be one of the robot's actuators {', '.join(actuators)}; got {name!r}"
        return None


@dataclass(frozen=True, kw_only=True)
class SensorFault(Fault):
    """Changes what the controller sees: ``sense`` edits the sensed Measurement (q, qd, lambda_h) in place."""

    category: ClassVar[str] = SENSOR
    #: called at every step of the run, in the window or not (``active`` says which): a fault that keeps a
    #: history (a delay) needs the samples from before its start
    every_step: ClassVar[bool] = False

    def sense(self, st: FaultState, t: float, seen: Any, active: bool = True) -> None:
        """Edit the sensed measurement ``seen`` in place."""
        raise NotImplementedError


@dataclass(frozen=True, kw_only=True)
class PlantFault(Fault):
    """Changes the world: ``act`` calls the plant's public methods at every step of the window; a kind that needs
    scene geometry adds it with ``edit_spec`` before the plant is compiled (tag: a name unique to the fault)."""

    category: ClassVar[str] = PLANT
    #: the fault acts through the MuJoCo plant's methods (contacts, geometry), which the ideal world lacks
    needs_mujoco: ClassVar[bool] = True

    def act(self, st: FaultState, t: float, plant: Any) -> None:
        """At every step of the window (after ``begin``), before the measurement."""

    def edit_spec(self, spec: Any, tag: str) -> None:
        """Add what the fault needs to the scene's ``mujoco.MjSpec`` (nothing by default)."""
