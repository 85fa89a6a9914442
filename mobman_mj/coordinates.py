"""MuJoCo state <-> nominal coordinates <-> Pinocchio's configuration.

Nominal coordinates (the seed's, note E10/E8), shape (7,):

    q = [x, y, theta, phi_R, phi_L, theta_1, theta_2]      (m, m, rad, rad, rad, rad, rad)
    q' = their time derivatives, world frame               (m/s, m/s, rad/s, ...)

``theta`` is the heading: the platform faces its local +y axis, so it moves
along (-sin theta, cos theta).

MuJoCo's plant has a free joint on the platform:
``qpos = [p (3), quat wxyz (4), phi_R, phi_L, theta_1, theta_2]`` and
``qvel = [v world (3), omega local (3), phi_R', ...]``.

Pinocchio's nominal model has a planar root joint:
``q_pin = [x, y, cos theta, sin theta, phi_R, phi_L, theta_1, theta_2]`` (8) and
``v_pin = [v_bx, v_by, omega, phi_R', phi_L', theta_1', theta_2']`` (7), where
``(v_bx, v_by) = R(theta)^T (x', y')`` is the velocity in the platform frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from mobman_mj.errors import UnknownNameError

COORDINATES = ("x", "y", "theta", "phi_R", "phi_L", "theta1", "theta2")
UNITS = ("m", "m", "rad", "rad", "rad", "rad", "rad")
JOINTS = ("wheel_R", "wheel_L", "theta1", "theta2")  # the hinge joints, in nominal order
ROOT_JOINT = "root"
ROOT_BODY = "platform"


@dataclass(frozen=True)
class MjLayout:
    """Addresses of the robot's joints in a compiled MjModel."""

    root_qpos: int  # address of the free joint's 7 qpos entries
    root_qvel: int  # address of its 6 qvel entries
    hinge_qpos: np.ndarray  # (2 + n,) qpos addresses of the actuated joints (JOINTS for the seed's robot)
    hinge_qvel: np.ndarray  # (2 + n,) their qvel addresses
    root_body: int

    @classmethod
    def from_model(
        cls, m: mujoco.MjModel, *, joints: tuple[str, ...] = JOINTS, root_joint: str = ROOT_JOINT
    ) -> MjLayout:
        """The addresses of the free joint ``root_joint`` and of ``joints`` (the actuated joints: the wheels, then
        the arm's, in the nominal coordinates' order) in ``m``."""
        names = [m.joint(i).name for i in range(m.njnt)]

        def jid(name: str) -> int:
            i = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
            if i < 0:
                raise UnknownNameError("joint", name, names)
            return i

        root = jid(root_joint)
        if m.jnt_type[root] != mujoco.mjtJoint.mjJNT_FREE:
            raise UnknownNameError("free joint", root_joint, [n for i, n in enumerate(names) if m.jnt_type[i] == 0])
        hinges = [jid(n) for n in joints]
        return cls(
            root_qpos=int(m.jnt_qposadr[root]),
            root_qvel=int(m.jnt_dofadr[root]),
            hinge_qpos=np.array([m.jnt_qposadr[j] for j in hinges]),
            hinge_qvel=np.array([m.jnt_dofadr[j] for j in hinges]),
            root_body=int(m.jnt_bodyid[root]),
        )


def heading_from_quat(quat_wxyz: np.ndarray) -> float:
    """Heading theta (rad) of the platform's forward (+y) axis projected on the ground."""
    w, x, y, z = quat_wxyz
    # second column of the rotation matrix: the body's +y axis in the world frame
    fx = 2.0 * (x * y - w * z)
    fy = 1.0 - 2.0 * (x * x + z * z)
    return math.atan2(-fx, fy)


def tilt_from_quat(quat_wxyz: np.ndarray) -> float:
    """Angle (rad) between the platform's +z axis and the world's vertical."""
    _w, x, y, _z = quat_wxyz
    r22 = 1.0 - 2.0 * (x * x + y * y)
    return math.acos(max(-1.0, min(1.0, r22)))


