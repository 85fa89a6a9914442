"""A described robot's MuJoCo plant behind the loop's ``PlantInterface``: measure, actuate, step.

The plant is ``mujoco_model.build_model`` of the robot (the true system). Its measurement is written in the
nominal coordinates of ``dims.Dims`` (``measurement.measurement_fields``)::

    q  = [x, y, theta, phi_R, phi_L, q_a1 .. q_an]    theta: the heading of the platform's forward axis
    q' = world-frame rates                           (theta' the world z rate of the platform)

The floor contacts are the driven wheels (R, L), then the casters (``RobotDescription.caster_bodies``); the
slip is the axle centre's (the platform body's origin) speed along the axle. ``lambda_h`` is MuJoCo's normal
force of the tip on the table (the truth). ``lambda_sensed`` is what the robot's force sensor reads:

* ``"wrist"``: the wrist force/torque sensor, as the real robot measures. MuJoCo's ``force`` sensor reads the
  force ``F_p`` the sensor body's parent exerts on the subtree beyond the sensor (mass ``m_s``, in the site's
  frame); the contact force it implies along the table's normal ``n`` is ``n . (-F_p)``, less the subtree's
  weight ``m_s g`` along ``n``, which a real sensor's driver removes with the tool's known mass (here the plant's
  own mass beyond the sensor). What remains of the difference to ``lambda_h`` is the inertial term ``-m_s a``
  (``wrist_force.py`` measures both terms).
* ``"contact"``: ``lambda_h`` itself (an ideal force sensor at the tip).

Timing as in ``plant.py``: after ``mj_step`` the state is the new one, the contact and sensor forces those of
the step just taken.
"""

from __future__ import annotations

import math

import mujoco
import numba
import numpy as np

from mobman_mj import measurement
from mobman_mj.dims import Dims
from mobman_mj.errors import InvalidParameterError
from mobman_mj.fixed_order import dot, matvec
from mobman_mj.plant import TorquePlant
from mobman_mj.robots.description import RobotDescription
from mobman_mj.robots.mujoco_model import (
    FORCE_SENSOR,
    PAYLOAD_BODY,
    ROOT_JOINT,
    SENSOR_SITE,
    SURFACE_GEOM,
    TIP_GEOM,
    build_model,
    wheel_geom,
)
from mobman_mj.robots.urdf import RobotURDF

FORCE_SENSORS = ("wrist", "contact")

# contact roles: none, the tip, the table, then floor contact k as _FLOOR + k
_NONE, _TIP, _SURFACE, _FLOOR = 0, 1, 2, 3

# the measurement's offsets, by the index of measurement.offset_table
_MQ, _MQD, _MWN, _MCP, _MTILT, _MSLIP, _MLAM, _MINC, _MLS = (
    measurement.M_Q, measurement.M_QD, measurement.M_WN, measurement.M_CP, measurement.M_TILT, measurement.M_SLIP,
    measurement.M_LAM, measurement.M_INC, measurement.M_LSENS,
)  # fmt: skip


