"""Replay a run: rerun it from its saved resolved scenario and its law, here, and compare the numbers.

What can be replayed (``targets``):

* a run's folder (``metrics.json`` with its ``provenance``, ``scenario.toml``): rerun from ``scenario.toml``, and
  compared with ``rundiff``: its metrics.json, and its rows.parquet row by row when the run wrote one;
* a comparison's folder (``comparison.md``, written by ``mobman compare``): every run folder in it (each
  controller's, and each plant's with ``--plants``), each replayed as above;
* one run of a sweep (``results.parquet``, by its ``run_id``): rerun from its row's ``scenario_toml``, and
  compared with the row's metric columns and, when the sweep wrote them (``--rows``), with
  ``runs/<run_id>/``'s metrics.json and rows.parquet.

The law comes from the provenance (``law.spec``, ``kind``, ``file``): a built-in or an entry point by name, a
module law as ``module:Name``, a file law from its recorded file (``file:Name``).

Before anything runs, the recorded provenance is compared with this environment's (``provenance.differences``;
``check``), and each difference is sorted by what it does to the numbers (``effect``):

* ``REFUSES`` (the numbers follow it): the versions of mujoco, pin, numpy, numba and Python, the law's source
  (its kind, file and the file's sha256) and the scenario's sha256 (``scenario.toml``, or a row's text, edited
  since the run). A replay under one of these is refused (``ReplayRefused``) unless forced, and a forced one says
  so. A fact this module does not know refuses too.
* ``WARNS``: this package's version, git commit and uncommitted changes (the code is what a replay checks:
  running another commit is the point of asking), and rerun-sdk's version (the recording only).
* ``IGNORES``: the CPU's model and flags: a run's numbers are the same on every x86-64 CPU by design (docs/portable.md,
  "Same numbers on every CPU").

A run is rerun without a recording or figures unless the original has them (a replay is about numbers), with
rows when the original has rows. Its outputs go to their own folder (``default_out``: ``RUN_DIR/replay``, for a
sweep's run ``SWEEP_DIR/replay/<run_id>``), never into the original's.
"""

from __future__ import annotations

import json
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mobman_mj import limits, provenance, rundiff
from mobman_mj import scenario as scn
from mobman_mj.errors import MobmanError
from mobman_mj.provenance import Difference
from mobman_mj.rows import FILE_NAME as ROWS_FILE
from mobman_mj.sweep import results

METRICS_FILE = rundiff.METRICS_FILE
COMPARISON_FILE = "comparison.md"
#: a replay's outputs inside the replayed folder, unless ``--out``
REPLAY_DIR = "replay"
#: a sweep's run folders (``sweep.execute.RUNS_DIR``: metrics.json and rows.parquet by run_id, with ``--rows``)
SWEEP_RUNS_DIR = "runs"

#: provenance fields (dotted prefixes) by what a difference in them does to a replay (see the module docstring)
REFUSES = (
    "versions.mujoco", "versions.pin", "versions.numpy", "versions.numba", "versions.python", "law", "laws",
    "scenario.sha256",
)  # fmt: skip
WARNS = ("mobman_mj", "versions.rerun")
IGNORES = ("cpu",)
#: metric columns of a sweep row that say where and how fast it ran, not what it computed
_ROW_IGNORED = tuple(f"{k}." for k in rundiff.IGNORED_METRICS)
#: a row's columns that are compared with the rerun's metrics.json entries of the same name
_ROW_LEAD = ("controller", "seed", "plant", "status", "reason")


class ReplayError(MobmanError):
    """What cannot be replayed: a missing or unreadable folder or file, a run without provenance, a bad option."""


class ReplayRefused(ReplayError):
    """The environment differs from the recorded one in a fact the numbers follow (``REFUSES``)."""


def _matches(fld: str, prefixes: Sequence[str]) -> bool:
    return any(fld == p or fld.startswith(f"{p}.") for p in prefixes)


def effect(d: Difference) -> str:
    """What the difference ``d`` does to a replay: "refuse", "warn" or "ignore" (see the module docstring)."""
    if _matches(d.field, IGNORES):
        return "ignore"
    if _matches(d.field, WARNS):
        return "warn"
    return "refuse"  # REFUSES, and any fact this module does not know


