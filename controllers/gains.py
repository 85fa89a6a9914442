"""Gains declared once: a law's gains are one frozen dataclass whose fields carry their unit, range and meaning.

Everything else derives from that declaration: the keys of a scenario's ``[gains.<law>]`` table (the field
names), their validation (type, length, range; ``Gains.__post_init__``), the text of ``mobman list`` and the
documentation (``describe``)::

    @dataclass(frozen=True)
    class MyGains(MotionForceGains):
        k_obs: float = gain(10.0, unit="1/s", doc="observer bandwidth", minimum=0.0, strict=True)

A field is a number (``float``), a switch (``bool``) or a fixed-length vector (``length=n``: a tuple of floats;
a single number is broadcast to all entries). Strings and booleans are never accepted where a number belongs.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from mobman_mj.errors import InvalidParameterError


def gain(
    default: Any,
    *,
    unit: str,
    doc: str,
    minimum: float | None = None,
    maximum: float | None = None,
    strict: bool = False,
    length: int | None = None,
) -> Any:
    """A gain field: ``default`` value, its ``unit``, a one-line ``doc``; for numbers a range
    (``minimum``/``maximum``; ``strict``: the minimum itself is excluded); ``length``: a vector of that many."""
    meta = {"unit": unit, "doc": doc, "minimum": minimum, "maximum": maximum, "strict": strict, "length": length}
    if length is not None and not isinstance(default, tuple):
        default = (float(default),) * length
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
            out.append({"key": f.name, "default": f.default, "unit": m["unit"], "range": rng, "doc": m["doc"]})
        return out


def format_gains(cls: type[Gains], indent: str = "    ") -> str:
    """The gains of ``cls`` as text lines: ``key = default  [unit, range]  doc``."""

    def fmt(v: Any) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, tuple):
            return "[" + ", ".join(f"{x:g}" for x in v) + "]"
        return f"{v:g}"

    lines = []
    for d in cls.describe():
        extra = ", ".join(x for x in (d["unit"], d["range"]) if x)
        lines.append(f"{indent}{d['key']} = {fmt(d['default'])}  [{extra}]  {d['doc']}")
    return "\n".join(lines)


@dataclass(frozen=True)
class MotionForceGains(Gains):
    """The gains every seed law shares: the motion loop per coordinate (y, theta, theta1) and the force loop."""

    K_zeta: tuple[float, float, float] = gain(
        1.0, length=3, unit="1/s", minimum=0.0, strict=True, doc="zeta_r' = zeta_ref' - K_zeta e (seed: 1)"
    )
    K_p: tuple[float, float, float] = gain(
        1.0, length=3, unit="N s/m, N m s/rad", minimum=0.0, strict=True, doc="on r = e' + K_zeta e (seed: 1)"
    )
    K_i: tuple[float, float, float] = gain(
        0.0, length=3, unit="N/m, N m/rad", minimum=0.0, doc="on the integral of r (seed: 0)"
    )
    K_f: float = gain(0.5, unit="1", minimum=0.0, doc="u_b per N of force error e_lambda (seed: 0.5)")
    K_fi: float = gain(0.0, unit="1/s", minimum=0.0, doc="on the integral of e_lambda (note E5 variant; seed: 0)")
    compensate_bias: bool = gain(
        False, unit="", doc="add the nominal -Z (C^1 zeta' + G^1 - u_a) to u_b instead of the printed feed-forward (E5)"
    )
