"""Gains declared once: a law's gains are one frozen dataclass whose fields carry their unit, range and meaning.

Everything else derives from that declaration: the keys of a scenario's ``[gains.<law>]`` table (the field
names), their validation (type, length, range; ``Gains.__post_init__``), the text of ``mobman list`` and the
documentation (``describe``)::

    @dataclass(frozen=True)
    class MyGains(MotionForceGains):
        k_obs: float = gain(10.0, unit="1/s", doc="observer bandwidth", minimum=0.0, strict=True)

A field is a number (``float``), a switch (``bool``), a fixed-length vector (``length=n``: a tuple of floats;
a single number is broadcast to all entries) or a per-coordinate vector (``per_coordinate=True``: one entry per
zeta coordinate, whose count ``nz`` = 1 + n depends on the robot's arm of n joints). A per-coordinate gain holds a
number (every coordinate) or a list as given; ``Gains.for_robot(dims)`` checks a list's length against the
robot's ``nz`` and broadcasts a number, and a law built for a robot keeps those sized gains. Strings and
booleans are never accepted where a number belongs.

A scenario may also write a per-coordinate gain as a table, ``K_p = { scale_by_inertia = 10.0 }``: 10.0 times the
diagonal of the nominal model's reduced inertia ``M_L`` (seed eq. (17)) at the scenario's start, per coordinate,
``K_p[i] = 10.0 M_L[i, i]``, so that a gain for a new robot needs no hand-computed inertias. The factor's unit
is the gain's divided by the inertia's (kg on a metre coordinate, kg m^2 on a radian one): 1/s for ``K_p``,
1/s^2 for ``K_i``; a gain declares it (``gain(..., inertia_unit=...)``, ``mobman list --gains`` prints it).
``resolve_inertia_scaled`` turns such a table into the list the law is built with (``scenario.make_controller``,
where the run knows its start); the factor is checked against the gain's range (the inertias are positive), the
list again when the law is built.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from mobman_mj.errors import InvalidParameterError

if TYPE_CHECKING:
    from mobman_mj.dims import Dims


def gain(
    default: Any,
    *,
    unit: str,
    doc: str,
    minimum: float | None = None,
    maximum: float | None = None,
    strict: bool = False,
    length: int | None = None,
    per_coordinate: bool = False,
    inertia_unit: str = "",
    robot_default: Callable[[Dims], bool] | None = None,
) -> Any:
    """A gain field: ``default`` value, its ``unit``, a one-line ``doc``; for numbers a range
    (``minimum``/``maximum``; ``strict``: the minimum itself is excluded); ``length``: a vector of that many;
    ``per_coordinate``: one entry per zeta coordinate (a number for all of them, or a list of ``nz``);
    ``inertia_unit``: a per-coordinate gain's unit divided by the inertia's, the unit of its ``scale_by_inertia``
    factor (default: said as ``unit`` per kg or kg m^2); ``robot_default``: a switch whose default depends on the
    robot, ``robot_default(dims)`` (then ``default`` is its description, a string: the field holds None until
    ``for_robot``)."""
    if per_coordinate and length is not None:
        raise ValueError("a gain is either per_coordinate or of a fixed length, not both")
    if inertia_unit and not per_coordinate:
        raise ValueError("only a per_coordinate gain can be scaled by the inertia (inertia_unit)")
    if per_coordinate and not inertia_unit:
        inertia_unit = f"({unit}) per (kg, kg m^2)" if unit else "per (kg, kg m^2)"
    meta = {"unit": unit, "doc": doc, "minimum": minimum, "maximum": maximum, "strict": strict, "length": length,
            "per_coordinate": per_coordinate, "inertia_unit": inertia_unit, "robot_default": robot_default,
            "default_text": ""}  # fmt: skip
    if robot_default is not None:
        if not isinstance(default, str):
            raise ValueError("a switch with a robot_default has its description for its default")
        meta["default_text"] = default
        return dataclasses.field(default=None, metadata={"gain": meta})
    if length is not None and not isinstance(default, tuple):
        default = (float(default),) * length
    elif per_coordinate:
        default = tuple(float(x) for x in default) if isinstance(default, (list, tuple)) else float(default)
    return dataclasses.field(default=default, metadata={"gain": meta})


def _is_switch(f: dataclasses.Field) -> bool:
    return isinstance(f.default, bool) or f.metadata["gain"].get("robot_default") is not None


def _is_number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _check_number(name: str, value: Any, x: Any, meta: dict[str, Any], what: str) -> float:
    """``x`` (an entry of ``value``) as a float within the gain's range; ``what`` names the expected form."""
    if not _is_number(x) or not math.isfinite(x):
        raise InvalidParameterError(name, value, f"must be {what} (not a string, a boolean, inf or nan)")
    x = float(x)
    lo, hi, strict = meta["minimum"], meta["maximum"], meta["strict"]
    if lo is not None and (x < lo or (strict and x == lo)):
        raise InvalidParameterError(name, value, f"every entry must be finite and {'>' if strict else '>='} {lo:g}")
    if hi is not None and x > hi:
        raise InvalidParameterError(name, value, f"every entry must be <= {hi:g}")
    return x