@numba.njit(cache=True)
def _measure(qpos, qvel, root, qadr, dadr, forward_x, roles, geom, efc_address, efc_force, cpos, wrist, mb, mo):
    """The measurement into ``mb`` (offsets ``mo``, ``measurement.offset_table``).

    root: (qpos address, dof address) of the free joint; qadr, dadr: (2 + n,) the wheels' and the arm's qpos and
    dof addresses; forward_x: the platform faces its local +x (else +y); roles (ngeom,): contact role of each geom;
    geom (ncon, 2), efc_address (ncon,), efc_force: MuJoCo's contacts and forces; cpos (ncon, 3) their positions;
    wrist: the wrist sensor's contact force along the normal, already compensated (N), or NaN for the contact
    force itself."""
    a, b = root[0], root[1]
    w, x, y, z = qpos[a + 3], qpos[a + 4], qpos[a + 5], qpos[a + 6]
    q0, qd0 = mo[_MQ], mo[_MQD]
    mb[q0] = qpos[a]
    mb[q0 + 1] = qpos[a + 1]
    r00 = 1.0 - 2.0 * (y * y + z * z)
    r10 = 2.0 * (x * y + w * z)
    r01 = 2.0 * (x * y - w * z)
    r11 = 1.0 - 2.0 * (x * x + z * z)
    r20 = 2.0 * (x * z - w * y)
    r21 = 2.0 * (y * z + w * x)
    r22 = 1.0 - 2.0 * (x * x + y * y)
    if forward_x:
        mb[q0 + 2] = math.atan2(r10, r00)
        ax, ay, az = r01, r11, r21  # the axle: the body's y axis
    else:
        mb[q0 + 2] = math.atan2(-r01, r11)
        ax, ay, az = r00, r10, r20  # the axle: the body's x axis
    mb[qd0] = qvel[b]
    mb[qd0 + 1] = qvel[b + 1]
    mb[qd0 + 2] = r20 * qvel[b + 3] + r21 * qvel[b + 4] + r22 * qvel[b + 5]
    for k in range(qadr.shape[0]):
        mb[q0 + 3 + k] = qpos[qadr[k]]
        mb[qd0 + 3 + k] = qvel[dadr[k]]
    mb[mo[_MTILT]] = math.acos(max(-1.0, min(1.0, r22)))
    mb[mo[_MSLIP]] = ax * qvel[b] + ay * qvel[b + 1] + az * qvel[b + 2]
    wn = mo[_MWN]
    nf = mo[_MCP] - wn
    for k in range(nf):
        mb[wn + k] = 0.0
    lam = 0.0
    tip = -1
    for i in range(geom.shape[0]):
        r1 = roles[geom[i, 0]]
        r2 = roles[geom[i, 1]]
        if r1 < r2:
            r1, r2 = r2, r1
        f = efc_force[efc_address[i]] if efc_address[i] >= 0 else 0.0
        if r1 >= _FLOOR:
            mb[wn + r1 - _FLOOR] += f
        elif r1 == _SURFACE and r2 == _TIP:
            lam += f
            if tip < 0:
                tip = i
    mb[mo[_MLAM]] = lam
    cp = mo[_MCP]
    if tip >= 0:
        mb[mo[_MINC]] = 1.0
        for i in range(3):
            mb[cp + i] = cpos[tip, i]
    else:
        mb[mo[_MINC]] = 0.0
        for i in range(3):
            mb[cp + i] = math.nan
    mb[mo[_MLS]] = lam if math.isnan(wrist) else wrist


