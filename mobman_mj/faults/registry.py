"""The fault kinds by name, and faults built from the ``[[faults]]`` tables of a scenario file.

A new kind is one class (``base.py`` says what it implements) and one entry in ``BUILTIN``; the tests run
over the registry, so it is covered with no list to edit.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

from mobman_mj.errors import InvalidParameterError
from mobman_mj.faults.actuator import DeadMotor, LossOfEffectiveness, StuckMotor, TorqueBias, TorqueLimit
from mobman_mj.faults.base import Fault
from mobman_mj.faults.sensor import DelayJump, EncoderQuantisation, ForceBias, ForceDropout, VelocityNoiseBurst
from mobman_mj.faults.world import FrictionPatch, Impulse, PayloadDrop, StepForce, SurfaceGap, SurfaceStep

#: the built-in kinds, grouped by where they act (actuator, sensor, plant), in the order `mobman list` shows them
BUILTIN: tuple[type[Fault], ...] = (
    TorqueBias, LossOfEffectiveness, DeadMotor, StuckMotor, TorqueLimit,
    ForceBias, ForceDropout, EncoderQuantisation, VelocityNoiseBurst, DelayJump,
    Impulse, StepForce, FrictionPatch, SurfaceStep, SurfaceGap, PayloadDrop,
)  # fmt: skip
#: kind name -> class
KINDS: dict[str, type[Fault]] = {f.kind: f for f in BUILTIN}


def make(table: Mapping[str, Any]) -> Fault:
    """The fault a ``[[faults]]`` table describes (``kind`` and the kind's keys). Errors name the key:
    ``InvalidParameterError`` with ``name`` = "kind", a parameter, or the unknown key."""
    if not isinstance(table, Mapping):
        raise InvalidParameterError("(entry)", table, "must be a table ([[faults]] with kind, start_s, ...)")
    kind = table.get("kind")
    if kind is None:
        raise InvalidParameterError("kind", None, f"missing (required); valid kinds: {', '.join(KINDS)}")
    if not isinstance(kind, str) or kind not in KINDS:
        raise InvalidParameterError("kind", kind, f"unknown fault kind; valid kinds: {', '.join(KINDS)}")
    cls = KINDS[kind]
    valid = cls.keys()
    for key in table:
        if key not in valid and key != "end_s":  # an instantaneous kind says why it has no end_s
            raise InvalidParameterError(key, table[key], f"unknown key of {kind}; valid keys: {', '.join(valid)}")
    for f in dataclasses.fields(cls):
        required = f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
        if required and f.name not in table:
            raise InvalidParameterError(f.name, None, f"missing (required by {kind})")
    return cls(**{k: v for k, v in table.items() if k != "kind"})
