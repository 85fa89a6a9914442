"""Both engines of a described robot, and the map between their states, for ``mobman check --robot NAME``.

Pinocchio's state ``(q, v)`` (``pinocchio_model``: planar root, platform velocity in its own frame,
unbounded revolute wheels as ``(cos, sin)``) is written into MuJoCo with the platform level on the
floor (free joint ``z = 0``, a yaw-only quaternion) and every other joint matched by name. MuJoCo's
``qvel = T v``: the planar velocity ``[v_x, v_y, omega]`` becomes the free joint's world linear
velocity ``[R(theta) [v_x, v_y], 0]`` and its angular velocity ``[0, 0, omega]``; the joints map
one to one. ``T' v = [R(theta) (omega e_z x [v_x, v_y]), 0, ...]`` (the rotating frame's term).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pinocchio as pin

from mobman_mj.engine_pair import EnginePair
from mobman_mj.errors import InvalidParameterError, ModelFileError
from mobman_mj.robots import get
from mobman_mj.robots.description import RobotDescription
from mobman_mj.robots.mujoco_model import ROOT_JOINT, TIP_SITE, build_model
from mobman_mj.robots.pinocchio_model import build_nominal
from mobman_mj.robots.urdf import load_urdf


class RobotPair(EnginePair):
    """A described robot in both engines: ``nominal.NominalModel`` (Pinocchio) against its MuJoCo plant.

    ``nominal_scale`` multiplies every Pinocchio joint inertia (mass and rotational inertia) to inject a
    known model error (the checks must then fail).
    """

    mode = "robot"

    def __init__(self, desc: RobotDescription, *, nominal_scale: float = 1.0):
        if not (math.isfinite(nominal_scale) and nominal_scale > 0):
            raise InvalidParameterError("nominal_scale", nominal_scale, "must be a positive finite number")
        urdf = load_urdf(desc)
        self.robot = desc
        self.source = urdf.path
        self.nominal = build_nominal(desc, urdf=urdf)
        self.mj_model = build_model(desc, urdf=urdf)
        self.mj_data = mujoco.MjData(self.mj_model)
        model = self.nominal.model
        if nominal_scale != 1.0:
            for j in range(1, model.njoints):
                J = model.inertias[j]
                model.inertias[j] = pin.Inertia(nominal_scale * J.mass, J.lever.copy(), nominal_scale * J.inertia)
        self.pin_model, self.pin_data = model, self.nominal.data
        self.pin_tip = self.nominal.tip_frame
        self.mj_tip = mujoco.mj_name2id(self.mj_model, mujoco.mjtObj.mjOBJ_SITE, TIP_SITE)
        origin = f"{urdf.path.name} of {desc.package} {urdf.version}" if desc.package else str(urdf.path)
        self.description = (
            f"{desc.name}: Pinocchio (planar root, {len(desc.held_joints)} joints held) vs MuJoCo (free joint, "
            f"level platform), from {origin}"
        )
        m = self.mj_model
        root = m.joint(ROOT_JOINT).id
        self._root_qadr, self._root_dadr = int(m.jnt_qposadr[root]), int(m.jnt_dofadr[root])
        # (Pinocchio q address, nq, Pinocchio v address, MuJoCo qpos address, MuJoCo dof address, sampling range)
        self._joints: list[tuple[int, int, int, int, int, tuple[float, float]]] = []
        for j in range(2, model.njoints):
            name, jm = model.names[j], model.joints[j]
            jid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
            if jid < 0 or jm.nv != 1:
                raise ModelFileError(f"{desc.name}: Pinocchio joint {name!r} has no 1-dof MuJoCo twin")
            rng = tuple(float(x) for x in m.jnt_range[jid]) if m.jnt_limited[jid] else (-math.pi, math.pi)
            self._joints.append(
                (jm.idx_q, jm.nq, jm.idx_v, int(m.jnt_qposadr[jid]), int(m.jnt_dofadr[jid]), rng)  # type: ignore[arg-type]
            )
        if len(self._joints) + 3 != model.nv or m.nv != model.nv + 3:
            raise ModelFileError(f"{desc.name}: Pinocchio nv = {model.nv}, MuJoCo nv = {m.nv}: not the same joints")

    def random_state(self, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        q = np.empty(self.pin_model.nq)
        q[:2] = rng.uniform(-3.0, 3.0, 2)
        theta = rng.uniform(-math.pi, math.pi)
        q[2:4] = math.cos(theta), math.sin(theta)
        for iq, nq, _iv, _qa, _da, (lo, hi) in self._joints:
            angle = rng.uniform(lo, hi)
            q[iq : iq + nq] = angle if nq == 1 else (math.cos(angle), math.sin(angle))
        return q, rng.normal(0.0, 1.0, self.pin_model.nv)

    def set_state(self, q: np.ndarray, v: np.ndarray) -> None:
        d, a = self.mj_data, self._root_qadr
        half = 0.5 * math.atan2(q[3], q[2])
        d.qpos[a : a + 7] = (q[0], q[1], 0.0, math.cos(half), 0.0, 0.0, math.sin(half))
        for iq, nq, _iv, qa, _da, _rng in self._joints:
            d.qpos[qa] = q[iq] if nq == 1 else math.atan2(q[iq + 1], q[iq])
        d.qvel[:] = self.velocity_map(q) @ v
        mujoco.mj_forward(self.mj_model, d)

    def velocity_map(self, q: np.ndarray) -> np.ndarray:
        T = np.zeros((self.mj_model.nv, self.pin_model.nv))
        b = self._root_dadr
        c, s = q[2], q[3]
        T[b : b + 2, 0:2] = ((c, -s), (s, c))
        T[b + 5, 2] = 1.0
        for _iq, _nq, iv, _qa, da, _rng in self._joints:
            T[da, iv] = 1.0
        return T

    def velocity_map_rate(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        c, s = q[2], q[3]
        ax, ay = -v[2] * v[1], v[2] * v[0]
        out = np.zeros(self.mj_model.nv)
        b = self._root_dadr
        out[b], out[b + 1] = c * ax - s * ay, s * ax + c * ay
        return out


def robot_pair(name: str, *, nominal_scale: float = 1.0) -> RobotPair:
    """Both engines of the registered robot ``name``."""
    return RobotPair(get(name), nominal_scale=nominal_scale)
