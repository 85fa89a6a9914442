"""Running a sweep: the task a worker runs, the Dask cluster, the loop that writes rows as runs finish.

Execution is Dask distributed's:

* by default a ``LocalCluster`` of worker processes, one per core the process may use, one thread each
  (``workers`` sets their number; ``0`` runs every task in this process, without Dask, for debugging);
* ``scheduler="tcp://host:port"``: an existing cluster (``dask scheduler`` and ``dask worker``, or
  dask-jobqueue's ``SLURMCluster``); every worker needs mobman-mj installed (the same version: a row's metrics
  carry the versions and the CPU flags of the worker that produced it).

A task carries one run's fully resolved specification (``spec.Run.task``: plain data, no arrays) and returns its
metrics flattened (``results.flatten``); the row is completed on the client. A run that raises becomes an
``error`` row and the sweep goes on. A worker that dies while running a task (a crash of MuJoCo, the nanny's
memory limit) has that task retried once on another worker, then recorded as ``failed``: the local cluster's
scheduler is started with ``distributed.scheduler.allowed-failures = 1`` and ``worker-saturation = 1.0`` (a
worker holds only the task it runs, so that a death counts against that task alone); an existing cluster's
scheduler applies its own setting (Dask's default is 3 retries: start it with
``DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES=1`` for the same behaviour).

What a worker keeps between runs: what the process has loaded (the imported modules and numba's compiled
kernels: loading them from the on-disk cache is most of a worker's first run, 0.3-0.9 s per law), and the plants
and Pinocchio models it compiled, in one ``reuse.BuildCache`` per process (``worker_cache``): a run whose scene,
variations, timestep and fault geometry match an earlier run's takes that run's plant and models, rewound to
their compiled state, instead of compiling them (the build, 8-12 ms a run afresh, takes about 1 ms with them
reused, 8-10 times less: ``mobman bench --sweep`` prints both; ``reuse`` says what is keyed, what is rewound and
when a run does not reuse). The scenario and the controller are built for every run. A run's bits do not depend
on what ran before it on that worker: a test compares a row with the same run done alone in a fresh process, and
another a mixed sequence of reused runs with fresh ones. (The metrics' schema check, once 35 ms a run, is built
once too: about 0.8 ms.)
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mobman_mj import provenance
from mobman_mj import scenario as scn
from mobman_mj.errors import InvalidParameterError, MobmanError, UnknownNameError
from mobman_mj.outputs import OutputFolder
from mobman_mj.sweep import results as res
from mobman_mj.sweep.spec import PLANTS, Run, Sweep

TaskFn = Callable[[dict[str, Any]], dict[str, Any]]
#: with ``--rows``, each run's folder (metrics.json, rows.parquet) is ``<out>/runs/<run_id>/``
RUNS_DIR = "runs"


class SweepError(MobmanError):
    """The sweep could not go on (a cluster that cannot be reached, workers that cannot run the task)."""


_cache: Any = None  # this process's reuse.BuildCache, made at its first task (worker_cache)


def worker_cache() -> Any:
    """This process's ``reuse.BuildCache`` (a worker's compiled plants and models, see the module docstring)."""
    global _cache
    if _cache is None:
        from mobman_mj.sweep.reuse import BuildCache

        _cache = BuildCache()
    return _cache


def run_task(task: dict[str, Any]) -> dict[str, Any]:
    """Run one task (``spec.Run.task``) and return ``{run_id, status, reason, metrics (flattened), task_s,
    scenario_toml}`` (``scenario_toml``: the resolved scenario the run ran, ``RunResult.scenario_toml``; absent if
    the run raised before it).

    Runs ``runner.run_scenario`` with no outputs (no folder, no recording, no figures, no rows kept), on the
    plant and models of ``worker_cache()``; a task with ``rows_dir`` (``execute``'s) writes that run's
    metrics.json and rows.parquet there (a folder the worker can reach). Any exception of the run becomes status
    ``error`` with the exception as the reason."""
    t0 = time.perf_counter()
    out: dict[str, Any] = {"run_id": task["run_id"]}
    try:
        if task["plant"] not in PLANTS:
            raise UnknownNameError("plant", task["plant"], PLANTS)
        from mobman_mj.runner import run_scenario

        sc = scn.from_dict(task["scenario"])
        rows_dir = task.get("rows_dir")
        with worker_cache().checkout(sc, task["plant"]) as models:
            ran = run_scenario(sc, task["controller"], out_dir=Path(rows_dir) if rows_dir else None, record=False,
                               figures=False, keep_rows=False, seed=task["seed"], plant=task["plant"], models=models,
                               rows=bool(rows_dir))  # fmt: skip
        m = ran.metrics
        out["scenario_toml"] = ran.scenario_toml
        if (m["plant"], m["seed"]) != (task["plant"], task["seed"]):  # the row's columns say what ran
            raise RuntimeError(f"ran plant {m['plant']} seed {m['seed']}, not {task['plant']} {task['seed']}")
        out.update(status=m["status"], reason=m["reason"], metrics=res.flatten(m))
    except Exception as exc:  # the sweep goes on: the row says what went wrong
        out.update(status="error", reason=f"{type(exc).__name__}: {exc}", metrics={})
    out["task_s"] = time.perf_counter() - t0
    return out


def replay_text(run: Run) -> str:
    """The resolved scenario of ``run`` as TOML (``scenario.dumps``), the text its worker runs (``run_task``)."""
    return scn.dumps(scn.from_dict(run.scenario))


def make_row(run: Run, result: dict[str, Any]) -> dict[str, Any]:
    """The table's row of ``run`` from its task's result; its replay columns (``results.REPLAY``) from the text the
    worker ran, or, for a run that raised first or was lost, the one it was to run."""
    text = result.get("scenario_toml")
    if not text:
        try:
            text = replay_text(run)
        except MobmanError:  # (validated when the sweep was loaded: not expected)
            text = None
    return {
        "run_id": run.run_id, "controller": run.controller, "seed": run.seed, "plant": run.plant, **run.swept,
        "status": result["status"], "reason": result["reason"], **result["metrics"],
        "timing.task_s": result.get("task_s"),
        "scenario_sha256": None if text is None else provenance.sha256_bytes(text.encode("utf-8")),
        "scenario_toml": text,
    }  # fmt: skip


def failed_result(run: Run, why: str) -> dict[str, Any]:
    return {"run_id": run.run_id, "status": "failed", "reason": why, "metrics": {}, "task_s": None}


def default_workers() -> int:
    """One worker per core this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


#: the local cluster's scheduler settings (see the module docstring)
LOCAL_CONFIG = {"distributed.scheduler.allowed-failures": 1, "distributed.scheduler.worker-saturation": 1.0}


@contextlib.contextmanager
def _workers_ignore_sigint() -> Iterator[None]:
    """Start worker processes with SIGINT ignored (they inherit it): a Ctrl-C in a terminal reaches the whole
    process group, and only this process should act on it (write the pending rows, shut the cluster down)."""
    try:
        old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    except ValueError:  # not the main thread: nothing to change
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


@contextlib.contextmanager
def connect(workers: int | None = None, scheduler: str | None = None) -> Iterator[Any]:
    """A Dask client: of an existing cluster at ``scheduler``, else of a new LocalCluster of ``workers`` processes
    (default: ``default_workers()``) with one thread each; closed (and the local cluster shut down) on exit."""
    import dask
    from distributed import Client, LocalCluster

    if scheduler:
        try:
            client = Client(scheduler, timeout="20s")
        except (OSError, TimeoutError, ValueError, TypeError) as exc:  # (ValueError: an address Dask cannot parse)
            raise SweepError(f"cannot reach the Dask scheduler at {scheduler!r}: {type(exc).__name__}: {exc}") from None
        try:
            yield client
        finally:
            client.close()
        return
    n = default_workers() if workers is None else workers
    with dask.config.set(LOCAL_CONFIG), _workers_ignore_sigint():
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0",
                               silence_logs=logging.ERROR)  # fmt: skip
    try:
        with Client(cluster) as client:
            yield client
    finally:
        cluster.close()


