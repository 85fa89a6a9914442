"""A robot description file (TOML) read into a ``RobotDescription``, validated against the robot's own URDF.

The file's keys are ``RobotDescription``'s fields (docs: "Robot description files")::

    name = "rover"                          # required; a word
    urdf = "rover.urdf"                     # the URDF, relative to this file; or
    # package = "example-robot-data"        #   an installed distribution and
    # urdf_file = "tiago_no_hand.urdf"      #   the URDF's file name in it
    platform_body = "base_link"             # the URDF's root link
    forward_axis = "x"                      # "x" or "y": the axis positive wheel rates drive along
    wheel_joints = ["wheel_r", "wheel_l"]   # right, left
    wheel_radius_m = 0.1
    wheel_track_m = 0.4
    caster_bodies = ["caster_link"]         # each with one collision sphere
    arm_joints = ["j1", "j2", "j3"]         # base to tip, along one chain
    held_joints = { head_joint = 0.0 }      # optional: the other moving joints, welded at these values
    sensor_body = "wrist_link"              # the wrist force/torque sensor's link
    tool_body = "tool_link"                 # at or beyond the sensor
    tip_offset_m = [0.0, 0.0, 0.05]         # the tip sphere's centre in tool_body's frame
    tip_radius_m = 0.01
    press_configuration = [0.0, 0.5, 1.0]   # optional: solved from the table's height (``robots.press``)
    # press_seed = [0.0, 0.3, 0.3]          # optional, without press_configuration: where the solver starts
    collision_primitives = { arm_link = "capsule" }   # optional: links whose collision meshes MuJoCo cannot read

    [surface]                               # the table, with the robot at its start pose (the origin)
    height_m = 0.5
    centre_xy_m = [0.6, 0.0]
    half_size_xy_m = [0.3, 0.5]
    thickness_m = 0.04                      # optional

Every error is a ``RobotFileError`` naming the file, the key and, for a name, what the URDF has
(``wheel_joints[1]: no joint 'x' in rover.urdf; its joints: ...``); ``mobman`` exits 2 on it. An unknown key is
refused. A description file is read once per process and file version (path, modification time, size).
"""

from __future__ import annotations

import functools
import math
import re
import tomllib
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from mobman_mj import limits
from mobman_mj.errors import MobmanError, short_repr
from mobman_mj.robots.description import PRIMITIVES, RobotDescription, Surface
from mobman_mj.robots.urdf import locate

#: the URDF joint types an arm or held joint may have (one degree of freedom)
ONE_DOF = ("revolute", "continuous", "prismatic")
#: the URDF joint types a driven wheel may have
WHEEL_TYPES = ("revolute", "continuous")
#: the URDF joint types an arm joint may have (``continuous`` is Pinocchio's two-entry unbounded joint)
ARM_TYPES = ("revolute", "prismatic")

_NAME = re.compile(rf"[A-Za-z0-9][A-Za-z0-9_-]{{0,{limits.MAX_NAME_CHARS - 1}}}")


@dataclass(frozen=True)
class Key:
    """One key of a description file: whether it must be given, what its value is, what it means (the docs'
    reference is generated from these, ``scripts/gen_docs.py``)."""

    required: bool
    value: str
    meaning: str


