"""The flat measurement a plant writes each step (``PlantInterface.measure_flat``): one field table, sized by the robot.

Fields, in order (``measurement_fields``; nq = 5 + n nominal coordinates, ``dims.Dims``)::

    q (nq,)              nominal coordinates [x, y, theta, phi_R, phi_L, q_a ...] (m, rad)
    qd (nq,)             their rates, world frame (m/s, rad/s)
    wheel_normal (nf,)   normal forces of the floor on the driven wheels (R, L), then the casters (N)
    contact_pos (3,)     world position of the tip-surface contact (m); NaN without contact
    tilt                 angle of the platform's z axis from the vertical (rad)
    slip                 lateral speed of the axle centre along the axle (m/s), signed
    lambda_h             the tip-surface normal force MuJoCo computes (N), >= 0: the truth
    in_contact           1.0 if the tip touches the surface, else 0.0
    lambda_sensed        the force the robot's sensor reads (N): ``lambda_h`` itself for a contact sensor, the
                         wrist force/torque sensor's reading along the surface normal for a wrist sensor

``layout`` gives each field's offset for a given robot; ``Measurement`` is the same numbers as named arrays.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from mobman_mj.dims import Dims
from mobman_mj.layout import offsets


def fields(nq: int, n_floor: int) -> tuple[tuple[str, int], ...]:
    """The measurement's field table for ``nq`` nominal coordinates and ``n_floor`` floor contacts."""
    return (
        ("q", nq), ("qd", nq), ("wheel_normal", n_floor), ("contact_pos", 3), ("tilt", 1),
        ("slip", 1), ("lambda_h", 1), ("in_contact", 1), ("lambda_sensed", 1),
    )  # fmt: skip


def measurement_fields(dims: Dims) -> tuple[tuple[str, int], ...]:
    """The measurement's field table for a robot of ``dims``."""
    return fields(dims.nq, dims.n_floor)


MEASUREMENT_NAMES = tuple(name for name, _ in fields(0, 0))


@dataclass
class Measurement:
    """What the plant reports at one instant, as named arrays (filled in place by ``Plant.measure``; the loop uses
    the flat layout above, the same numbers).

    q, qd: nominal coordinates (5 + n,) and their rates (5 + n,) (``dims.Dims.coordinates``), m, rad, m/s, rad/s.
    wheel_normal: normal forces of the floor on the driven wheels (R, L), then the casters (n_floor,) (N).
    lambda_h: normal force of the tip on the surface (N), >= 0.
    in_contact: whether the tip touches the surface.
    contact_pos: world position of the tip-surface contact (3,) (m); NaN without contact.
    slip: lateral speed of the axle centre along the axle (m/s), signed.
    tilt: angle of the platform's z axis from the vertical (rad).
    lambda_sensed: what the robot's force sensor reads (N).

    q, qd, wheel_normal left out (None): sized by the plant that first fills it (``Plant.measure``), its robot's.
    """

    q: np.ndarray | None = None
    qd: np.ndarray | None = None
    wheel_normal: np.ndarray | None = None
    lambda_h: float = 0.0
    in_contact: bool = False
    contact_pos: np.ndarray = field(default_factory=lambda: np.full(3, math.nan))
    slip: float = 0.0
    tilt: float = 0.0
    lambda_sensed: float = 0.0

    @classmethod
    def zeros(cls, nq: int, n_floor: int) -> Measurement:
        """A measurement of ``nq`` coordinates and ``n_floor`` floor contacts, zero (contact_pos NaN)."""
        return cls(q=np.zeros(nq), qd=np.zeros(nq), wheel_normal=np.zeros(n_floor))

    @classmethod
    def of(cls, dims: Dims) -> Measurement:
        """``zeros`` sized for a robot of ``dims``."""
        return cls.zeros(dims.nq, dims.n_floor)


def layout(dims: Dims) -> tuple[dict[str, int], int]:
    """``(offset of each field, size)`` of the measurement of a robot of ``dims``."""
    return offsets(measurement_fields(dims))


def offset_table(dims: Dims) -> np.ndarray:
    """The offsets as an int64 array in ``MEASUREMENT_NAMES`` order (for the compiled loop; index with ``M_*``)."""
    off, _ = layout(dims)
    return np.array([off[name] for name in MEASUREMENT_NAMES], dtype=np.int64)


#: indices into ``offset_table``
M_Q, M_QD, M_WN, M_CP, M_TILT, M_SLIP, M_LAM, M_INC, M_LSENS = range(len(MEASUREMENT_NAMES))
