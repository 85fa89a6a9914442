"""Inertial variations of the robot: one description for the plant and the nominal model.

The plant applies a variation to the MJCF before compiling it (a payload the
controller does not know, a heavier link); the nominal model applies one to
its Pinocchio model (the seed's "30 % uncertainty" is ``scale = 0.7``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

from mobman_mj.errors import InvalidParameterError


def _positive(name: str, value: float) -> None:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise InvalidParameterError(name, value, "must be a positive finite number")


@dataclass(frozen=True)
class Payload:
    """A point-like payload rigidly fixed to a body.

    mass_kg: payload mass (kg), >= 0.
    body: the body it is fixed to (MJCF body name).
    pos_m: its position in that body's frame (m), shape (3,).
    radius_m: radius of the solid sphere whose inertia it has (m); > 0.
    """

    mass_kg: float = 0.0
    body: str = "link2"
    pos_m: tuple[float, float, float] = (0.0, 0.6, 0.0)
    radius_m: float = 0.05

    def __post_init__(self) -> None:
        if not (math.isfinite(self.mass_kg) and self.mass_kg >= 0):
            raise InvalidParameterError("payload.mass_kg", self.mass_kg, "must be a finite number >= 0")
        if len(self.pos_m) != 3 or not all(math.isfinite(x) for x in self.pos_m):
            raise InvalidParameterError("payload.pos_m", self.pos_m, "must be three finite numbers")
        _positive("payload.radius_m", self.radius_m)
        object.__setattr__(self, "pos_m", tuple(float(x) for x in self.pos_m))

    @property
    def inertia_diag(self) -> tuple[float, float, float]:
        """Principal inertia of a solid sphere of the payload's mass and radius (kg m^2)."""
        i = 0.4 * self.mass_kg * self.radius_m**2
        return (i, i, i)


@dataclass(frozen=True)
class InertialVariation:
    """Changes to the robot's inertial parameters.

    scale: factor on every body's mass and rotational inertia (1); 0.7 is the
        seed's 30 % model error.
    body_scales: extra factor per body name (1), applied on top of ``scale``.
    payload: an added point-like payload (none by default).
    """

    scale: float = 1.0
    body_scales: Mapping[str, float] = field(default_factory=dict)
    payload: Payload = field(default_factory=Payload)

    def __post_init__(self) -> None:
        _positive("scale", self.scale)
        for name, s in self.body_scales.items():
            _positive(f"body_scales[{name!r}]", s)
        object.__setattr__(self, "body_scales", MappingProxyType(dict(self.body_scales)))

    def factor(self, body: str) -> float:
        """The total factor on the mass and inertia of ``body``."""
        return self.scale * self.body_scales.get(body, 1.0)

    @property
    def is_identity(self) -> bool:
        return self.scale == 1.0 and all(s == 1.0 for s in self.body_scales.values()) and self.payload.mass_kg == 0.0