#: the keys of a description file, in the order the reference lists them
KEYS: dict[str, Key] = {
    "name": Key(True, "a word", "the robot's name: what a scenario's `robot` and `mobman check --robot` call it"),
    "urdf": Key(
        False,
        "a path",
        "the URDF file, relative to the description file (or give `package` and "
        "`urdf_file`); its `package://NAME/` meshes are found above it or in an installed distribution",
    ),
    "package": Key(
        False,
        "a distribution's name",
        "the installed distribution that ships the URDF (with `urdf_file`), e.g. `example-robot-data`",
    ),
    "urdf_file": Key(False, "a file name", "the URDF's file name in `package`"),
    "platform_body": Key(
        True, "a link", "the URDF's root link: the platform (MuJoCo's free joint, Pinocchio's planar joint)"
    ),
    "forward_axis": Key(True, '"x" or "y"', "the platform's axis along which positive wheel rates drive it"),
    "wheel_joints": Key(
        True, "2 joints", "the driven wheels, right then left (revolute or continuous, with an effort limit)"
    ),
    "wheel_radius_m": Key(True, "m, > 0", "the driven wheels' radius"),
    "wheel_track_m": Key(True, "m, > 0", "the distance between the two wheels' contact points"),
    "caster_bodies": Key(
        True, "links", "the passive casters' links, each with one collision sphere (its ball); may be empty"
    ),
    "arm_joints": Key(
        True,
        "joints",
        "the arm's joints, base to tip along one chain (revolute or prismatic, with "
        "an effort limit): the generalised coordinates, one of them dependent",
    ),
    "held_joints": Key(
        False,
        "a table joint = value",
        "every other moving joint, welded at the value (rad or m) "
        "in both engines; a moving joint with no role is an error",
    ),
    "sensor_body": Key(True, "a link", "the wrist force/torque sensor's link, beyond the last arm joint"),
    "tool_body": Key(True, "a link", "the link that carries the tip, at or beyond `sensor_body`"),
    "tip_offset_m": Key(True, "3 numbers, m", "the tip sphere's centre in `tool_body`'s frame"),
    "tip_radius_m": Key(True, "m, > 0", "the tip sphere's radius"),
    "press_configuration": Key(
        False,
        "one number per arm joint",
        "the arm's pose (rad or m) at which the tip "
        "touches the table with the platform at the origin; left out: solved from the "
        "table's height (`press_seed`)",
    ),
    "press_seed": Key(
        False,
        "one number per arm joint",
        "where the solver of a left-out `press_configuration` starts (default: the URDF's zero pose)",
    ),
    "collision_primitives": Key(
        False,
        "a table link = kind",
        "links whose collision meshes MuJoCo cannot read "
        "(COLLADA): one `box`, `cylinder`, `capsule` or `ellipsoid` fitted to the link's "
        "visual mesh replaces them",
    ),
    "surface": Key(True, "a table", "the table top that only the tip touches (`[surface]`, below)"),
}
SURFACE_KEYS: dict[str, Key] = {
    "height_m": Key(True, "m", "the world height of the table's top"),
    "centre_xy_m": Key(
        True, "2 numbers, m", "the table's centre in the world, the robot at the origin facing its forward axis"
    ),
    "half_size_xy_m": Key(True, "2 numbers, m, > 0", "half the table's length and depth"),
    "thickness_m": Key(False, "m, > 0", "the table slab's thickness (default 0.04)"),
}
#: the keys of a description file of a robot written in MJCF (``mjcf`` instead of ``urdf``), in the reference's order
MJCF_KEYS: dict[str, Key] = {
    "name": KEYS["name"],
    "mjcf": Key(
        True,
        "a path",
        "the robot's MJCF file, relative to the description file (the seed's robot.xml): "
        "a body with a free joint, joint torque motors of gear 1 on the wheels and the arm",
    ),
    "platform_body": Key(True, "a body", "the body that carries the MJCF's free joint: the platform"),
    "forward_axis": KEYS["forward_axis"],
    "wheel_joints": Key(True, "2 joints", "the driven wheels' hinge joints, right then left, each with a motor"),
    "wheel_geoms": Key(True, "2 geoms", "the driven wheels' contact spheres, right then left, on their bodies"),
    "wheel_radius_m": Key(True, "m, > 0", "the driven wheels' radius: their contact spheres' radius"),
    "wheel_track_m": Key(True, "m, > 0", "the distance between the two wheels' contact points (their bodies)"),
    "caster_geoms": Key(True, "geoms", "the passive casters' contact spheres; may be empty"),
    "arm_joints": Key(True, "joints", "the arm's hinge joints, base to tip along one chain, each with a motor"),
    "tip_geom": Key(True, "a geom", "the tip sphere (its body is the tool, its position and size the tip's)"),
    "press_configuration": Key(
        True,
        "one number per arm joint",
        "the arm's pose (rad) at which the tip touches the surface of the first scene with the platform at the origin",
    ),
    "scenes": Key(
        True,
        "a table name = path",
        "the worlds a scenario's `scene` chooses from (the first is the "
        "default), each an MJCF file relative to the description file: the robot, a floor, and a plane "
        "geom `surface` the tip presses (a table top, a wall)",
    ),
}
#: keys of a URDF robot's file that this version does not read yet, and what to do instead
NOT_YET = {
    "wall": (
        "a [wall] is not available on a robot read from a URDF yet: its tip presses the [surface] table "
        "(a robot written in MJCF names its wall scene in [scenes])"
    ),
}


