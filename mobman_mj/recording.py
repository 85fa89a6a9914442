"""A Rerun recording of a closed-loop run: a sink (``mobman_mj.loop.Sink``) that writes an ``.rrd`` file.

The loop creates a :class:`Recorder` only when recording is asked for; this module imports
``rerun`` lazily (in ``begin``), so importing it costs nothing and nothing is built for
Rerun when recording is off. Usage::

    rec = Recorder(Path("run.rrd"), plant=plant, title="adaptive_robust, paper")
    traj = loop.run(..., sinks=[rec])        # begin / write (chunks) / event / end, end in a finally

or, outside the loop, ``with Recorder(...) as rec: rec.begin(...); rec.write(rows, 0); ...``
(leaving the ``with`` block ends the recording, with status "error" if it raised).

What the file holds (entity paths in :data:`ENTITY_PATHS`; ``{body}``, ``{geom}`` are MuJoCo's names):

* ``world/robot/{body}``: each body that has drawn geoms, its world pose (``Transform3D``
  translation + quaternion) per step, from the row's ``qpos`` through ``mj_kinematics``
  on the recorder's own ``MjData``;
  ``world/robot/{body}/{geom}``: that geom's shape, static, in the body frame (boxes as
  ``Boxes3D``, spheres and ellipsoids as ``Ellipsoids3D``, capsules as ``Capsules3D``,
  cylinders as ``Cylinders3D``; meshes, height fields and SDFs are not drawn). Drawn are
  geoms of groups 0-2 and opaque geoms (alpha >= 0.5) of higher groups (the casters), not
  the faint collision proxies (the wheels' contact spheres).
* ``world/scene/{geom}``: the world body's geoms, static; planes (floor, surface, wall) as
  thin boxes just behind the plane, an infinite plane (size 0) drawn ``FLOOR_HALF_SIZE_M``
  wide.
* ``world/contact/point`` (``Points3D``) and ``world/contact/force`` (``Arrows3D``): the tip's
  contact point and the measured normal force the surface exerts on the tip, an arrow from
  the contact point along the surface normal, ``FORCE_SCALE_M_PER_N`` metres per newton;
  both empty on steps without contact.
* ``plots/...``: one ``Scalars`` entity per series (see :data:`SERIES`): ``plots/zeta/{c}`` and
  ``plots/zeta/{c}_d`` (c in y m, theta rad, theta1 rad), ``plots/e_zeta/{c}`` = zeta - zeta_d,
  ``plots/force/lambda_h``, ``plots/force/lambda_hd``, ``plots/force/e_lambda`` (N),
  ``plots/torque/{wheel_R, wheel_L, theta1, theta2}`` (applied, N m),
  ``plots/adapt/c{1..5}`` (the estimates c_hat), ``plots/adapt/delta``, ``plots/slip/lateral``
  (m/s). A series whose values are all NaN in a chunk (c_hat and delta of laws without
  them) is not sent for that chunk.
* ``events``: a ``TextLog`` line per loop event (``kind: message``, level WARN for
  contact_lost, saturation_start, wheel_lift; ERROR for abort; INFO otherwise) and one at
  the end (``end: status (reason)``); ``run/summary``: a static ``TextDocument`` (title,
  status, reason, steps written), "running" until ``end``.

Timelines: ``sim_time`` (duration, s, the row's ``t``) and ``step`` (sequence, the row's
step index). Every row is one entry on both. A default blueprint (a 3D view with the event
log under it, and grouped time-series views: tracking, force, torques, adaptation, slip)
is sent with the recording, so the file opens ready to read.

Cost: ``write`` copies the rows into a buffer and computes the body poses vectorised over the
chunk (``_BatchKinematics``, MuJoCo's kinematics in NumPy, checked against ``mj_kinematics`` at
construction; ``mj_kinematics`` row by row otherwise); every ``send_rows`` rows (default 10000)
and at ``end`` the buffer goes out with one ``send_columns`` per entity (never one ``log`` per
step: each call costs about 0.15 ms, whatever its length). Measured on a shared 2-core machine
(20000 rows in chunks of 1000): about 2.8 us a row of the calling thread's
CPU, 5.4 us with Rerun's encoder and writer threads, 6.5 us wall.

Rows still in the buffer are sent by ``end`` (the loop calls it in a ``finally``); a process
killed without it loses them, and ``os._exit`` loses the whole file.
"""

