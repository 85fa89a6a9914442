"""The two constraints of the seed's Section II, for the shipped robot.

Nonholonomic (seed eq. (2), reading E8): the platform rolls without lateral
slip and each wheel rolls without slipping. In Pinocchio's velocity
coordinates ``v = [v_bx, v_by, omega, phi_R', phi_L', theta_1', theta_2']``
(platform-frame velocity, see ``coordinates.py``) the constraint
``A v = 0`` has the constant matrix (3, 7)

    [1  0   0  0  0  0  0]      v_bx = 0                   (no lateral slip)
    [0  1   l -r  0  0  0]      v_by + l omega = r phi_R'  (right wheel rolls)
    [0  1  -l  0 -r  0  0]      v_by - l omega = r phi_L'  (left wheel rolls)

with ``l`` the half axle length and ``r`` the wheel radius (m).

Its null space gives the seed's eq. (6) with ``eta = (y, theta)`` (note E10):
``v = S(theta) xi'``, ``xi = [y, theta, theta_1, theta_2]``, where S (7, 4) is

    v_bx = 0,  v_by = y' / cos(theta),  omega = theta',
    phi_R' = y' / (r cos theta) + l theta' / r,  phi_L' = y' / (r cos theta) - l theta' / r,

and the arm's rates pass through. (In world axes ``x' = -tan(theta) y'``: the
seed's ``H = [[-tan theta, 0], [1, 0], [0, 1]]``.) S is singular at
``theta = +-pi/2``.

Holonomic (seed eq. (8)): the tip on a plane, ``h(q) = n . (p_tip(q) - p_0) - rho``
with unit normal ``n`` pointing out of the surface, a point ``p_0`` of the plane
and the tip sphere's radius ``rho``. ``h = 0`` is contact; the surface pushes
the tip with ``lambda_h n``, so ``lambda_h > 0`` means the tip pushes on the surface.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from mobman_mj.errors import InvalidParameterError, UnknownNameError
from mobman_mj.fixed_order import dot


@dataclass(frozen=True)
class DriveGeometry:
    """half_axle_m: l, the distance from the axle centre to each wheel (m); wheel_radius_m: r (m)."""

    half_axle_m: float
    wheel_radius_m: float

    def __post_init__(self) -> None:
        for name in ("half_axle_m", "wheel_radius_m"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise InvalidParameterError(name, v, "must be a positive length in metres")

    @classmethod
    def from_model(cls, m: mujoco.MjModel) -> DriveGeometry:
        """Read l from the wheel bodies' positions and r from the wheel contact spheres."""
        names = [m.body(b).name for b in range(m.nbody)]
        try:
            r_body, l_body = m.body("wheel_R"), m.body("wheel_L")
        except KeyError as exc:
            missing = "wheel_R" if "wheel_R" not in names else "wheel_L"
            raise UnknownNameError("body", missing, names) from exc
        half = 0.5 * float(abs(r_body.pos[0] - l_body.pos[0]))
        radius = float(m.geom("wheel_R_contact").size[0])
        return cls(half_axle_m=half, wheel_radius_m=radius)

    def A(self) -> np.ndarray:
        """The nonholonomic constraint matrix (3, 7) in Pinocchio's velocity coordinates."""
        l, r = self.half_axle_m, self.wheel_radius_m
        A = np.zeros((3, 7))
        A[0, 0] = 1.0
        A[1, 1], A[1, 2], A[1, 3] = 1.0, l, -r
        A[2, 1], A[2, 2], A[2, 4] = 1.0, -l, -r
        return A


@dataclass(frozen=True)
class PlaneSurface:
    """A plane the tip presses on: h(q) = n . (p_tip - p_0) - rho.

    normal: unit outward normal n (3,); point_m: a point p_0 of the plane (3,) (m);
    tip_radius_m: rho, the tip sphere's radius (m).
    """

    normal: tuple[float, float, float]
    point_m: tuple[float, float, float]
    tip_radius_m: float

    def __post_init__(self) -> None:
        n = np.asarray(self.normal, dtype=float)
        if n.shape != (3,) or not np.isfinite(n).all() or abs(np.linalg.norm(n) - 1.0) > 1e-9:
            raise InvalidParameterError("normal", self.normal, "must be a unit vector of three numbers")
        if not self.tip_radius_m >= 0:
            raise InvalidParameterError("tip_radius_m", self.tip_radius_m, "must be >= 0")

    @property
    def offset(self) -> float:
        """c in h = n . p_tip - c (m)."""
        return dot(np.array(self.normal, dtype=float), np.array(self.point_m, dtype=float)) + self.tip_radius_m

    @classmethod
    def from_model(cls, m: mujoco.MjModel, *, surface: str = "surface", tip: str = "tip") -> PlaneSurface:
        """Read the plane geom ``surface`` (its z axis is the normal) and the tip sphere's radius."""
        names = [m.geom(g).name for g in range(m.ngeom) if m.geom(g).name]
        for g in (surface, tip):
            if g not in names:
                raise UnknownNameError("geom", g, names)
        d = mujoco.MjData(m)
        mujoco.mj_kinematics(m, d)
        gs = m.geom(surface)
        if gs.type[0] != mujoco.mjtGeom.mjGEOM_PLANE:
            raise InvalidParameterError(f"geom {surface!r} type", int(gs.type[0]), "must be a plane")
        R = d.geom(surface).xmat.reshape(3, 3)
        return cls(
            normal=tuple(float(x) for x in R[:, 2]),
            point_m=tuple(float(x) for x in d.geom(surface).xpos),
            tip_radius_m=float(m.geom(tip).size[0]),
        )
