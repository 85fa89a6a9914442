"""``mobman check``: do the two engines (MuJoCo, Pinocchio) agree on the model?

Both engines are built from one MJCF file and evaluated at random states
(fixed seed). Each check is a :class:`Check` record ``(name, value, limit,
ok)``; :func:`print_checks` prints one line per record.

Two modes:

* ``nominal``: the testbed's own robot (a scene with the platform's free joint
  ``root``, the joints of ``coordinates.JOINTS``, the tip and the surface):
  :class:`~mobman_mj.nominal.NominalModel` (planar root) against
  :class:`~mobman_mj.plant.Plant`, the objects the controllers and the
  simulation use, through ``coordinates.pin_velocity_map``.
* ``generic``: any MJCF whose root body carries a free joint (Pinocchio
  free-flyer) or that has a fixed base (``root_joint="fixed"``); joints are
  matched by name (by body where a name is missing or Pinocchio merged a
  body's joints into a composite joint). Pinocchio's MJCF parser reads only
  the first body under the world, so static top-level bodies (no joints) are
  left out of both engines, and a file with two moving trees is refused.
  Known Pinocchio limitation the check reports: its Coriolis matrix is wrong
  for composite joints (stack-of-tasks/pinocchio#2053).
* ``robot`` (``--robot NAME``): a real robot of ``mobman_mj.robots``, built
  from its installed URDF (``mobman_mj.robots.engines.RobotPair``).

Velocity maps (MuJoCo's ``qvel = T v_pin``):

* free joint: MuJoCo ``qpos = [p, quat wxyz]``, ``qvel = [v world, omega
  local]``; Pinocchio's free-flyer ``q = [p, quat xyzw]``, ``v = [v local,
  omega local]``. So ``T = diag(R, I)`` and ``T' v = [R (omega x v_local), 0]``.
* ball joint: quaternion wxyz vs xyzw, both velocities local: ``T = I``.
* hinge, slide: ``T = 1``.

The comparison is then ``M_pin = T^T M_mj T`` and ``b_pin = T^T (b_mj +
M_mj T' v)``. The Coriolis checks are Pinocchio's own consistency: ``M' - 2C``
skew-symmetric (``M'`` by central differences along ``pinocchio.integrate``),
and ``C v = b - G``.

More checks: decorate a function ``(CheckContext) -> Iterable[Check]`` with
``@register("name")``; it runs after the built-in ones, in registration
order, and returns nothing where it does not apply (``ctx.mode``,
``ctx.plant``, ``ctx.nominal`` tell what was built). The module that holds it
must be imported before :func:`run_checks` is called (import it at the end of
this file).
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TextIO

import mujoco
import numpy as np
import pinocchio as pin

from mobman_mj import nominal as nom
from mobman_mj import resources
from mobman_mj.coordinates import JOINTS, ROOT_JOINT, coords_to_pin, pin_to_coords, pin_velocity_map
from mobman_mj.engine_pair import EnginePair
from mobman_mj.errors import InvalidParameterError, ModelFileError, UnknownNameError
from mobman_mj.limits import MAX_CHECK_STATES
from mobman_mj.mjcf import compile_spec, flattened_xml, load_spec
from mobman_mj.nominal import NominalModel
from mobman_mj.plant import SURFACE_GEOM, TIP_GEOM, Plant
from mobman_mj.reduction_checks import reduction_checks
from mobman_mj.robots import resolve
from mobman_mj.robots.checks import robot_reduction_checks
from mobman_mj.robots.engines import RobotPair
from mobman_mj.robots.press import press_line
from mobman_mj.variation import InertialVariation

#: the model ``mobman check`` compares when given no --model, --robot or --scenario
DEFAULT_MODEL = resources.SURFACE_SCENE

#: Limits of the built-in checks (relative values are relative to the largest |entry| over the sample).
LIMITS = {
    "M": 1e-9,
    "bias": 1e-9,
    "gravity": 1e-9,
    "tip_position": 1e-9,  # m
    "tip_jacobian": 1e-9,
    "tip_drift": 1e-6,  # finite differences
    "skew": 1e-6,  # finite differences
    "cv_identity": 1e-10,
}
FD_STEP = 1e-5  # s, central differences along q(t) = integrate(q, t v)
PROGRESS_STATES = 10_000  # from this many states, `mobman check` prints a line before each check on a terminal


@dataclass(frozen=True)
class Check:
    """One check's result: ``value`` must be at most ``limit``."""

    name: str
    value: float
    limit: float
    ok: bool

    @classmethod
    def at_most(cls, name: str, value: float, limit: float) -> Check:
        """A check that passes when ``value <= limit`` (NaN fails)."""
        value = float(value)
        return cls(name, value, float(limit), bool(value <= limit))