@dataclass(frozen=True)
class Target:
    """One run to replay: what names it in a report, what it ran, what it recorded, where its rerun goes.

    ``scenario_text``: the resolved scenario as saved (``scenario.toml``'s text, or a sweep row's
    ``scenario_toml``); ``recorded``: its provenance (the facts ``provenance.differences`` compares);
    ``run_dir``: a recorded run folder to compare with (``rundiff.compare_runs``), or None; ``row``: a sweep's row
    to compare with, or None; ``swept``: that table's swept columns; ``rows``, ``record``, ``figures``: what the
    rerun writes (as the original did)."""

    label: str
    scenario_text: str
    scenario_source: str
    recorded: Mapping[str, Any]
    out: Path
    run_dir: Path | None = None
    row: Mapping[str, Any] | None = None
    swept: tuple[str, ...] = ()
    rows: bool = False
    record: bool = False
    figures: bool = False
    notes: tuple[str, ...] = ()

    @property
    def law(self) -> Mapping[str, Any]:
        return self.recorded["law"]


# --- what to replay --------------------------------------------------------------------------------------------------
def default_out(folder: Path, run_id: str | None = None) -> Path:
    """Where a replay of the run in ``folder`` (or of a sweep's run ``run_id``) writes by default."""
    return folder / REPLAY_DIR if run_id is None else folder / REPLAY_DIR / run_id


def targets(folder: Path, *, run_id: str | None = None, out: Path | None = None) -> list[Target]:
    """The runs ``folder`` holds to replay (see the module docstring), each with its output folder: ``out`` (a
    comparison's runs below it, by their path in the comparison) or ``default_out``. A ``ReplayError`` names what
    is missing or wrong."""
    folder = Path(folder)
    if not folder.is_dir():
        raise ReplayError(f"{folder}: no such folder (a run's, a comparison's or a sweep's output folder)")
    if (folder / results.FILE_NAME).is_file():
        if run_id is None:
            raise ReplayError(f"{folder} is a sweep's folder: name one of its runs with --run RUN_ID ("
                              f"{_some_ids(folder / results.FILE_NAME)})")  # fmt: skip
        return [_sweep_target(folder, run_id, out)]
    if run_id is not None:
        raise ReplayError(f"--run {run_id}: applies to a sweep's folder (with {results.FILE_NAME}); {folder} has none")
    if (folder / METRICS_FILE).is_file():
        return [_run_target(folder, out if out is not None else default_out(folder))]
    if (folder / COMPARISON_FILE).is_file():
        runs = _compared_runs(folder)
        if not runs:
            raise ReplayError(f"{folder}: a comparison's folder without any run folder (with {METRICS_FILE}) in it")
        return [_run_target(r, (out / r.relative_to(folder)) if out is not None else default_out(r)) for r in runs]
    raise ReplayError(f"{folder}: not a run's folder (no {METRICS_FILE}), a comparison's (no {COMPARISON_FILE}) "
                      f"nor a sweep's (no {results.FILE_NAME})")  # fmt: skip


def _compared_runs(folder: Path) -> list[Path]:
    """The run folders of a comparison: its subfolders with metrics.json, and those of each plant's comparison."""
    out: list[Path] = []
    for sub in sorted(p for p in folder.iterdir() if p.is_dir() and p.name != REPLAY_DIR):
        if (sub / METRICS_FILE).is_file():
            out.append(sub)
        elif (sub / COMPARISON_FILE).is_file():
            out.extend(_compared_runs(sub))
    return out


def _json(path: Path) -> dict[str, Any]:
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ReplayError(f"{path}: not valid JSON ({exc})") from None
    if not isinstance(doc, dict):
        raise ReplayError(f"{path}: not a run's metrics (a JSON object)")
    return doc


def _provenance_of(metrics: Mapping[str, Any], path: Path) -> Mapping[str, Any]:
    prov = metrics.get("provenance")
    if not isinstance(prov, Mapping):
        raise ReplayError(f"{path}: no provenance (schema_version {metrics.get('schema_version', '?')}: written "
                          "before runs recorded what replays them); rerun it with `mobman run`")  # fmt: skip
    if not isinstance(prov.get("law"), Mapping) or not prov["law"].get("spec"):
        raise ReplayError(f"{path}: its provenance names no law (provenance.law.spec)")
    return prov


def _check_out(out: Path, *recorded: Path) -> None:
    for r in recorded:
        if out.resolve() == r.resolve():
            raise ReplayError(f"--out {out}: is the recorded run's folder; a replay never overwrites it")


