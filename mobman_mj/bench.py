"""``mobman bench``: what one control step costs on the paper scenario, piece by piece, against one raw ``mj_step``.

Printed per step in microseconds and as a ratio to one raw ``mj_step`` of the same plant measured in
the same run:

* the pieces, each timed alone in batches of ``--steps`` calls at one settled state (the paper
  scenario after ``SETTLE_S`` of the adaptive robust law: tip on the surface, robot moving): the raw
  ``mj_step`` (each batch restarts from that state), ``Plant.measure``, ``Plant.measure_flat`` (what the loop
  runs, compiled into its step), ``Reduction.evaluate`` and
  each controller's ``compute`` (``controllers.CONTROLLERS``);
* the whole closed loop of each controller, ``runner.run_scenario`` over ``--steps`` steps from the
  scenario's start with recording off and ``keep_rows=False`` (its ``timing.wall_s`` per step, which
  covers the loop only), with its real-time factor and the part left after the timed pieces (the
  reference, the sensors, the row, the guards, the disturbance, the clip; taken against the paired raw
  ``mj_step``); its ratio to mj_step is also given paired: each loop run over a raw ``mj_step`` batch timed
  just before it (the target uses that);
* recording: the same loop (adaptive robust) with the Rerun recorder on against off, the ratio of
  their ``wall_s``;
* memory: the peak resident set size (``resource.getrusage(RUSAGE_SELF).ru_maxrss``, the whole
  process: interpreter, MuJoCo, Pinocchio, numba) of a ``--long-s`` run against a ``SHORT_S`` run,
  each in a fresh subprocess with recording off and ``keep_rows=False`` (MEMORY_CONTROLLER), and how much each run
  raised the peak over what the process held before it started.

Each figure is the median over ``--repeat`` batches (batches of the different pieces alternate, so
that a change in the machine's load hits them alike). The targets (issue 6) are printed next to the
figures; they are not assertions.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from mobman_mj import argtypes

TARGET_LOOP = 3.0  # closed loop (adaptive robust, recording off) / raw mj_step
TARGET_RECORDING = 1.25  # recording on / off
TARGET_MEMORY = 1.2  # peak memory, long run / short run
SETTLE_S = 1.0
SHORT_S = 20.0
LOOP_CONTROLLER = "adaptive_robust"
# the seed's adaptive robust law aborts on the paper scenario after about 217 s (the H singularity guard), so the
# long memory run uses the project's law, which completes it
MEMORY_CONTROLLER = "adaptive_robust_plus"
SCENARIO = "paper"


@dataclass
class Row:
    name: str
    us: float
    note: str = ""
    batches: list[float] = field(default_factory=list)


def _median_us(batches_ns: list[float], n: int) -> tuple[float, list[float]]:
    per = [b / n / 1e3 for b in batches_ns]
    return float(np.median(per)), per


def _time_calls(f: Callable[[], object], n: int) -> float:
    """Nanoseconds for ``n`` calls of ``f``."""
    t0 = time.perf_counter_ns()
    for _ in range(n):
        f()
    return float(time.perf_counter_ns() - t0)


def pieces(steps: int, repeat: int, names: list[str]) -> tuple[list[Row], dict]:
    """Time the raw mj_step, Plant.measure, Reduction.evaluate and each controller's compute at one settled state."""
    from mobman_mj import controllers
    from mobman_mj import scenario as scn
    from mobman_mj.controllers.base import ControlInput
    from mobman_mj.loop import run
    from mobman_mj.plant import MEASUREMENT_SIZE, Measurement
    from mobman_mj.runner import build

    sc = scn.resolve(SCENARIO)
    setup = build(sc)
    plant, red = setup.plant, setup.reduction
    ref = sc.reference.build()
    run(
        plant=plant, reduction=red, controller=scn.make_controller(sc, LOOP_CONTROLLER), reference=ref,
        q0=setup.q0, duration_s=SETTLE_S, disturbance=sc.disturbance.build(), sensors=sc.sensors.build(),
        seed=sc.seed, decimation=sc.decimation, keep_rows=False,
    )  # fmt: skip
    m, d = plant.model, plant.data
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    state = np.empty(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, d, state, spec)
    meas = Measurement()
    plant.measure(meas)
    mb = np.zeros(MEASUREMENT_SIZE)
    q, zd = meas.q.copy(), meas.qd[[1, 2, 5]].copy()
    inp = ControlInput()
    inp.t = d.time
    inp.zeta[:] = q[[1, 2, 5]]
    inp.zeta_dot[:] = zd
    inp.lambda_h = meas.lambda_h
    inp.lambda_ref = ref.evaluate(d.time, inp.zeta_ref, inp.zeta_ref_dot, inp.zeta_ref_ddot)
    inp.red = red.evaluate(q, zd)
    dt = plant.timestep
    inp.dt = dt
    ctrls = {n: scn.make_controller(sc, n) for n in names}
    assert set(ctrls) <= set(controllers.CONTROLLERS)

    def restore() -> None:
        mujoco.mj_setState(m, d, state, spec)

    def mj_step() -> None:
        mujoco.mj_step(m, d)

    # warm up everything (numba loads its cache on the first call)
    restore()
    _time_calls(mj_step, 200)
    restore()
    mujoco.mj_forward(m, d)
    mujoco.mj_step(m, d)
    _time_calls(lambda: plant.measure(meas), 200)
    _time_calls(lambda: plant.measure_flat(mb), 200)
    _time_calls(lambda: red.evaluate(q, zd), 200)
    for c in ctrls.values():
        _time_calls(lambda c=c: c.compute(inp), 200)

    raw: dict[str, list[float]] = {
        "mj_step": [], "measure": [], "measure_flat": [], "evaluate": [], **{n: [] for n in ctrls}
    }  # fmt: skip
    for _ in range(repeat):
        restore()
        raw["mj_step"].append(_time_calls(mj_step, steps))
        restore()
        mujoco.mj_forward(m, d)
        raw["measure"].append(_time_calls(lambda: plant.measure(meas), steps))
        raw["measure_flat"].append(_time_calls(lambda: plant.measure_flat(mb), steps))
        raw["evaluate"].append(_time_calls(lambda: red.evaluate(q, zd), steps))
        for n, c in ctrls.items():
            c.reset()
            raw[n].append(_time_calls(lambda c=c: c.compute(inp), steps))
    rows = []
    labels = {
        "mj_step": "raw mj_step", "measure": "Plant.measure", "measure_flat": "Plant.measure_flat (loop's)",
        "evaluate": "Reduction.evaluate",
    }  # fmt: skip
    for key, b in raw.items():
        us, per = _median_us(b, steps)
        rows.append(Row(labels.get(key, f"{key}.compute"), us, batches=per))
    info = {"ncon": int(d.ncon), "t": float(inp.t), "lambda_h": float(meas.lambda_h), "dt": dt}

    def raw_step_us(n: int) -> float:
        """A fresh batch of raw mj_steps from the settled state (us per step), to pair with a loop run."""
        restore()
        return _time_calls(mj_step, n) / n / 1e3

    info["raw_step_us"] = raw_step_us
    return rows, info


