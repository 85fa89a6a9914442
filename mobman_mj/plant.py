"""MuJoCo side: the one plant of every robot (the seed's 2-link robot and described ones): measure, actuate, step.

The plant is the true system. Its measurement is written in the nominal coordinates of ``dims.Dims``
(``measurement.fields``)::

    q  = [x, y, theta, phi_R, phi_L, q_a1 .. q_an]    theta: the heading of the platform's forward axis
    q' = world-frame rates                           (theta' the world z rate of the platform)

The floor contacts are the driven wheels (R, L), then the casters; the slip is the axle centre's (the
platform body's origin) speed along the axle. ``lambda_h`` is MuJoCo's normal force of the tip on the surface
(the truth). ``lambda_sensed`` is what the robot's force sensor reads:

* ``"contact"``: ``lambda_h`` itself (an ideal force sensor at the tip; the seed's robot);
* ``"wrist"``: a wrist force/torque sensor (a robot built with one, ``PlantParts.force_site``). MuJoCo's
  ``force`` sensor reads the force ``F_p`` the sensor body's parent exerts on the subtree beyond the sensor (mass
  ``m_s``, in the site's frame); the contact force it implies along the table's normal ``n`` is ``n . (-R F_p)``,
  less the subtree's weight ``m_s g`` along ``n``, which a real sensor's driver removes with the tool's known mass
  (here the plant's own mass beyond the sensor at the start). What remains of the difference to ``lambda_h`` is
  the inertial term ``-m_s a`` (``robots/wrist_force.py`` measures both terms).

Measurement timing: after ``mj_step`` the state ``(qpos, qvel)`` is the new one, while the contact and sensor
forces are those of the step just taken (the forces that produced the current velocity), as a sensor sampled at
the step would read them.

One class (``Plant``) and one compiled kernel (``measure_kernel``) serve every robot; what differs between robots
is which of the compiled model's parts play which role (``PlantParts``): ``Plant.from_mjcf`` builds the seed's
scenes, ``robots.setup.build_plant`` a described robot from its URDF.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numba
import numpy as np

from mobman_mj import measurement
from mobman_mj.contact import CASTER, STIFF, TIP, ContactParams
from mobman_mj.coordinates import MjLayout, coords_to_mj
from mobman_mj.errors import InvalidParameterError, UnknownNameError
from mobman_mj.fixed_order import dot, matvec
from mobman_mj.layout import offsets
from mobman_mj.measurement import Measurement
from mobman_mj.mjcf import compile_spec, load_spec
from mobman_mj.variation import InertialVariation

WHEEL_GEOMS = ("wheel_R_contact", "wheel_L_contact")
CASTER_GEOMS = ("caster_R", "caster_L", "caster_BR", "caster_BL")
#: the seed's scenes' floor contacts, in the order of Measurement.wheel_normal
FLOOR_CONTACTS = (*WHEEL_GEOMS, *CASTER_GEOMS)
TIP_GEOM = "tip"
SURFACE_GEOM = "surface"
#: geoms named with this prefix are parts of the surface (their tip contacts are the surface's): the tiles a
#: surface fault builds (faults/geometry.py), swapped in for the plane by ``Plant.use_surface``
SURFACE_PART_PREFIX = "surface_part_"
PAYLOAD_BODY = "payload"
#: what ``lambda_sensed`` may read (see the module docstring)
FORCE_SENSORS = ("contact", "wrist")

# contact roles in the lookup table: none, the tip, floor contact k as _FLOOR + k, the surface above them all
_NONE, _TIP, _FLOOR = 0, 1, 2
_SURFACE = 1 << 30

# the measurement's offsets, by the index of measurement.offset_table
_MQ, _MQD, _MWN, _MCP, _MTILT, _MSLIP, _MLAM, _MINC, _MLS = (
    measurement.M_Q, measurement.M_QD, measurement.M_WN, measurement.M_CP, measurement.M_TILT, measurement.M_SLIP,
    measurement.M_LAM, measurement.M_INC, measurement.M_LSENS,
)  # fmt: skip

__all__ = ["FORCE_SENSORS", "Measurement", "Plant", "PlantParts", "measure_kernel"]


def kernel_int_fields(n_joints: int) -> tuple[tuple[str, int], ...]:
    """``measure_kernel``'s integer table: the free joint's (qpos, dof) addresses, whether the platform faces +x,
    whether lambda_sensed is the wrist sensor's, the force sensor's address in ``sensordata``, the measurement's
    offsets (``measurement.offset_table``), then the actuated joints' qpos and dof addresses."""
    return (("root", 2), ("forward_x", 1), ("wrist", 1), ("f_adr", 1), ("mo", len(measurement.MEASUREMENT_NAMES)),
            ("qadr", n_joints), ("dadr", n_joints))  # fmt: skip


