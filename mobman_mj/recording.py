"""A Rerun recording of a closed-loop run: a sink (``mobman_mj.loop.Sink``) that writes an ``.rrd`` file.

The loop creates a :class:`Recorder` only when recording is asked for; this module imports
``rerun`` lazily (in ``begin``), so importing it costs nothing and nothing is built for
Rerun when recording is off. Usage::

    rec = Recorder(Path("run.rrd"), plant=plant, title="adaptive_robust, paper")
    traj = loop.run(..., sinks=[rec])        # begin / write (chunks) / event / end, end in a finally

or, outside the loop, ``with Recorder(...) as rec: rec.begin(...); rec.write(rows, 0); ...``
(leaving the ``with`` block ends the recording, with status "error" if it raised).

What the file holds (entity paths in :func:`entity_paths`, per robot; ``{body}``, ``{geom}`` are MuJoCo's names):

* ``world/robot/{body}``: each body that has drawn geoms, its world pose (``Transform3D``
  translation + quaternion) every ``pose_every`` steps (``POSE_EVERY``), from the row's ``qpos``
  through ``mj_kinematics`` on the recorder's own ``MjData``;
  ``world/robot/{body}/{geom}``: that geom's shape, static, in the body frame (boxes as
  ``Boxes3D``, spheres and ellipsoids as ``Ellipsoids3D``, capsules as ``Capsules3D``,
  cylinders as ``Cylinders3D``, meshes as ``Mesh3D`` from the model's compiled vertices and faces;
  height fields and SDFs are not drawn). Any robot's model works: the bodies and geoms are the
  model's own (an unnamed one is ``body<i>``, ``geom<i>``). Drawn are
  geoms of groups 0-2 and opaque geoms (alpha >= 0.5) of higher groups (the casters), not
  the faint collision proxies (the wheels' contact spheres).
* ``world/scene/{geom}``: the world body's geoms, static; planes (floor, surface, wall) as
  thin boxes just behind the plane, an infinite plane (size 0) drawn ``FLOOR_HALF_SIZE_M``
  wide.
* ``world/contact/point`` (``Points3D``) and ``world/contact/force`` (``Arrows3D``): the tip's
  contact point and the measured normal force the surface exerts on the tip, an arrow from
  the contact point along the surface normal (the z axis of the model's ``surface`` geom, a plane
  or a box's top face; +z without one), ``FORCE_SCALE_M_PER_N`` metres per newton;
  both empty on steps without contact; at the pose rate, like the bodies.
* ``plots/...``: ``Scalars`` entities, each holding a group of series (see :func:`plots`, per robot: its
  ``dims.Dims``): ``plots/zeta/{c}`` = [c, c_d] for each c of
  ``dims.zeta_names`` (m for the travel coordinate, rad for the rest: y, theta, theta1 on the seed's robot),
  ``plots/e_zeta`` = zeta - zeta_d (nz series), ``plots/force`` = [lambda_h, lambda_hd, e_lambda] (N),
  ``plots/torque`` = the applied torque of each of ``dims.tau_names`` (wheel_R, wheel_L, then the arm's
  joints; N m), ``plots/adapt/c_hat`` (5 estimates), ``plots/adapt/delta``,
  ``plots/slip`` (lateral, m/s). The adaptation entities are not sent for chunks where they are all
  NaN (laws without estimates).
* ``events``: a ``TextLog`` line per loop event (``kind: message``, level WARN for
  contact_lost, saturation_start, wheel_lift, fault_start; ERROR for abort; INFO otherwise) and one at
  the end (``end: status (reason)``); ``run/summary``: a static ``TextDocument`` (title,
  status, reason, steps written), "running" until ``end``.

* ``__properties/...``: the recording's properties (``Recorder(properties=...)``): a run's provenance, one
  property per section (``provenance_versions``, ``provenance_law``, ...) and the whole as JSON
  (``provenance``, field ``json``): ``provenance.recording_properties``.

Timelines: ``sim_time`` (duration, s, the row's ``t``) and ``step`` (sequence, the row's
step index). Every row is one entry on both. A default blueprint (a 3D view with the event
log under it, and grouped time-series views: tracking, force, torques, adaptation, slip)
is sent with the recording, so the file opens ready to read.

Cost: ``write`` copies the rows into a buffer and, on pose steps, runs ``mj_kinematics``
(about 2 us, so 0.2 us a row at ``POSE_EVERY = 10``); every ``send_rows`` rows (default 10000)
and at ``end`` the buffer goes out with one ``send_columns`` per entity (never one ``log`` per
step: each call costs about 0.15 ms, whatever its length). ``mobman bench`` prints the
recording's cost as the loop's wall time with recording on over off.

Rows still in the buffer are sent by ``end`` (the loop calls it in a ``finally``); a process
killed without it loses them, and ``os._exit`` loses the whole file.
"""

