"""A sweep's table, ``<out>/results.parquet``: one row per run, written as runs finish.

Columns, in order:

* ``run_id``, ``controller``, ``seed``, ``plant``;
* one per swept key, named by its dotted path (``nominal.scale``, ``disturbance.sin_amp[0]``), holding the
  resolved value (a list for a vector entry swept whole);
* ``status`` (``completed`` or ``aborted`` as in metrics.json; ``error``: the run raised, the reason is the
  exception; ``failed``: the workers running it died, on the retry too) and ``reason``;
* every entry of metrics.json flattened under its dotted name (``tracking.tail_rms.y``, ``force.tail_rms_error``,
  ``effort.max_abs_tau.wheel_R``, ``adaptation.c_hat[0]``, ``faults[0].recovery_time_s``, ``events.contact_lost``,
  ``versions.mujoco``, ``determinism.cpu_flags``), except what the columns above already hold, the file-local
  ``schema_version`` and ``scenario_file``, and ``provenance`` (the sweep's is the table's metadata, below); an
  event kind a run did not have counts 0; null where a run has no value (a law without estimates, an error row);
* ``timing.*``: metrics.json's loop timing and ``timing.task_s``, the whole task on the worker (scenario,
  build, loop, metrics);
* ``scenario_sha256`` and ``scenario_toml`` last: what replays the run, its resolved scenario as the text a run
  folder's ``scenario.toml`` would hold (``scenario.dumps``: the law in ``controllers``, the seed and the plant
  included; ``scenario.load`` of a file with this text gives the scenario back) and the SHA-256 of its UTF-8
  bytes (metrics.json's ``provenance.scenario.sha256``).

The table's Parquet schema metadata holds the sweep's provenance (``provenance.sweep_provenance``: the sweep file
and its hash, each law's source and hash, the versions, the git commit, the CPU and the command line of the
process that ran it) as JSON under ``mobman_mj.provenance``; a table resumed by a later session keeps the earlier
sessions' under ``mobman_mj.provenance.earlier`` (a list, oldest first). Read it with
``provenance.from_parquet_metadata(pyarrow.parquet.read_schema(path).metadata)``.

``--resume`` reads the table back only if it is a sweep's (``check_table``: the lead and status columns
present, the known columns of their types, ``run_id`` a non-null string naming each run once); a row is added
once per run (``ResultsTable.add`` refuses a run_id already there). The table is written under the output
folder's lock (``outputs.OutputFolder``, taken by ``execute.run_sweep``): one sweep or run at a time.

Nothing is lost: the table is rewritten whole, atomically (a temporary file, then a rename), after runs finish:
a reader, or a crash, sees either the previous table or the new one. To keep the rewrites (whose cost grows with
the table) to a small share of the client's time, a write waits until ``DUTY`` times its last duration has
passed since the last one; whatever is pending is written at the end, on Ctrl-C and on any error. A hard kill
(SIGKILL, power loss) can lose the rows that finished within that wait (about 20 times one write: 0.1 s for a
few hundred rows) besides the runs in flight; ``--resume`` runs them again.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from mobman_mj.errors import MobmanError

FILE_NAME = "results.parquet"
LEAD = ("run_id", "controller", "seed", "plant")
STATUS = ("status", "reason")
#: metrics.json entries that are columns of their own, or local to one file
NOT_FLATTENED = ("status", "reason", "controller", "plant", "seed", "schema_version", "scenario_file", "provenance")
#: the last columns: what replays a run (its resolved scenario's text and hash)
REPLAY = ("scenario_sha256", "scenario_toml")
STATUSES = ("completed", "aborted", "error", "failed")
#: the rewrite waits this many times its last duration (a duty of at most 1 / DUTY of the client's time)
DUTY = 20.0


def _is_list(schema: Mapping[str, Any] | None) -> bool:
    kinds = (schema or {}).get("type", ())
    return "array" in ([kinds] if isinstance(kinds, str) else kinds)


def flatten(metrics: Mapping[str, Any], prefix: str = "", schema: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """metrics.json -> {dotted name: value}; lists become ``name[i]`` entries (a list entry that is null, as
    ``adaptation.c_hat`` of a law without estimates, gives no entry: its ``name[i]`` columns are null)."""
    if schema is None and not prefix:
        from mobman_mj.metrics import GENERIC_SCHEMA

        schema = GENERIC_SCHEMA
    props = (schema or {}).get("properties", {})
    out: dict[str, Any] = {}
    for k, v in metrics.items():
        if not prefix and k in NOT_FLATTENED:
            continue
        key = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(flatten(v, f"{key}.", props.get(k, {})))
        elif v is None and _is_list(props.get(k)):
            continue
        elif isinstance(v, (list, tuple)):
            for i, x in enumerate(v):
                if isinstance(x, Mapping):  # a list of tables (the faults list): name[i].entry
                    out.update(flatten(x, f"{key}[{i}].", props.get(k, {}).get("items", {})))
                else:
                    out[f"{key}[{i}]"] = x
        else:
            out[key] = v
    return out


def _order(columns: Iterable[str], swept: Sequence[str]) -> list[str]:
    """Lead, swept keys, status, metrics in first-seen order, timing, then the replay columns."""
    seen = dict.fromkeys(columns)
    head = [*LEAD, *swept, *STATUS]
    rest = [c for c in seen if c not in head and c not in REPLAY]
    tail = [c for c in REPLAY if c in seen]
    return [*head, *(c for c in rest if not c.startswith("timing.")), *(c for c in rest if c.startswith("timing.")),
            *tail]  # fmt: skip


def _column(values: list[Any]) -> pa.Array:
    try:
        return pa.array(values)
    except (pa.ArrowInvalid, pa.ArrowTypeError, OverflowError):
        # mixed types (a `choice` of a number and a text), or an integer beyond int64 (refused at load, so not
        # expected: kept as text rather than losing the table): as text
        return pa.array([None if v is None else repr(v) for v in values], type=pa.string())


def to_table(
    rows: Sequence[Mapping[str, Any]], swept: Sequence[str] = (), metadata: Mapping[bytes, bytes] | None = None
) -> pa.Table:
    """The rows (dicts) as an Arrow table in column order; missing event counts of finished runs are 0.
    ``metadata``: the schema's metadata (the sweep's provenance, ``provenance.parquet_metadata``)."""
    cols = _order((k for r in rows for k in r), swept)
    data = {}
    for c in cols:
        vals = [r.get(c) for r in rows]
        if c.startswith("events."):
            vals = [0 if v is None and r.get("status") in ("completed", "aborted") else v
                    for v, r in zip(vals, rows, strict=True)]  # fmt: skip
        data[c] = _column(vals)
    table = pa.table(data) if data else pa.table({c: pa.array([], pa.null()) for c in (*LEAD, *STATUS)})
    return table.replace_schema_metadata(dict(metadata)) if metadata else table


class ResultsError(MobmanError):
    """A results table that cannot be read back (``--resume``)."""


def read_metadata(path: Path) -> dict[bytes, bytes]:
    """The schema metadata of a results table ({} if there is none, or no table)."""
    path = Path(path)
    if not path.is_file():
        return {}
    try:
        return dict(pq.read_schema(path).metadata or {})
    except (OSError, pa.ArrowException) as exc:
        raise ResultsError(f"{path} is not a readable Parquet table ({exc}); move it away to start afresh") from None


#: the type of each column every sweep's table has (or may have), and whether each row must hold a value there
KNOWN: dict[str, tuple[str, Any, bool]] = {
    "run_id": ("a string", pa.types.is_string, True),
    "controller": ("a string", pa.types.is_string, True),
    "seed": ("an integer", pa.types.is_integer, True),
    "plant": ("a string", pa.types.is_string, True),
    "status": ("a string", pa.types.is_string, True),
    "reason": ("a string", pa.types.is_string, False),
    "timing.task_s": ("a number", pa.types.is_floating, False),
    "scenario_sha256": ("a string", pa.types.is_string, False),
    "scenario_toml": ("a string", pa.types.is_string, False),
}
_AFRESH = "move it away to start afresh, or choose another folder"


def check_table(table: pa.Table, path: Path) -> None:
    """Refuse (``ResultsError`` naming the column) a table that is not a sweep's: a missing lead or status
    column, a known column of another type (``KNOWN``; a column of nulls only is of any type), a null where a row
    must hold a value, a status outside ``STATUSES``, a run_id twice."""
    names = table.column_names
    for c in (*LEAD, *STATUS):
        if c not in names:
            raise ResultsError(f"{path} has no {c} column: not a sweep's table; {_AFRESH}")
    for c, (kind, is_kind, required) in KNOWN.items():
        if c not in names:
            continue
        col = table.column(c)
        if not (pa.types.is_null(col.type) or is_kind(col.type)):
            raise ResultsError(f"{path}: column {c} holds {col.type}, not {kind}: not a sweep's table; {_AFRESH}")
        if required and col.null_count:
            raise ResultsError(f"{path}: column {c} has {col.null_count} empty rows (each row needs one); {_AFRESH}")
    if table.num_rows and pa.types.is_string(table.column("status").type):
        bad = sorted(set(table.column("status").to_pylist()) - set(STATUSES))
        if bad:
            raise ResultsError(f"{path}: column status holds {', '.join(map(repr, bad[:3]))}, not one of "
                               f"{', '.join(STATUSES)}; {_AFRESH}")  # fmt: skip
    ids = table.column("run_id").to_pylist()
    if len(set(ids)) != len(ids):
        twice = sorted(_twice(ids))
        raise ResultsError(f"{path}: column run_id names {len(twice)} run(s) twice ({', '.join(twice[:3])}); a "
                           f"run has one row: {_AFRESH}")  # fmt: skip


def _twice(ids: list[str]) -> set[str]:
    seen: set[str] = set()
    out: set[str] = set()
    for i in ids:
        (out if i in seen else seen).add(i)
    return out


def read_rows(path: Path) -> list[dict[str, Any]]:
    """The rows of a results table (empty if there is none), its schema checked (``check_table``)."""
    path = Path(path)
    if not path.is_file():
        return []
    try:
        table = pq.read_table(path)
    except (OSError, pa.ArrowException) as exc:
        raise ResultsError(f"{path} is not a readable Parquet table ({exc}); {_AFRESH}") from None
    check_table(table, path)
    return table.to_pylist()


class ResultsTable:
    """The table of one output folder: the rows already there (``--resume``) and those added, rewritten atomically.

    ``add`` appends a row and writes if the last write is long enough ago (see the module docstring); ``flush``
    writes whatever is pending. ``swept``: the swept keys (their columns come right after the lead). ``metadata``:
    the Parquet schema metadata of every write (the sweep's provenance).
    """

    def __init__(
        self,
        path: Path,
        rows: Sequence[Mapping[str, Any]] = (),
        swept: Sequence[str] = (),
        metadata: Mapping[bytes, bytes] | None = None,
    ):
        self.path = Path(path)
        self.rows: list[dict[str, Any]] = [dict(r) for r in rows]
        self._ids = {r["run_id"] for r in self.rows}
        if len(self._ids) != len(self.rows):
            raise ResultsError(f"{self.path}: the rows name a run twice; a run has one row")
        self.swept = list(swept)
        self.metadata = dict(metadata or {})
        self.pending = 0
        self.writes = 0
        self.write_s = 0.0
        self._last_end = -math.inf
        self._last_cost = 0.0

    @property
    def run_ids(self) -> set[str]:
        return set(self._ids)

    def add(self, row: Mapping[str, Any]) -> None:
        """Append ``row``; a run already in the table is refused (``ResultsError``): a run has one row."""
        rid = row["run_id"]
        if rid in self._ids:
            raise ResultsError(f"{self.path}: run {rid} has a row already; a run has one row")
        self._ids.add(rid)
        self.rows.append(dict(row))
        self.pending += 1
        if time.perf_counter() - self._last_end >= DUTY * self._last_cost:
            self.flush()

    def flush(self) -> None:
        """Write the table now if anything is pending (or if it was never written)."""
        if self.pending == 0 and self.path.is_file():
            return
        t0 = time.perf_counter()
        self.path.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.path.with_name(f".{self.path.name}.{os.getpid()}.tmp")
        pq.write_table(to_table(self.rows, self.swept, self.metadata), tmp)
        os.replace(tmp, self.path)
        t1 = time.perf_counter()
        self._last_end, self._last_cost = t1, t1 - t0
        self.pending = 0
        self.writes += 1
        self.write_s += t1 - t0
