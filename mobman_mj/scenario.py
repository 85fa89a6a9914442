"""A scenario as data: the TOML schema, loading with validation, and the objects a run needs.

A scenario file (see ``scenarios/*.toml``) has these tables; every key is
optional unless marked, and an unknown key, a wrong type or an out-of-range
value is a ``ScenarioError`` naming the field (``reference.sin_amp``) and what
it must be::

    name = "paper"                    # required; a word
    description = "..."
    robot = "tiago"                   # a described robot instead of the scene's 2-link robot: a registered name
                                      # (`mobman list --robots`) or a description file (relative to this file)
    dependent = "arm_4"               # a described robot's dependent arm joint (default: largest |dh/dq| at start)
    scene = "surface"                 # the 2-link robot's: "surface", "wall", or an MJCF path (relative to the file)
    duration_s = 20.0                 # s, > 0
    timestep_s = 0.001                # s, MuJoCo's dt (default: the scene's)
    seed = 0                          # sensor-noise seed
    controllers = ["adaptive_robust", "laws.py:MyLaw"]   # required; names from `mobman list`, module:Name, file.py:Name
    decimation = 1                    # control every N plant steps
    lost_contact_timeout_s = 0.05     # s
    tail_start_s = 10.0               # s; default: half the duration
    settle_band = [0.02, 0.02, 0.02]  # m, rad, rad: |e| within which a coordinate counts as settled

    [initial]      x, y (m), theta, theta1 (rad); theta_2 is solved onto the constraint (note E7); a described
                   robot: x, y, theta and arm (its n joints, rad), the dependent one solved onto the table

A key that does not apply to the scenario's robot is refused, naming it: on a described robot ``scene`` (its
table comes with its description), ``initial.theta1`` (its arm's start is ``initial.arm``) and an empty
``dependent`` (leave it out for the default); on the 2-link robot ``initial.arm`` and ``dependent``.
    [reference]    offset, rate, sin_amp, cos_amp, omega: one number per coordinate of zeta each (y, theta,
                   theta1; a described robot: 1 + n, ``dims.Dims.zeta_names``; left out: the default for each,
                   the offset's the start configuration's zeta, ``start_zeta``);
                   lambda_hd_n (N); lambda_step_n (N), lambda_step_time_s (s)   -> reference.Reference
    [nominal]      scale, body_scales = {link2 = 0.9}, payload_kg   (the controller's model error; the payload is
                   on link 2, on a described robot at its tip)
    [plant]        engine ("mujoco" or "ideal"), force_sensor ("contact" or, on a described robot, "wrist"),
                   scale, body_scales, payload_kg, tip_friction, and
                   [[plant.payload_steps]] time_s, mass_kg            (the true robot)
    [disturbance]  sin_amp, cos_amp (N, x and y), omega (rad/s)      -> loop.Disturbance
    [sensors]      force_noise_std_n, position_noise_std, velocity_noise_std, delay_steps
    [sensors.encoder]  counts_per_rev, per_joint = {wheel_R = 2048}, velocity ("difference" or "filter"),
                   window, cutoff_hz                                  -> hardware.config.EncoderSpec
    [sensors.force]    cutoff_hz, order, delay_s, noise_n, bias_drift_n_per_s, rate_hz
                                                                      -> hardware.config.ForceSensorSpec
    [actuators]    model ("ideal" or "dc_motor") and the dc_motor's parameters, for every motor; and
                   [actuators.<joint>] for one (``dims.Dims.tau_names``)  -> hardware.config.MotorSpec
    [gains.<law>]  that law's gains by key (its ``Gains`` dataclass: `mobman list --gains`); the rest stay defaults
    [[faults]]     kind, start_s (s), end_s (s, optional), the kind's parameters (`mobman list --faults`;
                   mobman_mj.faults): an actuator, sensor or plant fault in its window

Every number must be finite (``inf`` is allowed only where it means "never": ``lost_contact_timeout_s``,
``reference.lambda_step_time_s``), and no boolean or string stands where a number belongs, gains
included. Sizes are bounded (``mobman_mj.limits``): a run has 1 to ``MAX_STEPS`` steps of
``timestep_s`` in [``MIN_TIMESTEP_S``, ``MAX_TIMESTEP_S``]; ``delay_steps`` <= ``MAX_DELAY_STEPS``; the name
is ASCII letters, digits, ``_`` and ``-``, at most ``MAX_NAME_CHARS``; inertial scales in
[``MIN_INERTIAL_SCALE``, ``MAX_INERTIAL_SCALE``]; payloads at most ``MAX_PAYLOAD_KG``; bodies in
``body_scales`` must exist in the scene; the file is UTF-8 and at most ``MAX_SCENARIO_BYTES``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import json
import math
import re
import tomllib
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mobman_mj import controllers, limits, resources
from mobman_mj import faults as fault_kinds
from mobman_mj.controllers.gains import SCALE_BY_INERTIA, resolve_inertia_scaled
from mobman_mj.controllers.user import calling, check_gains_class, is_builtin
from mobman_mj.dims import Dims, mjcf_dims
from mobman_mj.errors import MobmanError, ScenarioError, UnknownNameError, UserLawError, short_repr
from mobman_mj.hardware import ActuatorsSpec, EncoderSpec, ForceSensorSpec, Hardware, MotorSpec
from mobman_mj.hardware.config import motor_tables
from mobman_mj.loop import Disturbance, seed_arm
from mobman_mj.plant_interface import ENGINES
from mobman_mj.reference import Reference
from mobman_mj.sensors import SensorModel
from mobman_mj.variation import InertialVariation, Payload

MODELS = resources.models_dir()
SCENARIO_DIR = resources.scenarios_dir()


@functools.cache
def seed_description():
    """The seed's 2-link robot's description (``models/two_link.toml``): the robot of a scenario that names none."""
    from mobman_mj import robots

    return robots.get(robots.SEED_ROBOT)


def seed_scenes() -> dict[str, Path]:
    """The seed's robot's scenes by name ("surface", "wall"): its description's ``[scenes]``."""
    return {name: Path(path) for name, path in seed_description().scenes}


