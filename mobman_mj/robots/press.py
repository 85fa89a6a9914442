"""A robot's press configuration solved from its table's height: the arm pose at which the tip sphere touches the top.

With the platform at its start pose (the origin, facing its forward axis) and the wheels at 0, the tip
sphere's centre ``p(q_a)`` (``tip_offset_m`` in ``tool_body``'s frame) must stand ``tip_radius_m`` above the
table: ``h(q_a) = p_z(q_a) - (height_m + tip_radius_m) = 0`` (m), one equation in the n arm joints (the
seed's eq. (8) at the start). It is solved by damped least squares (Levenberg-Marquardt) on the nominal model
(Pinocchio, ``pinocchio_model.build_nominal``), from the description's ``press_configuration`` taken as the
seed (the URDF's zero pose, or the file's ``press_seed``):

    q_a <- clip(q_a - J^T h / (J J^T + mu^2), limits),   J = dh/dq_a (1, n) (m/rad),

the minimum-norm correction of each step, so the pose stays near the seed. The solution must put the tip over
the table's top (inside its half sizes, at least one tip radius from an edge); otherwise the error says so and
asks for a ``press_seed`` nearer the table. Sums in a fixed order (``fixed_order.dot``): the same solution, so
the same run, on every CPU.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from mobman_mj.errors import MobmanError
from mobman_mj.fixed_order import dot
from mobman_mj.robots.description import RobotDescription
from mobman_mj.robots.pinocchio_model import build_nominal

#: the damping mu (m): keeps a step bounded where the height barely moves with the arm
DAMPING_M = 1e-3
#: converged when |h| is below this (m)
TOLERANCE_M = 1e-10
MAX_ITERATIONS = 200


class PressSolveError(MobmanError):
    """The press configuration could not be solved (no convergence, or the tip lands off the table)."""


def tip_position(desc: RobotDescription, arm: tuple[float, ...] | np.ndarray, nominal=None) -> np.ndarray:
    """The tip sphere's centre (3,) in the world (m), the platform at the origin and the arm at ``arm``."""
    nominal = nominal or build_nominal(desc)
    q = nominal.configuration(np.asarray(arm, dtype=float))
    pin.framesForwardKinematics(nominal.model, nominal.data, q)
    return nominal.data.oMf[nominal.tip_frame].translation.copy()


def solve_press_configuration(desc: RobotDescription) -> tuple[float, ...]:
    """The arm pose (n,) (rad or m) at which the tip touches the table top, from ``desc.press_configuration`` as the
    seed (see the module docstring); a ``PressSolveError`` if it does not converge or lands off the table."""
    nominal = build_nominal(desc)
    model, data = nominal.model, nominal.data
    target = desc.surface.height_m + desc.tip_radius_m
    v_idx = [nominal.joint_slices(j)[1].start for j in desc.arm_joints]
    q_idx = [nominal.joint_slices(j)[0].start for j in desc.arm_joints]
    lo = np.array([model.lowerPositionLimit[i] for i in q_idx])
    hi = np.array([model.upperPositionLimit[i] for i in q_idx])
    arm = np.clip(np.asarray(desc.press_configuration, dtype=float), lo, hi)
    h = np.inf
    for _ in range(MAX_ITERATIONS):
        q = nominal.configuration(arm)
        J = pin.computeFrameJacobian(model, data, q, nominal.tip_frame, pin.LOCAL_WORLD_ALIGNED)
        h = float(data.oMf[nominal.tip_frame].translation[2]) - target
        if abs(h) < TOLERANCE_M:
            break
        row = np.array([J[2, i] for i in v_idx])
        arm = np.clip(arm - row * (h / (dot(row, row) + DAMPING_M**2)), lo, hi)
    else:
        raise PressSolveError(
            f"after {MAX_ITERATIONS} steps from {list(desc.press_configuration)} the tip is still {h:.3g} m off the "
            f"table's height (+ tip radius, {target:g} m): give a press_seed nearer a pose that reaches it"
        )
    p = tip_position(desc, arm, nominal)
    s = desc.surface
    margin = np.array(s.half_size_xy_m) - desc.tip_radius_m
    offset = p[:2] - np.array(s.centre_xy_m)
    if np.any(np.abs(offset) > margin):
        raise PressSolveError(
            f"from {list(desc.press_configuration)} the tip reaches the table's height at x, y = "
            f"({p[0]:.3f}, {p[1]:.3f}) m, off the table (centre {list(s.centre_xy_m)}, half sizes "
            f"{list(s.half_size_xy_m)} m): give a press_seed whose tip is over the table"
        )
    return tuple(float(a) for a in arm)


def press_line(desc: RobotDescription) -> str:
    """One line on ``desc``'s press configuration: given or solved (from which seed), its values, where the tip is."""
    p = tip_position(desc, desc.press_configuration)
    how = f"solved from {list(desc.press_seed)}" if desc.press_seed else "given"
    values = ", ".join(f"{v:.6f}" for v in desc.press_configuration)
    return (f"press configuration ({how}): [{values}]; tip centre at ({p[0]:.4f}, {p[1]:.4f}, {p[2]:.4f}) m, "
            f"the table top at {desc.surface.height_m:g} m")  # fmt: skip