from __future__ import annotations

import functools
import math
import uuid
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np

from mobman_mj.dims import Dims
from mobman_mj.fixed_order import matmul_t

if TYPE_CHECKING:
    from mobman_mj.plant import Plant

C_NAMES = ("c1", "c2", "c3", "c4", "c5")

# series styling
_BLUE, _ORANGE, _GREEN, _RED, _PURPLE, _GREY = (
    (31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189), (150, 150, 150),
)  # fmt: skip
_PALETTE = (_BLUE, _ORANGE, _GREEN, _RED, _PURPLE)
#: matplotlib's ten colours (the first five are _PALETTE), cycled for series of a longer group
_PALETTE10 = (*_PALETTE, (140, 86, 75), (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207))

Entry = tuple[str, int | None, str, tuple[int, int, int], float]


def entity_paths(dims: Dims) -> dict[str, str]:
    """The entity paths of a recording of a robot of ``dims`` (its zeta coordinates' own plot entities).
    Templates take MuJoCo's body and geom names. The same object on every call: do not modify it."""
    return _entity_paths(dims)


@functools.cache
def _entity_paths(dims: Dims) -> dict[str, str]:
    return {
        "body": "world/robot/{body}",
        "geom": "world/robot/{body}/{geom}",
        "scene": "world/scene/{geom}",
        "contact_point": "world/contact/point",
        "contact_force": "world/contact/force",
        **{f"zeta_{c}": f"plots/zeta/{c}" for c in dims.zeta_names},
        "e_zeta": "plots/e_zeta",
        "force": "plots/force",
        "torque": "plots/torque",
        "c_hat": "plots/adapt/c_hat",
        "delta": "plots/adapt/delta",
        "slip": "plots/slip",
        "events": "events",
        "summary": "run/summary",
    }


def plots(dims: Dims) -> dict[str, tuple[Entry, ...]]:
    """The plotted series of a robot of ``dims``, grouped by entity (one ``Scalars`` entity holds several series,
    one per entry, so that the time columns are sent once per group: a third of the cost of one entity per
    series). Each entry: (row column, index within the row or None for a scalar column, legend name, colour,
    width). ``e_zeta`` is computed here as zeta - zeta_d. The same object on every call: do not modify it."""
    return _plots(dims)


@functools.cache
def _plots(dims: Dims) -> dict[str, tuple[Entry, ...]]:
    zeta, tau = dims.zeta_names, dims.tau_names
    return {
        **{
            f"plots/zeta/{c}": (("zeta", i, c, _BLUE, 1.5), ("zeta_d", i, f"{c}_d", _GREY, 1.5))
            for i, c in enumerate(zeta)
        },
        "plots/e_zeta": tuple(("e_zeta", i, f"e_{c}", _PALETTE10[i % 10], 1.5) for i, c in enumerate(zeta)),
        "plots/force": (
            ("lambda_h", None, "lambda_h", _RED, 1.5),
            ("lambda_hd", None, "lambda_hd", _GREY, 1.5),
            ("e_lambda", None, "e_lambda", _ORANGE, 1.0),
        ),
        "plots/torque": tuple(("tau", i, n, _PALETTE10[i % 10], 1.0) for i, n in enumerate(tau)),
        "plots/adapt/c_hat": tuple(("c_hat", i, c, _PALETTE[i], 1.5) for i, c in enumerate(C_NAMES)),
        "plots/adapt/delta": (("delta", None, "delta", _GREY, 1.5),),
        "plots/slip": (("slip", None, "lateral slip", _PURPLE, 1.0),),
    }