def __getattr__(name: str) -> Any:
    if name == "SCENES":  # the seed's scenes, read from its description when first asked for
        return seed_scenes()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


# --- the schema ---------------------------------------------------------------------------------
Pair = tuple[float, float]
#: one number per coordinate of zeta (three for the seed's robot; 1 + n for an arm of n joints)
PerCoordinate = tuple[float, ...]


@dataclass(frozen=True)
class Initial:
    """Initial platform pose and arm (m, m, rad, rad); the dependent coordinate is solved onto the constraint.

    theta1: the seed's robot's first joint (theta_2 is dependent). arm: a described robot's n joints (rad; empty:
    its ``press_configuration``), the dependent one only Newton's start."""

    x: float = 0.0
    y: float = 0.4
    theta: float = 0.785
    theta1: float = 0.1
    arm: tuple[float, ...] = ()


@dataclass(frozen=True)
class ReferenceSpec:
    """See ``reference.Reference``; defaults are a constant zeta_d at the start configuration and 10 N."""

    offset: PerCoordinate = ()  # (): the start's zeta (``start_zeta``: ``_sized``)
    rate: PerCoordinate = ()  # (): 0
    sin_amp: PerCoordinate = ()  # (): 0
    cos_amp: PerCoordinate = ()  # (): 0
    omega: PerCoordinate = ()  # (): 1 rad/s
    lambda_hd_n: float = 10.0
    lambda_step_n: float = 0.0
    lambda_step_time_s: float = math.inf

    def build(self) -> Reference:
        return Reference(**dataclasses.asdict(self))


@dataclass(frozen=True)
class ModelError:
    """The nominal model's inertial error: scale on every body (1), per-body scales, a payload it assumes (kg)."""

    scale: float = 1.0
    body_scales: dict[str, float] = field(default_factory=dict)
    payload_kg: float = 0.0

    def build(self) -> InertialVariation:
        return InertialVariation(scale=self.scale, body_scales=self.body_scales, payload=Payload(self.payload_kg))


@dataclass(frozen=True)
class PayloadStep:
    """At ``time_s`` (s) the plant's payload becomes ``mass_kg`` (kg)."""

    time_s: float
    mass_kg: float


@dataclass(frozen=True)
class PlantSpec:
    """The true robot: inertial scale, per-body scales, payload on link 2 (kg), its steps, tip friction (1),
    the engine that simulates it: "mujoco" (physics) or "ideal" (the seed's ideal world, ``ideal.py``), and the
    force sensor the controller reads: "contact" (the tip's contact force) or, on a described robot, "wrist" (its
    wrist force/torque sensor, ``plant.py``)."""

    engine: str = "mujoco"
    force_sensor: str = "contact"
    scale: float = 1.0
    body_scales: dict[str, float] = field(default_factory=dict)
    payload_kg: float = 0.0
    payload_steps: tuple[PayloadStep, ...] = ()
    tip_friction: float = 0.0

    def build(self) -> InertialVariation:
        return InertialVariation(scale=self.scale, body_scales=self.body_scales, payload=Payload(self.payload_kg))


@dataclass(frozen=True)
class DisturbanceSpec:
    """World-frame force on the platform (N): sin_amp, cos_amp per axis (x, y), omega (rad/s)."""

    sin_amp: Pair = (0.0, 0.0)
    cos_amp: Pair = (0.0, 0.0)
    omega: float = 1.0

    def build(self) -> Disturbance | None:
        if not any(self.sin_amp) and not any(self.cos_amp):
            return None
        return Disturbance(sin_amp=self.sin_amp, cos_amp=self.cos_amp, omega=self.omega)


@dataclass(frozen=True)
class SensorSpec:
    """See ``sensors.SensorModel``; ``encoder`` and ``force``: the encoders and the force/torque sensor
    (``hardware.config``)."""

    force_noise_std_n: float = 0.0
    position_noise_std: float = 0.0
    velocity_noise_std: float = 0.0
    delay_steps: int = 0
    encoder: EncoderSpec = field(default_factory=EncoderSpec)
    force: ForceSensorSpec = field(default_factory=ForceSensorSpec)

    def build(self) -> SensorModel:
        return SensorModel(self.force_noise_std_n, self.position_noise_std, self.velocity_noise_std,
                           self.delay_steps)  # fmt: skip


@dataclass(frozen=True)
class Scenario:
    """One scenario; ``source`` is the file it came from (for messages and relative paths)."""

    name: str
    controllers: tuple[str, ...]
    description: str = ""
    robot: str = ""  # "": the scene's 2-link robot; a registered name or a description file: that robot (its table)
    dependent: str = ""  # a described robot's dependent arm coordinate ("": the largest |dh/dq| at the start)
    scene: str = "surface"
    duration_s: float = 20.0
    timestep_s: float = 0.0  # 0: the scene's own
    seed: int = 0
    decimation: int = 1
    lost_contact_timeout_s: float = 0.05
    tail_start_s: float = -1.0  # < 0: half the duration
    settle_band: PerCoordinate = ()  # (): 0.02 for every coordinate of zeta (``_sized``)
    initial: Initial = field(default_factory=Initial)
    reference: ReferenceSpec = field(default_factory=ReferenceSpec)
    nominal: ModelError = field(default_factory=ModelError)
    plant: PlantSpec = field(default_factory=PlantSpec)
    disturbance: DisturbanceSpec = field(default_factory=DisturbanceSpec)
    sensors: SensorSpec = field(default_factory=SensorSpec)
    gains: dict[str, dict[str, Any]] = field(default_factory=dict)
    faults: tuple[fault_kinds.Fault, ...] = ()
    actuators: ActuatorsSpec = field(default_factory=ActuatorsSpec)
    source: str = ""

    @property
    def hardware(self) -> Hardware:
        """The motors, encoders and force/torque sensor the run's loop applies (``hardware``)."""
        return Hardware(actuators=self.actuators, encoder=self.sensors.encoder, force=self.sensors.force)

    @property
    def tail_start(self) -> float:
        """Start of the tail window (s)."""
        return self.duration_s / 2 if self.tail_start_s < 0 else self.tail_start_s

    @property
    def scene_path(self) -> Path:
        """The MJCF world of a robot written in MJCF: its description's scene ``scene``, or an MJCF file (relative
        to the scenario file)."""
        scenes = dict(scenario_description(self).scenes) if self.robot else seed_scenes()
        if self.scene in scenes:
            return Path(scenes[self.scene])
        p = Path(self.scene)
        if not p.is_absolute() and self.source:
            p = Path(self.source).parent / p
        return p

    def with_overrides(self, **changes) -> Scenario:
        """A copy with top-level fields replaced (validated like a file: e.g. ``duration_s=2``)."""
        data = to_dict(self)
        data.update(changes)
        return from_dict(data, source=self.source)