def _worker_versions() -> dict[str, str]:
    """This package's version and those the provenance records (``provenance.package_versions``)."""
    from mobman_mj import __version__

    return {"mobman_mj": __version__, **provenance.package_versions()}


def check_workers(client: Any) -> list[str]:
    """Warnings for connected workers whose versions differ from this process's (their rows' bits may differ; the
    table's metadata records this process's)."""
    mine = _worker_versions()
    try:
        theirs = client.run(_worker_versions)
    except Exception as exc:
        raise SweepError(f"the workers cannot import mobman_mj ({type(exc).__name__}: {exc}); install mobman-mj "
                         f"{mine['mobman_mj']} on every worker") from None  # fmt: skip
    out = []
    for addr, v in sorted(theirs.items()):
        diff = {k: (v.get(k), mine[k]) for k in mine if v.get(k) != mine[k]}
        if diff:
            out.append(f"worker {addr} runs " + ", ".join(f"{k} {a} (here {b})" for k, (a, b) in diff.items()))
    return out


def execute(
    runs: Sequence[Run],
    on_result: Callable[[Run, dict[str, Any]], None],
    *,
    client: Any | None = None,
    task: TaskFn = run_task,
    on_workers: Sequence[str] | None = None,
    rows_dir: Path | None = None,
) -> None:
    """Run ``runs`` on ``client`` (in this process if None) and call ``on_result(run, result)`` as each finishes.
    ``on_workers``: only on these workers (addresses; the benchmark's one-worker sweep). ``rows_dir``: each run
    writes its metrics.json and rows.parquet in ``rows_dir/<run_id>/`` (``run_task``).

    A task whose workers died (Dask's ``KilledWorker``) gives a ``failed`` result. Any other exception of a
    future (a worker that cannot unpickle the task, an import error there) stops the sweep with a SweepError."""

    def task_of(r: Run) -> dict[str, Any]:
        t = r.task()
        if rows_dir is not None:
            t["rows_dir"] = str(Path(rows_dir).resolve() / r.run_id)
        return t

    if client is None:
        for r in runs:
            on_result(r, task(task_of(r)))
        return
    from distributed import as_completed
    from distributed.scheduler import KilledWorker

    by_key = {f"mobman-run-{r.run_id}": r for r in runs}
    futures = client.map(task, [task_of(r) for r in runs], key=list(by_key), pure=False, workers=on_workers)
    pending = set(futures)
    try:
        for fut in as_completed(futures):
            run = by_key[fut.key]
            try:
                result = fut.result()
            except KilledWorker as exc:
                result = failed_result(run, f"KilledWorker: the workers running it died ({exc})")
            except Exception as exc:
                raise SweepError(
                    f"a worker could not run {run.controller} at {run.swept or 'the base'} "
                    f"({type(exc).__name__}: {exc}); is mobman-mj installed on every worker?"
                ) from None
            pending.discard(fut)
            fut.release()
            on_result(run, result)
    finally:
        if pending:
            client.cancel(list(pending))