def series(dims: Dims) -> dict[tuple[str, int], tuple[str, int | None]]:
    """Every series of ``plots(dims)``, flat: (entity path, index of the series in that entity) -> (row column,
    index or None)."""
    return {(path, k): (e[0], e[1]) for path, entries in plots(dims).items() for k, e in enumerate(entries)}


#: The seed's 2-link robot's entity paths, plotted series and series flat (``entity_paths``, ``plots``, ``series``)

TIMELINES = ("sim_time", "step")
#: the 3D scene (body poses, contact point and force arrow) is logged every this many steps (10 ms at
#: dt = 1 ms: smooth to scrub, a tenth of the cost); the plots get every step
POSE_EVERY = 10
FORCE_SCALE_M_PER_N = 0.05
FLOOR_HALF_SIZE_M = 5.0
PLANE_THICKNESS_M = 0.002
PLANE_GRID_M = 0.5
EVENT_LEVELS = {
    "contact_lost": "WARN", "saturation_start": "WARN", "wheel_lift": "WARN", "fault_start": "WARN", "abort": "ERROR",
    "warning": "WARN",
}  # fmt: skip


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
    if typ == T.mjGEOM_MESH:  # the compiled mesh: vertices in the mesh frame, which the geom's pos, quat place
        k = int(m.geom_dataid[g])
        v0, nv = int(m.mesh_vertadr[k]), int(m.mesh_vertnum[k])
        f0, nf = int(m.mesh_faceadr[k]), int(m.mesh_facenum[k])
        if nv == 0 or nf == 0:
            return None
        verts = np.empty((nv, 3))
        matmul_t(m.mesh_vert[v0 : v0 + nv].astype(float), R.reshape(3, 3), verts)  # fixed order (fixed_order)
        verts += pos
        faces = m.mesh_face[f0 : f0 + nf].astype(np.uint32)
        return rr.Mesh3D(vertex_positions=verts, triangle_indices=faces, albedo_factor=color)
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
    out = []
    for s in strips:
        p = np.empty(s.shape)
        matmul_t(s, np.ascontiguousarray(R, dtype=float), p)  # fixed order (fixed_order)
        out.append(pos + p)
    return out


#: the geom types whose z axis is a face's normal (a plane's, a box's top)
_FLAT = (int(mujoco.mjtGeom.mjGEOM_PLANE), int(mujoco.mjtGeom.mjGEOM_BOX))


def _drawn(m: mujoco.MjModel, g: int) -> bool:
    alpha = float(m.geom_rgba[g][3])
    return alpha > 0.0 and (int(m.geom_group[g]) < 3 or alpha >= 0.5)


