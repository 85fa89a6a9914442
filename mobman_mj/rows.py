"""A run's rows as a Parquet file, ``rows.parquet``: a loop sink (``chunks.Sink``) that streams them to disk.

One Parquet row per step, one float column per coordinate of each row field (``chunks.columns(dims)``, then the
plant's ``qpos`` and the law's ``reports``). Column names (``row_columns``):

* a scalar field keeps its name: ``t``, ``lambda_h``, ``lambda_hd``, ``e_lambda``, ``lambda_sensed``,
  ``lambda_h_measured``, ``delta``, ``slip``, ``tilt``, ``saturated`` and ``in_contact`` (booleans);
* a vector field is split into ``field/coordinate``, the coordinates named from the robot's ``dims`` as the Rerun
  recording names its series: ``zeta/y`` (``dims.zeta_names``: ``y``, ``theta``, ``theta1`` on the 2-link robot,
  ``x``, ``theta``, ``arm_1`` ... on TIAGo), ``zeta_d/..``, ``zetad/..``, ``zeta_d1/..``, ``r/..``,
  ``zeta_measured/..``, ``zetad_measured/..``; ``tau/wheel_R`` and ``tau_cmd/..`` (``dims.tau_names``);
  ``q/x`` .. and ``qd/..`` (``dims.coordinates``); ``c_hat/c1`` .. ``c5``; ``wheel_normal/wheel_R``,
  ``wheel_L``, ``caster1`` ..; ``contact_pos/x``, ``y``, ``z``; ``qpos/<joint>`` (MuJoCo's joints: a free joint
  as ``<joint>/x, y, z, qw, qx, qy, qz``); ``reports/<name>[i]`` (the recording's series names).

``*_measured`` is what the controller received (after the sensor model's noise and delay and the sensor faults),
beside the true value: ``lambda_h`` is the contact force MuJoCo computes, ``lambda_sensed`` the force sensor's raw
reading, ``lambda_h_measured`` the controller's input.

Each field's metadata holds ``unit`` (SI: ``m``, ``rad``, ``m/s``, ``rad/s``, ``N``, ``N m``, ``s``; ``1`` for a
dimensionless number, ``bool``; empty where the law does not declare one) and, for a column the recording plots,
``rerun_entity`` and ``rerun_series`` (its entity path and legend name, ``recording.plots``). The schema's
metadata ``mobman`` is JSON: ``scenario``, ``controller``, ``dt`` (s), the run's ``provenance`` and ``dims`` (arm,
dependent, along, n_floor, zeta_names, tau_names); on close, ``mobman_end`` adds ``status``, ``reason`` and ``steps``.

Memory: the sink holds at most ``row_group_rows`` rows (plus the chunk being taken) and writes them as one
Parquet row group, so it does not grow with the run (a row group per chunk of 1000 rows would make the file's
footer, held in memory until the close, grow with it). The file is written as ``.rows.parquet.tmp`` and renamed
``rows.parquet`` by ``end`` (the loop calls it in a ``finally``: an aborted or interrupted run leaves the rows it
wrote); a process killed without ``end`` leaves only the temporary file.

Reading: ``pandas.read_parquet("out/paper/adaptive_robust/rows.parquet")``, or ``read_rows(path)`` (a
``pyarrow.Table``, the file checked).
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mobman_mj.chunks import BOOL_COLUMNS, columns
from mobman_mj.dims import Dims
from mobman_mj.errors import InvalidParameterError, MobmanError

FILE_NAME = "rows.parquet"
TMP_NAME = ".rows.parquet.tmp"
#: the schema metadata keys: written at the start, and added at the close
META_KEY, END_KEY = "mobman", "mobman_end"
#: rows per Parquet row group (the most rows the sink holds)
ROW_GROUP_ROWS = 16_384
C_NAMES = ("c1", "c2", "c3", "c4", "c5")
CONTACT_AXES = ("x", "y", "z")


class RowsError(MobmanError):
    """A rows file that is missing, unreadable or not a run's rows."""