def _convert(name: str, value: Any, f: dataclasses.Field) -> Any:
    meta = f.metadata["gain"]
    if meta.get("robot_default") is not None and value is None:
        return None  # (the robot's default: ``for_robot``)
    if _is_switch(f):
        if not isinstance(value, bool):
            raise InvalidParameterError(name, value, "must be true or false")
        return value
    if meta["per_coordinate"]:
        what = "a finite number or a list of finite numbers (one per zeta coordinate)"
        if isinstance(value, Mapping):
            raise InvalidParameterError(name, dict(value), f"must be {what} here: a table {{ {SCALE_BY_INERTIA} = k }} "
                                        "is a scenario's, resolved at its start (resolve_inertia_scaled)")  # fmt: skip
        if _is_number(value):
            return _check_number(name, value, value, meta, what)
        if not isinstance(value, (list, tuple)):
            raise InvalidParameterError(name, value, f"must be {what} (not a string, a boolean, inf or nan)")
        if not value:
            raise InvalidParameterError(name, value, "must have one entry per zeta coordinate, not none")
        return tuple(_check_number(name, value, x, meta, what) for x in value)
    n = meta["length"]
    if n is None:
        return _check_number(name, value, value, meta, "a finite number")
    what = f"a finite number or a list of {n} finite numbers"
    if _is_number(value):
        return (_check_number(name, value, value, meta, what),) * n
    if not isinstance(value, (list, tuple)):
        raise InvalidParameterError(name, value, f"must be {what} (not a string, a boolean, inf or nan)")
    if len(value) != n:
        raise InvalidParameterError(name, value, f"must have {n} entries")
    return tuple(_check_number(name, value, x, meta, what) for x in value)


#: the key of a per-coordinate gain's table form: ``K_p = { scale_by_inertia = 10.0 }``
SCALE_BY_INERTIA = "scale_by_inertia"


def inertia_factor(name: str, value: Any, f: dataclasses.Field) -> float:
    """The factor of gain ``name``'s table form ``value`` (``{ scale_by_inertia = k }``), checked against the
    gain's range; an ``InvalidParameterError`` names ``name.<key>`` (an unknown key, or a bad factor) or ``name``
    (not a per-coordinate gain, no factor)."""
    meta = f.metadata["gain"]
    if not meta["per_coordinate"]:
        raise InvalidParameterError(name, dict(value), f"must be a finite number: a table {{ {SCALE_BY_INERTIA} = k }} "
                                    f"is for per-coordinate gains only, and {name} is one value for the whole "
                                    "robot")  # fmt: skip
    for k in value:
        if k != SCALE_BY_INERTIA:
            raise InvalidParameterError(f"{name}.{k}", value[k], f"unknown key; a per-coordinate gain's table has "
                                        f"one key, {SCALE_BY_INERTIA} (times the nominal M_L's diagonal at the "
                                        "start)")  # fmt: skip
    if SCALE_BY_INERTIA not in value:
        raise InvalidParameterError(name, dict(value), f"a table here needs {SCALE_BY_INERTIA} = <factor>")
    k = value[SCALE_BY_INERTIA]
    return _check_number(f"{name}.{SCALE_BY_INERTIA}", k, k, meta, f"a finite number (in {meta['inertia_unit']})")


def resolve_inertia_scaled(cls: type[Gains], table: Mapping[str, Any], inertia: Any) -> dict[str, Any]:
    """``table`` (a ``[gains.<law>]`` table of gains ``cls``) with each per-coordinate gain written
    ``{ scale_by_inertia = k }`` replaced by the list ``[k M_L[i, i] for each coordinate i]``, the other entries as
    they are. ``inertia``: the nominal M_L's diagonal at the start (nz,) (kg, kg m^2), or a function of no
    argument returning it (called only if a gain needs it). A table form that is malformed is an
    ``InvalidParameterError`` naming the gain and its key (``inertia_factor``); a key that is not a gain is left
    for the law to refuse."""
    fields = {f.name: f for f in dataclasses.fields(cls) if "gain" in f.metadata}
    out = dict(table)
    diag = None
    for name, value in table.items():
        if name not in fields or not isinstance(value, Mapping):
            continue
        k = inertia_factor(name, value, fields[name])
        if diag is None:
            diag = [float(x) for x in (inertia() if callable(inertia) else inertia)]
        out[name] = [k * m for m in diag]
    return out