class Recorder:
    """A loop sink that records a run to a Rerun ``.rrd`` file at ``path`` (see the module docstring).

    ``plant`` gives the MuJoCo model (geometry, body tree; the rows' ``qpos`` are its
    coordinates). ``app_id`` and ``recording_id`` name the recording in the viewer (a fresh
    id if None); ``title`` becomes the recording's name. ``reports``: the law's declared reports
    (name -> length), plotted under ``plots/reports/{name}``. ``dims``: the robot (its zeta and torque
    series, named ``dims.zeta_names`` and ``dims.tau_names``; the rows' zeta columns (m, nz), tau (m, ntau));
    the seed's 2-link robot by default. ``properties``: recording properties (name -> {field: text}), sent
    as ``AnyValues`` by ``RecordingStream.send_property`` at ``begin`` (a run sends its provenance:
    ``provenance.recording_properties``); readers find them under the entity ``/__properties/{name}``.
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
        pose_every: int = POSE_EVERY,
        reports: Mapping[str, int] | None = None,
        dims: Dims,
        properties: Mapping[str, Mapping[str, str]] | None = None,
    ) -> None:
        if not isinstance(dims, Dims):
            raise ValueError(f"dims must be a dims.Dims, got {dims!r}")
        if not (isinstance(send_rows, int) and send_rows >= 1):
            raise ValueError(f"send_rows must be a whole number >= 1, got {send_rows!r}")
        if not (isinstance(pose_every, int) and pose_every >= 1):
            raise ValueError(f"pose_every must be a whole number >= 1, got {pose_every!r}")
        self.path = Path(path)
        self.send_rows = send_rows
        self.pose_every = pose_every
        self.plant = plant
        self.dims = dims
        self.paths = entity_paths(dims)
        self.app_id = app_id
        self.recording_id = recording_id if recording_id is not None else uuid.uuid4().hex
        self.title = title
        self.properties = {str(k): {str(f): str(v) for f, v in fs.items()} for k, fs in (properties or {}).items()}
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
        self._body_paths = [self.paths["body"].format(body=_name(m, m.body(b), "body", b)) for b in bodies]
        self._tip_normal = self._surface_normal(m)
        # the fixed plots, then the law's declared reports (``Controller.reports``: name -> length)
        self._plots = dict(plots(dims))
        o = 0
        for name, n in (reports or {}).items():
            self._plots[f"plots/reports/{name}"] = tuple(
                ("reports", o + i, f"{name}[{i}]", _PALETTE[i % len(_PALETTE)], 1.5) for i in range(n)
            )
            o += n
        self._series_src = [(e[0], e[1]) for entries in self._plots.values() for e in entries]
        self._groups = [(path, len(e)) for path, e in self._plots.items()]

    @staticmethod
    def _surface_normal(m: mujoco.MjModel) -> np.ndarray:
        """The outward normal (3,) of the surface the tip presses on: the z axis of the world geom ``surface``, a
        plane or a box (its top face) at the model's initial configuration; +z without one."""
        names = {m.geom(g).name for g in range(m.ngeom)}
        if "surface" in names and int(m.geom("surface").type[0]) in _FLAT:
            d = mujoco.MjData(m)
            mujoco.mj_kinematics(m, d)
            return d.geom("surface").xmat.reshape(3, 3)[:, 2].astype(float)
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
        # the 3D scene's rows: every pose_every-th step (its step index and time kept alongside)
        pcap = cap // self.pose_every + 2
        self._np = 0
        self._pstep = np.zeros(pcap, dtype=np.int64)
        self._pt = np.zeros(pcap)
        self._xpos = np.zeros((pcap, nb, 3))
        self._xquat = np.zeros((pcap, nb, 4))
        self._cpos = np.zeros((pcap, 3))
        self._inc = np.zeros(pcap, dtype=bool)
        self._lam = np.zeros(pcap)
        self._series = np.zeros((cap, len(self._series_src)))  # row-major: each group's block is (n, k)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        rec = rr.RecordingStream(self.app_id, recording_id=self.recording_id)
        rec.save(self.path, default_blueprint=self.blueprint())
        self._rec = rec
        if self.title:
            rec.send_recording_name(self.title)
        for name, fields in self.properties.items():
            rec.send_property(name, rr.AnyValues(**fields))
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        self._log_geometry()
        for path, entries in self._plots.items():
            style = rr.SeriesLines(
                colors=[e[3] for e in entries], widths=[e[4] for e in entries], names=[e[2] for e in entries]
            )
            rec.log(path, style, static=True)
        rec.log(self.paths["contact_force"], rr.Arrows3D.from_fields(colors=[_RED], radii=[0.02]), static=True)
        rec.log(self.paths["contact_point"], rr.Points3D.from_fields(colors=[_RED], radii=[0.04]), static=True)
        self._log_summary("running", "")

    def write(self, rows: Mapping[str, np.ndarray], start: int) -> None:
        """Take a chunk of ``m`` consecutive rows (steps ``start .. start + m - 1``).

        The rows are copied into the recorder's buffer (body poses computed on the way) and
        sent as columns whenever ``send_rows`` rows have gathered, and at ``end``.
        """
        if self._rec is None:
            raise RuntimeError("Recorder.write before begin")
        m = int(np.shape(rows["t"])[0])
        for col, w in (("zeta", self.dims.nz), ("zeta_d", self.dims.nz), ("tau", self.dims.ntau)):
            if np.shape(rows[col])[1:] != (w,):
                raise ValueError(
                    f"rows[{col!r}] has shape {np.shape(rows[col])}, not (rows, {w}) for this recorder's robot"
                )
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
        """Copy rows ``off .. off + m - 1`` of the chunk into the buffer (the 3D scene's rows at the pose rate)."""
        j0, j1 = self._n, self._n + m
        src = slice(off, off + m)
        self._t[j0:j1] = rows["t"][src]
        # the steps of this slice that are pose steps, and MuJoCo's kinematics at each
        first = self._buf_start + j0
        ks = np.arange((-first) % self.pose_every, m, self.pose_every)
        mdl, d, kin = self._model, self._data, mujoco.mj_kinematics
        qpos = rows["qpos"]
        for k in ks:
            i = self._np
            d.qpos[:] = qpos[off + k]
            kin(mdl, d)
            self._xpos[i] = d.xpos
            self._xquat[i] = d.xquat
            self._pstep[i] = first + k
            self._pt[i] = rows["t"][off + k]
            self._cpos[i] = rows["contact_pos"][off + k]
            self._inc[i] = rows["in_contact"][off + k]
            self._lam[i] = rows["lambda_h"][off + k]
            self._np = i + 1
        S = self._series
        for i, (col, c) in enumerate(self._series_src):
            if col == "e_zeta":
                S[j0:j1, i] = rows["zeta"][src, c]
                S[j0:j1, i] -= rows["zeta_d"][src, c]
            elif c is None:
                S[j0:j1, i] = rows[col][src]
            else:
                S[j0:j1, i] = rows[col][src, c]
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
        npose, self._np = self._np, 0
        if npose:
            pindex = [
                rr.TimeColumn("sim_time", duration=_ns(self._pt[:npose])),
                rr.TimeColumn("step", sequence=self._pstep[:npose].copy()),
            ]
            bodies = self._bodies
            xpos = self._xpos[:npose, bodies]
            xquat = _wxyz_to_xyzw(self._xquat[:npose, bodies])
            for i, path in enumerate(self._body_paths):
                send(path, pindex, rr.Transform3D.columns(translation=xpos[:, i], quaternion=xquat[:, i]))
            # the contact point and the force arrow, only on rows in contact
            inc = self._inc[:npose] & np.isfinite(self._cpos[:npose]).all(axis=1)
            lengths = inc.astype(np.int32)
            pts = self._cpos[:npose][inc]
            vec = self._lam[:npose][inc, None] * FORCE_SCALE_M_PER_N * self._tip_normal
            send(self.paths["contact_point"], pindex, rr.Points3D.columns(positions=pts).partition(lengths))
            arrows = rr.Arrows3D.columns(origins=pts, vectors=vec).partition(lengths)
            send(self.paths["contact_force"], pindex, arrows)
        col = 0
        for path, k in self._groups:
            v = self._series[:n, col : col + k]
            col += k
            if path.startswith("plots/adapt/") and np.isnan(v).all():  # a law without estimates
                continue
            send(path, index, rr.Scalars.columns(scalars=np.ascontiguousarray(v if k > 1 else v[:, 0])))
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
            self.paths["events"],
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
            self.paths["summary"], rr.TextDocument("\n".join(lines), media_type=rr.MediaType.MARKDOWN), static=True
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
                path = self.paths["scene"].format(geom=gname)
            else:
                path = self.paths["geom"].format(body=_name(m, m.body(b), "body", b), geom=gname)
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

        tracking = [ts(f"{c} vs {c}_d", [self.paths[f"zeta_{c}"]]) for c in self.dims.zeta_names]
        tracking.append(ts("e_zeta", ["plots/e_zeta"]))
        force = [ts("lambda_h vs lambda_hd (N)", ["plots/force"]), ts("slip (m/s)", ["plots/slip"])]
        torques = [ts("torques (N m)", ["plots/torque"])]
        adapt = [ts("c_hat, delta", ["plots/adapt/c_hat", "plots/adapt/delta"])]
        own = [ts(p.removeprefix("plots/reports/"), [p]) for p in self._plots if p.startswith("plots/reports/")]
        plots = rrb.Grid(*tracking, *force, *torques, *adapt, *own, grid_columns=2, name="plots")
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
            rrb.TimePanel(state="collapsed", timeline="sim_time"),
        )