from __future__ import annotations

import math
import uuid
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np

if TYPE_CHECKING:
    from mobman_mj.plant import Plant

ZETA_NAMES = ("y", "theta", "theta1")
TORQUE_NAMES = ("wheel_R", "wheel_L", "theta1", "theta2")
C_NAMES = ("c1", "c2", "c3", "c4", "c5")

#: The entity paths of a recording. Templates take MuJoCo's body and geom names.
ENTITY_PATHS: dict[str, str] = {
    "body": "world/robot/{body}",
    "geom": "world/robot/{body}/{geom}",
    "scene": "world/scene/{geom}",
    "contact_point": "world/contact/point",
    "contact_force": "world/contact/force",
    **{f"zeta_{c}": f"plots/zeta/{c}" for c in ZETA_NAMES},
    **{f"zeta_d_{c}": f"plots/zeta/{c}_d" for c in ZETA_NAMES},
    **{f"e_zeta_{c}": f"plots/e_zeta/{c}" for c in ZETA_NAMES},
    "lambda_h": "plots/force/lambda_h",
    "lambda_hd": "plots/force/lambda_hd",
    "e_lambda": "plots/force/e_lambda",
    **{f"tau_{n}": f"plots/torque/{n}" for n in TORQUE_NAMES},
    **{f"c_hat_{c}": f"plots/adapt/{c}" for c in C_NAMES},
    "delta": "plots/adapt/delta",
    "slip": "plots/slip/lateral",
    "events": "events",
    "summary": "run/summary",
}

#: Each plotted series: entity path -> (row column, index within the row or None for a scalar column).
#: ``e_zeta`` is computed here as zeta - zeta_d.
SERIES: dict[str, tuple[str, int | None]] = {
    **{f"plots/zeta/{c}": ("zeta", i) for i, c in enumerate(ZETA_NAMES)},
    **{f"plots/zeta/{c}_d": ("zeta_d", i) for i, c in enumerate(ZETA_NAMES)},
    **{f"plots/e_zeta/{c}": ("e_zeta", i) for i, c in enumerate(ZETA_NAMES)},
    "plots/force/lambda_h": ("lambda_h", None),
    "plots/force/lambda_hd": ("lambda_hd", None),
    "plots/force/e_lambda": ("e_lambda", None),
    **{f"plots/torque/{n}": ("tau", i) for i, n in enumerate(TORQUE_NAMES)},
    **{f"plots/adapt/{c}": ("c_hat", i) for i, c in enumerate(C_NAMES)},
    "plots/adapt/delta": ("delta", None),
    "plots/slip/lateral": ("slip", None),
}

TIMELINES = ("sim_time", "step")
FORCE_SCALE_M_PER_N = 0.05
FLOOR_HALF_SIZE_M = 5.0
PLANE_THICKNESS_M = 0.002
PLANE_GRID_M = 0.5
EVENT_LEVELS = {"contact_lost": "WARN", "saturation_start": "WARN", "wheel_lift": "WARN", "abort": "ERROR"}