#: ``measure_kernel``'s float table: the surface's normal (3,), the weight beyond the wrist sensor along it (N), and
#: the sensor's force in the world frame (3,) (the kernel's scratch)
KERNEL_FLOAT_FIELDS = (("normal", 3), ("weight_n", 1), ("f_world", 3))
_KI = offsets(kernel_int_fields(0))[0]
_KI_ROOT, _KI_FX, _KI_WRIST, _KI_FADR, _KI_MO, _KI_Q = (
    _KI[n] for n in ("root", "forward_x", "wrist", "f_adr", "mo", "qadr"))  # fmt: skip
_KF = offsets(KERNEL_FLOAT_FIELDS)[0]
_KF_N, _KF_W, _KF_F = _KF["normal"], _KF["weight_n"], _KF["f_world"]


@numba.njit(cache=True)
def measure_kernel(qpos, qvel, ix, roles, geom, efc_address, efc_force, cpos, xmat, sdata, fx, mb):
    """The measurement into ``mb``; returns the tip contact's index in ``geom`` or -1.

    ix: the integer table (``kernel_int_fields``: the free joint's addresses, the platform's forward axis (+x, else
    +y: the seed's robot), whether the wrist sensor is read, its address in ``sdata``, the measurement's offsets
    ``mo`` (``measurement.offset_table``), the wheels' and the arm's qpos and dof addresses); roles (ngeom,): contact
    role of each geom; geom (ncon, 2), efc_address (ncon,), efc_force: MuJoCo's contacts and their normal forces
    (``efc_force[efc_address[i]]``); cpos (ncon, 3): their positions; xmat (9,): the wrist sensor site's frame R;
    sdata: MuJoCo's ``sensordata``; fx: the float table (``KERNEL_FLOAT_FIELDS``). With the wrist sensor,
    lambda_sensed = ``-n . (R F) + weight_n`` (F its force sensor's reading), else lambda_h.
    The expressions are those of ``coordinates.mj_to_coords`` (heading, yaw rate) and ``tilt_from_quat``, in the
    same order, so the results are the same to the last bit.
    """
    mo = ix[_KI_MO : _KI_MO + 9]
    nj = (ix.shape[0] - _KI_Q) // 2
    a, b = ix[_KI_ROOT], ix[_KI_ROOT + 1]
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
    if ix[_KI_FX] != 0:
        mb[q0 + 2] = math.atan2(r10, r00)
        ax, ay, az = r01, r11, r21  # the axle: the body's y axis
    else:
        mb[q0 + 2] = math.atan2(-r01, r11)
        ax, ay, az = r00, r10, r20  # the axle: the body's x axis
    mb[qd0] = qvel[b]
    mb[qd0 + 1] = qvel[b + 1]
    mb[qd0 + 2] = r20 * qvel[b + 3] + r21 * qvel[b + 4] + r22 * qvel[b + 5]
    for k in range(nj):
        mb[q0 + 3 + k] = qpos[ix[_KI_Q + k]]
        mb[qd0 + 3 + k] = qvel[ix[_KI_Q + nj + k]]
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
        if r1 == _SURFACE:
            if r2 == _TIP:
                lam += f
                if tip < 0:
                    tip = i
        elif r1 >= _FLOOR:
            mb[wn + r1 - _FLOOR] += f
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
    if ix[_KI_WRIST] != 0:
        fa = ix[_KI_FADR]
        f_world = fx[_KF_F : _KF_F + 3]
        matvec(xmat.reshape(3, 3), sdata[fa : fa + 3], f_world)  # fixed order (fixed_order)
        mb[mo[_MLS]] = -dot(fx[_KF_N : _KF_N + 3], f_world) + fx[_KF_W]
    else:
        mb[mo[_MLS]] = lam
    return tip


@numba.njit(cache=True, inline="always")
def _apply_kernel(tau, lo, hi, act, ctrl, force, xfrc):
    """``Plant.apply``'s work: ctrl[act] = clip(tau, lo, hi) (as ``np.clip``), xfrc[:3] = force if given
    (force.size == 3); returns whether any torque was clipped (NaN counts as clipped, as ``clipped != tau``)."""
    clipped = False
    for i in range(tau.shape[0]):
        x = tau[i]
        c = x
        if c < lo[i]:
            c = lo[i]
        if c > hi[i]:
            c = hi[i]
        ctrl[act[i]] = c
        if c != x:
            clipped = True
    if force.shape[0] == 3:
        for i in range(3):
            xfrc[i] = force[i]
    return clipped


@numba.njit(cache=True)
def actuate_kernel(tau, lo, hi, act, ctrl, force, xfrc, applied):
    """``_apply_kernel``, and the applied (clipped) torques into ``applied``."""
    clipped = _apply_kernel(tau, lo, hi, act, ctrl, force, xfrc)
    for i in range(tau.shape[0]):
        applied[i] = ctrl[act[i]]
    return clipped


BAD_QACC = int(mujoco.mjtWarning.mjWARN_BADQACC)


@numba.njit(cache=True)
def stepped_ok(qacc, warnings, bad):
    """After mj_step: every acceleration finite and no ``bad`` (mjWARN_BADQACC) warning counted."""
    for i in range(qacc.shape[0]):
        if not math.isfinite(qacc[i]):
            return False
    return warnings[bad] == 0