def law_of(scenario: Scenario, spec: str) -> type[controllers.Controller]:
    """The law class ``spec`` names (a registered name, ``module:Name`` or ``file.py:Name``; a relative file is
    resolved against the scenario file's folder)."""
    base = Path(scenario.source).parent if scenario.source else None
    return controllers.resolve(spec, base_dir=base)


def make_controller(
    scenario: Scenario,
    spec: str,
    dims: Dims | None = None,
    *,
    inertia: typing.Callable[[], typing.Sequence[float]] | typing.Sequence[float] | None = None,
) -> controllers.Controller:
    """Build the law ``spec`` names for a robot of ``dims`` (None: the scenario's robot's, ``scenario_dims``) with the
    scenario's ``[gains.<law name>]`` applied over its defaults (a per-coordinate gain's list must have
    ``dims.nz`` entries: else a ``ScenarioError`` naming it).

    ``inertia``: the nominal M_L's diagonal at the run's start (nz,), or a function of no argument giving it
    (``Reduction.inertia_diagonal`` at the start state; called only if a gain needs it), for the gains written
    ``{ scale_by_inertia = k }`` (``controllers.gains.resolve_inertia_scaled``); such a gain without it is a
    ``ScenarioError`` naming the gain.

    A user's law (``controllers.user``) that fails to build, its ``Gains`` not a ``Gains`` dataclass or any
    exception but a ``MobmanError`` from its ``__init__`` (``SystemExit`` included), raises ``UserLawError``
    naming its file and line; a ``MobmanError`` (a gain out of range) is bad input, as for a built-in."""
    law = law_of(scenario, spec)
    dims = scenario_dims(scenario) if dims is None else dims
    user = not is_builtin(law)
    if user:
        check_gains_class(law)
    table = dict(scenario.gains.get(law.name, {}))
    where = f"gains.{law.name}"
    with calling(law, "Gains") if user else contextlib.nullcontext():
        valid = tuple(law.Gains.keys())
    for k in table:
        if k not in valid:
            raise ScenarioError(
                f"{where}.{k}", f"unknown gain; valid for {law.name}: {', '.join(valid)}", scenario.source
            )
    scaled = [k for k, v in table.items() if isinstance(v, Mapping)]
    if scaled and inertia is None:
        raise ScenarioError(f"{where}.{scaled[0]}", f"{SCALE_BY_INERTIA} needs the nominal M_L at the run's start "
                            "(make_controller(..., inertia=...))", scenario.source)  # fmt: skip
    try:
        if scaled:
            table = resolve_inertia_scaled(law.Gains, table, inertia)
        with calling(law, "__init__") if user else contextlib.nullcontext():
            return law(dims=dims, **table)
    except (MobmanError, UserLawError) as exc:
        if isinstance(exc, UserLawError):
            if not isinstance(exc.__cause__, MobmanError):
                raise
            exc = exc.__cause__  # a gain the law refuses: bad input, as for a built-in
        bad = getattr(exc, "name", "")
        raise ScenarioError(f"{where}.{bad}" if bad else where, str(exc), scenario.source) from None


def check_gains_used(scenario: Scenario, laws: typing.Sequence[str]) -> None:
    """Every ``[gains.<law>]`` table of ``scenario`` must be for one of its ``controllers`` or of ``laws`` (what
    the command runs): else a ``ScenarioError`` naming the table and those laws (a table for a law that does not
    run would silently do nothing)."""
    used = [law_of(scenario, c).name for c in (*scenario.controllers, *laws)]
    for name in scenario.gains:
        if name not in used:
            raise ScenarioError(
                f"gains.{key(name)}", f"gains for a law this run does not use; the run's laws (the scenario's "
                f"controllers and those run): {', '.join(dict.fromkeys(used))}", scenario.source,
            )  # fmt: skip


#: the gains tables already built for validation, by (law class, the table as canonical JSON, dims): a sweep
#: validates thousands of scenarios that differ elsewhere
_CHECKED_GAINS: dict[tuple[Any, str, Dims], None] = {}


def _check_gains(scenario: Scenario, spec: str, dims: Dims) -> None:
    """``make_controller`` for its errors only, once per law, gains table and robot (a gain written
    ``{ scale_by_inertia = k }`` is checked as k times unit inertias: its form and its factor's range; the run
    scales by the start's)."""
    law = law_of(scenario, spec)
    try:
        memo = (law, json.dumps(scenario.gains.get(law.name, {}), sort_keys=True, default=repr), dims)
    except (TypeError, ValueError):  # (not JSON: build it, the error names the gain)
        memo = None
    if memo is not None and memo in _CHECKED_GAINS:
        return
    make_controller(scenario, spec, dims, inertia=(1.0,) * dims.nz)
    if memo is not None:
        if len(_CHECKED_GAINS) > 4096:
            _CHECKED_GAINS.clear()
        _CHECKED_GAINS[memo] = None


# --- loading and validation ------------------------------------------------------------------------
def _type_name(tp: Any) -> str:
    origin = typing.get_origin(tp)
    if tp is float:
        return "a number"
    if tp is int:
        return "a whole number"
    if tp is bool:
        return "true or false"
    if tp is str:
        return "a string"
    if origin is tuple:
        args = typing.get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:
            return f"a list of {_type_name(args[0])[2:] if _type_name(args[0]).startswith('a ') else 'items'}s"
        return f"a list of {len(args)} numbers"
    if origin is dict:
        return "a table"
    if dataclasses.is_dataclass(tp):
        return "a table"
    return str(tp)