# series styling: (colour, width, legend name)
_BLUE, _ORANGE, _GREEN, _RED, _PURPLE, _GREY = (
    (31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189), (150, 150, 150),
)  # fmt: skip
_PALETTE = (_BLUE, _ORANGE, _GREEN, _RED, _PURPLE)
_STYLE: dict[str, tuple[tuple[int, int, int], float, str]] = {
    **{f"plots/zeta/{c}": (_BLUE, 1.5, c) for c in ZETA_NAMES},
    **{f"plots/zeta/{c}_d": (_GREY, 1.5, f"{c}_d") for c in ZETA_NAMES},
    **{f"plots/e_zeta/{c}": (col, 1.5, f"e_{c}") for c, col in zip(ZETA_NAMES, _PALETTE, strict=False)},
    "plots/force/lambda_h": (_RED, 1.5, "lambda_h"),
    "plots/force/lambda_hd": (_GREY, 1.5, "lambda_hd"),
    "plots/force/e_lambda": (_ORANGE, 1.0, "e_lambda"),
    **{f"plots/torque/{n}": (col, 1.0, n) for n, col in zip(TORQUE_NAMES, _PALETTE, strict=False)},
    **{f"plots/adapt/{c}": (col, 1.5, c) for c, col in zip(C_NAMES, _PALETTE, strict=True)},
    "plots/adapt/delta": (_GREY, 1.5, "delta"),
    "plots/slip/lateral": (_PURPLE, 1.0, "lateral slip"),
}


def _ns(t: np.ndarray) -> np.ndarray:
    """Seconds as whole nanoseconds, rounded (Rerun truncates float seconds: 1.007 s would read 1006999999 ns)."""
    return np.round(np.asarray(t, dtype=float) * 1e9).astype("timedelta64[ns]")


def _wxyz_to_xyzw(q: np.ndarray) -> np.ndarray:
    return q[..., [1, 2, 3, 0]]


def _rgba_u8(rgba: np.ndarray) -> list[int]:
    return [round(255 * float(np.clip(c, 0.0, 1.0))) for c in rgba]


def _name(m: mujoco.MjModel, obj: Any, prefix: str, i: int) -> str:
    n = obj.name
    return n if n else f"{prefix}{i}"


def _geom_archetype(rr: Any, m: mujoco.MjModel, g: int) -> Any | None:
    """The static Rerun archetype of geom ``g`` in its body's frame, or None if it is not drawn."""
    T = mujoco.mjtGeom
    typ = int(m.geom_type[g])
    size = m.geom_size[g].astype(float)
    pos = m.geom_pos[g].astype(float)
    quat_wxyz = m.geom_quat[g].astype(float)
    quat = _wxyz_to_xyzw(quat_wxyz)
    rgba = m.geom_rgba[g].astype(float)
    color = _rgba_u8(rgba)
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, quat_wxyz)
    z_axis = R.reshape(3, 3)[:, 2]
    if typ == T.mjGEOM_BOX:
        return rr.Boxes3D(half_sizes=[size], centers=[pos], quaternions=[quat], colors=[color], fill_mode="solid")
    if typ == T.mjGEOM_SPHERE:
        return rr.Ellipsoids3D(half_sizes=[[size[0]] * 3], centers=[pos], colors=[color], fill_mode="solid")
    if typ == T.mjGEOM_ELLIPSOID:
        return rr.Ellipsoids3D(half_sizes=[size], centers=[pos], quaternions=[quat], colors=[color], fill_mode="solid")
    if typ == T.mjGEOM_CAPSULE:
        # Rerun's capsule runs from its translation along +z for `length`; MuJoCo's is centred on pos
        start = pos - z_axis * size[1]
        return rr.Capsules3D(
            lengths=[2 * size[1]], radii=[size[0]], translations=[start], quaternions=[quat], colors=[color],
            fill_mode="solid",
        )  # fmt: skip
    if typ == T.mjGEOM_CYLINDER:
        return rr.Cylinders3D(
            lengths=[2 * size[1]], radii=[size[0]], centers=[pos], quaternions=[quat], colors=[color],
            fill_mode="solid",
        )  # fmt: skip
    if typ == T.mjGEOM_PLANE:
        hx = size[0] if size[0] > 0 else FLOOR_HALF_SIZE_M
        hy = size[1] if size[1] > 0 else FLOOR_HALF_SIZE_M
        if size[0] > 0 and size[1] > 0:  # a finite surface: a see-through grid of lines on it
            return rr.LineStrips3D(_plane_grid(hx, hy, pos, R.reshape(3, 3)), colors=[color], radii=[0.006])
        centre = pos - z_axis * PLANE_THICKNESS_M / 2  # an infinite one (the floor): a thin box, its face the plane
        return rr.Boxes3D(
            half_sizes=[[hx, hy, PLANE_THICKNESS_M / 2]], centers=[centre], quaternions=[quat], colors=[color],
            fill_mode="solid",
        )  # fmt: skip
    return None


