"""Compare two runs' outputs: their metrics.json and rows.parquet (``mobman diff``; ``compare_runs``).

Equal means bit for bit by default (``rtol = 0``); with ``rtol > 0`` two numbers a, b are equal when
``|a - b| <= rtol * max(|a|, |b|)``. NaN equals NaN (a law without estimates has NaN ``c_hat`` columns), an
infinity only the same infinity, a boolean or a string only itself; ``null`` in metrics.json only ``null``.

Metrics keys about the machine and the clock, not the numbers, are left out (``IGNORED_METRICS``). The first
difference is reported: in metrics.json the first key path, in document order, whose values differ (dotted,
``tracking.tail_rms.y``, with ``[i]`` for list entries); in the rows the first row (its step and time) at which
a column differs, the first such column in the file's order. Runs whose rows have different columns (another
robot, another law's reports) are not comparable: a ``RunDiffError``.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mobman_mj.errors import InvalidParameterError, MobmanError
from mobman_mj.rows import FILE_NAME, read_rows

#: metrics.json keys (top level) that say where, when and how fast a run ran, not what it computed
IGNORED_METRICS = ("timing", "versions", "determinism", "provenance", "scenario_file", "platform")
METRICS_FILE = "metrics.json"


class RunDiffError(MobmanError):
    """Two runs that cannot be compared: a missing folder or file, or rows of different columns."""


@dataclass(frozen=True)
class MetricDifference:
    """The first metrics.json entry that differs: its dotted ``key`` and both values (``MISSING`` if absent)."""

    key: str
    a: Any
    b: Any


@dataclass(frozen=True)
class RowDifference:
    """The first row that differs: its ``step`` (row index), time ``t`` (s, run A's; None past A's last row), the
    first differing ``column`` and both values (None past a run's last row)."""

    step: int
    t: float | None
    column: str
    a: Any
    b: Any


@dataclass(frozen=True)
class Difference:
    """Where two runs first differ (either part None where that part is equal)."""

    metric: MetricDifference | None
    row: RowDifference | None

    def describe(self, a: str = "A", b: str = "B") -> str:
        """The differences in words, each side named by ``a`` and ``b`` (``mobman replay``: recorded, replay)."""
        lines = []
        if self.metric is not None:
            m = self.metric
            lines.append(f"first metric difference: {m.key}: {_show(m.a)} ({a}) != {_show(m.b)} ({b})")
        if self.row is not None:
            r = self.row
            when = f"t = {r.t!r} s" if r.t is not None else f"past {a}'s last row"
            lines.append(f"first row difference: step {r.step} ({when}), {r.column}: {_show(r.a)} ({a}) != "
                         f"{_show(r.b)} ({b})")  # fmt: skip
        return "\n".join(lines)


MISSING = "(missing)"


def _show(v: Any) -> str:
    return v if v == MISSING else repr(v)


def _check_rtol(rtol: float) -> float:
    if isinstance(rtol, bool) or not (isinstance(rtol, (int, float)) and math.isfinite(rtol) and rtol >= 0):
        raise InvalidParameterError("rtol", rtol, "must be a finite number >= 0")
    return float(rtol)


def _close(a: Any, b: Any, rtol: float) -> bool:
    """Whether two metrics.json leaves are equal (see the module docstring)."""
    if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in (a, b)):
        return type(a) is type(b) and a == b  # null, a string, a boolean: only itself
    if a == b or (math.isnan(a) and math.isnan(b)):
        return True
    return math.isfinite(a) and math.isfinite(b) and abs(a - b) <= rtol * max(abs(a), abs(b))


def first_metric_difference(a: Any, b: Any, *, rtol: float = 0.0, path: str = "") -> MetricDifference | None:
    """The first entry where two metrics documents differ (document order of ``a``, then keys only in ``b``);
    the top-level ``IGNORED_METRICS`` are skipped."""
    rtol = _check_rtol(rtol)
    if isinstance(a, dict) and isinstance(b, dict):
        keys = [*a, *(k for k in b if k not in a)]
        for k in keys:
            if not path and k in IGNORED_METRICS:
                continue
            sub = f"{path}.{k}" if path else str(k)
            if k not in a or k not in b:
                return MetricDifference(sub, a.get(k, MISSING), b.get(k, MISSING))
            d = first_metric_difference(a[k], b[k], rtol=rtol, path=sub)
            if d is not None:
                return d
        return None
    if isinstance(a, list) and isinstance(b, list):
        for i in range(max(len(a), len(b))):
            sub = f"{path}[{i}]"
            if i >= len(a) or i >= len(b):
                return MetricDifference(sub, a[i] if i < len(a) else MISSING, b[i] if i < len(b) else MISSING)
            d = first_metric_difference(a[i], b[i], rtol=rtol, path=sub)
            if d is not None:
                return d
        return None
    if isinstance(a, (dict, list)) or isinstance(b, (dict, list)):
        return MetricDifference(path, a, b)
    return None if _close(a, b, rtol) else MetricDifference(path, a, b)