_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")


def key(k: object) -> str:
    """A key as it appears in a dotted field name: bare if TOML allows it bare, else quoted (``"my key"``, ``""``)."""
    k = str(k)
    return k if _BARE_KEY.fullmatch(k) else json.dumps(k)


#: the fields where inf means "never" (every other number must be finite)
_MAY_BE_INFINITE = frozenset({"lost_contact_timeout_s", "reference.lambda_step_time_s"})


class _Bad:
    """The type error of one value, made only when raised (``_convert`` checks tens of values per scenario, and a
    sweep thousands of scenarios)."""

    __slots__ = ("path", "source", "tp", "value")

    def __init__(self, path: str, tp: Any, value: Any, source: str):
        self.path, self.tp, self.value, self.source = path, tp, value, source

    def error(self) -> ScenarioError:
        return ScenarioError(self.path, f"must be {_type_name(self.tp)}, got {short_repr(self.value)}", self.source)


@functools.cache
def _hints(cls: type) -> dict[str, Any]:
    """The resolved annotations of a schema dataclass (``typing.get_type_hints`` is most of a small scenario's
    validation otherwise)."""
    return typing.get_type_hints(cls)


def _convert(value: Any, tp: Any, path: str, source: str) -> Any:
    """Check ``value`` (from TOML) against annotation ``tp`` and convert it; ``path`` names it."""
    origin = typing.get_origin(tp)
    bad = _Bad(path, tp, value, source)
    if tp is bool:
        if not isinstance(value, bool):
            raise bad.error()
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise bad.error()
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise bad.error()
        try:
            f = float(value)
        except OverflowError:
            raise ScenarioError(path, f"must be a finite number, got {short_repr(value)}", source) from None
        if math.isnan(f):
            raise ScenarioError(path, "must be a number, not nan", source)
        if math.isinf(f) and not (f > 0 and path in _MAY_BE_INFINITE):
            raise ScenarioError(path, f"must be a finite number, got {f}", source)
        return f
    if tp is str:
        if not isinstance(value, str):
            raise bad.error()
        return value
    if origin is tuple:
        args = typing.get_args(tp)
        if not isinstance(value, (list, tuple)):
            raise bad.error()
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(v, args[0], f"{path}[{i}]", source) for i, v in enumerate(value))
        if len(value) != len(args):
            raise ScenarioError(path, f"must be {_type_name(tp)}, got {len(value)}: {short_repr(value)}", source)
        return tuple(_convert(v, a, f"{path}[{i}]", source) for i, (v, a) in enumerate(zip(value, args, strict=True)))
    if origin is dict:
        _, vt = typing.get_args(tp)
        if not isinstance(value, Mapping):
            raise bad.error()
        return {str(k): (_convert(v, vt, f"{path}.{key(k)}", source) if vt is not Any else v) for k, v in value.items()}
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, Mapping):
            raise bad.error()
        return _build(tp, value, path, source)
    if origin in (typing.Union, types.UnionType):  # pragma: no cover - not used in the schema
        raise TypeError(tp)
    raise TypeError(f"unsupported annotation {tp!r} at {path}")


def _build(cls: type, table: Mapping[str, Any], path: str, source: str) -> Any:
    hints = _hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.name != "source"}
    prefix = f"{path}." if path else ""
    for k in table:
        if k not in fields:
            raise ScenarioError(f"{prefix}{key(k)}", f"unknown key; valid keys: {', '.join(fields)}", source)
    kwargs = {}
    for name, f in fields.items():
        if name in table:
            kwargs[name] = _convert(table[name], hints[name], f"{prefix}{name}", source)
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            raise ScenarioError(f"{prefix}{name}", f"missing (required, {_type_name(hints[name])})", source)
    return cls(**kwargs)


_NAME = re.compile(rf"[A-Za-z0-9][A-Za-z0-9_-]{{0,{limits.MAX_NAME_CHARS - 1}}}")


@functools.lru_cache(maxsize=64)
def _scene_facts(path: str, mtime_ns: int, size: int) -> tuple[float, tuple[str, ...]]:
    """(MuJoCo's timestep in s, the names of the bodies but the world) of a scene file, compiled as written."""
    from mobman_mj.mjcf import compile_spec, load_spec

    m = compile_spec(load_spec(path), path)
    return float(m.opt.timestep), tuple(m.body(b).name for b in range(1, m.nbody))


def scene_facts(sc: Scenario) -> tuple[float, tuple[str, ...]]:
    """The scene's timestep (s) and body names; a scene that does not compile is a ScenarioError on ``scene``."""
    p = sc.scene_path
    try:
        st = p.stat()
        return _scene_facts(str(p), st.st_mtime_ns, st.st_size)
    except (MobmanError, OSError) as exc:
        raise ScenarioError("scene", str(exc), sc.source) from None


def scenario_description(sc: Scenario):
    """The description of the scenario's robot: ``robot``'s (``scenario_robot``), or the seed's 2-link robot's for a
    scenario that names none."""
    return scenario_robot(sc) if sc.robot else seed_description()


def written_in_mjcf(sc: Scenario) -> bool:
    """Whether the scenario's robot is written in MJCF (the seed's, or a description with ``mjcf``): its world is a
    scene (``scene``), its arm starts at ``initial.theta1`` or ``initial.arm``; else it is read from a URDF (its
    table comes with its description)."""
    return not sc.robot or scenario_robot(sc).is_mjcf


def start_arm(sc: Scenario) -> tuple[float, ...]:
    """The arm's n joint values (rad) a run of the scenario starts from, the dependent one only Newton's start
    (``loop.initial_state`` solves it onto the surface): ``initial.arm`` of a robot read from a URDF (left out: its
    description's ``press_configuration``); ``loop.seed_arm(initial.theta1)`` for a robot written in MJCF."""
    ini = sc.initial
    if written_in_mjcf(sc):
        return seed_arm(ini.theta1)
    return tuple(ini.arm or scenario_robot(sc).press_configuration)


