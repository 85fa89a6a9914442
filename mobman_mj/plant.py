"""MuJoCo side: compile the scene, apply plant variations, measure, apply torques, step.

The plant is the true system. Its measurements are expressed in the nominal
model's coordinates (``coordinates.py``). Measurement timing: after
``mj_step`` the state ``(qpos, qvel)`` is the new one, while the contact
forces are those of the step just taken (the forces that produced the
current velocity), as a force sensor sampled at the step would read them.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numba
import numpy as np

from mobman_mj.contact import CASTER, STIFF, TIP, ContactParams
from mobman_mj.coordinates import JOINTS, MjLayout, coords_to_mj
from mobman_mj.errors import InvalidParameterError, UnknownNameError
from mobman_mj.measurement import MF_CP, MF_INC, MF_LAM, MF_LSENS, MF_Q, MF_QD, MF_TILT, MF_WN
from mobman_mj.mjcf import compile_spec, load_spec
from mobman_mj.variation import InertialVariation

WHEEL_GEOMS = ("wheel_R_contact", "wheel_L_contact")
CASTER_GEOMS = ("caster_R", "caster_L", "caster_BR", "caster_BL")
#: the floor contacts, in the order of Measurement.wheel_normal
FLOOR_CONTACTS = (*WHEEL_GEOMS, *CASTER_GEOMS)
TIP_GEOM = "tip"
SURFACE_GEOM = "surface"
#: geoms named with this prefix are parts of the surface (their tip contacts are the surface's): the tiles a
#: surface fault builds (faults/geometry.py), swapped in for the plane by ``Plant.use_surface``
SURFACE_PART_PREFIX = "surface_part_"
PAYLOAD_BODY = "payload"

# contact roles in the lookup table
_NONE, _TIP, _WHEEL_R, _WHEEL_L, _CASTER_R, _CASTER_L, _CASTER_BR, _CASTER_BL, _SURFACE = range(9)
_N_FLOOR = len(FLOOR_CONTACTS)


@dataclass
class Measurement:
    """What the plant reports at one instant (preallocated, filled in place by ``Plant.measure``).

    q, qd: nominal coordinates (7,) and their rates (7,) (see ``coordinates.py``).
    lambda_h: normal force of the tip on the surface (N), >= 0.
    in_contact: whether the tip touches the surface.
    contact_pos: world position of the tip-surface contact (3,) (m); NaN without contact.
    slip: lateral speed of the axle centre along the axle (m/s), signed.
    tilt: angle of the platform's z axis from the vertical (rad).
    wheel_normal: normal forces of the floor on FLOOR_CONTACTS (wheel_R, wheel_L, front casters R, L,
        back casters R, L) (N), shape (6,).
    """

    q: np.ndarray = field(default_factory=lambda: np.zeros(7))
    qd: np.ndarray = field(default_factory=lambda: np.zeros(7))
    lambda_h: float = 0.0
    in_contact: bool = False
    contact_pos: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    slip: float = 0.0
    tilt: float = 0.0
    wheel_normal: np.ndarray = field(default_factory=lambda: np.zeros(_N_FLOOR))


@numba.njit(cache=True)
def _measure_kernel(qpos, qvel, addr, roles, geom, efc_address, efc_force, q, qd, wheel_normal, scalars):
    """``Plant.measure``'s arithmetic, in place; returns the index of the first tip contact, or -1.

    addr: (10,) [root qpos address, root qvel address, 4 hinge qpos addresses, 4 hinge qvel addresses].
    roles: (ngeom,) contact role of each geom. geom (ncon, 2), efc_address (ncon,): MuJoCo's contacts.
    efc_force: where ``efc_address`` points, the contacts' normal forces.
    Writes q (7,), qd (7,), wheel_normal (6,) and scalars = (tilt, slip, lambda_h).
    The expressions are those of coordinates.mj_to_coords, heading_from_quat and tilt_from_quat, in the
    same order, so the results are the same to the last bit.
    """
    a = addr[0]
    b = addr[1]
    w = qpos[a + 3]
    x = qpos[a + 4]
    y = qpos[a + 5]
    z = qpos[a + 6]
    q[0] = qpos[a]
    q[1] = qpos[a + 1]
    q[2] = math.atan2(-(2.0 * (x * y - w * z)), 1.0 - 2.0 * (x * x + z * z))
    qd[0] = qvel[b]
    qd[1] = qvel[b + 1]
    r20 = 2.0 * (x * z - w * y)
    r21 = 2.0 * (y * z + w * x)
    r22 = 1.0 - 2.0 * (x * x + y * y)
    qd[2] = r20 * qvel[b + 3] + r21 * qvel[b + 4] + r22 * qvel[b + 5]
    for k in range(4):
        q[3 + k] = qpos[addr[2 + k]]
        qd[3 + k] = qvel[addr[6 + k]]
    scalars[0] = math.acos(max(-1.0, min(1.0, r22)))
    # lateral slip: velocity of the axle centre along the body x axis (first column of R)
    vx = qvel[b]
    vy = qvel[b + 1]
    vz = qvel[b + 2]
    scalars[1] = (1.0 - 2.0 * (y * y + z * z)) * vx + 2.0 * (x * y + w * z) * vy + 2.0 * (x * z - w * y) * vz
    lam = 0.0
    for k in range(wheel_normal.shape[0]):
        wheel_normal[k] = 0.0
    tip = -1
    for i in range(geom.shape[0]):
        r1 = roles[geom[i, 0]]
        r2 = roles[geom[i, 1]]
        if r1 < r2:
            r1, r2 = r2, r1
        f = efc_force[efc_address[i]] if efc_address[i] >= 0 else 0.0
        if _WHEEL_R <= r1 <= _CASTER_BL:
            # the floor's contacts: wheel_normal is ordered as the roles _WHEEL_R .. _CASTER_BL
            wheel_normal[r1 - _WHEEL_R] += f
        elif r1 == _SURFACE and r2 == _TIP:
            lam += f
            if tip < 0:
                tip = i
    scalars[2] = lam
    return tip


@numba.njit(cache=True, inline="always")
def measure_flat_kernel(qpos, qvel, addr, roles, geom, efc_address, efc_force, cpos, mb):
    """``_measure_kernel`` into the flat measurement ``mb`` (``measurement.MF_*``), with the tip contact's position
    (``cpos`` (ncon, 3): MuJoCo's contact positions) and in_contact; returns the tip contact's index or -1."""
    tip = _measure_kernel(
        qpos, qvel, addr, roles, geom, efc_address, efc_force,
        mb[MF_Q : MF_Q + 7], mb[MF_QD : MF_QD + 7], mb[MF_WN : MF_WN + _N_FLOOR], mb[MF_TILT : MF_TILT + 3],
    )  # fmt: skip
    if tip >= 0:
        mb[MF_INC] = 1.0
        for i in range(3):
            mb[MF_CP + i] = cpos[tip, i]
    else:
        mb[MF_INC] = 0.0
        for i in range(3):
            mb[MF_CP + i] = math.nan
    mb[MF_LSENS] = mb[MF_LAM]  # the seed's robot senses the contact force itself
    return tip


@numba.njit(cache=True)
def _measure_flat(qpos, qvel, addr, roles, geom, efc_address, efc_force, cpos, mb):
    return measure_flat_kernel(qpos, qvel, addr, roles, geom, efc_address, efc_force, cpos, mb)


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
    tip = spec.geom(TIP_GEOM)
    if tip is None:
        raise UnknownNameError("geom", TIP_GEOM, [g.name for g in spec.geoms if g.name])
    if tip_friction > 0:
        tip.condim = 3
        tip.friction = [tip_friction, 0.0, 0.0]
    for edit in spec_edits:
        edit(spec)
    return spec


class TorquePlant:
    """The part of the loop's interface (``plant_interface.PlantInterface``) every MuJoCo plant driven by joint
    torque motors shares: the subclass sets ``model``, ``data``, ``actuators`` (the motors in the law's torque
    order), ``tau_min``/``tau_max`` (N m), ``platform_body`` (its body id), and the views ``_ctrl`` (``data.ctrl``),
    ``_xfrc_platform`` (the platform's row of ``data.xfrc_applied``), ``_qacc``, ``_warnings``
    (``data.warning.number``) and ``_tau_applied`` (its own array)."""

    model: mujoco.MjModel
    data: mujoco.MjData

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

    def actuate(self, tau: np.ndarray, force_world: np.ndarray) -> bool:
        """Torques ``tau`` (ntau,) float64 clipped to the motors' ranges, for the loop (no argument checks);
        ``force_world`` (3,) (N, on the platform) or (0,); returns whether a torque was clipped."""
        return actuate_kernel(tau, self.tau_min, self.tau_max, self.actuators, self._ctrl, force_world,
                              self._xfrc_platform, self._tau_applied)  # fmt: skip

    def advance(self) -> bool:
        """``mj_step``; False if the simulation became unstable (a non-finite acceleration, or MuJoCo's
        bad-acceleration warning)."""
        mujoco.mj_step(self.model, self.data)
        return stepped_ok(self._qacc, self._warnings, BAD_QACC)

    @property
    def timestep(self) -> float:
        return float(self.model.opt.timestep)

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

    @property
    def time(self) -> float:
        return float(self.data.time)


class Plant(TorquePlant):
    """The MuJoCo plant: model, data, and the addresses measurement needs.

    Build with ``Plant.from_mjcf``; the plant's variations (payload, scaled
    bodies) are not known to the nominal model unless it is given the same.
    """

    def __init__(self, model: mujoco.MjModel, *, variation: InertialVariation, source: Path):
        self.model = model
        self.data = mujoco.MjData(model)
        self.variation = variation
        self.source = source
        self.layout = MjLayout.from_model(model)
        m = model
        self.tip_geom = _geom_id(m, TIP_GEOM)
        self.surface_geom = _geom_id(m, SURFACE_GEOM)
        self.payload_body = _body_id(m, PAYLOAD_BODY)
        self.platform_body = self.layout.root_body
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
        for role, name in zip((_WHEEL_R, _WHEEL_L), WHEEL_GEOMS, strict=True):
            roles[_geom_id(m, name)] = role
        for role, name in zip((_CASTER_R, _CASTER_L, _CASTER_BR, _CASTER_BL), CASTER_GEOMS, strict=True):
            roles[_geom_id(m, name)] = role
        self._roles = roles
        self._elliptic = m.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
        # measure()'s buffers: the kernel's addresses, its scalar outputs, the pyramidal-cone forces
        lay = self.layout
        self._addr = np.array([lay.root_qpos, lay.root_qvel, *lay.hinge_qpos, *lay.hinge_qvel], dtype=np.int64)
        self._scalars = np.zeros(3)
        self._force6 = np.zeros(6)
        self._fn = np.zeros(16)  # grown on demand
        self._arange = np.arange(16, dtype=np.int32)
        # actuators in nominal joint order, and their ranges (N m)
        act_for_joint = {}
        for a in range(m.nu):
            if m.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT:
                act_for_joint[m.joint(m.actuator_trnid[a, 0]).name] = a
        missing = [j for j in JOINTS if j not in act_for_joint]
        if missing:
            raise UnknownNameError("actuated joint", missing[0], act_for_joint)
        self.actuators = np.array([act_for_joint[j] for j in JOINTS])
        lo = np.full(len(JOINTS), -np.inf)
        hi = np.full(len(JOINTS), np.inf)
        for k, a in enumerate(self.actuators):
            if m.actuator_ctrllimited[a]:
                lo[k], hi[k] = m.actuator_ctrlrange[a]
            if m.actuator_gear[a, 0] != 1.0:
                raise InvalidParameterError(f"actuator {m.actuator(a).name} gear", m.actuator_gear[a, 0], "must be 1")
        self.tau_min, self.tau_max = lo, hi
        # the wheels: their contact geoms (whose friction wins over the floor's) and bodies
        self.wheel_geoms = np.array([_geom_id(m, name) for name in WHEEL_GEOMS])
        self._wheel_bodies = m.geom_bodyid[self.wheel_geoms].copy()
        # views into MjData (its buffers do not move) for apply()
        self._ctrl = self.data.ctrl
        self._xfrc_platform = self.data.xfrc_applied[self.platform_body]
        self._no_force = np.zeros(0)
        self._tau_applied = np.zeros(len(JOINTS))
        self._qacc = self.data.qacc
        self._warnings = self.data.warning.number
        self.rest_height = float(m.body_pos[self.platform_body][2])
        # what a run may change in the model through this class's methods, as built (``rewind`` restores it)
        self._built_payload = (float(m.body_mass[self.payload_body]), m.body_inertia[self.payload_body].copy())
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
    ) -> Plant:
        """Compile the scene ``path`` with a plant ``variation`` and the contact parameters.

        ``contact``: parameters set on the wheel contact geoms; ``caster_contact``: on the caster
        geoms; ``tip_contact``: on the tip (contact.TIP says why it is softer); None keeps the file's values.
        ``spec_edits``: changes to the scene's spec before compiling (``build_spec``), e.g. a fault's geometry.
        """
        variation = variation or InertialVariation()
        spec = build_spec(path, variation=variation, tip_friction=tip_friction, spec_edits=spec_edits)
        m = compile_spec(spec, path)
        for names, params in ((WHEEL_GEOMS, contact), (CASTER_GEOMS, caster_contact), ((TIP_GEOM,), tip_contact)):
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
        plant = cls(m, variation=variation, source=Path(path))
        mujoco.mj_setConst(m, plant.data)
        return plant

    # --- state ---------------------------------------------------------------------

    def set_state(self, q: np.ndarray, qd: np.ndarray, *, height_m: float | None = None) -> None:
        """Set a level platform state from nominal coordinates ``q`` (7,) and rates ``qd`` (7,), then ``mj_forward``."""
        d = self.data
        coords_to_mj(self.layout, q, qd, d.qpos, d.qvel, height_m=self.rest_height if height_m is None else height_m)
        d.qacc_warmstart[:] = 0.0
        mujoco.mj_forward(self.model, d)

    def pose(self, q: np.ndarray, qd: np.ndarray) -> None:
        """Pose the scene at nominal ``q`` (7,), ``qd`` (7,), the platform level at its rest height (``set_state``;
        ``mj_forward``, no step): how the ideal world draws its state."""
        self.set_state(q, qd, height_m=self.rest_height)

    def set_payload_mass(self, mass_kg: float) -> None:
        """Change the payload's mass during a run (its inertia follows as a solid sphere)."""
        if not (math.isfinite(mass_kg) and mass_kg >= 0):
            raise InvalidParameterError("payload mass_kg", mass_kg, "must be a finite number >= 0")
        m, b = self.model, self.payload_body
        r = self.variation.payload.radius_m
        m.body_mass[b] = mass_kg
        m.body_inertia[b] = 0.4 * mass_kg * r * r
        # mj_setConst works in (and overwrites the state of) the MjData it is given: a scratch one
        mujoco.mj_setConst(m, mujoco.MjData(m))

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
        """Set wheel ``wheel``'s (0: wheel_R, 1: wheel_L) sliding friction (>= 0); its contact uses it (the wheel
        geoms have priority over the floor)."""
        if wheel not in (0, 1):
            raise InvalidParameterError("wheel", wheel, "must be 0 (wheel_R) or 1 (wheel_L)")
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

    @property
    def payload_mass(self) -> float:
        """The payload's mass now (kg)."""
        return float(self.model.body_mass[self.payload_body])

    def rewind(self) -> None:
        """The plant as built (``from_mjcf``), for another run on the same compiled model: MuJoCo's data reset
        (``mj_resetData``: time 0, ``qpos0``, zero rates, controls, applied forces (a push), warm start and warning
        counters), no torque applied, and what a run changes in the model through this class's methods back to
        the built bits: the surface in use (the plane), the wheels' friction, the payload's mass and inertia
        (then the model's derived constants, ``mj_setConst``, as ``from_mjcf`` left them). The data's buffers stay
        where they are (the views this class keeps into them stay valid)."""
        m = self.model
        mujoco.mj_resetData(m, self.data)
        self._tau_applied[:] = 0.0
        self.use_surface(None)
        m.geom_friction[self.wheel_geoms] = self._built_wheel_friction
        b, (mass_kg, inertia) = self.payload_body, self._built_payload
        if m.body_mass[b] != mass_kg or not np.array_equal(m.body_inertia[b], inertia):
            m.body_mass[b] = mass_kg
            m.body_inertia[b] = inertia
            mujoco.mj_setConst(m, mujoco.MjData(m))  # in a scratch data, as set_payload_mass

    # --- measure, apply, step ------------------------------------------------------

    def measure(self, out: Measurement) -> Measurement:
        """Fill ``out`` with the current measurement (see the module docstring for timing).

        The work is done by ``_measure_kernel`` (compiled); the result equals
        ``coordinates.mj_to_coords`` and a per-contact ``mujoco.mj_contactForce``
        sum bit for bit (tests/test_plant.py checks it).
        """
        d = self.data
        con = d.contact
        force, adr = self.normal_forces(con)
        s = self._scalars
        tip = _measure_kernel(
            d.qpos, d.qvel, self._addr, self._roles, con.geom, adr, force, out.q, out.qd, out.wheel_normal, s
        )
        out.tilt, out.slip, out.lambda_h = s.tolist()
        if tip >= 0:
            out.in_contact = True
            out.contact_pos[:] = con.pos[tip]
        else:
            out.in_contact = False
            out.contact_pos.fill(math.nan)
        return out

    def normal_forces(self, con) -> tuple[np.ndarray, np.ndarray]:
        """``(force, adr)``: the normal force of contact i (< ncon) of ``con`` (``data.contact``) is
        ``force[adr[i]]``; MuJoCo's own arrays for elliptic cones, for pyramidal ones a sum over the pyramid's
        edges (``mj_contactForce``)."""
        d = self.data
        if self._elliptic:
            # elliptic cones: a contact's normal force is its first efc row
            return d.efc_force, con.efc_address
        # pyramidal cones: the normal force is a sum over the pyramid's edges
        ncon = d.ncon
        if ncon > self._fn.size:
            self._fn = np.zeros(2 * ncon)
            self._arange = np.arange(2 * ncon, dtype=np.int32)
        force, adr, f6 = self._fn, self._arange[:ncon], self._force6
        for i in range(ncon):
            mujoco.mj_contactForce(self.model, d, i, f6)
            force[i] = f6[0]
        return force, adr

    def measure_flat(self, mb: np.ndarray) -> np.ndarray:
        """``measure`` into one flat array ``mb`` (MEASUREMENT_SIZE,) (offsets MF_*; in_contact as 1.0 or 0.0),
        the same numbers bit for bit."""
        d = self.data
        con = d.contact
        force, adr = self.normal_forces(con)
        _measure_flat(d.qpos, d.qvel, self._addr, self._roles, con.geom, adr, force, con.pos, mb)
        return mb

    def apply(self, tau: np.ndarray, *, force_world: np.ndarray | None = None) -> bool:
        """Set the joint torques ``tau`` (4,) (N m, nominal joint order), clipped to the actuators' ranges.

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
        """The run's initial state: nominal ``q`` (7,), ``qd`` (7,), the platform 1 um into the floor so that
        every wheel and caster touches at t = 0."""
        self.set_state(q, qd, height_m=self.rest_height - 1e-6)