def _run_target(folder: Path, out: Path) -> Target:
    metrics_path = folder / METRICS_FILE
    metrics = _json(metrics_path)
    prov = _provenance_of(metrics, metrics_path)
    saved = folder / provenance.SCENARIO_FILE
    if not saved.is_file():
        raise ReplayError(f"{saved}: no such file (the resolved scenario every run saves); the run cannot be replayed")
    _check_out(out, folder)
    notes = ()
    if metrics.get("status") == "interrupted":
        at = (metrics.get("run") or {}).get("simulated_s")
        notes = (f"the recorded run was interrupted (at {at} s); the replay runs to the end, so their numbers "
                 "differ from there",)  # fmt: skip
    return Target(
        label=str(folder), scenario_text=_text(saved), scenario_source=str(saved), recorded=prov, out=out,
        run_dir=folder, rows=(folder / ROWS_FILE).is_file(), record=(folder / "recording.rrd").is_file(),
        figures=any((folder / "figures").glob("*.png")), notes=notes,
    )  # fmt: skip


def _text(path: Path) -> str:
    """A saved scenario's text, exactly (its bytes are what its sha256 covers), at most a scenario file's size."""
    size = path.stat().st_size
    if size > limits.MAX_SCENARIO_BYTES:
        raise ReplayError(f"{path}: {size} bytes; a scenario file has at most {limits.MAX_SCENARIO_BYTES}")
    try:
        return path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ReplayError(f"{path}: not UTF-8 text (offset {exc.start})") from None


def _some_ids(table: Path, shown: int = 5) -> str:
    ids = [r["run_id"] for r in results.read_rows(table)]
    more = f", ... ({len(ids)} runs)" if len(ids) > shown else ""
    return ("e.g. " + ", ".join(ids[:shown]) + more) if ids else "the table has no runs"


def _sweep_target(folder: Path, run_id: str, out: Path | None) -> Target:
    table = folder / results.FILE_NAME
    rows = results.read_rows(table)
    row = next((r for r in rows if r["run_id"] == run_id), None)
    if row is None:
        raise ReplayError(f"--run {run_id}: no such run in {table} ({_some_ids(table)})")
    label = f"{folder} --run {run_id}"
    if row.get("status") not in ("completed", "aborted"):
        raise ReplayError(f"{label}: status {row.get('status')} ({row.get('reason')}): the run has no metrics to "
                          "compare; run its scenario_toml with `mobman run` to see it again")  # fmt: skip
    text = row.get("scenario_toml")
    if not text:
        raise ReplayError(f"{label}: the row has no scenario_toml (a table written before rows carried it)")
    run_dir = folder / SWEEP_RUNS_DIR / run_id
    if (run_dir / METRICS_FILE).is_file():  # the sweep wrote rows: that run's own provenance
        recorded = dict(_provenance_of(_json(run_dir / METRICS_FILE), run_dir / METRICS_FILE))
    else:
        run_dir = None
        latest, _ = provenance.from_parquet_metadata(results.read_metadata(table))
        if latest is None:
            raise ReplayError(f"{table}: no provenance in its metadata (written before sweeps recorded it)")
        law = (latest.get("laws") or {}).get(row["controller"])
        if not isinstance(law, Mapping):
            raise ReplayError(f"{table}: its provenance names no law {row['controller']!r} (provenance laws)")
        recorded = {k: latest.get(k) for k in ("mobman_mj", "versions", "cpu")}
        recorded |= {"law": law, "scenario": {"sha256": row.get("scenario_sha256")}}
    out = out if out is not None else default_out(folder, run_id)
    _check_out(out, folder, *([run_dir] if run_dir is not None else []))
    columns = list(rows[0])  # the table's column order: lead, swept keys, status, ... (``results``)
    lead, status = columns.index(results.LEAD[-1]), columns.index(results.STATUS[0])
    return Target(
        label=label, scenario_text=text, scenario_source="", recorded=recorded, out=out, run_dir=run_dir, row=row,
        swept=tuple(columns[lead + 1 : status]), rows=run_dir is not None and (run_dir / ROWS_FILE).is_file(),
    )  # fmt: skip


# --- may it run here -------------------------------------------------------------------------------------------------
def law_spec(law: Mapping[str, Any]) -> str:
    """The law as a run names it again: a file law from its recorded file (``file:Name``), any other by its spec."""
    spec = str(law["spec"])
    if law.get("kind") == "file" and law.get("file"):
        return f"{law['file']}:{spec.rpartition(':')[2]}"
    return spec


def current_provenance(target: Target) -> dict[str, Any]:
    """The facts ``differences`` compares, as they are here: this environment, the law's source now (resolving it:
    a file or module law is imported) and the sha256 of the saved scenario's text."""
    from mobman_mj import controllers

    spec = law_spec(target.law)
    return {
        "scenario": {"sha256": provenance.sha256_bytes(target.scenario_text.encode("utf-8"))},
        "law": provenance.law_info(spec, controllers.resolve(spec)),
        **provenance.environment(),
    }