def loops(
    steps: int, repeat: int, names: list[str], raw_step_us: Callable[[int], float]
) -> dict[str, tuple[float, float, str, float, float]]:
    """Per controller: (us per step, real-time factor, status, ratio to mj_step, paired raw mj_step us) of the
    closed loop with recording off; the ratio is the median over batches of each loop run over a raw mj_step batch
    timed just before it (so that a change in the machine's load between the pieces and the loops does not skew
    it), the paired raw mj_step the median of those batches."""
    from mobman_mj import scenario as scn
    from mobman_mj.runner import run_scenario

    sc = scn.resolve(SCENARIO)
    dur = steps * (sc.timestep_s or 1e-3)
    for n in names:  # warm-up
        run_scenario(sc, n, duration_s=min(dur, 0.1), record=False, figures=False, keep_rows=False)
    per: dict[str, list[float]] = {n: [] for n in names}
    status: dict[str, str] = {}
    rtf: dict[str, list[float]] = {n: [] for n in names}
    ratio: dict[str, list[float]] = {n: [] for n in names}
    raws: dict[str, list[float]] = {n: [] for n in names}
    for _ in range(repeat):
        for n in names:
            raw = raw_step_us(steps)
            r = run_scenario(sc, n, duration_s=dur, record=False, figures=False, keep_rows=False)
            per[n].append(r.metrics["timing"]["us_per_step"])
            ratio[n].append(per[n][-1] / raw)
            raws[n].append(raw)
            rtf[n].append(r.metrics["timing"]["real_time_factor"])
            status[n] = r.metrics["status"]
            if status[n] != "completed":
                status[n] += f" at {r.metrics['run']['simulated_s']:.2f} s"
    return {
        n: (
            float(np.median(per[n])), float(np.median(rtf[n])), status[n], float(np.median(ratio[n])),
            float(np.median(raws[n])),
        )
        for n in names
    }  # fmt: skip