class RobotFileError(MobmanError, ValueError):
    """A robot description file is malformed; ``field`` is the key (``wheel_joints[1]``), ``source`` the file."""

    def __init__(self, field: str, message: str, source: str = ""):
        self.field, self.source = field, source
        where = f"{source}: " if source else ""
        super().__init__(f"{where}{field}: {message}")


@dataclass(frozen=True)
class URDFFacts:
    """What a description is checked against, read from the raw URDF file.

    name: the file's name. links: its link names. joints: joint name -> (type, parent link, child link).
    efforts: joint name -> ``<limit effort>``. limits: joint name -> (lower, upper) where the URDF bounds it.
    spheres: link name -> how many collision spheres it has. root: the root link.
    """

    name: str
    links: tuple[str, ...]
    joints: dict[str, tuple[str, str, str]]
    efforts: dict[str, float]
    limits: dict[str, tuple[float, float]]
    spheres: dict[str, int]
    root: str

    def parent_link(self, link: str) -> str | None:
        for _type, parent, child in self.joints.values():
            if child == link:
                return parent
        return None

    def is_at_or_below(self, link: str, ancestor: str) -> bool:
        """Whether ``link`` is ``ancestor`` or in its subtree."""
        seen: str | None = link
        while seen is not None:
            if seen == ancestor:
                return True
            seen = self.parent_link(seen)
        return False


def read_urdf_facts(path: Path, source: str) -> URDFFacts:
    """The links, joints and limits of the URDF at ``path`` (a file that cannot be parsed: ``urdf``'s error)."""
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise RobotFileError("urdf", f"cannot read the URDF {str(path)!r}: {exc}", source) from None
    if root.tag != "robot":
        raise RobotFileError("urdf", f"{path.name} is not a URDF (its root element is <{root.tag}>, not <robot>)",
                             source)  # fmt: skip
    links = tuple(link.get("name", "") for link in root.findall("link"))
    joints, efforts, bounds = {}, {}, {}
    for j in root.findall("joint"):
        name = j.get("name", "")
        parent, child = j.find("parent"), j.find("child")
        joints[name] = (j.get("type", ""), parent.get("link", "") if parent is not None else "",
                        child.get("link", "") if child is not None else "")  # fmt: skip
        limit = j.find("limit")
        if limit is not None and limit.get("effort") is not None:
            efforts[name] = float(limit.get("effort"))
        if j.get("type") in ("revolute", "prismatic") and limit is not None and limit.get("lower") is not None:
            bounds[name] = (float(limit.get("lower", "0")), float(limit.get("upper", "0")))
    spheres = {link.get("name", ""): len(link.findall("collision/geometry/sphere")) for link in root.findall("link")}
    children = {c for _t, _p, c in joints.values()}
    roots = [link for link in links if link not in children]
    return URDFFacts(path.name, links, joints, efforts, bounds, spheres, roots[0] if roots else "")