# --- progress ----------------------------------------------------------------------------------------
def _clock(s: float) -> str:
    s = round(s)
    return f"{s // 3600}h{s % 3600 // 60:02d}m{s % 60:02d}s" if s >= 3600 else f"{s // 60}m{s % 60:02d}s"


def progress_line(name: str, done: int, total: int, counts: dict[str, int], elapsed_s: float) -> str:
    """One line of progress: runs done of total, the statuses so far, elapsed time and the ETA (at the mean rate)."""
    pct = 100.0 * done / total if total else 100.0
    statuses = ", ".join(f"{counts[s]} {s}" for s in res.STATUSES if counts.get(s))
    eta = _clock(elapsed_s / done * (total - done)) if done else "?"
    return f"sweep {name}: {done}/{total} runs ({pct:.0f} %){'; ' + statuses if statuses else ''}; " \
           f"elapsed {_clock(elapsed_s)}, ETA {eta}"  # fmt: skip


class Progress:
    """A tqdm bar across runs (with its ETA) on a terminal; elsewhere a line at every tenth of the runs."""

    def __init__(self, name: str, total: int, *, enabled: bool = True, stream=None):
        self.name, self.total, self.done = name, total, 0
        self.counts: dict[str, int] = {}
        self.stream = stream or sys.stderr
        self.t0 = time.perf_counter()
        self.bar = None
        self.enabled = enabled and total > 0
        self.next_line = 0.1
        if self.enabled and getattr(self.stream, "isatty", lambda: False)():
            from tqdm import tqdm

            self.bar = tqdm(total=total, desc=f"sweep {name}", unit="run", dynamic_ncols=True, file=self.stream)

    def update(self, status: str) -> None:
        self.done += 1
        self.counts[status] = self.counts.get(status, 0) + 1
        if not self.enabled:
            return
        if self.bar is not None:
            self.bar.set_postfix({s: self.counts[s] for s in res.STATUSES if self.counts.get(s)}, refresh=False)
            self.bar.update(1)
        elif self.done >= self.next_line * self.total or self.done == self.total:
            print(progress_line(self.name, self.done, self.total, self.counts, time.perf_counter() - self.t0),
                  file=self.stream, flush=True)  # fmt: skip
            while self.next_line * self.total <= self.done:
                self.next_line += 0.1

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


