"""The environment's observation, one field table: names, sizes and units from the robot (``dims.Dims``).

Every field is a float64 Box of shape (size,); ``FIELDS`` is the one table the observation space, the observation
dict and ``spec_table`` are generated from. nz = 1 + n (zeta of the seed's eq. (14)): for the seed's 2-link robot
zeta = [y, theta, theta1], units m, rad, rad.

=============  =========  ==========================  ==================================================
field          size       unit (per coordinate)       what
=============  =========  ==========================  ==================================================
zeta           nz         m, rad                      the true reduced coordinates (eq. (14))
zeta_dot       nz         m/s, rad/s                  their rates
zeta_ref       nz         m, rad                      the reference zeta_d(t)
zeta_ref_dot   nz         m/s, rad/s                  its rate zeta_d'(t)
lambda_h       1          N                           the contact force as the law sensed it (sensor model,
                                                      sensor faults; held between control steps)
lambda_ref     1          N                           the force set-point lambda_hd(t)
e              nz         m, rad                      tracking error zeta - zeta_ref
e_dot          nz         m/s, rad/s                  its rate zeta_dot - zeta_ref_dot
e_lambda       1          N                           force error lambda_h - lambda_ref
=============  =========  ==========================  ==================================================

At ``reset`` (before the first step) the state is the initial one, the reference is evaluated at t = 0, and
lambda_h is 0 N: nothing has been sensed yet.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from mobman_mj.dims import Dims
from mobman_mj.stepper import Observation

__all__ = ["FIELDS", "Field", "observation", "sizes", "spec_rows", "units"]


class Field(NamedTuple):
    name: str
    size: str  # "nz" or "1"
    unit: str  # "zeta": the coordinates' units; "zeta/s": their rates; else the unit itself
    doc: str


FIELDS: tuple[Field, ...] = (
    Field("zeta", "nz", "zeta", "true reduced coordinates (eq. (14))"),
    Field("zeta_dot", "nz", "zeta/s", "their rates"),
    Field("zeta_ref", "nz", "zeta", "reference zeta_d(t)"),
    Field("zeta_ref_dot", "nz", "zeta/s", "reference rate zeta_d'(t)"),
    Field("lambda_h", "1", "N", "contact force as sensed by the law"),
    Field("lambda_ref", "1", "N", "force set-point lambda_hd(t)"),
    Field("e", "nz", "zeta", "tracking error zeta - zeta_ref"),
    Field("e_dot", "nz", "zeta/s", "its rate zeta_dot - zeta_ref_dot"),
    Field("e_lambda", "1", "N", "force error lambda_h - lambda_ref"),
)


def sizes(dims: Dims) -> dict[str, int]:
    """Each field's length for the robot of ``dims``."""
    return {f.name: dims.nz if f.size == "nz" else 1 for f in FIELDS}


def units(dims: Dims) -> dict[str, tuple[str, ...]]:
    """Each field's unit per entry, for the robot of ``dims``."""
    zu = dims.zeta_units
    out = {}
    for f in FIELDS:
        if f.unit == "zeta":
            out[f.name] = zu
        elif f.unit == "zeta/s":
            out[f.name] = tuple(f"{u}/s" for u in zu)
        else:
            out[f.name] = (f.unit,)
    return out


def spec_rows(dims: Dims) -> list[tuple[str, str, str, str]]:
    """(field, entries, units, meaning) per field: the entries named by the robot's coordinates."""
    names, u = dims.zeta_names, units(dims)
    rows = []
    for f in FIELDS:
        entries = ", ".join(names) if f.size == "nz" else "-"
        rows.append((f.name, entries, ", ".join(u[f.name]), f.doc))
    return rows


def observation(o: Observation) -> dict[str, np.ndarray]:
    """The observation dict (float64 arrays of their own) from the loop's ``Observation`` (whose arrays are copies
    already, kept as they are)."""
    lam, lam_ref = o.lambda_h_measured, o.lambda_ref
    return {
        "zeta": o.zeta, "zeta_dot": o.zeta_dot, "zeta_ref": o.zeta_ref, "zeta_ref_dot": o.zeta_ref_dot,
        "lambda_h": np.array([lam]), "lambda_ref": np.array([lam_ref]), "e": o.zeta - o.zeta_ref,
        "e_dot": o.zeta_dot - o.zeta_ref_dot, "e_lambda": np.array([lam - lam_ref]),
    }  # fmt: skip