@dataclass(frozen=True)
class Column:
    """One Parquet column: its ``name``, the row ``field`` and ``index`` (None for a scalar field) it comes from,
    its ``unit``, and where the recording plots it (``rerun_entity``, ``rerun_series``; empty if it does not)."""

    name: str
    field: str
    index: int | None
    unit: str
    rerun_entity: str = ""
    rerun_series: str = ""


def qpos_names(model: Any) -> tuple[str, ...]:
    """Names of a MuJoCo model's ``qpos`` entries (nq,): ``<joint>`` for a hinge or slide, ``<joint>/x, y, z, qw,
    qx, qy, qz`` for a free joint, ``<joint>/qw .. qz`` for a ball (an unnamed joint is ``joint<i>``)."""
    import mujoco

    J = mujoco.mjtJoint
    parts = {int(J.mjJNT_FREE): ("x", "y", "z", "qw", "qx", "qy", "qz"), int(J.mjJNT_BALL): ("qw", "qx", "qy", "qz")}
    out: list[str] = []
    for j in range(model.njnt):
        name = model.joint(j).name or f"joint{j}"
        sub = parts.get(int(model.jnt_type[j]))
        out += [f"{name}/{p}" for p in sub] if sub else [name]
    return tuple(out)


def _qpos_units(model: Any) -> tuple[str, ...]:
    import mujoco

    J = mujoco.mjtJoint
    units = {
        int(J.mjJNT_FREE): ("m", "m", "m", "1", "1", "1", "1"), int(J.mjJNT_BALL): ("1",) * 4,
        int(J.mjJNT_SLIDE): ("m",), int(J.mjJNT_HINGE): ("rad",),
    }  # fmt: skip
    return tuple(u for j in range(model.njnt) for u in units[int(model.jnt_type[j])])


def _rates(units: Sequence[str]) -> tuple[str, ...]:
    return tuple(f"{u}/s" for u in units)


def row_columns(
    dims: Dims,
    *,
    qpos: Sequence[str] = (),
    qpos_units: Sequence[str] | None = None,
    reports: Mapping[str, int] | None = None,
) -> tuple[Column, ...]:
    """The Parquet columns of a run of a robot of ``dims``, in the rows' field order (``chunks.columns(dims)``, then
    ``qpos`` (the plant's names, ``qpos_names``; units ``qpos_units``) and the law's ``reports`` (name -> length)).
    """
    from mobman_mj.recording import plots

    zeta, zu, tau = dims.zeta_names, dims.zeta_units, dims.tau_names
    floor = (*tau[:2], *(f"caster{i + 1}" for i in range(dims.n_floor - 2)))
    coords: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
        "q": (dims.coordinates, dims.units), "qd": (dims.coordinates, _rates(dims.units)),
        "zeta": (zeta, zu), "zetad": (zeta, _rates(zu)), "zeta_d": (zeta, zu), "zeta_d1": (zeta, _rates(zu)),
        "tau": (tau, ("N m",) * dims.ntau), "tau_cmd": (tau, ("N m",) * dims.ntau),
        "c_hat": (C_NAMES, ("",) * 5), "r": (zeta, _rates(zu)), "wheel_normal": (floor, ("N",) * dims.n_floor),
        "contact_pos": (CONTACT_AXES, ("m",) * 3), "zeta_measured": (zeta, zu), "zetad_measured": (zeta, _rates(zu)),
        "q_measured": (dims.coordinates, dims.units), "qd_measured": (dims.coordinates, _rates(dims.units)),
    }  # fmt: skip
    scalar_units = {
        "t": "s", "lambda_h": "N", "lambda_hd": "N", "e_lambda": "N", "saturated": "bool", "delta": "",
        "slip": "m/s", "tilt": "rad", "in_contact": "bool", "lambda_sensed": "N", "lambda_h_measured": "N",
    }  # fmt: skip
    plotted = {(e[0], e[1]): (path, e[2]) for path, entries in plots(dims).items() for e in entries}
    out: list[Column] = []
    for fld, shape in columns(dims).items():
        if shape == ():
            out.append(Column(fld, fld, None, scalar_units[fld], *plotted.get((fld, None), ("", ""))))
            continue
        names, units = coords[fld]
        if len(names) != shape[0]:  # a field added to chunks.columns without its names here
            raise InvalidParameterError("rows", fld, f"has {shape[0]} entries, {len(names)} names")
        out += [Column(f"{fld}/{n}", fld, i, u, *plotted.get((fld, i), ("", ""))) for i, (n, u) in
                enumerate(zip(names, units, strict=True))]  # fmt: skip
    qu = tuple(qpos_units) if qpos_units is not None else ("",) * len(qpos)
    out += [Column(f"qpos/{n}", "qpos", i, u) for i, (n, u) in enumerate(zip(qpos, qu, strict=True))]
    k = 0
    for name, n in (reports or {}).items():
        out += [Column(f"reports/{name}[{i}]", "reports", k + i, "", f"plots/reports/{name}", f"{name}[{i}]")
                for i in range(n)]  # fmt: skip
        k += n
    return tuple(out)