# --- the whole sweep ---------------------------------------------------------------------------------
@dataclass
class Outcome:
    """What a sweep left: the table, this sweep's rows, what ran now, whether it was interrupted."""

    out_dir: Path
    table: Path
    rows: list[dict[str, Any]]
    ran: int
    skipped: int
    interrupted: int = 0  # the signal that ended it (SIGINT, SIGTERM), else 0
    warnings: list[str] = field(default_factory=list)
    files: dict[str, Path] = field(default_factory=dict)
    table_writes: int = 0
    table_write_s: float = 0.0

    @property
    def counts(self) -> dict[str, int]:
        out: dict[str, int] = {}
        for r in self.rows:
            out[r["status"]] = out.get(r["status"], 0) + 1
        return out


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where the sweep waits, to end it as Ctrl-C does."""


@contextlib.contextmanager
def _sigterm_as_interrupt() -> Iterator[None]:
    """SIGTERM (a batch system's kill, `timeout`) ends the sweep like Ctrl-C: the pending rows are written."""

    def handler(signum, frame):
        raise Terminated

    try:
        old = signal.signal(signal.SIGTERM, handler)
    except ValueError:  # not the main thread
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def run_sweep(
    sweep: Sweep,
    out_dir: Path,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    resume: bool = False,
    limit: int | None = None,
    progress: bool = True,
    report: bool = True,
    client: Any | None = None,
    task: TaskFn = run_task,
    warn: Callable[[str], None] | None = None,
    rows: bool = False,
) -> Outcome:
    """Run the runs of ``sweep`` not yet in ``out_dir/results.parquet`` (all of them unless ``resume``), writing
    rows as they finish, then ``summary.md`` and the figures (``report``). ``limit``: run at most that many of the
    missing runs. ``client``: an open Dask client to use (else ``workers``/``scheduler`` as in ``connect``;
    ``workers=0``: in this process). Ctrl-C or SIGTERM stops it with every finished row written
    (``Outcome.interrupted``). ``warn``: called at once with each warning (workers whose versions differ), which
    ``Outcome.warnings`` also lists. ``rows``: each run that runs now writes its metrics.json and rows.parquet in
    ``out_dir/runs/<run_id>/`` (``RUNS_DIR``; results.parquet is unchanged).

    The folder is held from the start to the end (``outputs.OutputFolder``, the lock ``run`` and ``compare``
    take): another sweep or run into it is refused (``OutputFolderError``, naming the holder's process id), and
    the table is read and written under that lock only. A lock whose holder died is the system's to release."""
    with OutputFolder(out_dir):  # one sweep or run at a time writes there; none of its files is cleared
        return _run_sweep(sweep, Path(out_dir), workers=workers, scheduler=scheduler, resume=resume, limit=limit,
                          progress=progress, report=report, client=client, task=task, warn=warn, rows=rows)  # fmt: skip


def _run_sweep(
    sweep: Sweep,
    out_dir: Path,
    *,
    workers: int | None,
    scheduler: str | None,
    resume: bool,
    limit: int | None,
    progress: bool,
    report: bool,
    client: Any | None,
    task: TaskFn,
    warn: Callable[[str], None] | None,
    rows: bool,
) -> Outcome:
    """``run_sweep`` with the folder held."""
    path = out_dir / res.FILE_NAME
    if path.exists() and not resume:
        raise InvalidParameterError("--out", str(out_dir), f"holds {res.FILE_NAME} already: pass --resume to run only "
                                    "the missing points, or choose another folder")  # fmt: skip
    existing = res.read_rows(path) if resume else []
    latest, earlier = provenance.from_parquet_metadata(res.read_metadata(path) if resume else {})
    call = provenance.call_text("mobman_mj.sweep.execute.run_sweep", sweep.source or sweep.name, str(out_dir),
                                resume=resume, limit=limit)  # fmt: skip
    prov = provenance.sweep_provenance(sweep, call=call)
    metadata = provenance.parquet_metadata(prov, [*earlier, latest] if latest else earlier)
    done = {r["run_id"] for r in existing}
    todo = [r for r in sweep.runs if r.run_id not in done]
    skipped = len(sweep.runs) - len(todo)
    if limit is not None:
        todo = todo[:limit]
    rows_dir = out_dir / RUNS_DIR if rows else None
    table = res.ResultsTable(path, existing, sweep.swept_keys, metadata)
    table.flush()
    bar = Progress(sweep.name, len(todo), enabled=progress)
    warnings: list[str] = []
    interrupted = 0  # the signal that ended it

    def check(c: Any) -> None:
        for w in check_workers(c):
            warnings.append(w)
            if warn is not None:
                warn(w)

    def on_result(run: Run, result: dict[str, Any]) -> None:
        table.add(make_row(run, result))
        bar.update(result["status"])

    try:
        with _sigterm_as_interrupt():
            try:
                if not todo:
                    pass
                elif client is not None:
                    check(client)
                    execute(todo, on_result, client=client, task=task, rows_dir=rows_dir)
                elif workers == 0 and not scheduler:
                    execute(todo, on_result, task=task, rows_dir=rows_dir)
                else:
                    with connect(workers, scheduler) as c:
                        check(c)
                        execute(todo, on_result, client=c, task=task, rows_dir=rows_dir)
            except KeyboardInterrupt as exc:
                interrupted = signal.SIGTERM if isinstance(exc, Terminated) else signal.SIGINT
    finally:
        table.flush()
        bar.close()
    ids = {r.run_id for r in sweep.runs}
    rows = [r for r in res.read_rows(path) if r["run_id"] in ids]  # as the table holds them
    outcome = Outcome(out_dir, path, rows, len(table.rows) - len(existing), skipped, int(interrupted), warnings,
                      table_writes=table.writes, table_write_s=table.write_s)  # fmt: skip
    outcome.files["results"] = path
    if report and not interrupted and rows:
        from mobman_mj.sweep import report as rep

        outcome.files.update(rep.write(sweep, rows, out_dir, dims=scn.scenario_dims(sweep.scenario)))
    return outcome