def _geom_id(m: mujoco.MjModel, name: str) -> int:
    i = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, name)
    if i < 0:
        raise UnknownNameError("geom", name, [m.geom(g).name for g in range(m.ngeom) if m.geom(g).name])
    return i


def _body_id(m: mujoco.MjModel, name: str) -> int:
    i = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)
    if i < 0:
        raise UnknownNameError("body", name, [m.body(b).name for b in range(m.nbody)])
    return i


def build_spec(
    path: str | Path,
    *,
    variation: InertialVariation | None = None,
    tip_friction: float = 0.0,
    spec_edits: Sequence[Callable[[mujoco.MjSpec], None]] = (),
    tip_geom: str = TIP_GEOM,
) -> mujoco.MjSpec:
    """The scene's ``MjSpec`` with a payload body (possibly massless) and the tip's friction set.

    A payload body always exists on ``variation.payload.body`` so that its mass can
    change during a run (``Plant.set_payload_mass``). ``spec_edits``: called on the spec last, in order (the
    geometry a plant fault adds; none: the scene's bits are the file's).
    """
    variation = variation or InertialVariation()
    if not (math.isfinite(tip_friction) and tip_friction >= 0):
        raise InvalidParameterError("tip_friction", tip_friction, "must be a finite number >= 0")
    spec = load_spec(path)
    p = variation.payload
    parent = spec.body(p.body)
    if parent is None:
        raise UnknownNameError("body", p.body, [b.name for b in spec.bodies])
    body = parent.add_body(name=PAYLOAD_BODY, pos=list(p.pos_m))
    body.explicitinertial = True
    body.mass = p.mass_kg
    body.ipos = [0.0, 0.0, 0.0]
    body.inertia = list(p.inertia_diag)
    tip = spec.geom(tip_geom)
    if tip is None:
        raise UnknownNameError("geom", tip_geom, [g.name for g in spec.geoms if g.name])
    if tip_friction > 0:
        tip.condim = 3
        tip.friction = [tip_friction, 0.0, 0.0]
    for edit in spec_edits:
        edit(spec)
    return spec


@dataclass(frozen=True)
class PlantParts:
    """Which parts of a compiled MuJoCo model play which role in the plant (names in the model).

    root_joint: the platform's free joint. forward_axis: "x" or "y", the platform's axis along which positive
    wheel rates drive it. actuated_joints: the joints with a torque motor, in the law's torque order (the right
    and left wheels, then the arm base to tip); each is driven by one joint actuator of gear 1, and the motors are
    named by these names. floor_geoms: the floor contacts in the measurement's order (the right and left wheels'
    contact geoms, then the casters'). tip_geom, surface_geom: the tip and the surface it presses. payload_body:
    a body whose mass may change during a run (``set_payload_mass``), "" for none; payload_radius_m: the radius of
    the solid sphere whose inertia it has (m). force_site, force_sensor: the wrist force/torque sensor's site and
    its MuJoCo ``force`` sensor, "" for none.
    """

    root_joint: str
    forward_axis: str
    actuated_joints: tuple[str, ...]
    floor_geoms: tuple[str, ...]
    tip_geom: str = TIP_GEOM
    surface_geom: str = SURFACE_GEOM
    payload_body: str = ""
    payload_radius_m: float = 0.0
    force_site: str = ""
    force_sensor: str = ""

    def __post_init__(self) -> None:
        if self.forward_axis not in ("x", "y"):
            raise InvalidParameterError("forward_axis", self.forward_axis, "must be 'x' or 'y'")
        if len(self.actuated_joints) < 3:
            raise InvalidParameterError("actuated_joints", self.actuated_joints, "needs the two wheels and an arm")
        if len(self.floor_geoms) < 2:
            raise InvalidParameterError("floor_geoms", self.floor_geoms, "needs at least the two driven wheels")


def mjcf_parts(desc, model: mujoco.MjModel) -> PlantParts:
    """The roles of the parts of a robot written in MJCF (``desc``: a ``robots.RobotDescription`` with ``mjcf``) in
    ``model``, a scene of it compiled by ``build_spec`` (with its payload body ``PAYLOAD_BODY``)."""
    pb = _body_id(model, desc.platform_body)
    free = [model.joint(j).name for j in range(model.njnt)
            if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE and model.jnt_bodyid[j] == pb]  # fmt: skip
    if not free:
        raise UnknownNameError("free joint of body", desc.platform_body, [])
    return PlantParts(
        root_joint=free[0], forward_axis=desc.forward_axis, actuated_joints=desc.actuated_joints,
        floor_geoms=(*desc.wheel_geoms, *desc.caster_geoms), tip_geom=desc.tip_geom, payload_body=PAYLOAD_BODY,
    )  # fmt: skip


def seed_description():
    """The seed's 2-link robot's description (``models/two_link.toml``), the robot of a bare MJCF scene."""
    from mobman_mj import robots

    return robots.get(robots.SEED_ROBOT)