def schema(cols: Sequence[Column], metadata: Mapping[str, Any]) -> Any:
    """The Arrow schema of ``cols`` (float64, bool for ``chunks.BOOL_COLUMNS``; each field's metadata its unit and
    recording names) with ``metadata`` as JSON under ``META_KEY``."""
    import pyarrow as pa

    fields = []
    for c in cols:
        meta = {"unit": c.unit}
        if c.rerun_entity:
            meta.update(rerun_entity=c.rerun_entity, rerun_series=c.rerun_series)
        typ = pa.bool_() if c.field in BOOL_COLUMNS else pa.float64()
        fields.append(pa.field(c.name, typ, nullable=False, metadata=meta))
    return pa.schema(fields, metadata={META_KEY: json.dumps(dict(metadata), sort_keys=True)})


def dims_metadata(dims: Dims) -> dict[str, Any]:
    return {
        "arm": list(dims.arm), "dependent": dims.dependent, "along": dims.along, "n_floor": dims.n_floor,
        "zeta_names": list(dims.zeta_names), "tau_names": list(dims.tau_names),
    }  # fmt: skip


class RowsSink:
    """A loop sink writing every row to ``path`` (``rows.parquet``; see the module docstring).

    dims: the robot; plant: the plant whose MuJoCo ``model`` names the ``qpos`` columns (None: ``qpos/0`` ..);
    reports: the law's declared reports (name -> length, ``Controller.reports``); scenario, controller: the
    schema's metadata; row_group_rows: rows per row group, the most the sink holds."""

    def __init__(
        self,
        path: Path,
        *,
        dims: Dims,
        plant: Any = None,
        reports: Mapping[str, int] | None = None,
        scenario: str = "",
        controller: str = "",
        provenance: Mapping[str, Any] | None = None,
        row_group_rows: int = ROW_GROUP_ROWS,
    ):
        if not isinstance(dims, Dims):
            raise InvalidParameterError("dims", dims, "must be a dims.Dims")
        if not (isinstance(row_group_rows, int) and row_group_rows >= 1):
            raise InvalidParameterError("row_group_rows", row_group_rows, "must be a whole number >= 1")
        self.path = Path(path)
        self.tmp = self.path.with_name(TMP_NAME if self.path.name == FILE_NAME else f".{self.path.name}.tmp")
        self.dims = dims
        model = getattr(plant, "model", None)
        self._qpos = (qpos_names(model), _qpos_units(model)) if model is not None else None
        self.reports = dict(reports or {})
        self.meta = {"scenario": scenario, "controller": controller, "dims": dims_metadata(dims)}
        if provenance is not None:  # the run's (``provenance.gather``), as in metrics.json
            self.meta["provenance"] = dict(provenance)
        self.row_group_rows = row_group_rows
        self.columns: tuple[Column, ...] = ()
        self.rows_written = 0  # rows taken by write
        self.row_groups = 0  # row groups written to the file
        self._batches: list[Any] = []
        self._held = 0  # rows in _batches
        self._writer: Any = None
        self._schema: Any = None
        self._ended = False
        self._pq: Any = None  # pyarrow.parquet, from begin

    @property
    def held_rows(self) -> int:
        """Rows taken but not yet written to the file (at most ``row_group_rows`` between calls)."""
        return self._held

    def begin(self, *, dt: float, total_steps: int) -> None:
        import pyarrow.parquet as pq

        if self._pq is not None:
            raise RuntimeError("RowsSink.begin called twice")
        self.meta["dt"] = float(dt)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._pq = pq

    def _open(self, rows: Mapping[str, np.ndarray]) -> None:
        """The columns and the writer, at the first chunk (its qpos and reports widths are the run's)."""
        nq = np.shape(rows["qpos"])[1]
        qpos, units = self._qpos if self._qpos is not None else (tuple(str(i) for i in range(nq)), ("",) * nq)
        if len(qpos) != nq:
            raise InvalidParameterError("rows", "qpos", f"has {nq} entries; the plant's model names {len(qpos)}")
        self.columns = row_columns(self.dims, qpos=qpos, qpos_units=units, reports=self.reports)
        n_rep = np.shape(rows["reports"])[1]
        if n_rep != sum(self.reports.values()):
            raise InvalidParameterError("rows", "reports", f"has {n_rep} entries; the law declares {self.reports}")
        self._schema = schema(self.columns, self.meta)
        self._writer = self._pq.ParquetWriter(self.tmp, self._schema, compression="zstd")

    def write(self, rows: Mapping[str, np.ndarray], start: int) -> None:
        """Take a chunk of ``m`` rows (steps ``start .. start + m - 1``; ``rows[f]`` (m, *shape)): copied into Arrow
        arrays, written as a row group once ``row_group_rows`` rows are held. Rows taken already are skipped."""
        import pyarrow as pa

        m = int(np.shape(rows["t"])[0])
        if m == 0:
            return
        if self._writer is None:
            if self._pq is None:
                raise RuntimeError("RowsSink.write before begin")
            self._open(rows)
        if start > self.rows_written:
            raise InvalidParameterError("start", start, f"must follow the rows written ({self.rows_written})")
        for name, shape in columns(self.dims).items():
            if np.shape(rows[name])[1:] != shape:
                raise ValueError(f"rows[{name!r}] has shape {np.shape(rows[name])}, not (rows, *{shape}) for this "
                                 "sink's robot")  # fmt: skip
        # a chunk handed again (``ChunkBuffer.end`` flushes a chunk that another sink raised on): only its new rows
        skip = self.rows_written - start
        if skip >= m:
            return
        m -= skip
        arrays = []
        for c in self.columns:
            v = rows[c.field][skip:] if c.index is None else rows[c.field][skip:, c.index]
            arrays.append(pa.array(np.array(v, dtype=bool if c.field in BOOL_COLUMNS else float)))  # a copy
        self._batches.append(pa.RecordBatch.from_arrays(arrays, schema=self._schema))
        self._held += m
        self.rows_written += m
        while self._held >= self.row_group_rows:
            self._flush(self.row_group_rows)

    def _flush(self, n: int | None = None) -> None:
        """Write the first ``n`` held rows (all if None) as one row group."""
        import pyarrow as pa

        if not self._held:
            return
        table = pa.Table.from_batches(self._batches, schema=self._schema)
        n = self._held if n is None else n
        self._writer.write_table(table.slice(0, n), row_group_size=n)
        rest = table.slice(n)
        self._batches = rest.combine_chunks().to_batches() if rest.num_rows else []
        self._held = rest.num_rows
        self.row_groups += 1

    def event(self, event: Any) -> None:
        pass

    def end(self, *, status: str, reason: str) -> None:
        """Write the rows held, close the file and rename it ``rows.parquet``. Safe to call more than once."""
        if self._ended:
            return
        self._ended = True
        if self._writer is None:  # no row arrived (a run that raised before its first step)
            return
        try:
            self._flush()
            self._writer.add_key_value_metadata(
                {END_KEY: json.dumps({"status": status, "reason": reason, "steps": self.rows_written})}
            )
        finally:
            self._writer.close()
            self._writer = None
            self.tmp.replace(self.path)