# --- the two engines at a state (the base class: ``engine_pair.EnginePair``) --------------------


class NominalPair(EnginePair):
    """The testbed's robot: ``NominalModel`` (planar root) against ``Plant`` (level platform on the ground)."""

    mode = "nominal"

    def __init__(self, path: Path, *, nominal_scale: float = 1.0):
        self.plant = Plant.from_mjcf(path)
        self.nominal = NominalModel.from_mjcf(path, variation=InertialVariation(scale=nominal_scale))
        self.pin_model, self.pin_data = self.nominal.model, self.nominal.data
        self.mj_model, self.mj_data = self.plant.model, self.plant.data
        self.description = "NominalModel (Pinocchio, planar root) vs Plant (MuJoCo, free joint, level platform)"
        self._find_tip()
        self.pin_tip = self.nominal.tip_frame if self.mj_tip is not None else None

    def random_state(self, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        q = np.empty(7)
        q[:2] = rng.uniform(-3.0, 3.0, 2)
        q[2:6] = rng.uniform(-math.pi, math.pi, 4)
        q[6] = rng.uniform(-0.5 * math.pi, 0.5 * math.pi)
        qd = rng.normal(0.0, 1.0, 7)
        return coords_to_pin(q, qd)

    def set_state(self, q: np.ndarray, v: np.ndarray) -> None:
        self.plant.set_state(*pin_to_coords(q, v))

    def velocity_map(self, q: np.ndarray) -> np.ndarray:
        return pin_velocity_map(math.atan2(q[3], q[2]))

    def velocity_map_rate(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        # world linear acceleration = R (v_b' + omega e_z x v_b): the second term is T' v
        c, s = q[2], q[3]
        ax, ay = -v[2] * v[1], v[2] * v[0]
        out = np.zeros(self.mj_model.nv)
        out[0], out[1] = c * ax - s * ay, s * ax + c * ay
        return out


@dataclass(frozen=True)
class _JointMap:
    """One matched joint (or one sub-joint of a Pinocchio composite)."""

    kind: int  # mujoco.mjtJoint
    iq: int  # Pinocchio q address
    iv: int  # Pinocchio v address
    qadr: int  # MuJoCo qpos address
    dadr: int  # MuJoCo qvel address
    range: tuple[float, float] | None  # sampling range of a hinge or slide


_PIN_KIND = {  # MuJoCo joint type -> accepted Pinocchio joint short names
    mujoco.mjtJoint.mjJNT_FREE: ("JointModelFreeFlyer",),
    mujoco.mjtJoint.mjJNT_BALL: ("JointModelSpherical",),
    mujoco.mjtJoint.mjJNT_HINGE: ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned"),
    mujoco.mjtJoint.mjJNT_SLIDE: ("JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned"),
}


class GenericPair(EnginePair):
    """Any MJCF with a free-floating root body (Pinocchio free-flyer) or a fixed base."""

    mode = "generic"

    def __init__(self, path: Path, *, nominal_scale: float = 1.0):
        m = compile_spec(load_spec(path), path)
        top = [b for b in range(1, m.nbody) if m.body_parentid[b] == 0]
        moving = [b for b in top if any(m.body_rootid[m.jnt_bodyid[j]] == b for j in range(m.njnt))]
        free = [j for j in range(m.njnt) if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE]

        def names(bodies: Iterable[int]) -> list[str]:
            return [m.body(b).name or f"#{b}" for b in bodies]

        if len(moving) > 1:
            raise ModelFileError(
                f"mobman check needs one moving body tree under the world (Pinocchio's MJCF parser reads only the "
                f"first one); {path} has {len(moving)}: {', '.join(names(moving))}"
            )
        if free and not (len(free) == 1 and m.jnt_bodyid[free[0]] == moving[0]):
            raise ModelFileError(
                f"mobman check supports one root body with a free joint, or a fixed base; {path} has free joints "
                f"on bodies {', '.join(names(m.jnt_bodyid[j] for j in free))}"
            )
        root_joint = "freeflyer" if free else "fixed"
        root_name = (m.joint(free[0]).name or "root") if free else "root"
        static = [b for b in top if b not in moving]
        self._tmp: tempfile.TemporaryDirectory | None = None
        if static:
            # Pinocchio would take the first top-level body for the robot: drop the static ones (no dofs)
            path = self._without_top_bodies(path, [top.index(b) for b in static], len(top))
        model, self.mj_model = nom.build_pinocchio(path, root_joint=root_joint, root_name=root_name)
        if root_joint == "freeflyer":
            # MuJoCo's free joint holds the body's world pose: make Pinocchio's free-flyer hold the same
            model.jointPlacements[1] = pin.SE3.Identity()
        model.gravity = pin.Motion(np.concatenate([self.mj_model.opt.gravity, np.zeros(3)]))
        if nominal_scale != 1.0:
            for j in range(1, model.njoints):
                J = model.inertias[j]
                model.inertias[j] = pin.Inertia(nominal_scale * J.mass, J.lever.copy(), nominal_scale * J.inertia)
        self.pin_model, self.pin_data = model, model.createData()
        self.mj_data = mujoco.MjData(self.mj_model)
        self.root_joint = root_joint
        self.description = (
            f"Pinocchio ({'free-flyer' if root_joint == 'freeflyer' else 'fixed base'}) vs MuJoCo, joints by name"
        )
        if static:
            self.description += f" (static top-level bodies left out: {', '.join(names(static))})"
        self.joints = self._match_joints()
        self._find_tip()

    def _without_top_bodies(self, path: Path, indices: list[int], n_top: int) -> Path:
        """A copy of ``path`` (includes inlined) without the top-level bodies at ``indices``, asset paths kept."""
        xml, _ = flattened_xml(path, drop_root_freejoint=False)
        root = ET.fromstring(xml)
        world = root.find("worldbody")
        bodies = [] if world is None else world.findall("body")
        if len(bodies) != n_top:
            raise ModelFileError(f"cannot match the top-level bodies of {path} (<frame> or <replicate> at the top?)")
        for i in indices:
            world.remove(bodies[i])
        base = path.parent.resolve()
        compilers = root.findall("compiler") or [ET.SubElement(root, "compiler")]
        for c in compilers:
            for attr in ("meshdir", "texturedir", "assetdir"):
                if c.get(attr) is not None and not Path(c.get(attr)).is_absolute():
                    c.set(attr, str(base / c.get(attr)))
        if not any(c.get("assetdir") for c in compilers):
            compilers[0].set("assetdir", str(base))
        self._tmp = tempfile.TemporaryDirectory(prefix="mobman_check_")
        out = Path(self._tmp.name) / path.name
        out.write_text(ET.tostring(root, encoding="unicode"))
        return out

    def _match_joints(self) -> list[_JointMap]:
        model, m = self.pin_model, self.mj_model
        if model.nv != m.nv:
            raise ModelFileError(f"Pinocchio's model has nv = {model.nv}, MuJoCo's nv = {m.nv}")
        body_frames: dict[int, str] = {}
        for f in model.frames:  # a joint's own body is the first body frame on it
            if f.type == pin.FrameType.BODY:
                body_frames.setdefault(f.parentJoint, f.name)
        maps: list[_JointMap] = []
        for j in range(1, model.njoints):
            jm, name = model.joints[j], model.names[j]
            if j == 1 and self.root_joint == "freeflyer":
                mj_joints = [next(i for i in range(m.njnt) if m.jnt_type[i] == mujoco.mjtJoint.mjJNT_FREE)]
            else:
                jid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
                if jid >= 0 and jm.shortname() != "JointModelComposite":
                    mj_joints = [jid]
                else:
                    bid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, body_frames.get(j, ""))
                    if bid < 0:
                        raise ModelFileError(
                            f"cannot match Pinocchio joint {name!r} to a MuJoCo joint or body: name the joint"
                        )
                    mj_joints = [i for i in range(m.njnt) if m.jnt_bodyid[i] == bid]
            subs = list(jm.extract().joints) if jm.shortname() == "JointModelComposite" else [jm]
            if len(subs) != len(mj_joints):
                raise ModelFileError(f"Pinocchio joint {name!r} has {len(subs)} parts, MuJoCo {len(mj_joints)} joints")
            iq, iv = jm.idx_q, jm.idx_v
            for sub, i in zip(subs, mj_joints, strict=True):
                kind = int(m.jnt_type[i])
                if sub.shortname() not in _PIN_KIND[kind]:
                    raise ModelFileError(
                        f"MuJoCo joint {m.joint(i).name!r} (type {mujoco.mjtJoint(kind).name}) "
                        f"became Pinocchio's {sub.shortname()}"
                    )
                rng = None
                if kind in (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE):
                    half = math.pi if kind == mujoco.mjtJoint.mjJNT_HINGE else 0.5
                    rng = (-half, half)
                    if m.jnt_limited[i]:
                        rng = tuple(float(x) for x in m.jnt_range[i])
                maps.append(_JointMap(kind, iq, iv, int(m.jnt_qposadr[i]), int(m.jnt_dofadr[i]), rng))
                iq, iv = iq + sub.nq, iv + sub.nv
        covered = sorted(jmap.dadr for jmap in maps)
        if len(set(covered)) != len(maps):
            raise ModelFileError("two Pinocchio joints matched the same MuJoCo joint")
        return maps

    def random_state(self, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        q = np.zeros(self.pin_model.nq)
        for jm in self.joints:
            if jm.kind == mujoco.mjtJoint.mjJNT_FREE:
                q[jm.iq : jm.iq + 3] = rng.uniform(-1.0, 1.0, 3)
                quat = rng.normal(size=4)
                q[jm.iq + 3 : jm.iq + 7] = quat / np.linalg.norm(quat)
            elif jm.kind == mujoco.mjtJoint.mjJNT_BALL:
                quat = rng.normal(size=4)
                q[jm.iq : jm.iq + 4] = quat / np.linalg.norm(quat)
            else:
                q[jm.iq] = rng.uniform(*jm.range)
        return q, rng.normal(0.0, 1.0, self.pin_model.nv)

    def set_state(self, q: np.ndarray, v: np.ndarray) -> None:
        d = self.mj_data
        d.qvel[:] = self.velocity_map(q) @ v
        for jm in self.joints:
            a = jm.qadr
            if jm.kind == mujoco.mjtJoint.mjJNT_FREE:
                x, y, z, w = q[jm.iq + 3 : jm.iq + 7]
                d.qpos[a : a + 7] = (*q[jm.iq : jm.iq + 3], w, x, y, z)
            elif jm.kind == mujoco.mjtJoint.mjJNT_BALL:
                x, y, z, w = q[jm.iq : jm.iq + 4]
                d.qpos[a : a + 4] = (w, x, y, z)
            else:
                d.qpos[a] = q[jm.iq]
        mujoco.mj_forward(self.mj_model, d)

    def _rotation(self, q: np.ndarray, jm: _JointMap) -> np.ndarray:
        x, y, z, w = q[jm.iq + 3 : jm.iq + 7]
        R = np.empty(9)
        mujoco.mju_quat2Mat(R, np.array([w, x, y, z]))
        return R.reshape(3, 3)

    def velocity_map(self, q: np.ndarray) -> np.ndarray:
        T = np.zeros((self.mj_model.nv, self.pin_model.nv))
        for jm in self.joints:
            if jm.kind == mujoco.mjtJoint.mjJNT_FREE:
                T[jm.dadr : jm.dadr + 3, jm.iv : jm.iv + 3] = self._rotation(q, jm)
                T[jm.dadr + 3 : jm.dadr + 6, jm.iv + 3 : jm.iv + 6] = np.eye(3)
            elif jm.kind == mujoco.mjtJoint.mjJNT_BALL:
                T[jm.dadr : jm.dadr + 3, jm.iv : jm.iv + 3] = np.eye(3)
            else:
                T[jm.dadr, jm.iv] = 1.0
        return T

    def velocity_map_rate(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        out = np.zeros(self.mj_model.nv)
        for jm in self.joints:
            if jm.kind == mujoco.mjtJoint.mjJNT_FREE:
                lin, ang = v[jm.iv : jm.iv + 3], v[jm.iv + 3 : jm.iv + 6]
                out[jm.dadr : jm.dadr + 3] = self._rotation(q, jm) @ np.cross(ang, lin)
        return out


def is_nominal_scene(path: Path) -> bool:
    """Whether ``path`` holds the testbed's robot (so ``NominalModel`` and ``Plant`` can be built)."""
    m = compile_spec(load_spec(path), path)
    joints = {m.joint(i).name: int(m.jnt_type[i]) for i in range(m.njnt)}
    geoms = {m.geom(i).name for i in range(m.ngeom)}
    return (
        joints.get(ROOT_JOINT) == mujoco.mjtJoint.mjJNT_FREE
        and all(joints.get(j) == mujoco.mjtJoint.mjJNT_HINGE for j in JOINTS)
        and {TIP_GEOM, SURFACE_GEOM} <= geoms
    )


# --- the registry and the context the checks see ----------------------------------------


@dataclass
class CheckContext:
    """What a check function sees: the built engines and the sample states (Pinocchio's coordinates)."""

    path: Path
    pair: EnginePair
    states: list[tuple[np.ndarray, np.ndarray]]
    seed: int
    extras: dict[str, object] = field(default_factory=dict)  # scratch space for checks that share work

    @property
    def mode(self) -> str:
        return self.pair.mode

    @property
    def plant(self) -> Plant | None:
        """The Plant, in nominal mode."""
        return getattr(self.pair, "plant", None)

    @property
    def nominal(self) -> NominalModel | None:
        """The NominalModel, in nominal mode."""
        return getattr(self.pair, "nominal", None)


CheckFn = Callable[[CheckContext], Iterable[Check]]
_REGISTRY: dict[str, CheckFn] = {}  # the built-in checks (BUILTIN_CHECKS, below), then any registered


def register(name: str) -> Callable[[CheckFn], CheckFn]:
    """Decorator: add a check function under ``name`` (unique)."""

    def deco(fn: CheckFn) -> CheckFn:
        if name in _REGISTRY:
            raise InvalidParameterError("check name", name, f"is already registered ({', '.join(_REGISTRY)})")
        _REGISTRY[name] = fn
        return fn

    return deco


def unregister(name: str) -> None:
    """Remove a registered check function (tests use it)."""
    if name not in _REGISTRY:
        raise UnknownNameError("check", name, _REGISTRY)
    del _REGISTRY[name]


def registered() -> tuple[str, ...]:
    return tuple(_REGISTRY)


class _RelMax:
    """Largest |a - b| over the sample, relative to the largest |b|."""

    def __init__(self) -> None:
        self.diff = 0.0
        self.scale = 0.0

    def add(self, a: np.ndarray, b: np.ndarray) -> None:
        self.diff = max(self.diff, float(np.max(np.abs(a - b))))
        self.floor(b)

    def floor(self, x: np.ndarray) -> None:
        """Let the scale be at least max |x| (for references that may vanish)."""
        self.scale = max(self.scale, float(np.max(np.abs(x))))

    @property
    def value(self) -> float:
        if not (math.isfinite(self.diff) and math.isfinite(self.scale)):
            return math.nan
        return self.diff / self.scale if self.scale > 0 else self.diff


def cross_engine_checks(ctx: CheckContext) -> list[Check]:
    """M, bias, gravity, tip position and tip Jacobian: Pinocchio against MuJoCo."""
    p = ctx.pair
    pm, pd, mm, md = p.pin_model, p.pin_data, p.mj_model, p.mj_data
    acc = {k: _RelMax() for k in ("M", "bias", "gravity", "tip_jacobian")}
    tip_err = 0.0
    M_mj = np.zeros((mm.nv, mm.nv))
    jac = np.zeros((3, mm.nv))
    for q, v in ctx.states:
        T = p.velocity_map(q)
        p.set_state(q, v)
        mujoco.mj_fullM(mm, md, M_mj)
        acc["M"].add(nom.mass_matrix(pm, pd, q), T.T @ M_mj @ T)
        b_mj = T.T @ (md.qfrc_bias + M_mj @ p.velocity_map_rate(q, v))
        acc["bias"].add(nom.bias(pm, pd, q, v), b_mj)
        if p.mj_tip is not None:
            x_pin = nom.frame_position(pm, pd, q, p.pin_tip)
            tip_err = max(tip_err, float(np.max(np.abs(x_pin - md.site_xpos[p.mj_tip]))))
            mujoco.mj_jacSite(mm, md, jac, None, p.mj_tip)
            acc["tip_jacobian"].add(nom.frame_jacobian(pm, pd, q, p.pin_tip), jac @ T)
        p.set_state(q, np.zeros_like(v))
        acc["gravity"].add(nom.gravity(pm, pd, q), T.T @ md.qfrc_bias)
    out = [
        Check.at_most("mass matrix M (rel)", acc["M"].value, LIMITS["M"]),
        Check.at_most("bias C v + G (rel)", acc["bias"].value, LIMITS["bias"]),
        Check.at_most("gravity G (rel)", acc["gravity"].value, LIMITS["gravity"]),
    ]
    if p.mj_tip is not None:
        out += [
            Check.at_most("tip position (m)", tip_err, LIMITS["tip_position"]),
            Check.at_most("tip Jacobian (rel)", acc["tip_jacobian"].value, LIMITS["tip_jacobian"]),
        ]
    return out


def coriolis_checks(ctx: CheckContext) -> list[Check]:
    """Pinocchio's C: ``M' - 2C`` skew-symmetric, ``C v = b - G``, and the tip's drift ``J' v``."""
    p = ctx.pair
    pm, pd = p.pin_model, p.pin_data
    h = FD_STEP
    cv, drift = _RelMax(), _RelMax()
    skew_res = skew_scale = 0.0
    for q, v in ctx.states:
        qp, qm = pin.integrate(pm, q, h * v), pin.integrate(pm, q, -h * v)
        M_dot = (nom.mass_matrix(pm, pd, qp) - nom.mass_matrix(pm, pd, qm)) / (2.0 * h)
        C = nom.coriolis_matrix(pm, pd, q, v)
        N = M_dot - 2.0 * C
        skew_res = max(skew_res, float(np.max(np.abs(N + N.T))))
        # relative to the largest of |M'|, |2C| and |M| |v| (M's rate of change per unit of q, times |v|):
        # a constant M, as of one hinge, has M' = 0 = C up to round-off
        M_v = float(np.max(np.abs(nom.mass_matrix(pm, pd, q)))) * float(np.max(np.abs(v)))
        skew_scale = max(skew_scale, float(np.max(np.abs(M_dot))), 2.0 * float(np.max(np.abs(C))), M_v)
        b = nom.bias(pm, pd, q, v)
        cv.add(C @ v, b - nom.gravity(pm, pd, q))
        cv.floor(b)  # relative to |b| where the velocity terms vanish
        if p.pin_tip is not None:
            J = nom.frame_jacobian(pm, pd, q, p.pin_tip)
            fd = (nom.frame_jacobian(pm, pd, qp, p.pin_tip) - nom.frame_jacobian(pm, pd, qm, p.pin_tip)) @ v / (2 * h)
            drift.add(nom.frame_drift(pm, pd, q, v, p.pin_tip), fd)
            drift.floor(np.abs(J @ v) * float(np.max(np.abs(v))))  # |p'| |v|: the drift's natural size
    out = [
        Check.at_most(
            "M' - 2C skew residual (rel)", skew_res / skew_scale if skew_scale > 0 else skew_res, LIMITS["skew"]
        ),
        Check.at_most("C v = b - G identity (rel)", cv.value, LIMITS["cv_identity"]),
    ]
    if p.pin_tip is not None:
        out.append(Check.at_most("tip drift J'v vs FD (rel)", drift.value, LIMITS["tip_drift"]))
    return out


# --- running and printing ------------------------------------------------------------


def uncompared_features(m: mujoco.MjModel) -> list[str]:
    """What the MJCF model has that these checks do not compare (the rigid-body dynamics M, bias, gravity and the
    tip's kinematics are compared; constraints and passive forces are not), one phrase each; empty if none."""

    def n(x) -> int:
        return int(np.count_nonzero(x))

    found = [
        (m.neq, "equality constraints"),
        (m.ntendon, "tendons"),
        (getattr(m, "nflex", 0), "flexes (deformable bodies)"),
        (n(m.jnt_limited), "joints with limits"),
        (n(m.dof_damping), "degrees of freedom with joint damping"),
        (n(m.dof_frictionloss), "degrees of freedom with friction loss"),
        (n(m.jnt_stiffness), "joints with springs (stiffness)"),
        (n(m.body_gravcomp), "bodies with gravity compensation"),
        (m.nmocap, "mocap bodies"),
        (getattr(m, "nplugin", 0), "plugins"),
    ]
    out = [f"{k} {what}" for k, what in found if k]
    if m.opt.density > 0 or m.opt.viscosity > 0:
        out.append("fluid forces (density or viscosity > 0)")
    return out


def build_pair(path: str | Path, *, generic: bool = False, nominal_scale: float = 1.0) -> EnginePair:
    """Both engines of ``path``: the nominal pair for the testbed's robot, else the generic one."""
    path = Path(path)
    if not (math.isfinite(nominal_scale) and nominal_scale > 0):
        raise InvalidParameterError("nominal_scale", nominal_scale, "must be a positive finite number")
    if not generic and is_nominal_scene(path):
        return NominalPair(path, nominal_scale=nominal_scale)
    return GenericPair(path, nominal_scale=nominal_scale)


def run_checks(
    path: str | Path = DEFAULT_MODEL,
    *,
    n_states: int = 20,
    seed: int = 0,
    generic: bool = False,
    nominal_scale: float = 1.0,
    pair: EnginePair | None = None,
    progress: Callable[[str], None] | None = None,
) -> tuple[CheckContext, list[Check]]:
    """Build both engines of ``path`` (or use ``pair``), sample ``n_states`` states (1 to ``MAX_CHECK_STATES``),
    run every registered check; ``progress`` is called with a line before each check function."""
    if isinstance(n_states, bool) or not (isinstance(n_states, int) and 1 <= n_states <= MAX_CHECK_STATES):
        raise InvalidParameterError("n_states", n_states, f"must be a whole number from 1 to {MAX_CHECK_STATES}")
    if isinstance(seed, bool) or not (isinstance(seed, int) and seed >= 0):
        raise InvalidParameterError("seed", seed, "must be a whole number >= 0")
    pair = pair or build_pair(path, generic=generic, nominal_scale=nominal_scale)
    rng = np.random.default_rng(seed)
    states = [pair.random_state(rng) for _ in range(n_states)]
    ctx = CheckContext(Path(path), pair, states, seed)
    checks: list[Check] = []
    for i, (name, fn) in enumerate(_REGISTRY.items()):
        if progress is not None:
            progress(f"check {i + 1} of {len(_REGISTRY)}: {name} on {n_states} states")
        checks.extend(fn(ctx))
    return ctx, checks


def print_checks(checks: Iterable[Check], file: TextIO | None = None) -> bool:
    """Print one line per check (name, value, limit, ok/FAIL); return whether all passed."""
    file = file or sys.stdout
    checks = list(checks)
    width = max((len(c.name) for c in checks), default=10)
    for c in checks:
        print(f"  {c.name:<{width}}  {c.value:10.3e}  <= {c.limit:8.1e}  {'ok' if c.ok else 'FAIL'}", file=file)
    n_fail = sum(not c.ok for c in checks)
    if n_fail:
        print(f"{n_fail} of {len(checks)} checks FAILED", file=file)
    else:
        print(f"all {len(checks)} checks ok", file=file)
    return n_fail == 0 and bool(checks)


# --- the CLI subcommand --------------------------------------------------------------


def main(args: argparse.Namespace, file: TextIO | None = None) -> int:
    """Run ``mobman check``; return the exit status."""
    file = file or sys.stdout
    if getattr(args, "scenario", None) is not None:
        return scenario_main(args, file)
    if getattr(args, "robot", None) is not None:
        desc = resolve(args.robot)
        if desc.is_mjcf:  # a robot written in MJCF: the checks of each of its scenes
            ok = True
            for name, path in desc.scenes:
                pair = build_pair(Path(path), nominal_scale=args.nominal_scale)
                ctx, checks = run_checks(Path(path), n_states=args.states, seed=args.seed, pair=pair)
                print(f"mobman check: robot {args.robot}, scene {name} ({Path(path).name})", file=file)
                print(f"  {ctx.pair.description}; {len(ctx.states)} random states, seed {ctx.seed}", file=file)
                ok = print_checks(checks, file) and ok
            return 0 if ok else 1
        pair = RobotPair(desc, nominal_scale=args.nominal_scale)
        ctx, checks = run_checks(pair.source, n_states=args.states, seed=args.seed, pair=pair)
        print(f"mobman check: robot {args.robot}", file=file)
        print(f"  {ctx.pair.description}; {len(ctx.states)} random states, seed {ctx.seed}", file=file)
        print(f"  {press_line(desc)}", file=file)
        return 0 if print_checks(checks, file) else 1
    pair = build_pair(args.model, generic=args.generic, nominal_scale=args.nominal_scale)
    for what in uncompared_features(pair.mj_model):
        print(f"mobman check: warning: {args.model} has {what}, which these checks do not compare", file=sys.stderr)
    # a line per check function on the terminal for large samples (all of them take about 0.3 ms per state)
    long = args.states >= PROGRESS_STATES and sys.stderr.isatty()
    ctx, checks = run_checks(
        args.model, n_states=args.states, seed=args.seed, pair=pair,
        progress=(lambda line: print(f"mobman check: {line}", file=sys.stderr)) if long else None,
    )  # fmt: skip
    print(f"mobman check: {args.model}", file=file)
    print(f"  {ctx.pair.description}; {len(ctx.states)} random states, seed {ctx.seed}", file=file)
    return 0 if print_checks(checks, file) else 1


def scenario_main(args: argparse.Namespace, file: TextIO) -> int:
    """``mobman check --scenario NAME``: the scenario's robot in both engines (exact models), and its reduction's
    identities and predictions against MuJoCo at the scenario's start (a described robot) or on its scene."""
    from mobman_mj import scenario as scn

    sc = scn.resolve(args.scenario)
    print(f"mobman check: scenario {sc.name} ({sc.source})", file=file)
    if scn.written_in_mjcf(sc):
        ctx, checks = run_checks(sc.scene_path, n_states=args.states, seed=args.seed)
        print(f"  {ctx.pair.description}; {len(ctx.states)} random states, seed {ctx.seed}", file=file)
        return 0 if print_checks(checks, file) else 1
    desc = scn.scenario_robot(sc)
    pair = RobotPair(desc)
    ctx, checks = run_checks(pair.source, n_states=args.states, seed=args.seed, pair=pair)
    ini = sc.initial
    line, rows = robot_reduction_checks(
        desc, x=ini.x, y=ini.y, theta=ini.theta, arm=ini.arm or None, dependent=sc.dependent or None
    )
    checks += [Check(f"reduction: {name}", value, limit, ok) for name, value, limit, ok in rows]
    print(f"  {ctx.pair.description}; {len(ctx.states)} random states, seed {ctx.seed}", file=file)
    print(f"  reduction at the scenario's start: {line}", file=file)
    return 0 if print_checks(checks, file) else 1


def reduction_check(ctx: CheckContext) -> list[Check]:
    """The reduced dynamics' identities and its predictions against MuJoCo (our robot's scenes only)."""
    if ctx.mode != "nominal":
        return []
    rows = reduction_checks(ctx.path, nominal=getattr(ctx.pair, "nominal", None))
    return [Check(f"reduction: {name}", value, limit, ok) for name, value, limit, ok in rows]


#: the built-in checks, in the order they run; ``register`` adds others after them
BUILTIN_CHECKS: dict[str, CheckFn] = {
    "cross-engine": cross_engine_checks,
    "coriolis": coriolis_checks,
    "reduction": reduction_check,
}
_REGISTRY.update(BUILTIN_CHECKS)
