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
"""

from __future__ import annotations

import dataclasses
import math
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
) -> Any:
    """A gain field: ``default`` value, its ``unit``, a one-line ``doc``; for numbers a range
    (``minimum``/``maximum``; ``strict``: the minimum itself is excluded); ``length``: a vector of that many;
    ``per_coordinate``: one entry per zeta coordinate (a number for all of them, or a list of ``nz``)."""
    if per_coordinate and length is not None:
        raise ValueError("a gain is either per_coordinate or of a fixed length, not both")
    meta = {"unit": unit, "doc": doc, "minimum": minimum, "maximum": maximum, "strict": strict, "length": length,
            "per_coordinate": per_coordinate}  # fmt: skip
    if length is not None and not isinstance(default, tuple):
        default = (float(default),) * length
    elif per_coordinate:
        default = tuple(float(x) for x in default) if isinstance(default, (list, tuple)) else float(default)
    return dataclasses.field(default=default, metadata={"gain": meta})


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
    if isinstance(f.default, bool):
        if not isinstance(value, bool):
            raise InvalidParameterError(name, value, "must be true or false")
        return value
    if meta["per_coordinate"]:
        what = "a finite number or a list of finite numbers (one per zeta coordinate)"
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
        broadcast; a list must have ``nz`` entries, else ``InvalidParameterError`` naming the gain)."""
        nz, changes = dims.nz, {}
        for f in dataclasses.fields(self):
            if "gain" not in f.metadata or not f.metadata["gain"]["per_coordinate"]:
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
        """One entry per gain: key, default, unit, range, doc (for ``mobman list`` and the documentation)."""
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
            if isinstance(f.default, bool):
                rng = "true/false"
            out.append({"key": f.name, "default": f.default, "unit": m["unit"], "range": rng, "doc": m["doc"],
                        "per_coordinate": m["per_coordinate"]})  # fmt: skip
        return out


def format_gains(cls: type[Gains], indent: str = "    ") -> str:
    """The gains of ``cls`` as text lines: ``key = default  [unit, range]  doc`` (a per-coordinate gain's bracket
    ends with ``each zeta coordinate``: its default applies to every coordinate, a list has one entry each)."""

    def fmt(v: Any) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, tuple):
            return "[" + ", ".join(f"{x:g}" for x in v) + "]"
        return f"{v:g}"

    lines = []
    for d in cls.describe():
        each = "each zeta coordinate" if d["per_coordinate"] else ""
        extra = ", ".join(x for x in (d["unit"], d["range"], each) if x)
        lines.append(f"{indent}{d['key']} = {fmt(d['default'])}  [{extra}]  {d['doc']}")
    return "\n".join(lines)


@dataclass(frozen=True)
class MotionForceGains(Gains):
    """The gains every seed law shares: the motion loop per zeta coordinate (y, theta, theta1 on the seed's robot;
    1 + n of them for an arm of n joints) and the force loop."""

    K_zeta: float | tuple[float, ...] = gain(
        1.0, per_coordinate=True, unit="1/s", minimum=0.0, strict=True, doc="zeta_r' = zeta_ref' - K_zeta e (seed: 1)"
    )
    K_p: float | tuple[float, ...] = gain(
        1.0, per_coordinate=True, unit="N s/m, N m s/rad", minimum=0.0, strict=True,
        doc="on r = e' + K_zeta e (seed: 1)",
    )  # fmt: skip
    K_i: float | tuple[float, ...] = gain(
        0.0, per_coordinate=True, unit="N/m, N m/rad", minimum=0.0, doc="on the integral of r (seed: 0)"
    )
    K_f: float = gain(0.5, unit="1", minimum=0.0, doc="u_b per N of force error e_lambda (seed: 0.5)")
    K_fi: float = gain(0.0, unit="1/s", minimum=0.0, doc="on the integral of e_lambda (note E5 variant; seed: 0)")
    compensate_bias: bool = gain(
        False, unit="", doc="add the nominal -Z (C^1 zeta' + G^1 - u_a) to u_b instead of the printed feed-forward (E5)"
    )