def read_rows(path: Path) -> Any:
    """The rows of ``path`` (a ``rows.parquet``, or a run's folder holding one) as a ``pyarrow.Table``; a
    ``RowsError`` naming the path if it is missing or not a run's rows."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    path = Path(path)
    if path.is_dir():
        path = path / FILE_NAME
    if not path.is_file():
        raise RowsError(f"{path}: no such file; rerun with --rows to write the run's rows")
    try:
        with pq.ParquetFile(path) as f:
            table = f.read()
            file_meta = dict(f.metadata.metadata or {})
    except (pa.ArrowException, OSError) as exc:
        raise RowsError(f"{path}: not a readable Parquet file ({exc})") from None
    if META_KEY.encode() not in file_meta:
        raise RowsError(f"{path}: not a run's rows (no {META_KEY!r} metadata)")
    file_meta.pop(b"ARROW:schema", None)  # the end's entry is in the file's metadata, not the Arrow schema's
    return table.replace_schema_metadata({**(table.schema.metadata or {}), **file_meta})


def metadata_of(table: Any) -> dict[str, Any]:
    """The schema metadata of a rows table: ``META_KEY``'s entries, and ``END_KEY``'s (status, reason, steps) under
    ``end`` when the file was closed by ``RowsSink.end``."""
    meta = table.schema.metadata or {}
    out = json.loads(meta[META_KEY.encode()])
    if END_KEY.encode() in meta:
        out["end"] = json.loads(meta[END_KEY.encode()])
    return out


def units(table: Any) -> dict[str, str]:
    """Each column's unit, from the field metadata."""
    return {f.name: (f.metadata or {}).get(b"unit", b"").decode() for f in table.schema}