# --- the file's values, by type ------------------------------------------------------------------------------
class _Reader:
    """Typed access to a description file's table; each error names the key and the file."""

    def __init__(self, table: Mapping[str, Any], source: str, prefix: str = ""):
        self.table, self.source, self.prefix = table, source, prefix

    def fail(self, key: str, message: str) -> RobotFileError:
        return RobotFileError(f"{self.prefix}{key}", message, self.source)

    def string(self, key: str, default: str | None = None) -> str:
        v = self.table.get(key, default)
        if not isinstance(v, str) or (not v and default is None):
            raise self.fail(key, f"must be a non-empty string, got {short_repr(v)}")
        return v

    def number(self, key: str, *, default: float | None = None, positive: bool = False, value: Any = None) -> float:
        v = self.table.get(key, default) if value is None else value
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
            raise self.fail(key, f"must be a finite number, got {short_repr(v)}")
        if positive and not v > 0:
            raise self.fail(key, f"must be > 0, got {v}")
        return float(v)

    def numbers(self, key: str, n: int | None = None, what: str = "") -> tuple[float, ...]:
        v = self.table.get(key)
        if not isinstance(v, list):
            raise self.fail(key, f"must be a list of numbers{what}, got {short_repr(v)}")
        if n is not None and len(v) != n:
            raise self.fail(key, f"must have {n} numbers{what}, got {len(v)}: {short_repr(v)}")
        return tuple(self.number(f"{key}[{i}]", value=x) for i, x in enumerate(v))

    def strings(self, key: str, n: int | None = None, *, allow_empty: bool = False) -> tuple[str, ...]:
        v = self.table.get(key)
        if not isinstance(v, list) or not all(isinstance(x, str) and x for x in v):
            raise self.fail(key, f"must be a list of names (strings), got {short_repr(v)}")
        if n is not None and len(v) != n:
            raise self.fail(key, f"must have {n} names, got {len(v)}: {short_repr(v)}")
        if not v and not allow_empty:
            raise self.fail(key, "must name at least one")
        return tuple(v)

    def names_to(self, key: str, kind: type) -> dict[str, Any]:
        v = self.table.get(key, {})
        if not isinstance(v, Mapping):
            raise self.fail(key, f"must be a table of name = value, got {short_repr(v)}")
        out = {}
        for k, x in v.items():
            if kind is float:
                out[str(k)] = self.number(f"{key}.{k}", value=x)
            elif not isinstance(x, kind):
                raise self.fail(f"{key}.{k}", f"must be a {kind.__name__}, got {short_repr(x)}")
            else:
                out[str(k)] = x
        return out


def _refuse_unknown(table: Mapping[str, Any], keys: Mapping[str, Key], source: str, prefix: str = "") -> None:
    for k in table:
        if k in NOT_YET and not prefix:
            raise RobotFileError(k, NOT_YET[k], source)
        if k not in keys:
            raise RobotFileError(f"{prefix}{k}", f"unknown key; valid keys: {', '.join(keys)}", source)
    for k, spec in keys.items():
        if spec.required and k not in table:
            raise RobotFileError(f"{prefix}{k}", "missing (required)", source)


def _listing(names: tuple[str, ...] | list[str]) -> str:
    return ", ".join(names) if names else "(none)"


