"""``mobman bench --sweep``: what running on Dask costs and gains, measured on one local cluster of 2 workers.

The sweep: ``RUNS`` runs of the paper scenario with ``CONTROLLER`` (seeds 0..RUNS-1; the scenario has no noise,
so every run does the same work), ``RUN_S`` simulated seconds each, on a LocalCluster of 2 worker processes
with one thread each (as ``mobman sweep`` starts it), warmed up first (each worker runs the law once, loading
its compiled kernels). Each timed sweep goes from submitting the tasks to the last row written to a
``results.parquet`` (the same writer as ``mobman sweep``).

* speed-up: the sweep on 1 worker (its tasks restricted to one of the two) over the same sweep on both; beside
  it, the share of a core each worker had (the loops' CPU time over their wall time, ``timing.cpu_s`` over
  ``timing.wall_s``) and the loops' summed wall time: on a machine whose other work takes cores, the same loops
  take longer with 2 workers, and that, not the scheduling, is what a missed speed-up then measures;
* overhead per run, on the 1-worker sweep: (elapsed - the sum of the tasks' own time) / runs, which is the
  scheduling, the transfers and the writing of the result (the worker waits for its next task meanwhile), as a
  fraction of the loop time (``timing.wall_s``) of one ``RUN_S`` run of the law measured in this process; and,
  printed beside it, what each task spends outside the loop (validating the scenario, the build with the
  worker's plant and models reused, the metrics);
* the build per run, in this process (``build_times``): the plant, the models, the reduction and the controller
  built afresh (as ``mobman run``) against taken from a worker's ``reuse.BuildCache`` and rewound (as a sweep's
  worker does), for the MuJoCo and the ideal engine, and their ratio.

Targets (issue 14; printed, not asserted): speed-up >= 1.8 on a 2-core machine, overhead <= 5 %.
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

import numpy as np

CONTROLLER = "adaptive_robust"
RUN_S = 20.0
RUNS = 8
#: runs (each way) and their simulated length (s) of the build's measure (``build_times``)
BUILD_RUNS = 20
BUILD_RUN_S = 0.05
TARGET_SPEEDUP = 1.8
TARGET_OVERHEAD = 0.05


def _load() -> str:
    """The 1-minute load average (processes wanting a core), or '?' where the system does not say."""
    try:
        return f"{os.getloadavg()[0]:.1f}"
    except OSError:  # pragma: no cover - not Unix
        return "?"


def _warm(controller: str) -> float:
    """Run the law briefly in this worker (loads its kernels); returns the seconds it took."""
    from mobman_mj import scenario as scn
    from mobman_mj.runner import run_scenario

    t0 = time.perf_counter()
    run_scenario(scn.resolve("paper"), controller, duration_s=0.05, record=False, figures=False, keep_rows=False)
    return time.perf_counter() - t0


def build_times(scenario: str, controller: str, runs: int) -> tuple[float, float]:
    """Median seconds per run of ``runner.run_scenario``'s build (its ``timings["build"]``: plant, nominal model,
    reduction, controller) over ``runs`` short runs of ``scenario`` each way, alternated: compiled afresh, and
    taken from a ``reuse.BuildCache`` (taking them counted: the keys, the pools) and rewound. Returns
    ``(fresh_s, reused_s)``; one run each way beforehand (the cache's compile, the kernels' loading) is not
    counted."""
    from mobman_mj import scenario as scn
    from mobman_mj.runner import run_scenario
    from mobman_mj.sweep.reuse import BuildCache

    sc = scn.resolve(scenario)
    cache = BuildCache()
    kw = {"duration_s": BUILD_RUN_S, "record": False, "figures": False, "keep_rows": False}
    fresh, reused = [], []
    for _ in range(runs + 1):
        tm: dict[str, float] = {}
        run_scenario(sc, controller, timings=tm, **kw)
        fresh.append(tm["build"])
        t0 = time.perf_counter()
        with cache.checkout(sc) as models:
            taken = time.perf_counter() - t0
            run_scenario(sc, controller, timings=tm, models=models, **kw)
        reused.append(taken + tm["build"])
    return float(np.median(fresh[1:])), float(np.median(reused[1:]))


def _timed_sweep(client, sweep, folder: Path, on_workers) -> tuple[float, list[dict]]:
    from mobman_mj.sweep import execute, results

    table = results.ResultsTable(folder / results.FILE_NAME, swept=sweep.swept_keys)
    t0 = time.perf_counter()
    execute.execute(sweep.runs, lambda run, r: table.add(execute.make_row(run, r)), client=client,
                    on_workers=on_workers)  # fmt: skip
    table.flush()
    return time.perf_counter() - t0, table.rows


def main(quick: bool = False) -> int:
    from mobman_mj import scenario as scn
    from mobman_mj.runner import run_scenario
    from mobman_mj.sweep import execute, spec

    run_s, runs = (1.0, 4) if quick else (RUN_S, RUNS)
    print(f"mobman bench --sweep: {runs} runs of paper/{CONTROLLER}, {run_s:g} s each, on a local cluster of 2 "
          f"workers ({os.cpu_count()} CPUs; load average {_load()} before)")  # fmt: skip
    sc = scn.resolve("paper")
    _warm(CONTROLLER)
    base = run_scenario(sc, CONTROLLER, duration_s=run_s, record=False, figures=False, keep_rows=False)
    loop_s = base.metrics["timing"]["wall_s"] * (RUN_S / run_s)
    scaled = "" if run_s == RUN_S else f" ({run_s:g} s run's x {RUN_S / run_s:g}, --quick)"
    print(f"  loop of one {RUN_S:g} s run in this process: {loop_s:.3f} s{scaled}")
    n = 5 if quick else BUILD_RUNS
    for name, engine in (("paper", "mujoco"), ("paper_ideal", "ideal")):
        fresh, reused = build_times(name, CONTROLLER, n)
        print(f"  build per run ({engine} engine, {name}; median of {n}): fresh {fresh * 1e3:.2f} ms, plant and "
              f"models reused {reused * 1e3:.2f} ms: {fresh / reused:.1f}x less")  # fmt: skip
    sweep = spec.from_dict({"name": "bench", "scenario": "paper", "controllers": [CONTROLLER], "seeds": runs,
                            "set": {"duration_s": run_s}})  # fmt: skip
    t0 = time.perf_counter()
    with execute.connect(workers=2) as client, tempfile.TemporaryDirectory(prefix="mobman-sweep-bench-") as tmp:
        started = time.perf_counter() - t0
        warm = client.run(_warm, CONTROLLER)
        print(f"  cluster started in {started:.1f} s; first run of the law on each worker (loads its kernels): "
              + ", ".join(f"{w:.2f} s" for w in warm.values()))  # fmt: skip
        one = sorted(client.scheduler_info()["workers"])[:1]
        t1, rows1 = _timed_sweep(client, sweep, Path(tmp) / "one", one)
        t2, rows2 = _timed_sweep(client, sweep, Path(tmp) / "two", None)
    for name, rows in (("1 worker", rows1), ("2 workers", rows2)):
        bad = [r for r in rows if r["status"] != "completed"]
        if bad:
            print(f"  warning: {len(bad)} runs on {name} did not complete: {bad[0]['reason']}")
    loops = float(np.sum([r["timing.wall_s"] for r in rows1]))
    tasks = float(np.sum([r["timing.task_s"] for r in rows1]))
    outside = (t1 - tasks) / runs
    inside = (tasks - loops) / runs
    speedup = t1 / t2
    print(f"  1 worker: {t1:.2f} s ({t1 / runs:.3f} s per run; loops {loops:.2f} s, tasks {tasks:.2f} s); "
          f"2 workers: {t2:.2f} s")  # fmt: skip
    print(f"  per run outside the task (scheduling, transfer, writing the row): {outside * 1e3:.1f} ms; inside the "
          f"task outside the loop (scenario, build, metrics): {inside * 1e3:.1f} ms")  # fmt: skip
    loops2 = float(np.sum([r["timing.wall_s"] for r in rows2]))
    share1 = float(np.sum([r["timing.cpu_s"] for r in rows1])) / loops
    share2 = float(np.sum([r["timing.cpu_s"] for r in rows2])) / loops2
    print(f"  the loops' CPU time over their wall time (the share of a core each worker had): 1 worker {share1:.2f}, "
          f"2 workers {share2:.2f}; the loops' summed wall time: 1 worker {loops:.2f} s, "
          f"2 workers {loops2:.2f} s")  # fmt: skip
    print(f"  load average after: {_load()} (other processes on the machine share its cores: a speed-up over 1 "
          "worker needs a second core free)")  # fmt: skip
    print("targets (issue 14; not assertions):")
    ok = "ok" if speedup >= TARGET_SPEEDUP else f"MISSED ({speedup / TARGET_SPEEDUP:.2f} of it)"
    print(f"  speed-up of 2 workers over 1 = {speedup:.2f}  (target >= {TARGET_SPEEDUP:g}): {ok}")
    frac = outside / loop_s
    ok = "ok" if frac <= TARGET_OVERHEAD else f"MISSED by {frac / TARGET_OVERHEAD:.2f}x"
    print(f"  overhead per run / a {RUN_S:g} s run's loop time = {frac:.2%}  (target <= {TARGET_OVERHEAD:.0%}): {ok}; "
          f"with the task's own set-up and metrics {(outside + inside) / loop_s:.2%}")  # fmt: skip
    return 0