def mj_to_coords(layout: MjLayout, qpos: np.ndarray, qvel: np.ndarray, q_out: np.ndarray, qd_out: np.ndarray) -> None:
    """Fill the nominal coordinates ``q_out`` (7,) and rates ``qd_out`` (7,) from MuJoCo's state."""
    a, b = layout.root_qpos, layout.root_qvel
    quat = qpos[a + 3 : a + 7]
    q_out[0] = qpos[a]
    q_out[1] = qpos[a + 1]
    q_out[2] = heading_from_quat(quat)
    q_out[3:] = qpos[layout.hinge_qpos]
    qd_out[0] = qvel[b]
    qd_out[1] = qvel[b + 1]
    # world-frame yaw rate: third row of R times the local angular velocity
    w, x, y, z = quat
    r20, r21, r22 = 2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)
    qd_out[2] = r20 * qvel[b + 3] + r21 * qvel[b + 4] + r22 * qvel[b + 5]
    qd_out[3:] = qvel[layout.hinge_qvel]


def coords_to_mj(
    layout: MjLayout,
    q: np.ndarray,
    qd: np.ndarray,
    qpos: np.ndarray,
    qvel: np.ndarray,
    *,
    height_m: float,
) -> None:
    """Write a level platform state at ``height_m`` (m) from nominal ``q`` (5 + n,), ``q'`` (5 + n,) into MuJoCo's
    arrays (the platform facing +y at theta = 0 for the seed's robot; the quaternion is a turn by theta about z
    either way)."""
    a, b = layout.root_qpos, layout.root_qvel
    th = float(q[2])
    qpos[a : a + 3] = (q[0], q[1], height_m)
    qpos[a + 3 : a + 7] = (math.cos(th / 2), 0.0, 0.0, math.sin(th / 2))
    qpos[layout.hinge_qpos] = q[3:]
    qvel[b : b + 6] = (qd[0], qd[1], 0.0, 0.0, 0.0, qd[2])
    qvel[layout.hinge_qvel] = qd[3:]


def coords_to_pin(q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pinocchio's ``(q_pin (8,), v_pin (7,))`` from nominal ``q`` (7,) and ``q'`` (7,)."""
    c, s = math.cos(q[2]), math.sin(q[2])
    q_pin = np.empty(8)
    q_pin[:2] = q[:2]
    q_pin[2], q_pin[3] = c, s
    q_pin[4:] = q[3:]
    v_pin = np.empty(7)
    v_pin[0] = c * qd[0] + s * qd[1]
    v_pin[1] = -s * qd[0] + c * qd[1]
    v_pin[2:] = qd[2:]
    return q_pin, v_pin


def pin_to_coords(q_pin: np.ndarray, v_pin: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Nominal ``(q (7,), q' (7,))`` from Pinocchio's ``q_pin`` (8,) and ``v_pin`` (7,)."""
    c, s = q_pin[2], q_pin[3]
    q = np.empty(7)
    q[:2] = q_pin[:2]
    q[2] = math.atan2(s, c)
    q[3:] = q_pin[4:]
    qd = np.empty(7)
    qd[0] = c * v_pin[0] - s * v_pin[1]
    qd[1] = s * v_pin[0] + c * v_pin[1]
    qd[2:] = v_pin[2:]
    return q, qd


def pin_velocity_map(theta: float) -> np.ndarray:
    """T (10, 7) with MuJoCo's ``qvel = T v_pin`` for a level platform at heading ``theta``."""
    c, s = math.cos(theta), math.sin(theta)
    T = np.zeros((10, 7))
    T[0, 0], T[0, 1], T[1, 0], T[1, 1] = c, -s, s, c
    T[5, 2] = 1.0
    T[6:, 3:] = np.eye(4)
    return T