def recording(steps: int, repeat: int) -> tuple[float, float, float, float] | str:
    """(wall s recording off, on, CPU s of all threads off, on) of the adaptive robust loop over ``steps`` steps,
    medians; or why not. The loop's timing includes the recorder's final send and close."""
    from mobman_mj import scenario as scn
    from mobman_mj.runner import run_scenario

    sc = scn.resolve(SCENARIO)
    dur = steps * (sc.timestep_s or 1e-3)
    off, on = [], []
    try:
        with tempfile.TemporaryDirectory(prefix="mobman-bench-") as tmp:
            run_scenario(sc, LOOP_CONTROLLER, duration_s=0.1, out_dir=Path(tmp) / "w", record=True, figures=False)
            for i in range(repeat):
                a = run_scenario(sc, LOOP_CONTROLLER, duration_s=dur, out_dir=Path(tmp) / f"off{i}", record=False,
                                 figures=False, keep_rows=False)  # fmt: skip
                b = run_scenario(sc, LOOP_CONTROLLER, duration_s=dur, out_dir=Path(tmp) / f"on{i}", record=True,
                                 figures=False, keep_rows=False)  # fmt: skip
                off.append((a.metrics["timing"]["wall_s"], a.metrics["timing"]["cpu_s"]))
                on.append((b.metrics["timing"]["wall_s"], b.metrics["timing"]["cpu_s"]))
    except Exception as exc:  # the recorder is optional here: say why it could not be measured
        return f"{type(exc).__name__}: {exc}"
    (w_off, c_off), (w_on, c_on) = np.median(off, axis=0), np.median(on, axis=0)
    return float(w_off), float(w_on), float(c_off), float(c_on)


_MEMORY_CHILD = """
import json, resource, sys
from mobman_mj import scenario as scn
from mobman_mj.runner import run_scenario
sc = scn.resolve(sys.argv[1])
run_scenario(sc, sys.argv[2], duration_s=0.05, record=False, figures=False, keep_rows=False, out_dir=None)
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
r = run_scenario(sc, sys.argv[2], duration_s=float(sys.argv[3]), record=False, figures=False, keep_rows=False,
                 out_dir=None)
after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(json.dumps({"before_kib": before, "peak_kib": after, "status": r.metrics["status"],
                  "simulated_s": r.metrics["run"]["simulated_s"], "wall_s": r.metrics["timing"]["wall_s"]}))
"""