def payload_body(sc: Scenario) -> str:
    """The body the plant's payload is on, as the run's payload events name it: the ``[plant]`` variation's
    payload body (a robot written in MJCF), or the description's ``tool_body`` (a robot read from a URDF: the
    payload sits at its tip)."""
    return sc.plant.build().payload.body if written_in_mjcf(sc) else scenario_robot(sc).tool_body


def scenario_robot(sc: Scenario):
    """The description (``robots.RobotDescription``) of a described robot's scenario: ``robot`` is a registered name
    or a description file, relative to the scenario file's folder; an error is a ScenarioError on ``robot``."""
    from mobman_mj.robots import resolve

    try:
        return resolve(sc.robot, Path(sc.source).parent if sc.source else None)
    except MobmanError as exc:
        raise ScenarioError("robot", str(exc), sc.source) from None


@functools.lru_cache(maxsize=16)
def _robot_dims(desc, arm: tuple[float, ...], dependent: str) -> Dims:
    from mobman_mj.robots.pinocchio_model import build_nominal
    from mobman_mj.robots.setup import robot_dims

    return robot_dims(desc, build_nominal(desc), arm=arm or desc.press_configuration, dependent=dependent or None)


def scenario_dims(sc: Scenario) -> Dims:
    """The sizes and coordinate names of the scenario's robot (for the seed's, ``dims.TWO_LINK``)."""
    if written_in_mjcf(sc):
        return mjcf_dims(scenario_description(sc))
    desc = scenario_robot(sc)
    try:
        return _robot_dims(desc, sc.initial.arm, sc.dependent)
    except MobmanError as exc:
        name = getattr(exc, "name", "")
        fld = {"dependent": "dependent", "initial.arm": "initial.arm"}.get(name, "robot")
        raise ScenarioError(fld, str(exc), sc.source) from None


def _check_robot(sc: Scenario, need) -> Dims:
    """What a described robot's scenario may not use, and its sizes."""
    n_arm = len(scenario_robot(sc).arm_joints)
    need(len(sc.initial.arm) in (0, n_arm), "initial.arm",
         f"must give the {n_arm} arm joints of {sc.robot} (rad), or be left out")  # fmt: skip
    dims = scenario_dims(sc)
    for part, spec in (("nominal", sc.nominal), ("plant", sc.plant)):
        need(not spec.body_scales, f"{part}.body_scales", f"not available on {sc.robot} (use {part}.scale)")
    need(sc.plant.tip_friction == 0, "plant.tip_friction", f"not available on {sc.robot} (its tip is frictionless)")
    return dims


