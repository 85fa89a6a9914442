"""Physical contact parameters -> MuJoCo's ``solref`` and ``solimp``.

MuJoCo's soft constraint with ``solref = (timeconst, dampratio)`` and a flat
impedance ``solimp = (d, d, width, ...)`` (so ``d`` does not depend on the
penetration) behaves, along the contact normal, as follows. With ``k = 1 / (d^2 tc^2 zeta^2)`` and ``b = 2 / (d tc)``
(MuJoCo's reference stiffness and damping, units 1/s^2 and 1/s), the
constraint's acceleration is ``a = d * (-b r' - k d r) + (1 - d) a0``, where
``a0`` is the acceleration without the contact. Hence:

* the transient is a mass-spring-damper with natural frequency
  ``omega = 1 / (tc zeta)`` (rad/s) and damping ratio ``zeta``;
* against a steady external load the contact is a spring of stiffness
  ``K = m_eff k d^2 / (1 - d) = m_eff / ((1 - d) tc^2 zeta^2)`` (N/m), where
  ``m_eff`` (kg) is the effective mass of the contact (the inverse of the
  diagonal of ``J M^-1 J^T`` along the normal).

``ContactParams`` holds the physical quantities; ``solref``/``solimp`` turn them
into MuJoCo's numbers. ``from_stiffness`` inverts the relation above.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from mobman_mj.errors import InvalidParameterError


@dataclass(frozen=True)
class ContactParams:
    """Soft-contact parameters in physical units.

    timeconst_s: time constant of the contact's transient (s); MuJoCo needs it
        at least twice the timestep.
    damping_ratio: damping ratio of the transient (1); 1 is critical.
    impedance: MuJoCo's constraint impedance d in (0, 1), flat over the
        penetration; closer to 1 is harder against static loads.
    width_m: width of MuJoCo's impedance transition (m); irrelevant when the
        impedance is flat, kept for the solimp vector.
    """

    timeconst_s: float = 0.005
    damping_ratio: float = 1.0
    impedance: float = 0.99
    width_m: float = 0.001

    def __post_init__(self) -> None:
        if not (self.timeconst_s > 0 and math.isfinite(self.timeconst_s)):
            raise InvalidParameterError("timeconst_s", self.timeconst_s, "must be a positive number of seconds")
        if not (self.damping_ratio > 0 and math.isfinite(self.damping_ratio)):
            raise InvalidParameterError("damping_ratio", self.damping_ratio, "must be positive")
        if not (0.0 < self.impedance < 1.0):
            raise InvalidParameterError("impedance", self.impedance, "must lie in the open interval (0, 1)")
        if not self.width_m > 0:
            raise InvalidParameterError("width_m", self.width_m, "must be positive")

    @property
    def solref(self) -> tuple[float, float]:
        """MuJoCo's ``solref = (timeconst, dampratio)``."""
        return (self.timeconst_s, self.damping_ratio)

    @property
    def solimp(self) -> tuple[float, float, float, float, float]:
        """MuJoCo's ``solimp = (dmin, dmax, width, midpoint, power)``, flat at ``impedance``."""
        return (self.impedance, self.impedance, self.width_m, 0.5, 2.0)

    @property
    def natural_frequency(self) -> float:
        """Natural frequency of the contact transient (rad/s)."""
        return 1.0 / (self.timeconst_s * self.damping_ratio)

    def static_stiffness(self, effective_mass_kg: float) -> float:
        """Stiffness against a steady external load (N/m), for a contact of effective mass ``m_eff`` (kg)."""
        if not effective_mass_kg > 0:
            raise InvalidParameterError("effective_mass_kg", effective_mass_kg, "must be positive")
        return effective_mass_kg / ((1.0 - self.impedance) * (self.timeconst_s * self.damping_ratio) ** 2)

    @classmethod
    def from_stiffness(
        cls,
        *,
        stiffness_n_per_m: float,
        damping_ratio: float,
        effective_mass_kg: float,
        impedance: float = 0.99,
    ) -> ContactParams:
        """The parameters whose static stiffness is ``stiffness_n_per_m`` (N/m) for ``effective_mass_kg``."""
        if not stiffness_n_per_m > 0:
            raise InvalidParameterError("stiffness_n_per_m", stiffness_n_per_m, "must be positive")
        if not effective_mass_kg > 0:
            raise InvalidParameterError("effective_mass_kg", effective_mass_kg, "must be positive")
        if not (0.0 < impedance < 1.0):
            raise InvalidParameterError("impedance", impedance, "must lie in the open interval (0, 1)")
        tc = math.sqrt(effective_mass_kg / ((1.0 - impedance) * stiffness_n_per_m)) / damping_ratio
        return cls(timeconst_s=tc, damping_ratio=damping_ratio, impedance=impedance)


#: The stiff contacts of the shipped robot: wheel-floor.
STIFF = ContactParams(timeconst_s=0.005, damping_ratio=1.0, impedance=0.99)
#: The tip-surface contact. MuJoCo leaves the drift J'v out of a contact's reference acceleration, so a
#: tip sliding on a curved path (its centripetal acceleration points away from the surface) settles where
#: R lambda balances J'v; with impedance 0.99 (R small) that is at a positive distance on the wall, and the
#: contact drops for a step and slams back (about 80 losses in a 20 s wall run). Impedance 0.9 makes R
#: ten times larger: about 8 um of penetration at 10 N (tests/test_contact.py) and no losses on the wall
#: scenario (`mobman compare wall`).
TIP = ContactParams(timeconst_s=0.005, damping_ratio=1.0, impedance=0.9)
#: The softer caster-floor contacts, so that the driven wheels carry most of the weight.
CASTER = ContactParams(timeconst_s=0.02, damping_ratio=1.0, impedance=0.99)