def memory(duration_s: float) -> dict:
    """Peak RSS of a fresh process running MEMORY_CONTROLLER's loop for ``duration_s`` (recording off, no rows)."""
    out = subprocess.run(
        # -P: the installed package, never a source folder that happens to be the current one
        [sys.executable, "-P", "-c", _MEMORY_CHILD, SCENARIO, MEMORY_CONTROLLER, repr(duration_s)],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    if out.returncode != 0:
        raise RuntimeError(f"memory run of {duration_s:g} s failed: {out.stderr.strip()[-2000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def _ratio(x: float, ref: float) -> str:
    return f"{x / ref:7.2f}x"


def _verdict(value: float, target: float) -> str:
    return "ok" if value <= target else f"MISSED by {value / target:.2f}x"


def main(args: argparse.Namespace) -> int:
    from mobman_mj import controllers

    if args.sweep:  # issue 14: Dask's speed-up and overhead per run (mobman_mj/sweep/bench.py)
        from mobman_mj.sweep import bench as sweep_bench

        return sweep_bench.main(quick=args.quick)

    steps, repeat, long_s, short_s = args.steps, args.repeat, args.long_s, SHORT_S
    if args.quick:
        steps, repeat = min(steps, 300), 1
        long_s = min(long_s, 2.0)
        short_s = 0.5
    names = list(controllers.CONTROLLERS)
    print(f"mobman bench: scenario {SCENARIO}, {repeat} batch(es) of {steps} steps, median per step")
    print(f"machine: {platform.machine()} {platform.processor() or ''} ({os.cpu_count()} CPUs), "
          f"python {platform.python_version()}, mujoco {mujoco.__version__}")  # fmt: skip
    rows, info = pieces(steps, repeat, names)
    step_us = rows[0].us
    print(f"pieces at one state (t = {info['t']:.2f} s, {info['ncon']} contacts, lambda_h {info['lambda_h']:.2f} N):")
    print(f"  {'piece':<40} {'us/step':>9} {'x mj_step':>9}")
    for r in rows:
        print(f"  {r.name:<40} {r.us:9.2f} {_ratio(r.us, step_us)}")
    loop = loops(steps, repeat, names, info["raw_step_us"])
    by = {r.name: r.us for r in rows}
    base = by["Plant.measure_flat (loop's)"] + by["Reduction.evaluate"]
    print(f"closed loop, recording off, keep_rows=False, {steps} steps from the start ({steps * info['dt']:g} s):")
    print(f"  {'controller':<22} {'us/step':>9} {'x mj_step':>9} {'paired':>8} {'RTF':>7} {'rest us':>8}  status")
    for n, (us, rtf, st, paired, raw) in loop.items():
        rest = us - raw - base - by[f"{n}.compute"]
        print(f"  {n:<22} {us:9.2f} {_ratio(us, step_us)} {paired:7.2f}x {rtf:7.2f} {rest:8.2f}  {st}")
    print("  (x mj_step: against the raw mj_step above; paired: median of each run over a raw mj_step batch timed")
    print("  just before it; rest: loop - paired mj_step - measure_flat - evaluate - compute: reference, row,")
    print("  guards, apply, the Python between)")
    rec = recording(steps, repeat)
    if isinstance(rec, str):
        print(f"recording: not measured ({rec})")
        rec_ratio = None
    else:
        off, on, c_off, c_on = rec
        rec_ratio = on / off
        print(f"recording ({LOOP_CONTROLLER}, {steps} steps, final send and close included): wall off "
              f"{off * 1e6 / steps:.2f} us/step, on {on * 1e6 / steps:.2f} us/step, on/off {rec_ratio:.2f}; "
              f"CPU of all threads on/off {c_on / c_off:.2f}")  # fmt: skip
    mem = {}
    for dur in (short_s, long_s):
        mem[dur] = memory(dur)
    a, b = mem[short_s], mem[long_s]
    mem_ratio = b["peak_kib"] / a["peak_kib"]
    print(f"memory (peak RSS, ru_maxrss of a fresh process; {MEMORY_CONTROLLER}, recording off, keep_rows=False):")
    for dur, m in mem.items():
        rise = (m["peak_kib"] - m["before_kib"]) / 1024
        print(f"  {dur:g} s: peak {m['peak_kib'] / 1024:.1f} MiB, raised by the run {rise:.1f} MiB, "
              f"{m['status']} ({m['simulated_s']:g} s simulated in {m['wall_s']:.1f} s)")  # fmt: skip
    print(f"  {long_s:g} s / {short_s:g} s = {mem_ratio:.3f}")
    ar = loop[LOOP_CONTROLLER][3]
    print("targets (issue 6; not assertions):")
    print(f"  closed loop {LOOP_CONTROLLER} / mj_step (paired) = {ar:.2f}  (target <= {TARGET_LOOP:g}): "
          f"{_verdict(ar, TARGET_LOOP)}")  # fmt: skip
    if rec_ratio is None:
        print(f"  recording on / off: not measured  (target <= {TARGET_RECORDING:g})")
    else:
        print(f"  recording on / off = {rec_ratio:.2f}  (target <= {TARGET_RECORDING:g}): "
              f"{_verdict(rec_ratio, TARGET_RECORDING)}")  # fmt: skip
    print(f"  memory {long_s:g} s / {short_s:g} s = {mem_ratio:.3f}  (target <= {TARGET_MEMORY:g}): "
          f"{_verdict(mem_ratio, TARGET_MEMORY)}")  # fmt: skip
    return 0


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("--steps", type=argtypes.whole(1), default=3000,
                   help="calls per batch of each piece, and steps of each closed-loop run (default 3000)")  # fmt: skip
    p.add_argument("--repeat", type=argtypes.whole(1), default=5, help="batches; the median is printed (default 5)")
    p.add_argument("--long-s", type=argtypes.seconds, default=600.0, dest="long_s",
                   help=f"simulated seconds of the long memory run, against {SHORT_S:g} s (default 600)")  # fmt: skip
    p.add_argument("--sweep", action="store_true",
                   help="instead: a sweep on a local Dask cluster, the speed-up of 2 workers over 1 and the overhead "
                        "per run (mobman_mj/sweep/bench.py)")  # fmt: skip
    p.add_argument("--quick", action="store_true",
                   help="a short smoke run: 300 steps, one batch, memory of 2 s against 0.5 s")  # fmt: skip


def add_parser(sub) -> None:
    p = sub.add_parser(
        "bench",
        help="cost per step of each piece of the closed loop against a raw mj_step; recording; memory",
        description=__doc__.split("\n\n")[0],
    )
    configure(p)
    p.set_defaults(func=main)