def _check(sc: Scenario) -> None:
    """Range checks and cross-field checks that the types alone do not catch."""
    src = sc.source
    L = limits

    def need(ok: bool, fld: str, msg: str) -> None:
        if not ok:
            raise ScenarioError(fld, msg, src)

    mjcf = written_in_mjcf(sc)
    if not mjcf:
        dims = _check_robot(sc, need)
    else:
        dims = scenario_dims(sc)
        who = f"robot {sc.robot}" if sc.robot else "the seed's 2-link robot"
        need(not sc.initial.arm, "initial.arm", f"does not apply to {who}, written in MJCF: its arm starts at "
             "initial.theta1")  # fmt: skip
        need(not sc.dependent, "dependent", f"does not apply to {who}, written in MJCF: its last arm joint "
             f"({dims.dependent_name}) is the dependent one")  # fmt: skip
    need(sc.plant.force_sensor in ("contact", "wrist"), "plant.force_sensor",
         f"must be \"contact\" or \"wrist\"; got {short_repr(sc.plant.force_sensor)}")  # fmt: skip
    need(sc.plant.force_sensor == "contact" or not mjcf, "plant.force_sensor",
         "the robot has no wrist sensor (a robot written in MJCF senses the contact): \"contact\" only")  # fmt: skip
    nz, names = dims.nz, ", ".join(dims.zeta_names)
    for vec in ("offset", "rate", "sin_amp", "cos_amp", "omega"):
        n = len(getattr(sc.reference, vec))
        need(n == nz, f"reference.{vec}", f"must have {nz} entries, one per coordinate of zeta ({names}); got {n}")
    need(len(sc.settle_band) == nz, "settle_band",
         f"must have {nz} entries, one per coordinate of zeta ({names}); got {len(sc.settle_band)}")  # fmt: skip

    need(_NAME.fullmatch(sc.name) is not None, "name",
         f"must be a word of ASCII letters, digits, _ and - (not starting with _ or -), at most "
         f"{L.MAX_NAME_CHARS} characters: {short_repr(sc.name)}")  # fmt: skip
    need(len(sc.controllers) > 0, "controllers", "must name at least one controller")
    names = set(controllers.registered())
    for i, c in enumerate(sc.controllers):
        try:
            names.add(law_of(sc, c).name)
        except MobmanError as exc:
            raise ScenarioError(f"controllers[{i}]", str(exc), src) from None
        need(c not in sc.controllers[:i], f"controllers[{i}]", f"{short_repr(c)} is listed twice")
    for c, table in sc.gains.items():
        if c not in names:
            raise ScenarioError(f"gains.{key(c)}", f"unknown controller; valid: {', '.join(sorted(names))}", src)
        if not isinstance(table, Mapping):
            raise ScenarioError(f"gains.{c}", "must be a table of gains", src)
    if mjcf:
        scenes = dict(scenario_description(sc).scenes)
        need(sc.scene in scenes or sc.scene_path.is_file(), "scene",
             f"must be one of {', '.join(scenes)} or an MJCF file that exists; got {short_repr(sc.scene)}")  # fmt: skip
    need(sc.plant.engine in ENGINES, "plant.engine",
         f"must be one of {', '.join(ENGINES)}; got {short_repr(sc.plant.engine)}")  # fmt: skip
    if not mjcf:
        from mobman_mj.robots.mujoco_model import TIMESTEP_S

        scene_dt, bodies = TIMESTEP_S, ()
    else:
        scene_dt, bodies = scene_facts(sc)
    need(sc.duration_s > 0, "duration_s", f"must be > 0 s, got {sc.duration_s}")
    dt_ok = sc.timestep_s == 0 or L.MIN_TIMESTEP_S <= sc.timestep_s <= L.MAX_TIMESTEP_S
    dt_range = f"[{L.MIN_TIMESTEP_S:g}, {L.MAX_TIMESTEP_S:g}] s"
    need(dt_ok, "timestep_s", f"must be 0 (the scene's own) or in {dt_range}, got {sc.timestep_s}")
    dt = sc.timestep_s or scene_dt
    steps = round(sc.duration_s / dt) if dt > 0 else 0
    need(1 <= steps <= L.MAX_STEPS, "duration_s",
         f"{sc.duration_s:g} s is {steps:.3g} steps of {dt:g} s; a run has 1 to {L.MAX_STEPS:.0e} steps")  # fmt: skip
    need(0 <= sc.seed <= L.MAX_SEED, "seed", f"must be in 0 .. 2^63 - 1 ({L.MAX_SEED}), got {short_repr(sc.seed)}")
    need(1 <= sc.decimation <= L.MAX_STEPS, "decimation", f"must be 1 to {L.MAX_STEPS:.0e}, got {sc.decimation}")
    need(sc.lost_contact_timeout_s >= 0, "lost_contact_timeout_s", "must be >= 0 s (or inf: never abort)")
    need(sc.tail_start < sc.duration_s, "tail_start_s", f"must be before the end ({sc.duration_s} s)")
    need(all(b > 0 for b in sc.settle_band), "settle_band", "every entry must be > 0")
    scale_ok = f"must be in [{L.MIN_INERTIAL_SCALE:g}, {L.MAX_INERTIAL_SCALE:g}]"
    for part, spec in (("nominal", sc.nominal), ("plant", sc.plant)):
        need(
            L.MIN_INERTIAL_SCALE <= spec.scale <= L.MAX_INERTIAL_SCALE, f"{part}.scale", f"{scale_ok}, got {spec.scale}"
        )
        for body, f in spec.body_scales.items():
            need(body in bodies, f"{part}.body_scales.{key(body)}",
                 f"no body {short_repr(body)} in the scene; bodies: {', '.join(bodies)}")  # fmt: skip
            need(
                L.MIN_INERTIAL_SCALE <= f <= L.MAX_INERTIAL_SCALE,
                f"{part}.body_scales.{key(body)}",
                f"{scale_ok}, got {f}",
            )
        need(0 <= spec.payload_kg <= L.MAX_PAYLOAD_KG, f"{part}.payload_kg",
             f"must be in [0, {L.MAX_PAYLOAD_KG:g}] kg, got {spec.payload_kg}")  # fmt: skip
    need(sc.plant.tip_friction >= 0, "plant.tip_friction", f"must be >= 0, got {sc.plant.tip_friction}")
    for i, step in enumerate(sc.plant.payload_steps):
        # (a step after the end of a shortened run simply does not happen)
        at = f"plant.payload_steps[{i}]"
        need(0 <= step.time_s, f"{at}.time_s", f"must be >= 0 s, got {step.time_s}")
        need(0 <= step.mass_kg <= L.MAX_PAYLOAD_KG, f"{at}.mass_kg",
             f"must be in [0, {L.MAX_PAYLOAD_KG:g}] kg, got {step.mass_kg}")  # fmt: skip
    # the objects' own validators (ranges of the reference, the sensors, the variations, the gains)
    for fld, build in (
        ("reference", sc.reference.build), ("sensors", sc.sensors.build), ("nominal", sc.nominal.build),
        ("plant", sc.plant.build), ("disturbance", sc.disturbance.build),
    ):  # fmt: skip
        try:
            build()
        except MobmanError as exc:
            name = getattr(exc, "name", "")
            raise ScenarioError(f"{fld}.{name}" if name else fld, str(exc), src) from None
    for c in sc.controllers:
        try:
            _check_gains(sc, c, dims)
        except UserLawError:
            pass  # a user's law that cannot be built fails its run (aborted, metrics.json written), not the load
    ini, P, A = sc.initial, L.MAX_INITIAL_POSITION_M, L.MAX_INITIAL_ANGLE_RAD
    for fld, v, lim, unit in (("x", ini.x, P, "m"), ("y", ini.y, P, "m"), ("theta", ini.theta, A, "rad"),
                              ("theta1", ini.theta1, A, "rad"),
                              *((f"arm[{i}]", a, A, "rad") for i, a in enumerate(ini.arm))):  # fmt: skip
        need(abs(v) <= lim, f"initial.{fld}", f"must be within +-{lim:g} {unit}, got {v:g}")
    for part, bad in (
        ("actuators", sc.actuators.problem(dims.tau_names, sc.plant.engine)),
        ("sensors.encoder", sc.sensors.encoder.problem(dims.tau_names, dt)),
        ("sensors.force", sc.sensors.force.problem(dt)),
    ):  # fmt: skip
        if bad is not None:
            raise ScenarioError(f"{part}.{bad[0]}", bad[1], src)
    for i, f in enumerate(sc.faults):
        bad = f.check_robot(dims.tau_names, not mjcf) or f.check_scenario(sc)
        if bad is not None:
            raise ScenarioError(f"faults[{i}].{bad[0]}", bad[1], src)
        need(sc.plant.engine == "mujoco" or not getattr(f, "needs_mujoco", False), f"faults[{i}].kind",
             f"{f.kind} acts on MuJoCo's contacts and geometry: it needs plant.engine = \"mujoco\"")  # fmt: skip
    surface = [i for i, f in enumerate(sc.faults) if f.replaces_surface]
    need(len(surface) <= 1, f"faults[{surface[-1]}].kind" if surface else "faults",
         "at most one fault that replaces the surface (surface_step, surface_gap) per scenario")  # fmt: skip