@dataclass(frozen=True)
class Check:
    """What differs for one target, by effect (``effect``)."""

    refuses: tuple[Difference, ...]
    warns: tuple[Difference, ...]
    ignores: tuple[Difference, ...]


def check(target: Target) -> Check:
    found = provenance.differences(target.recorded, current_provenance(target))
    by = {e: tuple(d for d in found if effect(d) == e) for e in ("refuse", "warn", "ignore")}
    return Check(by["refuse"], by["warn"], by["ignore"])


def refusal(target: Target, c: Check) -> str:
    """Why ``target`` is not replayed here, in words."""
    return (f"{target.label}: not replayed: what its numbers depend on differs here: "
            + "; ".join(d.message for d in c.refuses) + " (--force replays it anyway)")  # fmt: skip


# --- rerun and compare -----------------------------------------------------------------------------------------------
@dataclass
class Outcome:
    """One replay: its target (``target.out``: where the rerun wrote) and each comparison made (what was compared,
    the first difference or None)."""

    target: Target
    compared: list[tuple[str, rundiff.Difference | None]] = field(default_factory=list)

    @property
    def identical(self) -> bool:
        return all(d is None for _, d in self.compared)


def rerun(target: Target, *, progress: bool = False, stop: Any = None) -> Any:
    """Run the target's saved scenario with its law into ``target.out`` (``runner.run_scenario``)."""
    from mobman_mj.runner import run_scenario

    try:
        data = tomllib.loads(target.scenario_text)
    except tomllib.TOMLDecodeError as exc:
        raise ReplayError(f"{target.label}: its saved scenario is not valid TOML: {exc}") from None
    sc = scn.from_dict(data, source=target.scenario_source)
    return run_scenario(
        sc, law_spec(target.law), out_dir=target.out, record=target.record, figures=target.figures,
        rows=target.rows, keep_rows=False, progress=progress, stop=stop,
    )  # fmt: skip


def replay(target: Target, *, progress: bool = False, stop: Any = None) -> Outcome:
    """Rerun ``target`` (already ``check``-ed) and compare: with its run folder (metrics.json, and rows.parquet
    when it has one) and with its sweep row."""
    res = rerun(target, progress=progress, stop=stop)
    outcome = Outcome(target)
    # the rerun resolved the saved scenario to the same text (scenario.dumps reads back what it wrote)
    saved = provenance.sha256_bytes(target.scenario_text.encode("utf-8"))
    ran = res.metrics["provenance"]["scenario"]["sha256"]
    d = None if ran == saved else rundiff.Difference(rundiff.MetricDifference("scenario sha256", saved, ran), None)
    outcome.compared.append(("the resolved scenario", d))
    if target.row is not None:
        d = _row_difference(target.row, res.metrics, target.swept)
        outcome.compared.append((f"its row of {results.FILE_NAME}", d))
    if target.run_dir is not None:
        if target.rows:
            d = rundiff.compare_runs(target.run_dir, target.out)
        else:
            m = rundiff.first_metric_difference(_json(target.run_dir / METRICS_FILE), _json(target.out / METRICS_FILE))
            d = None if m is None else rundiff.Difference(m, None)
        where = "" if target.row is None else f"{SWEEP_RUNS_DIR}/{target.run_dir.name}/"
        outcome.compared.append((where + METRICS_FILE + (f" and {ROWS_FILE}" if target.rows else ""), d))
    return outcome


def _row_difference(
    row: Mapping[str, Any], metrics: Mapping[str, Any], swept: Sequence[str]
) -> rundiff.Difference | None:
    """The first entry where a sweep row's columns and a run's metrics differ: the row's lead and status columns,
    then every flattened metric in the metrics' order (``results.flatten``), then the row's remaining metric
    columns, which must be null (a metric of other runs of the table) or, for an event count, 0."""
    mine = {k: metrics[k] for k in _ROW_LEAD} | results.flatten(metrics)
    mine = {k: v for k, v in mine.items() if not k.startswith(_ROW_IGNORED)}
    theirs = {k: row.get(k, rundiff.MISSING) for k in mine}
    skip = {*results.LEAD, *results.STATUS, *results.REPLAY, *swept, *mine}
    for k, v in row.items():
        if k in skip or k.startswith(_ROW_IGNORED):
            continue
        if not (v is None or (k.startswith("events.") and v == 0)):
            theirs[k], mine[k] = v, rundiff.MISSING
    m = rundiff.first_metric_difference(theirs, mine)
    return None if m is None else rundiff.Difference(m, None)