def _plane_grid(hx: float, hy: float, pos: np.ndarray, R: np.ndarray) -> list[np.ndarray]:
    """Line strips of a grid (about PLANE_GRID_M apart) over the rectangle +-hx, +-hy of a plane at pos, rotation R."""
    strips = []
    for u in np.linspace(-hx, hx, max(2, round(2 * hx / PLANE_GRID_M) + 1)):
        strips.append(np.array([[u, -hy, 0.0], [u, hy, 0.0]]))
    for v in np.linspace(-hy, hy, max(2, round(2 * hy / PLANE_GRID_M) + 1)):
        strips.append(np.array([[-hx, v, 0.0], [hx, v, 0.0]]))
    return [pos + s @ R.T for s in strips]


def _drawn(m: mujoco.MjModel, g: int) -> bool:
    alpha = float(m.geom_rgba[g][3])
    return alpha > 0.0 and (int(m.geom_group[g]) < 3 or alpha >= 0.5)


# --- body poses for a batch of rows ------------------------------------------------------------


def _quat_right(b: np.ndarray) -> np.ndarray:
    """M (4, 4) with a * b = a @ M for quaternions (w, x, y, z) as row vectors."""
    w, x, y, z = b
    return np.array([[w, x, y, z], [-x, w, -z, y], [-y, z, w, -x], [-z, -y, x, w]])


def _rot_tensor() -> np.ndarray:
    """T (3, 3, 4, 4): R(q)[r, c] = q^T T[r, c] q for a unit quaternion q = (w, x, y, z)."""
    T = np.zeros((3, 3, 4, 4))
    w, x, y, z = 0, 1, 2, 3
    for r, signs in enumerate(((1, 1, -1, -1), (1, -1, 1, -1), (1, -1, -1, 1))):
        for i, sgn in enumerate(signs):
            T[r, r, i, i] = sgn
    for r, c, i, j, k, sgn in ((0, 1, x, y, z, -1), (0, 2, x, z, y, 1), (1, 2, y, z, x, -1)):
        T[r, c, i, j] = T[c, r, i, j] = 2.0  # the symmetric parts 2 (q_i q_j)
        T[r, c, w, k] = 2.0 * sgn  # and the antisymmetric ones -+ 2 w q_k
        T[c, r, w, k] = -2.0 * sgn
    return T


_ROT = _rot_tensor()
_QMUL = np.stack([_quat_right(e) for e in np.eye(4)], axis=1)  # (a * b)_k = a_i b_j _QMUL[i, j, k]


def _rot_op(v: np.ndarray) -> np.ndarray:
    """B (16, 3) with R(q) v = kron(q, q) @ B."""
    return np.einsum("rcij,c->ijr", _ROT, np.asarray(v, dtype=float)).reshape(16, 3)


def _qq(q: np.ndarray) -> np.ndarray:
    return (q[:, :, None] * q[:, None, :]).reshape(len(q), 16)