def from_table(table: Mapping[str, Any], *, source: str = "", base_dir: Path | None = None) -> RobotDescription:
    """Validate a description table (as parsed from TOML; ``source``: its file, for messages and for ``urdf``
    relative to ``base_dir``, default that file's folder) against its URDF, and build the description; a left-out
    ``press_configuration`` is solved (``robots.press.solve_press_configuration``). A table with ``mjcf`` is a
    robot written in MJCF (``from_mjcf_table``)."""
    if not isinstance(table, Mapping):
        raise RobotFileError("(top level)", "must be a table", source)
    if "mjcf" in table:
        return from_mjcf_table(table, source=source, base_dir=base_dir)
    _refuse_unknown(table, KEYS, source)
    r = _Reader(table, source)
    name = r.string("name")
    if _NAME.fullmatch(name) is None:
        raise r.fail("name", f"must be a word of ASCII letters, digits, _ and -, got {short_repr(name)}")
    base = base_dir if base_dir is not None else (Path(source).parent if source else Path("."))
    has_urdf, has_pkg = "urdf" in table, "package" in table or "urdf_file" in table
    if has_urdf == has_pkg:
        raise r.fail("urdf", "give either `urdf` (a path relative to this file), or `package` and `urdf_file`"
                     + (", not both" if has_urdf else ""))  # fmt: skip
    src: dict[str, str] = {}
    if has_urdf:
        path = Path(r.string("urdf"))
        path = path if path.is_absolute() else (base / path)
        if not path.is_file():
            raise r.fail("urdf", f"no file {str(path)!r}")
        src["urdf_path"] = str(path.resolve())
    else:
        src["package"], src["urdf_file"] = r.string("package"), r.string("urdf_file")
    located, _version = locate(
        name, path=src.get("urdf_path", ""), package=src.get("package", ""), urdf_file=src.get("urdf_file", "")
    )
    facts = read_urdf_facts(located, source)
    in_file = f"in {facts.name}"

    def link(key: str, value: str) -> str:
        if value not in facts.links:
            raise r.fail(key, f"no link {value!r} {in_file}; its links: {_listing(facts.links)}")
        return value

    def joint(key: str, value: str, types: tuple[str, ...]) -> str:
        if value not in facts.joints:
            raise r.fail(key, f"no joint {value!r} {in_file}; its joints: {_listing(list(facts.joints))}")
        kind = facts.joints[value][0]
        if kind not in types:
            raise r.fail(key, f"joint {value!r} is {kind} {in_file}; it must be {' or '.join(types)}")
        return value

    platform = link("platform_body", r.string("platform_body"))
    if platform != facts.root:
        raise r.fail("platform_body", f"{platform!r} is not the root link of {facts.name} (its root: {facts.root!r})")
    forward = r.string("forward_axis")
    if forward not in ("x", "y"):
        raise r.fail("forward_axis", f'must be "x" or "y", got {short_repr(forward)}')
    wheels = r.strings("wheel_joints", 2)
    for i, w in enumerate(wheels):
        joint(f"wheel_joints[{i}]", w, WHEEL_TYPES)
    casters = r.strings("caster_bodies", allow_empty=True)
    for i, c in enumerate(casters):
        link(f"caster_bodies[{i}]", c)
        if facts.spheres.get(c, 0) != 1:
            raise r.fail(f"caster_bodies[{i}]", f"link {c!r} has {facts.spheres.get(c, 0)} collision spheres "
                         f"{in_file}; a caster's link needs exactly one (its ball)")  # fmt: skip
    arm = r.strings("arm_joints")
    for i, a in enumerate(arm):
        joint(f"arm_joints[{i}]", a, ARM_TYPES)
    for i in range(1, len(arm)):
        if not facts.is_at_or_below(facts.joints[arm[i]][1], facts.joints[arm[i - 1]][2]):
            raise r.fail(f"arm_joints[{i}]", f"{arm[i]!r} is not beyond {arm[i - 1]!r} {in_file}: list the arm's "
                         "joints base to tip, along one chain")  # fmt: skip
    held = r.names_to("held_joints", float)
    for h in held:
        joint(f"held_joints.{h}", h, ONE_DOF)
    roles: dict[str, str] = {}
    for role, names in (("wheel_joints", wheels), ("arm_joints", arm), ("held_joints", tuple(held))):
        for j in names:
            if j in roles:
                raise r.fail(role, f"joint {j!r} is already in {roles[j]}: a joint has one role")
            roles[j] = role
    for j, (kind, _p, _c) in facts.joints.items():
        if kind != "fixed" and j not in roles:
            raise r.fail("held_joints", f"joint {j!r} ({kind}) {in_file} has no role: name it in arm_joints or "
                         "held_joints (with the value it is held at)")  # fmt: skip
    for key_, names in (("wheel_joints", wheels), ("arm_joints", arm)):
        for i, j in enumerate(names):
            if j not in facts.efforts:
                raise r.fail(f"{key_}[{i}]", f"joint {j!r} has no <limit effort> {in_file}: its motor's torque bound")
    sensor = link("sensor_body", r.string("sensor_body"))
    if not facts.is_at_or_below(sensor, facts.joints[arm[-1]][2]):
        raise r.fail("sensor_body", f"{sensor!r} is not beyond the last arm joint {arm[-1]!r} {in_file}")
    tool = link("tool_body", r.string("tool_body"))
    if not facts.is_at_or_below(tool, sensor):
        raise r.fail("tool_body", f"{tool!r} is not at or beyond the sensor's link {sensor!r} {in_file}")
    tip_offset = r.numbers("tip_offset_m", 3, " (m, in tool_body's frame)")
    tip_radius = r.number("tip_radius_m", positive=True)
    radius = r.number("wheel_radius_m", positive=True)
    track = r.number("wheel_track_m", positive=True)
    primitives = r.names_to("collision_primitives", str)
    for lk, kind in primitives.items():
        link(f"collision_primitives.{lk}", lk)
        if kind not in PRIMITIVES:
            raise r.fail(f"collision_primitives.{lk}", f"must be one of {', '.join(PRIMITIVES)}, got {kind!r}")
    surface_table = table["surface"]
    if not isinstance(surface_table, Mapping):
        raise r.fail("surface", f"must be a table ([surface]), got {short_repr(surface_table)}")
    _refuse_unknown(surface_table, SURFACE_KEYS, source, "surface.")
    s = _Reader(surface_table, source, "surface.")
    half = s.numbers("half_size_xy_m", 2, " (m)")
    for i, h in enumerate(half):
        if not h > 0:
            raise s.fail(f"half_size_xy_m[{i}]", f"must be > 0, got {h}")
    surface = Surface(
        height_m=s.number("height_m"), centre_xy_m=s.numbers("centre_xy_m", 2, " (m)"), half_size_xy_m=half,
        thickness_m=s.number("thickness_m", default=0.04, positive=True),
    )  # fmt: skip
    n_arm = f" (rad or m), one per arm joint ({len(arm)})"
    if "press_configuration" in table and "press_seed" in table:
        raise r.fail("press_seed", "is where the solver of a left-out press_configuration starts: give one of them")
    given = "press_configuration" in table
    press = r.numbers("press_configuration" if given else "press_seed", len(arm), n_arm) if (
        given or "press_seed" in table) else (0.0,) * len(arm)  # fmt: skip
    for i, (a, v) in enumerate(zip(arm, press, strict=True)):
        lo, hi = facts.limits.get(a, (-math.inf, math.inf))
        if not lo <= v <= hi:
            key_ = "press_configuration" if given else "press_seed"
            if given or "press_seed" in table:
                raise r.fail(f"{key_}[{i}]", f"{v} is outside {a}'s limits [{lo}, {hi}] {in_file}")
    desc = RobotDescription(
        name=name, platform_body=platform, forward_axis=forward, wheel_joints=wheels, wheel_radius_m=radius,
        wheel_track_m=track, caster_bodies=casters, arm_joints=arm, held_joints=tuple(held.items()),
        sensor_body=sensor, tool_body=tool, tip_offset_m=tip_offset, tip_radius_m=tip_radius, surface=surface,
        press_configuration=press, collision_primitives=tuple(primitives.items()), source=source, **src,
    )  # fmt: skip
    if given:
        return desc
    from mobman_mj.robots.press import solve_press_configuration

    try:
        return replace(desc, press_configuration=solve_press_configuration(desc), press_seed=press)
    except MobmanError as exc:
        raise r.fail("press_configuration", f"left out, and not solved from the table's height: {exc}") from None