def _faults(tables: Any, source: str) -> tuple[fault_kinds.Fault, ...]:
    """The ``[[faults]]`` entries as Fault objects; an error names ``faults[i].<key>``."""
    if not isinstance(tables, (list, tuple)):
        raise ScenarioError("faults", "must be a list of tables ([[faults]] entries)", source)
    out = []
    for i, table in enumerate(tables):
        try:
            out.append(fault_kinds.make(table))
        except MobmanError as exc:
            name = getattr(exc, "name", "")
            raise ScenarioError(f"faults[{i}].{name}" if name else f"faults[{i}]", str(exc), source) from None
    return tuple(out)


def _actuators(table: Any, source: str) -> ActuatorsSpec:
    """``[actuators]`` (its keys: a ``MotorSpec`` for every motor) and its ``[actuators.<joint>]`` sub-tables
    (one motor's), typed as ``MotorSpec``'s fields; the joints' names and the values are checked in ``_check``."""
    if not isinstance(table, Mapping):
        raise ScenarioError("actuators", "must be a table ([actuators], [actuators.<joint>])", source)
    common, joints = motor_tables(table)
    _build(MotorSpec, common, "actuators", source)
    for j, t in joints.items():
        _build(MotorSpec, t, f"actuators.{key(j)}", source)
    typed = {k: _convert(v, _hints(MotorSpec)[k], f"actuators.{k}", source) for k, v in common.items()}
    return ActuatorsSpec(
        common=typed,
        joints={j: {k: _convert(v, _hints(MotorSpec)[k], f"actuators.{key(j)}.{k}", source) for k, v in t.items()}
                for j, t in joints.items()},
    )  # fmt: skip


def from_dict(data: Mapping[str, Any], *, source: str = "") -> Scenario:
    """Validate a scenario table (as parsed from TOML) and build the Scenario."""
    if not isinstance(data, Mapping):
        raise ScenarioError("(top level)", "must be a table", source)
    data = {k: v for k, v in data.items() if k != "source"}
    _refuse_keys_for_robot(data, source)
    faults = _faults(data.pop("faults", ()), source)
    actuators = _actuators(data.pop("actuators", {}), source)
    sc = _build(Scenario, data, "", source)
    sc = dataclasses.replace(sc, source=source, faults=faults, actuators=actuators)
    sc = _sized(sc)
    _check(sc)
    return sc


#: the keys a scenario of a robot read from a URDF may not hold (those of a robot written in MJCF), and why
_NOT_FOR_A_DESCRIBED_ROBOT = {
    "scene": "selects a scene of a robot written in MJCF; a URDF robot's table comes with its description",
    "initial.theta1": (
        "is the first joint of a robot written in MJCF (the seed's); a URDF robot's arm starts at initial.arm"
    ),
}


def _refuse_keys_for_robot(data: Mapping[str, Any], source: str) -> None:
    """A key that does not apply to the scenario's robot read from a URDF (``robot = ...``) is an error naming it,
    never ignored; a robot written in MJCF takes them (and refuses ``initial.arm`` and ``dependent``, ``_check``)."""
    if not data.get("robot") or not isinstance(data["robot"], str):
        return
    from mobman_mj.robots import resolve

    try:
        if resolve(data["robot"], Path(source).parent if source else None).is_mjcf:
            return
    except MobmanError:
        pass  # ``robot`` itself is refused later (``scenario_robot``), naming it
    initial = data.get("initial")
    present = {"scene": "scene" in data, "initial.theta1": isinstance(initial, Mapping) and "theta1" in initial}
    for fld, why in _NOT_FOR_A_DESCRIBED_ROBOT.items():
        if present[fld]:
            raise ScenarioError(fld, f"does not apply to robot {short_repr(data['robot'])}: it {why}", source)
    if data.get("dependent", None) == "":
        raise ScenarioError("dependent", "is empty: name an arm coordinate, or leave the key out for the default "
                            "(the arm joint with the largest |dh/dq| at the start)", source)  # fmt: skip


#: what a per-coordinate vector left out means, for every coordinate of zeta (``reference.offset``: the start's,
#: ``start_zeta``)
_PER_COORDINATE_DEFAULTS = {"rate": 0.0, "sin_amp": 0.0, "cos_amp": 0.0, "omega": 1.0}
_SETTLE_BAND_DEFAULT = 0.02


def start_zeta(sc: Scenario, dims: Dims) -> tuple[float, ...]:
    """zeta (nz,) (m, rad) at the scenario's start, as ``[initial]`` gives it: the nominal coordinates
    ``q = [x, y, theta, wheel_R, wheel_L, arm ...]`` (5 + n,) with the arm at ``theta1`` (the seed's robot) or
    ``arm`` (a described robot; left out: its press configuration), read at ``dims.zeta_q``. The dependent
    coordinate, which the run solves onto the constraint, is not in zeta: this is the start the run has."""
    ini = sc.initial
    if not written_in_mjcf(sc):
        arm = ini.arm or scenario_robot(sc).press_configuration
    else:
        arm = (ini.theta1,) + (0.0,) * (dims.n_arm - 1)  # (theta2, the dependent one, is not in zeta)
    q = (ini.x, ini.y, ini.theta, 0.0, 0.0, *arm)
    return tuple(float(q[i]) for i in dims.zeta_q)


def _sized(sc: Scenario) -> Scenario:
    """The per-coordinate vectors left out (empty) filled with their defaults, one per coordinate of zeta (3 for the
    2-link robot, 1 + n for a described robot of n arm joints); ``reference.offset`` left out is the start's zeta
    (``start_zeta``), so that a reference needs only the amplitudes and frequencies of the coordinates it moves.
    Such an offset is marked as the start's: ``to_dict`` leaves it out again, so a changed ``[initial]`` (an
    override, a sweep's point) moves it along."""
    nz = 1 + len(scenario_description(sc).arm_joints)
    ref = {k: (v,) * nz for k, v in _PER_COORDINATE_DEFAULTS.items() if not getattr(sc.reference, k)}
    if not sc.reference.offset:
        ref["offset"] = start_zeta(sc, scenario_dims(sc))
    changes: dict[str, Any] = {}
    if ref:
        changes["reference"] = dataclasses.replace(sc.reference, **ref)
        if "offset" in ref:
            object.__setattr__(changes["reference"], "_offset_from_start", True)
    if not sc.settle_band:
        changes["settle_band"] = (_SETTLE_BAND_DEFAULT,) * nz
    return dataclasses.replace(sc, **changes) if changes else sc