@dataclass(frozen=True)
class Gains:
    """Base of every law's gains: validates and normalises each field from its ``gain`` metadata."""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            if "gain" in f.metadata:
                object.__setattr__(self, f.name, _convert(f.name, getattr(self, f.name), f))

    @classmethod
    def keys(cls) -> tuple[str, ...]:
        """The keys of a ``[gains.<law>]`` table: the declared fields, in order."""
        return tuple(f.name for f in dataclasses.fields(cls) if "gain" in f.metadata)

    def for_robot(self, dims: Dims) -> Gains:
        """These gains for a robot of ``dims``: each per-coordinate gain as a tuple of ``dims.nz`` entries (a number
        broadcast; a list must have ``nz`` entries, else ``InvalidParameterError`` naming the gain), and each switch
        left to the robot's default (``robot_default``) set by it."""
        nz, changes = dims.nz, {}
        for f in dataclasses.fields(self):
            if "gain" not in f.metadata:
                continue
            by_robot = f.metadata["gain"].get("robot_default")
            if by_robot is not None and getattr(self, f.name) is None:
                changes[f.name] = bool(by_robot(dims))
                continue
            if not f.metadata["gain"]["per_coordinate"]:
                continue
            v = getattr(self, f.name)
            if isinstance(v, tuple):
                if len(v) != nz:
                    names = ", ".join(dims.zeta_names)
                    raise InvalidParameterError(
                        f.name, list(v), f"must have {nz} entries, one per zeta coordinate ({names}), or be one number"
                    )
            else:
                changes[f.name] = (v,) * nz
        return dataclasses.replace(self, **changes) if changes else self

    @classmethod
    def size(cls, name: str, dims: Dims) -> int:
        """How many numbers gain ``name`` packs into for a robot of ``dims``: nz per coordinate, its length, or 1."""
        f = next((f for f in dataclasses.fields(cls) if f.name == name and "gain" in f.metadata), None)
        if f is None:
            raise KeyError(f"{cls.__name__} declares no gain {name!r}")
        m = f.metadata["gain"]
        return dims.nz if m["per_coordinate"] else (m["length"] or 1)

    @classmethod
    def describe(cls) -> list[dict[str, Any]]:
        """One entry per gain: key, default, unit, range, doc, per_coordinate and, for a per-coordinate gain,
        inertia_unit (its ``scale_by_inertia`` factor's unit) (for ``mobman list`` and the documentation)."""
        out = []
        for f in dataclasses.fields(cls):
            if "gain" not in f.metadata:
                continue
            m = f.metadata["gain"]
            rng = ""
            if m["minimum"] is not None:
                rng = f"{'>' if m['strict'] else '>='} {m['minimum']:g}"
            if m["maximum"] is not None:
                rng += f"{', ' if rng else ''}<= {m['maximum']:g}"
            if _is_switch(f):
                rng = "true/false"
            default = m.get("default_text") or f.default
            out.append({"key": f.name, "default": default, "unit": m["unit"], "range": rng, "doc": m["doc"],
                        "per_coordinate": m["per_coordinate"],
                        "inertia_unit": m.get("inertia_unit", "")})  # fmt: skip
        return out


def format_gains(cls: type[Gains], indent: str = "    ") -> str:
    """The gains of ``cls`` as text lines: ``key = default  [unit, range]  doc`` (a per-coordinate gain's bracket
    ends with ``each zeta coordinate``: its default applies to every coordinate, a list has one entry each; and
    ``or { scale_by_inertia = k } in <unit>``, k's unit)."""

    def fmt(v: Any) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, tuple):
            return "[" + ", ".join(f"{x:g}" for x in v) + "]"
        if isinstance(v, str):  # a robot's default, described
            return f"({v})"
        return f"{v:g}"

    lines = []
    for d in cls.describe():
        scaled = f"each zeta coordinate, or {{ {SCALE_BY_INERTIA} = k }} in {d['inertia_unit']}"
        each = scaled if d["per_coordinate"] else ""
        extra = ", ".join(x for x in (d["unit"], d["range"], each) if x)
        lines.append(f"{indent}{d['key']} = {fmt(d['default'])}  [{extra}]  {d['doc']}")
    return "\n".join(lines)


@dataclass(frozen=True)
class MotionForceGains(Gains):
    """The gains every seed law shares: the motion loop per zeta coordinate (y, theta, theta1 on the seed's robot;
    1 + n of them for an arm of n joints) and the force loop."""

    K_zeta: float | tuple[float, ...] = gain(
        1.0, per_coordinate=True, unit="1/s", minimum=0.0, strict=True, doc="zeta_r' = zeta_ref' - K_zeta e (seed: 1)",
        inertia_unit="1/(kg s), 1/(kg m^2 s)",
    )  # fmt: skip
    K_p: float | tuple[float, ...] = gain(
        1.0, per_coordinate=True, unit="N s/m, N m s/rad", minimum=0.0, strict=True, inertia_unit="1/s",
        doc="on r = e' + K_zeta e (seed: 1)",
    )  # fmt: skip
    K_i: float | tuple[float, ...] = gain(
        0.0, per_coordinate=True, unit="N/m, N m/rad", minimum=0.0, inertia_unit="1/s^2",
        doc="on the integral of r (seed: 0)",
    )  # fmt: skip
    K_f: float = gain(0.5, unit="1", minimum=0.0, doc="u_b per N of force error e_lambda (seed: 0.5)")
    K_fi: float = gain(0.0, unit="1/s", minimum=0.0, doc="on the integral of e_lambda (note E5 variant; seed: 0)")
    compensate_bias: bool = gain(
        False, unit="", doc="add the nominal -Z (C^1 zeta' + G^1 - u_a) to u_b instead of the printed feed-forward (E5)"
    )