def _refuse_for_mjcf(table: Mapping[str, Any], source: str) -> None:
    for k in table:
        if k in KEYS and k not in MJCF_KEYS:
            raise RobotFileError(k, "does not apply to a robot written in MJCF (`mjcf`); its keys: "
                                 f"{', '.join(MJCF_KEYS)}", source)  # fmt: skip
    _refuse_unknown(table, MJCF_KEYS, source)


def _compile_mjcf(path: Path, key: str, r: _Reader):

    from mobman_mj.mjcf import compile_spec, load_spec

    try:
        return compile_spec(load_spec(path), path)
    except MobmanError as exc:
        raise r.fail(key, str(exc)) from None


def from_mjcf_table(table: Mapping[str, Any], *, source: str = "", base_dir: Path | None = None) -> RobotDescription:
    """``from_table`` for a robot written in MJCF (``MJCF_KEYS``): every name checked against the compiled MJCF
    (and each scene against its own file), the wheels' radius and track against their contact spheres and bodies."""
    import mujoco

    _refuse_for_mjcf(table, source)
    r = _Reader(table, source)
    name = r.string("name")
    if _NAME.fullmatch(name) is None:
        raise r.fail("name", f"must be a word of ASCII letters, digits, _ and -, got {short_repr(name)}")
    base = base_dir if base_dir is not None else (Path(source).parent if source else Path("."))

    def path_of(key: str, value: str) -> Path:
        p = Path(value)
        p = p if p.is_absolute() else base / p
        if not p.is_file():
            raise r.fail(key, f"no file {str(p)!r}")
        return p.resolve()

    mjcf = path_of("mjcf", r.string("mjcf"))
    m = _compile_mjcf(mjcf, "mjcf", r)
    in_file = f"in {mjcf.name}"
    obj = mujoco.mjtObj

    def names(kind, n: int) -> list[str]:
        return [mujoco.mj_id2name(m, kind, i) or "" for i in range(n)]

    def find(key: str, kind, what: str, value: str, n: int) -> int:
        i = mujoco.mj_name2id(m, kind, value)
        if i < 0:
            listing = _listing([x for x in names(kind, n) if x])
            raise r.fail(key, f"no {what} {value!r} {in_file}; its {what}s: {listing}")
        return i

    platform = r.string("platform_body")
    pb = find("platform_body", obj.mjOBJ_BODY, "body", platform, m.nbody)
    free = [j for j in range(m.njnt) if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE and m.jnt_bodyid[j] == pb]
    if not free:
        raise r.fail("platform_body", f"body {platform!r} has no free joint {in_file}")
    forward = r.string("forward_axis")
    if forward not in ("x", "y"):
        raise r.fail("forward_axis", f'must be "x" or "y", got {short_repr(forward)}')
    motors = {int(m.actuator_trnid[a, 0]) for a in range(m.nu) if m.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT}

    def hinge(key: str, value: str) -> int:
        j = find(key, obj.mjOBJ_JOINT, "joint", value, m.njnt)
        if m.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE:
            raise r.fail(key, f"joint {value!r} is not a hinge {in_file}")
        if j not in motors:
            raise r.fail(key, f"joint {value!r} has no joint motor {in_file}: its torque")
        return j

    def sphere(key: str, value: str) -> int:
        g = find(key, obj.mjOBJ_GEOM, "geom", value, m.ngeom)
        if m.geom_type[g] != mujoco.mjtGeom.mjGEOM_SPHERE:
            raise r.fail(key, f"geom {value!r} is not a sphere {in_file}")
        return g

    wheels = r.strings("wheel_joints", 2)
    wheel_joint_ids = [hinge(f"wheel_joints[{i}]", w) for i, w in enumerate(wheels)]
    wheel_geoms = r.strings("wheel_geoms", 2)
    for i, g in enumerate(wheel_geoms):
        gid = sphere(f"wheel_geoms[{i}]", g)
        if m.geom_bodyid[gid] != m.jnt_bodyid[wheel_joint_ids[i]]:
            raise r.fail(f"wheel_geoms[{i}]", f"geom {g!r} is not on the body of {wheels[i]!r} {in_file}")
    radius = r.number("wheel_radius_m", positive=True)
    track = r.number("wheel_track_m", positive=True)
    for i, g in enumerate(wheel_geoms):
        size = float(m.geom_size[m.geom(g).id][0])
        if size != radius:
            raise r.fail("wheel_radius_m", f"{radius} m, but wheel_geoms[{i}] {g!r} has radius {size} m {in_file}")
    bodies = [int(m.jnt_bodyid[j]) for j in wheel_joint_ids]
    apart = float(abs(m.body_pos[bodies[0]][0] - m.body_pos[bodies[1]][0]))
    if apart != track:
        raise r.fail("wheel_track_m", f"{track} m, but the wheels' bodies are {apart} m apart {in_file}")
    casters = r.strings("caster_geoms", allow_empty=True)
    for i, c in enumerate(casters):
        sphere(f"caster_geoms[{i}]", c)
    arm = r.strings("arm_joints")
    arm_ids = [hinge(f"arm_joints[{i}]", a) for i, a in enumerate(arm)]

    def beyond(body: int, ancestor: int) -> bool:
        while body > 0:
            if body == ancestor:
                return True
            body = int(m.body_parentid[body])
        return False

    for i in range(1, len(arm)):
        if not beyond(int(m.jnt_bodyid[arm_ids[i]]), int(m.jnt_bodyid[arm_ids[i - 1]])):
            raise r.fail(f"arm_joints[{i}]", f"{arm[i]!r} is not beyond {arm[i - 1]!r} {in_file}: list the arm's "
                         "joints base to tip, along one chain")  # fmt: skip
    roles = [*wheels, *arm]
    if len(set(roles)) != len(roles):
        raise r.fail("arm_joints", "a joint has two roles (a wheel and an arm joint, or listed twice)")
    for j in range(m.njnt):
        jn = mujoco.mj_id2name(m, obj.mjOBJ_JOINT, j) or f"#{j}"
        if m.jnt_type[j] != mujoco.mjtJoint.mjJNT_FREE and jn not in roles:
            raise r.fail("arm_joints", f"joint {jn!r} {in_file} has no role: name it in wheel_joints or arm_joints")
    tip = r.string("tip_geom")
    tg = sphere("tip_geom", tip)
    tool = int(m.geom_bodyid[tg])
    if not beyond(tool, int(m.jnt_bodyid[arm_ids[-1]])):
        raise r.fail("tip_geom", f"geom {tip!r} is not beyond the last arm joint {arm[-1]!r} {in_file}")
    press = r.numbers("press_configuration", len(arm), f" (rad), one per arm joint ({len(arm)})")
    scenes_table = r.names_to("scenes", str)
    if not scenes_table:
        raise r.fail("scenes", 'must name at least one scene (name = "scene.xml")')
    scenes = []
    for sname, file in scenes_table.items():
        key = f"scenes.{sname}"
        if _NAME.fullmatch(sname) is None:
            raise r.fail(key, "a scene's name must be a word of ASCII letters, digits, _ and -")
        p = path_of(key, file)
        sm = _compile_mjcf(p, key, r)
        for kind, what, value in ((obj.mjOBJ_BODY, "body", platform), (obj.mjOBJ_GEOM, "geom", "surface"),
                                  (obj.mjOBJ_GEOM, "geom", tip)):  # fmt: skip
            if mujoco.mj_name2id(sm, kind, value) < 0:
                raise r.fail(key, f"{p.name} has no {what} {value!r}: a scene holds the robot and a plane geom "
                             "'surface'")  # fmt: skip
        if sm.geom_type[sm.geom("surface").id] != mujoco.mjtGeom.mjGEOM_PLANE:
            raise r.fail(key, f"geom 'surface' of {p.name} is not a plane")
        scenes.append((sname, str(p)))
    return RobotDescription(
        name=name, platform_body=platform, forward_axis=forward, wheel_joints=wheels, wheel_radius_m=radius,
        wheel_track_m=track, caster_bodies=(), arm_joints=arm, held_joints=(), sensor_body="",
        tool_body=mujoco.mj_id2name(m, obj.mjOBJ_BODY, tool) or "",
        tip_offset_m=tuple(float(x) for x in m.geom_pos[tg]),
        tip_radius_m=float(m.geom_size[tg][0]), surface=None, press_configuration=press, source=source,
        mjcf_path=str(mjcf), scenes=tuple(scenes), wheel_geoms=wheel_geoms, caster_geoms=casters, tip_geom=tip,
    )  # fmt: skip