#: ``export``'s formats and the file each writes by default in the run's folder
EXPORT_FORMATS = {"csv": "rows.csv", "parquet": None}


def export(run_dir: Path, fmt: str, out: Path | None = None) -> Path:
    """Write the rows of the run in ``run_dir`` (its ``rows.parquet``) as ``fmt`` to ``out`` and return the path.

    csv: ``pyarrow.csv`` (a header of the column names; numbers as the shortest text that reads back as the same
    double, ``nan``/``inf`` for non-finite ones, booleans as ``true``/``false``); default ``run_dir/rows.csv``.
    parquet: a copy of the rows (zstd, the same schema and metadata); needs ``out`` (not the file itself)."""
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq

    if fmt not in EXPORT_FORMATS:
        from mobman_mj.errors import UnknownNameError

        raise UnknownNameError("format", fmt, EXPORT_FORMATS)
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise RowsError(f"{run_dir}: no such folder (a run's output folder, written with --rows)")
    src = run_dir / FILE_NAME
    table = read_rows(src)
    if out is None:
        if EXPORT_FORMATS[fmt] is None:
            raise RowsError(f"--format {fmt} needs --out FILE (the rows are {src} already)")
        out = run_dir / EXPORT_FORMATS[fmt]
    out = Path(out)
    if out.resolve() == src.resolve():
        raise InvalidParameterError("--out", str(out), "is the rows file itself; name another file")
    if out.is_dir():
        raise InvalidParameterError("--out", str(out), "is a folder; name a file")
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.tmp")
    if fmt == "csv":
        pacsv.write_csv(table, tmp)
    else:
        pq.write_table(table, tmp, compression="zstd")
    tmp.replace(out)
    return out
