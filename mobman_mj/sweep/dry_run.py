"""``mobman sweep FILE --dry-run``: the sweep's size, its first points and an estimated time, without running it.

The estimate is measured, not a figure from a table: one run of the sweep's first (law, plant) on its base
scenario for ``MEASURE_S`` simulated seconds, twice (the first loads the law's compiled kernels from numba's
cache, or compiles them, as every worker does once; the second is timed). A run of ``d`` simulated seconds is
then estimated at ``overhead + d / real-time factor`` (the overhead: the timed run's wall time outside its loop,
the build and the metrics), and the sweep at the sum over its runs divided by the workers (``--workers``, by
default one per core). It leaves out the workers' start and the first run's load on each, and runs whose
scenario is much slower or faster than the base (another plant, contacts lost, an abort).
"""

from __future__ import annotations

import sys
import time
from typing import TextIO

from mobman_mj.sweep.spec import Sweep

#: simulated seconds of the measured run
MEASURE_S = 0.2
#: points printed
FIRST = 5


def measure(sweep: Sweep) -> tuple[float, float, float]:
    """(real-time factor of the loop, overhead per run in s, the first run's wall time in s) of the sweep's first
    run's law and plant on its base scenario, ``MEASURE_S`` simulated seconds (see the module docstring)."""
    from mobman_mj.runner import run_scenario

    first = sweep.runs[0]
    kw = {"out_dir": None, "record": False, "figures": False, "keep_rows": False, "plant": first.plant,
          "duration_s": min(MEASURE_S, sweep.scenario.duration_s)}  # fmt: skip
    t0 = time.perf_counter()
    run_scenario(sweep.scenario, first.law, **kw)
    t1 = time.perf_counter()
    ran = run_scenario(sweep.scenario, first.law, **kw)
    t2 = time.perf_counter()
    timing = ran.metrics["timing"]
    return float(timing["real_time_factor"]), max(0.0, (t2 - t1) - float(timing["wall_s"])), t1 - t0


def _clock(s: float) -> str:
    if s < 60:
        return f"{s:.1f} s"
    s = round(s)
    if s >= 86400:
        return f"{s / 86400:.1f} days"
    return f"{s // 3600}h{s % 3600 // 60:02d}m{s % 60:02d}s"


def report(sweep: Sweep, *, workers: int | None = None, stream: TextIO | None = None) -> int:
    """Print the dry run (exit status 0)."""
    from mobman_mj.sweep.execute import default_workers

    out = stream or sys.stdout
    n = len(sweep.runs)
    points = n // max(1, len(sweep.controllers) * len(sweep.plants) * len(sweep.seeds))
    print(f"sweep {sweep.name}: {n} runs ({len(sweep.controllers)} controllers x {len(sweep.plants)} plants x "
          f"{len(sweep.seeds)} seeds x about {points} points); nothing is run", file=out)  # fmt: skip
    for r in sweep.runs[:FIRST]:
        swept = ", ".join(f"{k} = {v!r}" for k, v in r.swept.items()) or "(the base scenario)"
        print(f"  {r.run_id}  {r.controller} on {r.plant}, seed {r.seed}: {swept}", file=out)
    if n > FIRST:
        print(f"  ... and {n - FIRST} more", file=out)
    rtf, overhead, first_s = measure(sweep)
    simulated = sum(float(r.scenario["duration_s"]) for r in sweep.runs)
    w = workers if workers else default_workers()
    total = n * overhead + simulated / rtf
    print(f"measured: {MEASURE_S:g} s of {sweep.runs[0].controller} on {sweep.runs[0].plant} at a real-time factor "
          f"of {rtf:.2f}, {overhead * 1e3:.0f} ms per run besides the loop (the first run, loading the law's kernels, "
          f"took {first_s:.1f} s)", file=out)  # fmt: skip
    print(f"estimated: {simulated:g} simulated s in all, {_clock(total)} of one worker, about {_clock(total / w)} "
          f"on {w} worker{'s' if w > 1 else ''} (workers' start and first loads not included)", file=out)  # fmt: skip
    return 0