def read_table(path: Path) -> dict[str, Any]:
    """The table of a description file (UTF-8 TOML, a leading byte-order mark dropped, at most
    ``limits.MAX_SCENARIO_BYTES``); a file that cannot be read is a ``RobotFileError`` naming it."""
    source = str(path)
    try:
        size = path.stat().st_size
        if size > limits.MAX_SCENARIO_BYTES:
            raise RobotFileError("(file)", f"{size} bytes; a description file has at most {limits.MAX_SCENARIO_BYTES}",
                                 source)  # fmt: skip
        raw = path.read_bytes()
    except OSError as exc:
        raise RobotFileError("(file)", f"cannot read: {exc.strerror or exc}", source) from None
    try:
        return tomllib.loads(raw.decode("utf-8-sig"))
    except UnicodeDecodeError as exc:
        raise RobotFileError("(file)", f"not UTF-8 text (byte {raw[exc.start]:#04x} at offset {exc.start})",
                             source) from None  # fmt: skip
    except (tomllib.TOMLDecodeError, ValueError, RecursionError) as exc:
        raise RobotFileError("(syntax)", f"not valid TOML: {exc}", source) from None


@functools.lru_cache(maxsize=32)
def _load(path: str, mtime_ns: int, size: int) -> RobotDescription:
    return from_table(read_table(Path(path)), source=path)


def load(path: str | Path) -> RobotDescription:
    """Read and validate the robot description file at ``path`` (see the module docstring)."""
    p = Path(path)
    if not p.is_file():
        raise RobotFileError("(file)", f"no robot description file {str(p)!r}")
    st = p.stat()
    return _load(str(p), st.st_mtime_ns, st.st_size)