def to_dict(sc: Scenario) -> dict[str, Any]:
    """The scenario as TOML-ready data (``from_dict(to_dict(sc))`` gives ``sc`` back)."""
    d = dataclasses.asdict(sc)
    d.pop("source")
    if getattr(sc.reference, "_offset_from_start", False):
        d["reference"]["offset"] = []  # (the start's: resolved again from [initial] by from_dict)
    if not written_in_mjcf(sc):  # the keys of a robot written in MJCF, refused on a URDF's (``_refuse_keys_for_robot``)
        d.pop("scene")
        d["initial"].pop("theta1")
        if not sc.dependent:
            d.pop("dependent")
    d["plant"]["payload_steps"] = [dict(s) for s in d["plant"]["payload_steps"]]
    d["faults"] = [f.to_table() for f in sc.faults]
    # the hardware's tables only where a model is set (a scenario without them writes the same text as before)
    d.pop("actuators")
    if not sc.actuators.is_default:
        d["actuators"] = sc.actuators.to_table()
    for part, spec in (("encoder", sc.sensors.encoder), ("force", sc.sensors.force)):
        if spec == type(spec)():
            d["sensors"].pop(part)
    return d


#: the first line of a scenario file written by ``dumps`` (a comment: the file stays a scenario file like any other)
WRITTEN_HEADER = "# A resolved mobman-mj scenario (overrides applied, paths absolute): scenario.load reads it back.\n"


def with_absolute_paths(sc: Scenario) -> Scenario:
    """``sc`` with its MJCF scene, its robot's description file and its ``file.py:Name`` laws as absolute paths
    (resolved against its file's folder, as a run resolves them), so that it means the same from any folder; a
    built-in scene, a registered robot or a named law is kept."""
    scenes = dict(scenario_description(sc).scenes) if written_in_mjcf(sc) else {sc.scene: ""}
    scene = sc.scene if sc.scene in scenes else str(sc.scene_path.resolve())
    base = Path(sc.source).parent if sc.source else Path(".")
    robot = sc.robot
    if robot:
        from mobman_mj.robots import is_file_spec

        if is_file_spec(robot) and not Path(robot).is_absolute():
            robot = str((base / robot).resolve())
    laws = []
    for c in sc.controllers:
        target, sep, attr = c.rpartition(":")
        if sep and target.endswith(".py") and not Path(target).is_absolute():
            c = f"{(base / target).resolve()}:{attr}"
        laws.append(c)
    if scene == sc.scene and tuple(laws) == sc.controllers and robot == sc.robot:
        return sc
    return dataclasses.replace(sc, scene=scene, controllers=tuple(laws), robot=robot)


def dumps(sc: Scenario) -> str:
    """The scenario as TOML text (``WRITTEN_HEADER``, then ``to_dict(with_absolute_paths(sc))`` by ``tomli_w``):
    ``load`` of a file holding it gives ``with_absolute_paths(sc)`` back, ``source`` aside (the new file's path).
    The same scenario always gives the same text (its SHA-256 identifies it)."""
    import tomli_w

    return WRITTEN_HEADER + tomli_w.dumps(to_dict(with_absolute_paths(sc)))


def write(sc: Scenario, path: str | Path) -> str:
    """Write ``dumps(sc)`` to ``path`` whole or not at all (a temporary file beside it, renamed over it), UTF-8;
    returns the text written."""
    p = Path(path)
    text = dumps(sc)
    tmp = p.with_name(f".{p.name}.tmp")
    tmp.write_bytes(text.encode("utf-8"))
    tmp.replace(p)
    return text


def read_toml(path: str | Path, what: str = "scenario", max_bytes: int = limits.MAX_SCENARIO_BYTES) -> dict[str, Any]:
    """The table of a TOML file (UTF-8, a leading byte-order mark dropped, at most ``max_bytes``); a missing,
    unreadable, oversized, non-UTF-8 or malformed file is a ``ScenarioError`` naming it (``what``: "scenario",
    "sweep", for the messages)."""
    p = Path(path)
    if not p.is_file():
        raise ScenarioError("(file)", f"no {what} file {str(p)!r}")
    try:
        size = p.stat().st_size
        if size > max_bytes:
            raise ScenarioError("(file)", f"{size} bytes; a {what} file has at most {max_bytes}", str(p))
        raw = p.read_bytes()
    except OSError as exc:
        raise ScenarioError("(file)", f"cannot read: {exc.strerror or exc}", str(p)) from None
    try:
        text = raw.decode("utf-8-sig")  # TOML is UTF-8; a leading byte-order mark is dropped
    except UnicodeDecodeError as exc:
        raise ScenarioError(
            "(file)", f"not UTF-8 text (byte {raw[exc.start]:#04x} at offset {exc.start})", str(p)
        ) from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError("(syntax)", f"not valid TOML: {exc}", str(p)) from None
    except RecursionError:
        raise ScenarioError("(syntax)", "arrays or tables nested too deeply", str(p)) from None
    except ValueError as exc:  # tomllib lets int()'s refusal of an integer with over 4300 digits through
        raise ScenarioError("(syntax)", f"not valid TOML: {exc}", str(p)) from None


def load(path: str | Path) -> Scenario:
    """Load and validate a scenario file (UTF-8 TOML, at most ``limits.MAX_SCENARIO_BYTES``)."""
    return from_dict(read_toml(path), source=str(Path(path)))


def shipped() -> dict[str, Path]:
    """The scenario files shipped in ``scenarios/``, by name."""
    return {p.stem: p for p in sorted(SCENARIO_DIR.glob("*.toml"))}


def resolve(name_or_path: str | Path) -> Scenario:
    """A shipped scenario by name, or a scenario file by path."""
    s = str(name_or_path)
    files = shipped()
    if s in files:
        return load(files[s])
    if s.endswith(".toml") or Path(s).exists():
        return load(s)
    raise UnknownNameError("scenario", s, files)