class _BatchKinematics:
    """World poses of every body for a batch of ``qpos`` rows, in NumPy over the whole batch.

    MuJoCo's ``mj_kinematics`` for trees of free, ball, slide and hinge joints without mocap
    bodies (``supported``); at construction it is checked against ``mj_kinematics`` on a few
    configurations and marked unsupported if it differs (the recorder then calls
    ``mj_kinematics`` row by row).
    """

    def __init__(self, m: mujoco.MjModel) -> None:
        J = mujoco.mjtJoint
        self.nbody = m.nbody
        self.plan: list[tuple[int, np.ndarray, np.ndarray, np.ndarray, np.ndarray, list[tuple]]] = []
        self.supported = m.nmocap == 0
        for b in range(1, m.nbody):
            joints = []
            for j in range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b]):
                typ, a = int(m.jnt_type[j]), int(m.jnt_qposadr[j])
                jpos, axis = m.jnt_pos[j].astype(float), m.jnt_axis[j].astype(float)
                if typ == J.mjJNT_FREE and m.body_jntnum[b] != 1:
                    self.supported = False
                joints.append((typ, a, float(m.qpos0[a]), _rot_op(axis), _quat_right(np.r_[0.0, axis]), _rot_op(jpos),
                               bool(np.any(jpos != 0))))  # fmt: skip
            self.plan.append((
                int(m.body_parentid[b]), m.body_pos[b].astype(float), m.body_quat[b].astype(float),
                _rot_op(m.body_pos[b]), _quat_right(m.body_quat[b]), joints,
            ))  # fmt: skip
        if self.supported:
            self.supported = self._check(m)

    def __call__(self, qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """xpos (n, nbody, 3) and xquat (n, nbody, 4) (w, x, y, z) of ``qpos`` (n, nq)."""
        J = mujoco.mjtJoint
        n = len(qpos)
        xpos = np.zeros((n, self.nbody, 3))
        xquat = np.zeros((n, self.nbody, 4))
        xquat[:, 0, 0] = 1.0
        for b, (parent, bpos, bquat, bpos_op, bquat_m, joints) in enumerate(self.plan, start=1):
            if joints and joints[0][0] == J.mjJNT_FREE:
                a = joints[0][1]
                p = qpos[:, a : a + 3]
                q = qpos[:, a + 3 : a + 7]
            elif parent == 0:
                p = np.broadcast_to(bpos, (n, 3))
                q = np.broadcast_to(bquat, (n, 4))
            else:
                qp = xquat[:, parent]
                p = xpos[:, parent] + _qq(qp) @ bpos_op
                q = qp @ bquat_m
            for typ, a, q0, axis_op, axis_m, jpos_op, has_jpos in joints:
                if typ == J.mjJNT_FREE:
                    continue
                if typ == J.mjJNT_SLIDE:
                    p = p + (_qq(q) @ axis_op) * (qpos[:, a] - q0)[:, None]
                    continue
                anchor = p + _qq(q) @ jpos_op if has_jpos else p
                if typ == J.mjJNT_HINGE:
                    h = 0.5 * (qpos[:, a] - q0)
                    q = np.cos(h)[:, None] * q + np.sin(h)[:, None] * (q @ axis_m)
                else:  # ball
                    qb = qpos[:, a : a + 4]
                    qb = qb / np.linalg.norm(qb, axis=1, keepdims=True)
                    q = np.einsum("ni,nj,ijk->nk", q, qb, _QMUL)
                if has_jpos:
                    p = anchor - _qq(q) @ jpos_op
            xpos[:, b] = p
            xquat[:, b] = q / np.linalg.norm(q, axis=1, keepdims=True)
        return xpos, xquat

    def _check(self, m: mujoco.MjModel) -> bool:
        d = mujoco.MjData(m)
        rng = np.random.default_rng(0)
        qs = [m.qpos0.copy()]
        for _ in range(3):
            q = m.qpos0 + rng.uniform(-1.0, 1.0, m.nq)
            mujoco.mj_normalizeQuat(m, q)
            qs.append(q)
        xpos, xquat = self(np.array(qs))
        for k, q in enumerate(qs):
            d.qpos[:] = q
            mujoco.mj_kinematics(m, d)
            if not (
                np.allclose(xpos[k], d.xpos, atol=1e-9) and np.allclose(np.abs(np.sum(xquat[k] * d.xquat, axis=1)), 1.0)
            ):
                return False
        return True


class Recorder:
    """A loop sink that records a run to a Rerun ``.rrd`` file at ``path`` (see the module docstring).

    ``plant`` gives the MuJoCo model (geometry, body tree; the rows' ``qpos`` are its
    coordinates). ``app_id`` and ``recording_id`` name the recording in the viewer (a fresh
    id if None); ``title`` becomes the recording's name.
    """

    def __init__(
        self,
        path: Path,
        *,
        plant: Plant,
        app_id: str = "mobman",
        recording_id: str | None = None,
        title: str = "",
        send_rows: int = 10_000,
    ) -> None:
        if not (isinstance(send_rows, int) and send_rows >= 1):
            raise ValueError(f"send_rows must be a whole number >= 1, got {send_rows!r}")
        self.path = Path(path)
        self.send_rows = send_rows
        self.plant = plant
        self.app_id = app_id
        self.recording_id = recording_id if recording_id is not None else uuid.uuid4().hex
        self.title = title
        self.rows_written = 0  # rows taken by write
        self.rows_sent = 0  # rows handed to Rerun (the rest wait in the buffer)
        self.events_logged = 0
        self._n = 0  # rows in the buffer
        self._buf_start = 0  # step of the buffer's first row
        self._rec: Any = None
        self._rr: Any = None
        self._ended = False
        self._last = (0.0, 0)  # (t, step) of the last row sent
        self.dt = math.nan
        self.total_steps = 0
        m = plant.model
        self._model = m
        self._data = mujoco.MjData(m)
        bodies = sorted({int(m.geom_bodyid[g]) for g in range(m.ngeom) if _drawn(m, g)} - {0})
        self._bodies = bodies
        self._body_paths = [ENTITY_PATHS["body"].format(body=_name(m, m.body(b), "body", b)) for b in bodies]
        self._tip_normal = self._surface_normal(m)
        self._series_src = list(SERIES.values())
        self._kin = _BatchKinematics(m)

    @staticmethod
    def _surface_normal(m: mujoco.MjModel) -> np.ndarray:
        try:
            from mobman_mj.constraints import PlaneSurface

            return np.asarray(PlaneSurface.from_model(m).normal, dtype=float)
        except Exception:  # a model without the named surface: the force arrow points up
            return np.array([0.0, 0.0, 1.0])

    # --- context manager ----------------------------------------------------------------------
    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        if exc_type is None:
            self.end(status="completed", reason="")
        else:
            self.end(status="error", reason=f"{exc_type.__name__}: {exc}")

    # --- the sink interface -------------------------------------------------------------------
    def begin(self, *, dt: float, total_steps: int) -> None:
        """Open the recording stream, save it to ``path``, log the static scene and the blueprint."""
        import rerun as rr

        if self._rec is not None:
            raise RuntimeError("Recorder.begin called twice")
        self._rr = rr
        self.dt = float(dt)
        self.total_steps = int(total_steps)
        cap = self._cap = max(1, min(self.send_rows, self.total_steps))
        nb = self._model.nbody
        self._t = np.zeros(cap)
        self._xpos = np.zeros((cap, nb, 3))
        self._xquat = np.zeros((cap, nb, 4))
        self._cpos = np.zeros((cap, 3))
        self._inc = np.zeros(cap, dtype=bool)
        self._lam = np.zeros(cap)
        self._series = np.zeros((len(SERIES), cap))
        self.path.parent.mkdir(parents=True, exist_ok=True)
        rec = rr.RecordingStream(self.app_id, recording_id=self.recording_id)
        rec.save(self.path, default_blueprint=self.blueprint())
        self._rec = rec
        if self.title:
            rec.send_recording_name(self.title)
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        self._log_geometry()
        for path, (color, width, name) in _STYLE.items():
            rec.log(path, rr.SeriesLines(colors=[color], widths=[width], names=[name]), static=True)
        rec.log(ENTITY_PATHS["contact_force"], rr.Arrows3D.from_fields(colors=[_RED], radii=[0.02]), static=True)
        rec.log(ENTITY_PATHS["contact_point"], rr.Points3D.from_fields(colors=[_RED], radii=[0.04]), static=True)
        self._log_summary("running", "")

    def write(self, rows: Mapping[str, np.ndarray], start: int) -> None:
        """Take a chunk of ``m`` consecutive rows (steps ``start .. start + m - 1``).

        The rows are copied into the recorder's buffer (body poses computed on the way) and
        sent as columns whenever ``send_rows`` rows have gathered, and at ``end``.
        """
        if self._rec is None:
            raise RuntimeError("Recorder.write before begin")
        m = int(np.shape(rows["t"])[0])
        if m and self._n and start != self._buf_start + self._n:  # not contiguous with the buffer
            self._send()
        off = 0
        while off < m:
            if self._n == 0:
                self._buf_start = start + off
            take = min(m - off, self._cap - self._n)
            self._take(rows, off, take)
            off += take
            if self._n == self._cap:
                self._send()
        if m:
            self.rows_written = max(self.rows_written, start + m)
            self._last = (float(rows["t"][m - 1]), int(start + m - 1))

    def _take(self, rows: Mapping[str, np.ndarray], off: int, m: int) -> None:
        """Copy rows ``off .. off + m - 1`` of the chunk into the buffer."""
        j0, j1 = self._n, self._n + m
        src = slice(off, off + m)
        self._t[j0:j1] = rows["t"][src]
        qpos = rows["qpos"][src]
        if self._kin.supported:  # body poses, vectorised over the chunk
            self._xpos[j0:j1], self._xquat[j0:j1] = self._kin(qpos)
        else:  # the recorder's own MjData, one mj_kinematics per row
            mdl, d = self._model, self._data
            dq, dxp, dxq, kin = d.qpos, d.xpos, d.xquat, mujoco.mj_kinematics
            xp, xq = self._xpos, self._xquat
            for k in range(m):
                dq[:] = qpos[k]
                kin(mdl, d)
                xp[j0 + k] = dxp
                xq[j0 + k] = dxq
        self._cpos[j0:j1] = rows["contact_pos"][src]
        self._inc[j0:j1] = rows["in_contact"][src]
        self._lam[j0:j1] = rows["lambda_h"][src]
        S = self._series
        for i, (col, c) in enumerate(self._series_src):
            if col == "e_zeta":
                S[i, j0:j1] = rows["zeta"][src, c]
                S[i, j0:j1] -= rows["zeta_d"][src, c]
            elif c is None:
                S[i, j0:j1] = rows[col][src]
            else:
                S[i, j0:j1] = rows[col][src, c]
        self._n = j1

    def _send(self) -> None:
        """Send the buffered rows with one ``send_columns`` per entity, and empty the buffer."""
        n = self._n
        if n == 0:
            return
        self._n = 0
        rr, send = self._rr, self._rec.send_columns
        steps = np.arange(self._buf_start, self._buf_start + n, dtype=np.int64)
        index = [rr.TimeColumn("sim_time", duration=_ns(self._t[:n])), rr.TimeColumn("step", sequence=steps)]
        bodies = self._bodies
        xpos = self._xpos[:n, bodies]
        xquat = _wxyz_to_xyzw(self._xquat[:n, bodies])
        for i, path in enumerate(self._body_paths):
            send(path, index, rr.Transform3D.columns(translation=xpos[:, i], quaternion=xquat[:, i]))
        # the contact point and the force arrow, only on rows in contact
        inc = self._inc[:n] & np.isfinite(self._cpos[:n]).all(axis=1)
        lengths = inc.astype(np.int32)
        pts = self._cpos[:n][inc]
        vec = self._lam[:n][inc, None] * FORCE_SCALE_M_PER_N * self._tip_normal
        send(ENTITY_PATHS["contact_point"], index, rr.Points3D.columns(positions=pts).partition(lengths))
        send(ENTITY_PATHS["contact_force"], index, rr.Arrows3D.columns(origins=pts, vectors=vec).partition(lengths))
        for i, path in enumerate(SERIES):
            v = self._series[i, :n]
            if self._series_src[i][0] in ("c_hat", "delta") and np.isnan(v).all():
                continue
            send(path, index, rr.Scalars.columns(scalars=v.copy()))
        self.rows_sent = self._buf_start + n

    def event(self, event: Any) -> None:
        """Log a loop event (``.t``, ``.step``, ``.kind``, ``.message``) as a text line at its time."""
        if self._rec is None:
            return
        self._text(
            float(event.t), int(event.step), f"{event.kind}: {event.message}", EVENT_LEVELS.get(event.kind, "INFO")
        )
        self.events_logged += 1

    def end(self, *, status: str, reason: str) -> None:
        """Log the final status, flush and close the file. Safe to call more than once, or after an error."""
        if self._ended:
            return
        self._ended = True
        rec = self._rec
        if rec is None:
            return
        try:
            try:
                self._send()
            finally:
                t, step = self._last
                level = "INFO" if status == "completed" else "ERROR"
                self._text(t, step, f"end: {status}" + (f" ({reason})" if reason else ""), level)
                self._log_summary(status, reason)
        finally:
            try:
                rec.flush()
            finally:
                rec.disconnect()

    # --- helpers ------------------------------------------------------------------------------
    def _text(self, t: float, step: int, text: str, level: str) -> None:
        rr = self._rr
        self._rec.send_columns(
            ENTITY_PATHS["events"],
            [rr.TimeColumn("sim_time", duration=_ns(np.array([t]))), rr.TimeColumn("step", sequence=[step])],
            rr.TextLog.columns(text=[text], level=[level]),
        )

    def _log_summary(self, status: str, reason: str) -> None:
        rr = self._rr
        lines = [
            f"# {self.title or 'mobman run'}",
            "",
            f"- status: {status}",
            f"- reason: {reason or '-'}",
            f"- steps recorded: {self.rows_sent} of {self.total_steps} (dt = {self.dt:g} s)",
            f"- events: {self.events_logged}",
        ]
        self._rec.log(
            ENTITY_PATHS["summary"], rr.TextDocument("\n".join(lines), media_type=rr.MediaType.MARKDOWN), static=True
        )

    def _log_geometry(self) -> None:
        rr, rec, m = self._rr, self._rec, self._model
        for g in range(m.ngeom):
            if not _drawn(m, g):
                continue
            arch = _geom_archetype(rr, m, g)
            if arch is None:
                continue
            b = int(m.geom_bodyid[g])
            gname = _name(m, m.geom(g), "geom", g)
            if b == 0:
                path = ENTITY_PATHS["scene"].format(geom=gname)
            else:
                path = ENTITY_PATHS["geom"].format(body=_name(m, m.body(b), "body", b), geom=gname)
            rec.log(path, arch, static=True)

    def blueprint(self) -> Any:
        """The default layout: the 3D scene and the event log on the left, the plots on the right."""
        import rerun.blueprint as rrb

        def ts(name: str, paths: list[str]) -> Any:
            return rrb.TimeSeriesView(
                name=name,
                origin="plots",
                contents=["/" + p for p in paths],
                plot_legend=rrb.PlotLegend(corner="LeftTop", visible=True),
            )

        tracking = [ts(f"{c} vs {c}_d", [f"plots/zeta/{c}", f"plots/zeta/{c}_d"]) for c in ZETA_NAMES]
        tracking.append(ts("e_zeta", [f"plots/e_zeta/{c}" for c in ZETA_NAMES]))
        force = [
            ts("lambda_h vs lambda_hd (N)", ["plots/force/lambda_h", "plots/force/lambda_hd"]),
            ts("slip (m/s)", ["plots/slip/lateral"]),
        ]
        torques = [ts("torques (N m)", [f"plots/torque/{n}" for n in TORQUE_NAMES])]
        adapt = [ts("c_hat, delta", [f"plots/adapt/{c}" for c in C_NAMES] + ["plots/adapt/delta"])]
        plots = rrb.Grid(*tracking, *force, *torques, *adapt, grid_columns=2, name="plots")
        scene = rrb.Spatial3DView(
            name="scene",
            origin="world",
            contents=["world/**"],
        )
        left = rrb.Vertical(
            scene,
            rrb.TextLogView(name="events", origin="events"),
            row_shares=[4, 1],
        )
        return rrb.Blueprint(
            rrb.Horizontal(left, plots, column_shares=[2, 3]),
            rrb.BlueprintPanel(state="collapsed"),
            rrb.SelectionPanel(state="collapsed"),
            rrb.TimePanel(state="collapsed", timeline="sim_time", play_state="following"),
        )