def _unequal(x: np.ndarray, y: np.ndarray, rtol: float) -> np.ndarray:
    """Per entry, whether x and y differ (NaN equals NaN; rtol relative to the larger magnitude)."""
    if x.dtype == bool or y.dtype == bool:
        return x != y
    with np.errstate(invalid="ignore"):
        same = (x == y) | (np.isnan(x) & np.isnan(y))
        if rtol > 0:
            same |= np.abs(x - y) <= rtol * np.maximum(np.abs(x), np.abs(y))
    return ~same


def _some(names: list[str], shown: int = 6) -> str:
    more = f", ... ({len(names) - shown} more)" if len(names) > shown else ""
    return ", ".join(names[:shown]) + more if names else "-"


def first_row_difference(a: Any, b: Any, *, rtol: float = 0.0) -> RowDifference | None:
    """The first row (and in it the first column, in A's order) where two rows tables (``pyarrow.Table``, same
    columns) differ; a table with more rows differs at the shorter one's end."""
    rtol = _check_rtol(rtol)
    if a.column_names != b.column_names:
        only_a = [c for c in a.column_names if c not in b.column_names]
        only_b = [c for c in b.column_names if c not in a.column_names]
        what = f"only in A: {_some(only_a)}; only in B: {_some(only_b)}"
        if not (only_a or only_b):
            what = "the same columns in another order"
        raise RunDiffError(f"the runs' rows have different columns (another robot or law?): {what}")
    n = min(a.num_rows, b.num_rows)
    t = a.column("t").to_numpy()
    best: tuple[int, str, Any, Any] | None = None
    for name in a.column_names:
        x = a.column(name).to_numpy(zero_copy_only=False)[:n]
        y = b.column(name).to_numpy(zero_copy_only=False)[:n]
        bad = np.flatnonzero(_unequal(x, y, rtol))
        if bad.size and (best is None or bad[0] < best[0]):
            k = int(bad[0])
            best = (k, name, x[k].item(), y[k].item())
    if best is not None:
        k, name, x, y = best
        return RowDifference(k, float(t[k]), name, x, y)
    if a.num_rows != b.num_rows:
        k = n
        return RowDifference(
            k, float(t[k]) if k < a.num_rows else None, "t",
            a.column("t")[k].as_py() if k < a.num_rows else None, b.column("t")[k].as_py() if k < b.num_rows else None,
        )  # fmt: skip
    return None


def _metrics(folder: Path) -> dict[str, Any]:
    path = folder / METRICS_FILE
    if not path.is_file():
        raise RunDiffError(f"{path}: no such file; is {folder} a run's output folder?")
    try:
        return json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise RunDiffError(f"{path}: not valid JSON ({exc})") from None


def _folder(path: Path) -> Path:
    path = Path(path)
    if not path.is_dir():
        raise RunDiffError(f"{path}: no such folder (a run's output folder, with {METRICS_FILE} and {FILE_NAME})")
    return path


def compare_runs(a: Path, b: Path, *, rtol: float = 0.0) -> Difference | None:
    """Where the runs in folders ``a`` and ``b`` first differ (metrics.json and rows.parquet), or None when they
    are equal (bit for bit at ``rtol = 0``; see the module docstring). A ``RunDiffError`` (or ``rows.RowsError``)
    names a missing folder or file, or rows that are not comparable."""
    rtol = _check_rtol(rtol)
    a, b = _folder(a), _folder(b)
    ma, mb = _metrics(a), _metrics(b)
    ra, rb = read_rows(a / FILE_NAME), read_rows(b / FILE_NAME)
    row = first_row_difference(ra, rb, rtol=rtol)
    metric = first_metric_difference(ma, mb, rtol=rtol)
    return None if metric is None and row is None else Difference(metric, row)
