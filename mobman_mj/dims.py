"""The sizes and coordinate names of one robot's reduction (seed Section II for an arm of n joints).

A differential-drive platform carrying an arm of ``n`` joints, its tip on one plane (k = 1 holonomic
constraint, l = 3 nonholonomic ones with the wheels kept as joints, note E8):

    q    = [x, y, theta, phi_R, phi_L, q_a1 .. q_an]      nominal coordinates   (5 + n,)   m, rad
    xi   = [eta_1, theta, q_a1 .. q_an]                   eq. (6), v = S xi'    (2 + n,)
    zeta = xi without the dependent arm joint q_a^2      eq. (14), xi' = L zeta' (1 + n,)
    tau  = [wheel_R, wheel_L, q_a1 .. q_an]              actuated joints       (2 + n,)   N m

``eta_1`` is the world coordinate the platform drives along at ``theta = 0`` (``along``): ``y`` for the
seed's robot, which faces its local +y axis (note E10: ``x' = -tan(theta) y'``), ``x`` for a robot facing
+x (``y' = tan(theta) x'``). The seed's 2-link robot is ``TWO_LINK``: zeta = [y, theta, theta1].

Every layout sized by a robot (the reduction's workspace, the laws' states, the measurement, the rows)
takes its sizes from a ``Dims``; nothing else types them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mobman_mj.errors import InvalidParameterError

#: the platform's nominal coordinates, before the arm's
PLATFORM_COORDINATES = ("x", "y", "theta", "phi_R", "phi_L")
PLATFORM_UNITS = ("m", "m", "rad", "rad", "rad")


@dataclass(frozen=True)
class Dims:
    """The sizes of a robot's reduction and the names of its coordinates.

    arm: the arm's coordinate names, base to tip (rad: revolute joints).
    dependent: the index in ``arm`` of the dependent coordinate (the one the constraint h = 0 is solved for).
    along: "x" or "y", the world coordinate eta_1 the platform drives along at theta = 0.
    n_floor: the floor contacts the measurement reports (driven wheels, then casters).
    actuators: the motors' names in the order of tau, their joints' names (the right and left wheels', then the
        arm's; what an actuator fault names); () for ``wheel_R, wheel_L`` and the arm's coordinate names.
    """

    arm: tuple[str, ...]
    dependent: int
    along: str = "y"
    n_floor: int = 6
    actuators: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "arm", tuple(self.arm))
        if len(self.arm) < 1:
            raise InvalidParameterError("arm", self.arm, "needs at least one joint")
        if len(set(self.arm)) != len(self.arm) or set(self.arm) & set(PLATFORM_COORDINATES):
            raise InvalidParameterError("arm", self.arm, "names must be distinct and not a platform coordinate")
        if not (isinstance(self.dependent, (int, np.integer)) and 0 <= self.dependent < len(self.arm)):
            raise InvalidParameterError("dependent", self.dependent, f"must index the arm: 0..{len(self.arm) - 1}")
        object.__setattr__(self, "dependent", int(self.dependent))
        if self.along not in ("x", "y"):
            raise InvalidParameterError("along", self.along, "must be 'x' or 'y'")
        if not (isinstance(self.n_floor, int) and self.n_floor >= 2):
            raise InvalidParameterError("n_floor", self.n_floor, "must count at least the two driven wheels")
        acts = tuple(self.actuators)
        object.__setattr__(self, "actuators", () if acts == ("wheel_R", "wheel_L", *self.arm) else acts)
        if self.actuators and (len(acts) != 2 + len(self.arm) or len(set(acts)) != len(acts)):
            raise InvalidParameterError("actuators", self.actuators, f"must be {2 + len(self.arm)} distinct names: "
                                        "the two wheels' joints, then the arm's")  # fmt: skip

    # --- sizes -----------------------------------------------------------------------------
    @property
    def n_arm(self) -> int:
        return len(self.arm)

    @property
    def nq(self) -> int:
        """Nominal coordinates: 5 + n."""
        return 5 + self.n_arm

    @property
    def nxi(self) -> int:
        """xi of eq. (6): 2 + n."""
        return 2 + self.n_arm

    @property
    def nz(self) -> int:
        """zeta of eq. (14): 1 + n (k = 1)."""
        return self.nxi - 1

    @property
    def ntau(self) -> int:
        """Actuated joints: the two wheels and the arm."""
        return 2 + self.n_arm

    # --- names and index maps -----------------------------------------------------------------
    @property
    def coordinates(self) -> tuple[str, ...]:
        """Names of the nominal coordinates q (5 + n,)."""
        return (*PLATFORM_COORDINATES, *self.arm)

    @property
    def units(self) -> tuple[str, ...]:
        return (*PLATFORM_UNITS, *("rad",) * self.n_arm)

    @property
    def xi_names(self) -> tuple[str, ...]:
        return (self.along, "theta", *self.arm)

    @property
    def dependent_xi(self) -> int:
        """The dependent coordinate's index in xi."""
        return 2 + self.dependent

    @property
    def zeta_xi(self) -> np.ndarray:
        """xi's index of each zeta coordinate (nz,) int."""
        return np.array([i for i in range(self.nxi) if i != self.dependent_xi], dtype=np.int64)

    @property
    def xi_q(self) -> np.ndarray:
        """The nominal coordinate (index into q) of each xi coordinate (nxi,) int."""
        return np.array([PLATFORM_COORDINATES.index(self.along), 2, *range(5, 5 + self.n_arm)], dtype=np.int64)

    @property
    def zeta_q(self) -> np.ndarray:
        """The nominal coordinate of each zeta coordinate (nz,) int."""
        return self.xi_q[self.zeta_xi]

    @property
    def zeta_names(self) -> tuple[str, ...]:
        xi = self.xi_names
        return tuple(xi[i] for i in self.zeta_xi)

    @property
    def zeta_units(self) -> tuple[str, ...]:
        return tuple("m" if i == 0 else "rad" for i in self.zeta_xi)

    @property
    def tau_names(self) -> tuple[str, ...]:
        """The motors' names in the order of tau: their joints' names (``actuators``)."""
        return self.actuators or ("wheel_R", "wheel_L", *self.arm)

    @property
    def dependent_name(self) -> str:
        return self.arm[self.dependent]


#: The seed's robot: a 2-link arm, theta_2 dependent (J^1 = [0 0 0 *], note E6), facing +y (note E10).
TWO_LINK = Dims(arm=("theta1", "theta2"), dependent=1, along="y")


def mjcf_dims(desc) -> Dims:
    """The sizes of a robot written in MJCF (``desc``: a ``robots.RobotDescription`` with ``mjcf``): its arm's
    coordinates named by its joints (a ``_joint`` suffix dropped), the last one dependent (the seed's theta_2:
    J^1 = [0 0 0 *], note E6), its casters' contacts after the two wheels', its motors named by their joints."""
    arm = tuple(j.removesuffix("_joint") for j in desc.arm_joints)
    return Dims(arm=arm, dependent=len(arm) - 1, along=desc.forward_axis, n_floor=2 + len(desc.caster_geoms),
                actuators=desc.actuated_joints)  # fmt: skip