class RobotPlant(TorquePlant):
    """The MuJoCo plant of a described robot (see the module docstring), for the closed loop.

    desc: the robot; dims: its reduction's sizes (``robots.setup``); force_sensor: "wrist" or "contact";
    inertia_scale: every body's mass and inertia times this (the true robot's deviation from its URDF, 1);
    timestep_s: MuJoCo's dt (None: the model's); payload: (mass kg, radius m) of a payload at the tip whose mass
    may change during the run (``set_payload_mass``; the wrist sensor's weight compensation stays the one at the
    start, as a sensor tared once), or None for none.
    """

    def __init__(
        self,
        desc: RobotDescription,
        dims: Dims,
        *,
        urdf: RobotURDF | None = None,
        force_sensor: str = "wrist",
        inertia_scale: float = 1.0,
        timestep_s: float | None = None,
        payload: tuple[float, float] | None = None,
    ):
        if force_sensor not in FORCE_SENSORS:
            raise InvalidParameterError("force_sensor", force_sensor, f"must be one of {', '.join(FORCE_SENSORS)}")
        if not (math.isfinite(inertia_scale) and inertia_scale > 0):
            raise InvalidParameterError("plant.scale", inertia_scale, "must be a positive finite number")
        m = build_model(desc, urdf=urdf, payload=payload)
        self.payload_body = m.body(PAYLOAD_BODY).id if payload is not None else -1
        self._payload_radius_m = payload[1] if payload is not None else 0.0
        if timestep_s:
            m.opt.timestep = timestep_s
        if inertia_scale != 1.0:
            m.body_mass[1:] *= inertia_scale
            m.body_inertia[1:] *= inertia_scale
            if payload is not None:  # the payload is as given, not scaled with the robot
                m.body_mass[self.payload_body] = payload[0]
                m.body_inertia[self.payload_body] = 0.4 * payload[0] * payload[1] ** 2
        self.model, self.data = m, mujoco.MjData(m)
        mujoco.mj_setConst(m, mujoco.MjData(m))
        self.description, self.dims, self.force_sensor = desc, dims, force_sensor
        self._wrist = force_sensor == "wrist"
        root = m.joint(ROOT_JOINT)
        self._root = np.array([m.jnt_qposadr[root.id], m.jnt_dofadr[root.id]], dtype=np.int64)
        joints = desc.actuated_joints
        self._qadr = np.array([m.jnt_qposadr[m.joint(j).id] for j in joints], dtype=np.int64)
        self._dadr = np.array([m.jnt_dofadr[m.joint(j).id] for j in joints], dtype=np.int64)
        self._forward_x = desc.forward_axis == "x"
        roles = np.zeros(m.ngeom, dtype=np.int64)
        roles[m.geom(TIP_GEOM).id] = _TIP
        roles[m.geom(SURFACE_GEOM).id] = _SURFACE
        floor_bodies = [m.body(m.jnt_bodyid[m.joint(j).id]).name for j in desc.wheel_joints] + list(desc.caster_bodies)
        if len(floor_bodies) != dims.n_floor:
            raise InvalidParameterError(
                "dims.n_floor", dims.n_floor, f"the robot has {len(floor_bodies)} floor contacts"
            )
        for k, body in enumerate(floor_bodies):
            roles[m.geom(wheel_geom(body)).id] = _FLOOR + k
        self._roles = roles
        if m.opt.cone != mujoco.mjtCone.mjCONE_ELLIPTIC:
            raise InvalidParameterError("cone", int(m.opt.cone), "the robot plant needs MuJoCo's elliptic cones")
        self._mo = measurement.offset_table(dims)
        # the wrist sensor: its reading's address, its site, the weight beyond it along the table's normal
        sensor = m.sensor(FORCE_SENSOR)
        self._f_adr = int(m.sensor_adr[sensor.id])
        self._site = m.site(SENSOR_SITE).id
        body = int(m.site_bodyid[self._site])
        self.mass_beyond_sensor_kg = float(m.body_subtreemass[body])
        self._normal = np.array([0.0, 0.0, 1.0])  # the table's top
        self._weight_n = self.mass_beyond_sensor_kg * -dot(np.asarray(m.opt.gravity, dtype=float), self._normal)
        self._f_world = np.zeros(3)
        # actuators in (wheel_R, wheel_L, arm ...) order and their ranges (N m)
        self.actuators = np.array([m.actuator(j).id for j in joints], dtype=np.int64)
        self.tau_min = m.actuator_ctrlrange[self.actuators, 0].copy()
        self.tau_max = m.actuator_ctrlrange[self.actuators, 1].copy()
        d = self.data
        self._ctrl, self._qacc, self._warnings = d.ctrl, d.qacc, d.warning.number
        self.platform_body = int(m.jnt_bodyid[root.id])
        self._xfrc_platform = d.xfrc_applied[self.platform_body]
        self._tau_applied = np.zeros(len(joints))

    # --- the loop's interface (plant_interface.PlantInterface) --------------------------

    def reset(self, q: np.ndarray, qd: np.ndarray) -> None:
        """The run's initial state from nominal ``q`` (5 + n,) and ``qd`` (5 + n,): the platform level, its origin
        1 um into the floor so that every wheel and caster touches at t = 0."""
        mujoco.mj_resetData(self.model, self.data)
        self.pose(q, qd, height_m=-1e-6)

    def pose(self, q: np.ndarray, qd: np.ndarray, *, height_m: float = 0.0) -> None:
        """Pose the robot at nominal ``q`` (5 + n,), ``qd`` (5 + n,), the platform level with its origin at
        ``height_m`` (m; 0: on the floor), then ``mj_forward`` (no step): how the ideal world draws its state."""
        m, d = self.model, self.data
        a, b = self._root
        half = 0.5 * float(q[2])
        d.qpos[a : a + 7] = (q[0], q[1], height_m, math.cos(half), 0.0, 0.0, math.sin(half))
        d.qvel[b : b + 6] = (qd[0], qd[1], 0.0, 0.0, 0.0, qd[2])
        d.qpos[self._qadr] = q[3:]
        d.qvel[self._dadr] = qd[3:]
        mujoco.mj_forward(m, d)

    def nominal_acceleration(self) -> np.ndarray:
        """MuJoCo's acceleration ``qacc`` of the current step in nominal coordinates q'' (5 + n,): the platform's
        world x'', y'', its world z angular acceleration, the joints' (a new array; call after ``mj_forward``)."""
        d = self.data
        a, b = self._root
        w, x, y, _z = d.qpos[a + 3 : a + 7]
        r2 = np.array([2.0 * (x * _z - w * y), 2.0 * (y * _z + w * x), 1.0 - 2.0 * (x * x + y * y)])
        return np.array([d.qacc[b], d.qacc[b + 1], dot(r2, d.qacc[b + 3 : b + 6]), *d.qacc[self._dadr]])

    def joint_resistance(self) -> np.ndarray:
        """The URDF joints' damping and dry friction of the current step as the seed's disturbance d (5 + n,) in the
        nominal coordinates' generalised forces (N m, on the wheels and the arm; MuJoCo's ``qfrc_passive`` and the
        dof friction constraints' forces, with the sign of d in eq. (1): the plant is M q'' + ... + d = B tau)."""
        d = self.data
        f = d.qfrc_passive.copy()
        for i in range(d.nefc):
            if d.efc_type[i] == mujoco.mjtConstraint.mjCNSTR_FRICTION_DOF:
                f[d.efc_id[i]] += d.efc_force[i]
        return np.concatenate([np.zeros(3), -f[self._dadr]])

    def measure_flat(self, mb: np.ndarray) -> np.ndarray:
        d = self.data
        con = d.contact
        wrist = math.nan
        if self._wrist:
            R = d.site_xmat[self._site].reshape(3, 3)
            matvec(R, d.sensordata[self._f_adr : self._f_adr + 3], self._f_world)  # fixed order (fixed_order)
            wrist = -dot(self._normal, self._f_world) + self._weight_n
        _measure(d.qpos, d.qvel, self._root, self._qadr, self._dadr, self._forward_x, self._roles, con.geom,
                 con.efc_address, d.efc_force, con.pos, wrist, mb, self._mo)  # fmt: skip
        return mb

    def set_payload_mass(self, mass_kg: float) -> None:
        """Change the payload's mass during a run (its inertia follows as a solid sphere); the plant must have been
        built with a ``payload``."""
        if self.payload_body < 0:
            raise InvalidParameterError("payload mass_kg", mass_kg, f"this plant of {self.description.name} was "
                                        "built without a payload body (payload=None)")  # fmt: skip
        if not (math.isfinite(mass_kg) and mass_kg >= 0):
            raise InvalidParameterError("payload mass_kg", mass_kg, "must be a finite number >= 0")
        m, b, r = self.model, self.payload_body, self._payload_radius_m
        m.body_mass[b] = mass_kg
        m.body_inertia[b] = 0.4 * mass_kg * r * r
        # mj_setConst works in (and overwrites the state of) the MjData it is given: a scratch one
        mujoco.mj_setConst(m, mujoco.MjData(m))
