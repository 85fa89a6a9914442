"""Validators shared by the parameter dataclasses; each raises InvalidParameterError naming the argument."""

from __future__ import annotations

import math

from mobman_mj.errors import InvalidParameterError


def finite_tuple(name: str, value, n: int, labels: str) -> tuple[float, ...]:
    """``value`` as ``n`` finite floats; ``labels`` names the entries in messages (e.g. "y, theta, theta1")."""
    try:
        t = tuple(float(x) for x in value)
    except (TypeError, ValueError) as exc:
        raise InvalidParameterError(name, value, f"must be {n} numbers ({labels})") from exc
    if len(t) != n or not all(math.isfinite(x) for x in t):
        raise InvalidParameterError(name, value, f"must be {n} finite numbers ({labels})")
    return t