class Plant:
    """The MuJoCo plant of a robot: model, data, and the addresses measurement and actuation need.

    Build with ``Plant.from_mjcf`` (the seed's scenes) or ``robots.setup.build_plant`` (a described robot); the
    plant's variations (payload, scaled bodies) are not known to the nominal model unless it is given the same.

    model: the compiled model (its timestep is the run's); parts: the roles of its parts (``PlantParts``);
    force_sensor: what lambda_sensed reads ("contact", or "wrist" where ``parts`` has a wrist sensor);
    variation: the inertial variation it was built with (for messages); source: the file it was built from.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        parts: PlantParts,
        *,
        force_sensor: str = "contact",
        variation: InertialVariation | None = None,
        source: Path | str = "",
    ):
        if force_sensor not in FORCE_SENSORS:
            raise InvalidParameterError("force_sensor", force_sensor, f"must be one of {', '.join(FORCE_SENSORS)}")
        if force_sensor == "wrist" and not parts.force_site:
            raise InvalidParameterError("force_sensor", force_sensor, "this robot has no wrist force/torque sensor")
        m = model
        self.model = m
        self.data = mujoco.MjData(m)
        self.parts = parts
        self.force_sensor = force_sensor
        self.variation = variation or InertialVariation()
        self.source = Path(source) if source else Path()
        self.layout = MjLayout.from_model(m, joints=parts.actuated_joints, root_joint=parts.root_joint)
        lay = self.layout
        self.platform_body = lay.root_body
        self.nq_nominal = 3 + len(parts.actuated_joints)
        self.n_floor = len(parts.floor_geoms)
        self.tip_geom = _geom_id(m, parts.tip_geom)
        self.surface_geom = _geom_id(m, parts.surface_geom)
        self.payload_body = _body_id(m, parts.payload_body) if parts.payload_body else -1
        roles = np.zeros(m.ngeom, dtype=np.int64)
        roles[self.tip_geom] = _TIP
        roles[self.surface_geom] = _SURFACE
        # the surface's parts (tiles of a surface fault), by tag; each collides only while it is in use
        self.surface_parts: dict[str, list[int]] = {}
        for g in range(m.ngeom):
            name = m.geom(g).name
            if name.startswith(SURFACE_PART_PREFIX):
                roles[g] = _SURFACE
                self.surface_parts.setdefault(name[len(SURFACE_PART_PREFIX) :].rsplit("_", 1)[0], []).append(g)
        self._surface_affinity = int(m.geom_conaffinity[self.surface_geom])
        if self.surface_parts:
            self.use_surface(None)  # the plane until a fault swaps its parts in
        self.floor_geoms = np.array([_geom_id(m, name) for name in parts.floor_geoms], dtype=np.int64)
        roles[self.floor_geoms] = _FLOOR + np.arange(self.n_floor)
        self._roles = roles
        self._elliptic = m.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
        # measure_flat's arguments: addresses, the layout's offsets, the pyramidal-cone forces' buffers
        self._root = np.array([lay.root_qpos, lay.root_qvel], dtype=np.int64)
        self._qadr = np.asarray(lay.hinge_qpos, dtype=np.int64)
        self._dadr = np.asarray(lay.hinge_qvel, dtype=np.int64)
        self._forward_x = parts.forward_axis == "x"
        off, self.measurement_size = offsets(measurement.fields(self.nq_nominal, self.n_floor))
        self._off = off
        self._mo = np.array([off[name] for name in measurement.MEASUREMENT_NAMES], dtype=np.int64)
        self._mb = np.zeros(self.measurement_size)
        self._force6 = np.zeros(6)
        self._fn = np.zeros(16)  # grown on demand
        self._arange = np.arange(16, dtype=np.int32)
        # the wrist sensor: its reading's address, its site, the weight beyond it along the surface's normal (up)
        self._wrist = force_sensor == "wrist"
        self._normal = np.array([0.0, 0.0, 1.0])
        self.mass_beyond_sensor_kg = 0.0
        self._weight_n = 0.0
        self._site, self._f_adr = -1, 0
        if parts.force_site:
            self._site = _site_id(m, parts.force_site)
            sensor = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, parts.force_sensor)
            if sensor < 0:
                raise UnknownNameError("sensor", parts.force_sensor, [m.sensor(i).name for i in range(m.nsensor)])
            self._f_adr = int(m.sensor_adr[sensor])
            self.mass_beyond_sensor_kg = float(m.body_subtreemass[int(m.site_bodyid[self._site])])
            self._weight_n = self.mass_beyond_sensor_kg * -dot(np.asarray(m.opt.gravity, dtype=float), self._normal)
        self._no_xmat = np.zeros(9)
        self._no_sdata = np.zeros(3)
        # measure_kernel's tables (kernel_int_fields, KERNEL_FLOAT_FIELDS)
        ki, ki_size = offsets(kernel_int_fields(len(self._qadr)))
        ix = np.zeros(ki_size, dtype=np.int64)
        ix[ki["root"] : ki["root"] + 2] = self._root
        ix[ki["forward_x"]], ix[ki["wrist"]], ix[ki["f_adr"]] = int(self._forward_x), int(self._wrist), self._f_adr
        ix[ki["mo"] : ki["mo"] + len(self._mo)] = self._mo
        ix[ki["qadr"] : ki["qadr"] + len(self._qadr)] = self._qadr
        ix[ki["dadr"] : ki["dadr"] + len(self._dadr)] = self._dadr
        self._kernel_ix = ix
        kf, kf_size = offsets(KERNEL_FLOAT_FIELDS)
        fx = np.zeros(kf_size)
        fx[kf["normal"] : kf["normal"] + 3] = self._normal
        fx[kf["weight_n"]] = self._weight_n
        self._kernel_fx = fx
        # actuators in the law's torque order, and their ranges (N m)
        act_for_joint = {}
        for a in range(m.nu):
            if m.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT:
                act_for_joint[m.joint(m.actuator_trnid[a, 0]).name] = a
        missing = [j for j in parts.actuated_joints if j not in act_for_joint]
        if missing:
            raise UnknownNameError("actuated joint", missing[0], act_for_joint)
        self.actuators = np.array([act_for_joint[j] for j in parts.actuated_joints], dtype=np.int64)
        n = len(self.actuators)
        lo = np.full(n, -np.inf)
        hi = np.full(n, np.inf)
        for k, a in enumerate(self.actuators):
            if m.actuator_ctrllimited[a]:
                lo[k], hi[k] = m.actuator_ctrlrange[a]
            if m.actuator_gear[a, 0] != 1.0:
                raise InvalidParameterError(f"actuator {m.actuator(a).name} gear", m.actuator_gear[a, 0], "must be 1")
        self.tau_min, self.tau_max = lo, hi
        # the wheels: their contact geoms (whose friction wins over the floor's) and bodies
        self.wheel_geoms = self.floor_geoms[:2].copy()
        self._wheel_bodies = m.geom_bodyid[self.wheel_geoms].copy()
        # views into MjData (its buffers do not move) for actuate()
        d = self.data
        self._ctrl = d.ctrl
        self._xfrc_platform = d.xfrc_applied[self.platform_body]
        self._no_force = np.zeros(0)
        self._tau_applied = np.zeros(n)
        self._qacc = d.qacc
        self._qpos, self._qvel = d.qpos, d.qvel
        self._warnings = d.warning.number
        self._site_xmat = d.site_xmat[self._site] if self._site >= 0 else self._no_xmat
        self._sensordata = d.sensordata if m.nsensordata else self._no_sdata
        self.rest_height = float(m.body_pos[self.platform_body][2])
        # what a run may change in the model through this class's methods, as built (``rewind`` restores it)
        b = self.payload_body
        self._built_payload = (float(m.body_mass[b]), m.body_inertia[b].copy()) if b >= 0 else (0.0, np.zeros(3))
        self._built_wheel_friction = m.geom_friction[self.wheel_geoms].copy()

    @classmethod
    def from_mjcf(
        cls,
        path: str | Path,
        *,
        variation: InertialVariation | None = None,
        contact: ContactParams | None = STIFF,
        caster_contact: ContactParams | None = CASTER,
        tip_contact: ContactParams | None = TIP,
        tip_friction: float = 0.0,
        spec_edits: Sequence[Callable[[mujoco.MjSpec], None]] = (),
        description=None,
    ) -> Plant:
        """Compile the scene ``path`` (a robot written in MJCF with its floor and surface) with a plant
        ``variation`` and the contact parameters; ``description``: the robot's (``robots.RobotDescription`` with
        ``mjcf``: the roles of its parts), default the seed's 2-link robot's.

        ``contact``: parameters set on the wheel contact geoms; ``caster_contact``: on the caster
        geoms; ``tip_contact``: on the tip (contact.TIP says why it is softer); None keeps the file's values.
        ``spec_edits``: changes to the scene's spec before compiling (``build_spec``), e.g. a fault's geometry.
        """
        variation = variation or InertialVariation()
        desc = description or seed_description()
        spec = build_spec(path, variation=variation, tip_friction=tip_friction, spec_edits=spec_edits,
                          tip_geom=desc.tip_geom)  # fmt: skip
        m = compile_spec(spec, path)
        parts = mjcf_parts(desc, m)
        wheels, casters = parts.floor_geoms[:2], parts.floor_geoms[2:]
        for names, params in ((wheels, contact), (casters, caster_contact), ((parts.tip_geom,), tip_contact)):
            for name in names:
                g = _geom_id(m, name)
                if params is not None:
                    m.geom_solref[g] = params.solref
                    m.geom_solimp[g] = params.solimp
        # bodies that can be scaled: all but the world (body 0, no mass) and the payload (its mass is the payload's)
        scalable = [m.body(b).name for b in range(1, m.nbody) if m.body(b).name != PAYLOAD_BODY]
        for name in variation.body_scales:
            if name in scalable:
                continue
            if name == m.body(0).name or name == PAYLOAD_BODY:
                why = (
                    "the world body has no mass to scale"
                    if name == m.body(0).name
                    else "the payload's mass is set by the payload (payload_kg, set_payload_mass), not scaled"
                )
                valid = ", ".join(scalable)
                raise InvalidParameterError(
                    f"body_scales[{name!r}]", variation.body_scales[name], f"{why}; valid body names: {valid}"
                )
            raise UnknownNameError("body", name, scalable)
        for b in range(1, m.nbody):
            if m.body(b).name == PAYLOAD_BODY:
                continue
            f = variation.factor(m.body(b).name)
            m.body_mass[b] *= f
            m.body_inertia[b] *= f
        parts = dataclasses.replace(parts, payload_radius_m=variation.payload.radius_m)
        plant = cls(m, parts, variation=variation, source=Path(path))
        mujoco.mj_setConst(m, plant.data)
        return plant

    # --- sizes and views ------------------------------------------------------------

    @property
    def nq(self) -> int:
        """Width of ``qpos``, the MuJoCo configuration the rows keep for the 3D scene."""
        return int(self.model.nq)

    @property
    def qpos(self) -> np.ndarray:
        """MuJoCo's configuration (nq,), a view (the recording poses the bodies from it)."""
        return self.data.qpos

    @property
    def tau_applied(self) -> np.ndarray:
        """The torques applied over the current step (ntau,) (N m, the law's joint order), after clipping."""
        return self._tau_applied

    @property
    def timestep(self) -> float:
        return float(self.model.opt.timestep)

    @property
    def time(self) -> float:
        return float(self.data.time)

    # --- state ---------------------------------------------------------------------

    def set_state(self, q: np.ndarray, qd: np.ndarray, *, height_m: float | None = None) -> None:
        """Set a level platform state from nominal coordinates ``q`` (5 + n,) and rates ``qd`` (5 + n,) (the
        platform's origin at ``height_m``, default its rest height), then ``mj_forward``."""
        d = self.data
        coords_to_mj(self.layout, q, qd, d.qpos, d.qvel, height_m=self.rest_height if height_m is None else height_m)
        d.qacc_warmstart[:] = 0.0
        mujoco.mj_forward(self.model, d)

    def pose(self, q: np.ndarray, qd: np.ndarray) -> None:
        """The bodies posed at nominal ``q`` (5 + n,), ``qd`` (5 + n,), the platform level at its rest height
        (``mj_forward``, no step): for drawing a state the plant did not step to (the ideal plant's)."""
        self.set_state(q, qd)

    def set_payload_mass(self, mass_kg: float) -> None:
        """Change the payload's mass during a run (its inertia follows as a solid sphere); the plant must have been
        built with a payload body (``PlantParts.payload_body``)."""
        if self.payload_body < 0:
            raise InvalidParameterError("payload mass_kg", mass_kg, "this plant was built without a payload body "
                                        "(its scenario has no payload, payload steps or payload_drop)")  # fmt: skip
        if not (math.isfinite(mass_kg) and mass_kg >= 0):
            raise InvalidParameterError("payload mass_kg", mass_kg, "must be a finite number >= 0")
        m, b = self.model, self.payload_body
        r = self.parts.payload_radius_m
        m.body_mass[b] = mass_kg
        m.body_inertia[b] = 0.4 * mass_kg * r * r
        # mj_setConst works in (and overwrites the state of) the MjData it is given: a scratch one
        mujoco.mj_setConst(m, mujoco.MjData(m))

    @property
    def payload_mass(self) -> float:
        """The payload's mass now (kg; 0 without a payload body)."""
        return float(self.model.body_mass[self.payload_body]) if self.payload_body >= 0 else 0.0

    # --- what plant faults change (faults/world.py) ---------------------------------------

    def wheel_positions(self) -> np.ndarray:
        """World positions (2, 3) (m) of the wheels' centres [wheel_R, wheel_L] (of the last step's kinematics);
        on flat ground each wheel touches the floor below its centre."""
        return self.data.xpos[self._wheel_bodies]

    @property
    def wheel_friction(self) -> np.ndarray:
        """The wheels' sliding friction coefficients (2,) [wheel_R, wheel_L] now."""
        return self.model.geom_friction[self.wheel_geoms, 0].copy()

    def set_wheel_friction(self, wheel: int, friction: float) -> None:
        """Set wheel ``wheel``'s (0: right, 1: left) sliding friction (>= 0); its contact uses it (the wheel
        geoms have priority over the floor)."""
        if wheel not in (0, 1):
            raise InvalidParameterError("wheel", wheel, "must be 0 (the right wheel) or 1 (the left)")
        if not (math.isfinite(friction) and friction >= 0):
            raise InvalidParameterError("friction", friction, "must be a finite number >= 0")
        self.model.geom_friction[self.wheel_geoms[wheel], 0] = friction

    def use_surface(self, tag: str | None) -> None:
        """Let the surface parts of ``tag`` (``surface_parts``) collide with the tip instead of the plane; None:
        the plane again. The nominal model keeps the plane either way."""
        if tag is not None and tag not in self.surface_parts:
            raise UnknownNameError("surface part tag", tag, self.surface_parts)
        aff = self.model.geom_conaffinity
        for t, geoms in self.surface_parts.items():
            aff[geoms] = self._surface_affinity if t == tag else 0
        aff[self.surface_geom] = self._surface_affinity if tag is None else 0

    def push_platform(self, force_world: np.ndarray | None) -> None:
        """A world-frame force (3,) (N) on the platform's centre of mass from now on, on top of the disturbance
        (``actuate``'s force); None removes it. It goes through ``qfrc_applied`` (MuJoCo's ``mj_applyFT`` at the
        centre of mass of the last step's kinematics), which nothing else uses: call it every step a push lasts."""
        d = self.data
        d.qfrc_applied[:] = 0.0
        if force_world is not None:
            f = np.asarray(force_world, dtype=float)
            if f.shape != (3,) or not np.isfinite(f).all():
                raise InvalidParameterError("force_world", force_world, "must be 3 finite numbers (N)")
            b = self.platform_body
            mujoco.mj_applyFT(self.model, d, f, np.zeros(3), d.xipos[b], b, d.qfrc_applied)

    def rewind(self) -> None:
        """The plant as built, for another run on the same compiled model: MuJoCo's data reset
        (``mj_resetData``: time 0, ``qpos0``, zero rates, controls, applied forces (a push), warm start and warning
        counters), no torque applied, and what a run changes in the model through this class's methods back to
        the built bits: the surface in use (the plane), the wheels' friction, the payload's mass and inertia
        (then the model's derived constants, ``mj_setConst``, as they were built). The data's buffers stay
        where they are (the views this class keeps into them stay valid)."""
        m = self.model
        mujoco.mj_resetData(m, self.data)
        self._tau_applied[:] = 0.0
        self.use_surface(None)
        m.geom_friction[self.wheel_geoms] = self._built_wheel_friction
        b, (mass_kg, inertia) = self.payload_body, self._built_payload
        if b >= 0 and (m.body_mass[b] != mass_kg or not np.array_equal(m.body_inertia[b], inertia)):
            m.body_mass[b] = mass_kg
            m.body_inertia[b] = inertia
            mujoco.mj_setConst(m, mujoco.MjData(m))  # in a scratch data, as set_payload_mass

    # --- measure, apply, step ------------------------------------------------------

    def measure_flat(self, mb: np.ndarray) -> np.ndarray:
        """The measurement into one flat array ``mb`` (``measurement_size``,) (``measurement.layout`` of the robot's
        sizes; in_contact as 1.0 or 0.0), by the compiled ``measure_kernel``."""
        d = self.data
        con = d.contact
        if self._elliptic:  # a contact's normal force is its first efc row
            force, adr = d.efc_force, con.efc_address
        else:
            force, adr = self._pyramidal_normal_forces(d.ncon)
        measure_kernel(self._qpos, self._qvel, self._kernel_ix, self._roles, con.geom, adr, force, con.pos,
                       self._site_xmat, self._sensordata, self._kernel_fx, mb)  # fmt: skip
        return mb

    def measure(self, out: Measurement) -> Measurement:
        """Fill ``out`` (sized for this robot: ``Measurement.zeros``) with the current measurement: ``measure_flat``'s
        numbers as named arrays (see the module docstring for timing)."""
        mb, o = self.measure_flat(self._mb), self._off
        nq, nf = self.nq_nominal, self.n_floor
        if out.q is None and out.qd is None and out.wheel_normal is None:  # unsized: this robot's sizes
            out.q, out.qd, out.wheel_normal = np.zeros(nq), np.zeros(nq), np.zeros(nf)
        if (
            out.q is None
            or out.qd is None
            or out.wheel_normal is None
            or out.q.shape != (nq,)
            or out.qd.shape != (nq,)
            or out.wheel_normal.shape != (nf,)
        ):
            shapes = tuple(None if v is None else v.shape for v in (out.q, out.qd, out.wheel_normal))
            raise InvalidParameterError("measurement", shapes,
                                        f"this plant measures {nq} coordinates and {nf} floor contacts")  # fmt: skip
        out.q[:] = mb[o["q"] : o["q"] + nq]
        out.qd[:] = mb[o["qd"] : o["qd"] + nq]
        out.wheel_normal[:] = mb[o["wheel_normal"] : o["wheel_normal"] + nf]
        out.contact_pos[:] = mb[o["contact_pos"] : o["contact_pos"] + 3]
        out.tilt, out.slip, out.lambda_h = float(mb[o["tilt"]]), float(mb[o["slip"]]), float(mb[o["lambda_h"]])
        out.in_contact = bool(mb[o["in_contact"]] == 1.0)
        out.lambda_sensed = float(mb[o["lambda_sensed"]])
        return out

    def normal_forces(self, con) -> tuple[np.ndarray, np.ndarray]:
        """``(force, adr)``: the normal force of contact i (< ncon) of ``con`` (``data.contact``) is
        ``force[adr[i]]``; MuJoCo's own arrays for elliptic cones, for pyramidal ones a sum over the pyramid's
        edges (``mj_contactForce``)."""
        if self._elliptic:
            return self.data.efc_force, con.efc_address
        return self._pyramidal_normal_forces(self.data.ncon)

    def _pyramidal_normal_forces(self, ncon: int) -> tuple[np.ndarray, np.ndarray]:
        if ncon > self._fn.size:
            self._fn = np.zeros(2 * ncon)
            self._arange = np.arange(2 * ncon, dtype=np.int32)
        force, adr, f6 = self._fn, self._arange[:ncon], self._force6
        for i in range(ncon):
            mujoco.mj_contactForce(self.model, self.data, i, f6)
            force[i] = f6[0]
        return force, adr

    def apply(self, tau: np.ndarray, *, force_world: np.ndarray | None = None) -> bool:
        """Set the joint torques ``tau`` (2 + n,) (N m, the law's joint order), clipped to the actuators' ranges.

        ``force_world``: a world-frame force (3,) (N) on the platform's centre of mass.
        Returns whether any torque was clipped.
        """
        tau = np.asarray(tau, dtype=float)
        force = self._no_force if force_world is None else np.asarray(force_world, dtype=float)
        if force.shape not in ((0,), (3,)):
            raise InvalidParameterError("force_world", force_world, "must be 3 numbers (N)")
        return bool(
            _apply_kernel(tau, self.tau_min, self.tau_max, self.actuators, self._ctrl, force, self._xfrc_platform)
        )

    def step(self) -> None:
        """Advance one timestep (``mj_step``)."""
        mujoco.mj_step(self.model, self.data)

    # --- the loop's interface (plant_interface.PlantInterface) --------------------------

    def reset(self, q: np.ndarray, qd: np.ndarray) -> None:
        """The run's initial state: MuJoCo's data reset (``mj_resetData``: time 0, no control, no applied force),
        then nominal ``q`` (5 + n,), ``qd`` (5 + n,), the platform level, its origin 1 um below its rest height so
        that every wheel and caster touches at t = 0."""
        mujoco.mj_resetData(self.model, self.data)
        self.set_state(q, qd, height_m=self.rest_height - 1e-6)

    def actuate(self, tau: np.ndarray, force_world: np.ndarray) -> bool:
        """Torques ``tau`` (ntau,) float64 clipped to the motors' ranges, for the loop (no argument checks);
        ``force_world`` (3,) (N, on the platform) or (0,); returns whether a torque was clipped."""
        return actuate_kernel(tau, self.tau_min, self.tau_max, self.actuators, self._ctrl, force_world,
                              self._xfrc_platform, self._tau_applied)  # fmt: skip

    def actuation(self) -> tuple[np.ndarray, ...]:
        """What ``actuate`` hands ``actuate_kernel`` besides the torques and the force: (tau_min, tau_max, the
        actuators' indices, MuJoCo's ctrl, the platform's applied force, the applied torques), for a caller that
        runs ``actuate_kernel`` inside its own compiled step (the loop's lean step: ``loop.actuate_and_row``, on a
        plant whose ``actuate`` is this class's); the arrays are MuJoCo's and this plant's own, valid while their
        attributes are not replaced."""
        return (self.tau_min, self.tau_max, self.actuators, self._ctrl, self._xfrc_platform, self._tau_applied)

    def advance(self) -> bool:
        """``mj_step``; False if the simulation became unstable (a non-finite acceleration, or MuJoCo's
        bad-acceleration warning)."""
        mujoco.mj_step(self.model, self.data)
        return stepped_ok(self._qacc, self._warnings, BAD_QACC)

    # --- MuJoCo's dynamics in nominal coordinates (mobman check) -------------------------

    def nominal_acceleration(self) -> np.ndarray:
        """MuJoCo's acceleration ``qacc`` of the current step in nominal coordinates q'' (5 + n,): the platform's
        world x'', y'', its world z angular acceleration, the joints' (a new array; call after ``mj_forward``)."""
        d = self.data
        a, b = self._root
        w, x, y, z = d.qpos[a + 3 : a + 7]
        r2 = np.array([2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)])
        return np.array([d.qacc[b], d.qacc[b + 1], dot(r2, d.qacc[b + 3 : b + 6]), *d.qacc[self._dadr]])

    def joint_resistance(self) -> np.ndarray:
        """The joints' damping and dry friction of the current step as the seed's disturbance d (5 + n,) in the
        nominal coordinates' generalised forces (N m, on the wheels and the arm; MuJoCo's ``qfrc_passive`` and the
        dof friction constraints' forces, with the sign of d in eq. (1): the plant is M q'' + ... + d = B tau)."""
        d = self.data
        f = d.qfrc_passive.copy()
        for i in range(d.nefc):
            if d.efc_type[i] == mujoco.mjtConstraint.mjCNSTR_FRICTION_DOF:
                f[d.efc_id[i]] += d.efc_force[i]
        return np.concatenate([np.zeros(3), -f[self._dadr]])


def _site_id(m: mujoco.MjModel, name: str) -> int:
    i = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, name)
    if i < 0:
        raise UnknownNameError("site", name, [m.site(s).name for s in range(m.nsite)])
    return i
