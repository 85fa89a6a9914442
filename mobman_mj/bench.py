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
  raised the peak over what the process held before it started;
* start-up (issue 10): the wall and CPU time of ``mobman run paper --duration 0.1 --no-record --quiet`` with
  and without ``--no-figures``, each in a fresh process, warm (numba's cache filled) and cold (an empty
  ``NUMBA_CACHE_DIR``: every kernel compiled, as on a fresh install's first run); and the parts of that run
  path with recording and figures on (:func:`startup_parts`): interpreter start and exit, imports (numba's
  among them), the scenario file, building plant, nominal model, reduction and law, loading or compiling the
  kernels, the loop, metrics, recording, figures;
* memory on the user's path (issue 12): the peak RSS of a fresh process running ``mobman run`` with
  recording and figures on for ``--user-long-s`` against ``USER_SHORT_S``, what a recording costs per
  simulated second, and the recording with ``--scene-every SPARSE_SCENE_EVERY``.

Each figure is the median over ``--repeat`` batches (batches of the different pieces alternate, so
that a change in the machine's load hits them alike). The targets (issue 6) are printed next to the
figures; they are not assertions. ``mobman warmup`` (:func:`warmup`) compiles every kernel into numba's cache.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import resource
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
from mobman_mj.recording import POSE_EVERY

TARGET_LOOP = 2.3  # closed loop of every built-in law (recording off) / its paired raw mj_step (issue 23)
CEILING_LOOP = 2.6  # the same, the hard ceiling
#: issue 23: TIAGo's closed loop / its own raw mj_step, and its "rest" no larger than the 2-link robot's
TIAGO_SCENARIO, TIAGO_CONTROLLER, TARGET_TIAGO = "tiago_table", "adaptive_robust_plus", 3.0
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
    from mobman_mj.measurement import layout
    from mobman_mj.plant import Measurement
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
    mb = np.zeros(layout(red.dims)[1])
    zq = red.dims.zeta_q
    q, zd = meas.q.copy(), meas.qd[zq].copy()
    inp = ControlInput()
    inp.t = d.time
    inp.zeta[:] = q[zq]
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


def ideal_step(steps: int, repeat: int) -> float:
    """One step of the ideal plant (actuate + advance) on the paper scenario's robot, median us over batches."""
    from mobman_mj import scenario as scn
    from mobman_mj.runner import build

    setup = build(scn.resolve(SCENARIO), engine="ideal")
    plant = setup.plant
    zero, none = np.zeros(4), np.zeros(0)
    batches = []
    for _ in range(repeat):
        plant.reset(setup.q0, np.zeros(7))

        def one() -> None:
            plant.actuate(zero, none)
            plant.advance()

        batches.append(_time_calls(one, steps))
    return _median_us(batches, steps)[0]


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


# -- start-up: a short run's cost outside the simulation, in fresh processes -------------------------------------

#: the command whose start-up the targets are about (a warm start without figures at most TARGET_START_S)
START_ARGS = ("run", SCENARIO, "--duration", "0.1", "--no-record", "--quiet")
TARGET_START_S = 1.0
TARGET_FIGURES_S = 0.8
STARTUP_CONTROLLER = "adaptive_robust"  # the paper scenario's first law: what `mobman run paper` runs
PARTS = ("build", "kernels", "loop", "metrics", "recording", "figures")

_STARTUP_CHILD = """
import time
t0 = time.perf_counter()
import gc, json, sys, tempfile
from pathlib import Path
import numpy
t1 = time.perf_counter()
import numba
t_numba = time.perf_counter() - t1
import mobman_mj.cli  # what the mobman command imports first
from mobman_mj import scenario as scn
from mobman_mj.runner import run_scenario
gc.freeze()  # as `mobman run` does once it has imported (commands._imported)
t_imports = time.perf_counter() - t0
from mobman_mj import figures
fig_cpu = []
_write = figures.write_figures
def write_figures(*a, **kw):  # the PNGs' CPU time too (matplotlib's import happens in the first call)
    c = time.process_time()
    try:
        return _write(*a, **kw)
    finally:
        fig_cpu.append(time.process_time() - c)
figures.write_figures = write_figures
sc = scn.resolve(sys.argv[1])
t_scenario = time.perf_counter() - t0 - t_imports
out = Path(tempfile.mkdtemp(prefix="mobman-bench-start-"))
runs = []
for i in range(2):  # the second run in the same process: kernels loaded, modules imported
    timings = {}
    t1 = time.perf_counter()
    run_scenario(sc, sys.argv[2], duration_s=float(sys.argv[3]), out_dir=out / str(i), record=True, figures=True,
                 keep_rows=False, timings=timings)
    timings["wall"] = time.perf_counter() - t1
    runs.append(timings)
print(json.dumps({"imports": t_imports, "numba_import": t_numba, "scenario": t_scenario, "runs": runs,
                  "in_process": time.perf_counter() - t0, "figures_cpu": fig_cpu}))
"""


def _fresh_env(cold: bool, tmp: str) -> dict[str, str]:
    env = dict(os.environ)
    if cold:  # an empty numba cache: every kernel is compiled, as on a fresh install's first run
        env["NUMBA_CACHE_DIR"] = tempfile.mkdtemp(prefix="numba-cold-", dir=tmp)
    return env


def startup_parts(cold: bool, duration_s: float = 0.1) -> dict:
    """One fresh process running the ``mobman run`` path twice (recording and figures on), the parts of a start
    with one run in seconds, which add up to ``total``.

    imports: ``mobman_mj.cli`` and the runner (``numba import``: numba's share, not added); scenario: reading the
    scenario file; then the first run's parts from ``run_scenario(timings=...)``: kernels is its loop minus the
    second run's (numba loading, or with ``cold`` compiling, the kernels, and first-call costs), loop the second
    run's; rest: the first run's wall time not in its parts. python: the process's wall time minus what it
    measured itself (interpreter start and exit). total: the process's wall time less the second run's.
    """
    with tempfile.TemporaryDirectory(prefix="mobman-bench-") as tmp:
        t0 = time.perf_counter()
        out = subprocess.run(
            [sys.executable, "-P", "-c", _STARTUP_CHILD, SCENARIO, STARTUP_CONTROLLER, repr(duration_s)],
            capture_output=True, text=True, check=False, env=_fresh_env(cold, tmp),
        )  # fmt: skip
        wall = time.perf_counter() - t0
    if out.returncode != 0:
        raise RuntimeError(f"start-up run failed: {out.stderr.strip()[-2000:]}")
    doc = json.loads(out.stdout.strip().splitlines()[-1])
    first, second = doc["runs"]
    parts = {"python": wall - doc["in_process"], "imports": doc["imports"], "numba import": doc["numba_import"]}
    parts["scenario"] = doc["scenario"]
    parts.update(build=first["build"], kernels=first["loop"] - second["loop"], loop=second["loop"])
    parts.update({k: first[k] for k in ("metrics", "recording", "figures")})
    parts["rest"] = first["wall"] - sum(first[k] for k in ("build", "loop", "metrics", "recording", "figures"))
    parts["total"] = wall - second["wall"]
    parts["second run"] = second["wall"]
    parts["second run bare"] = second["wall"] - second["recording"] - second["figures"]
    parts["figures again"] = second["figures"]
    parts["figures cpu"], parts["figures again cpu"] = doc["figures_cpu"]
    return parts


def _mobman() -> list[str]:
    """The installed ``mobman`` command beside this interpreter, else the module."""
    script = Path(sys.executable).with_name("mobman")
    return [str(script)] if script.exists() else [sys.executable, "-P", "-m", "mobman_mj.cli"]


def _child_cpu_s() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def start_command(extra: tuple[str, ...], cold: bool) -> tuple[float, float, dict]:
    """(wall s, CPU s of all its threads, its metrics.json's timing) of ``mobman`` + START_ARGS + ``extra`` in a
    fresh process (exit 0)."""
    with tempfile.TemporaryDirectory(prefix="mobman-bench-") as tmp:
        argv = [*_mobman(), *START_ARGS, "--out", str(Path(tmp) / "out"), *extra]
        c0, t0 = _child_cpu_s(), time.perf_counter()
        out = subprocess.run(argv, capture_output=True, text=True, check=False, env=_fresh_env(cold, tmp))
        wall, cpu = time.perf_counter() - t0, _child_cpu_s() - c0
        if out.returncode != 0:
            raise RuntimeError(f"{' '.join(argv)} exited {out.returncode}: {out.stderr.strip()[-2000:]}")
        timing = json.loads((Path(tmp) / "out" / "metrics.json").read_text())["timing"]
    return wall, cpu, timing


# -- memory on the user's path: `mobman run` with recording and figures -------------------------------------------

USER_SHORT_S = 20.0
SPARSE_SCENE_EVERY = 100
_USER_MEMORY_CHILD = """
import json, resource, sys, tempfile
from pathlib import Path
from mobman_mj.cli import main
out = Path(tempfile.mkdtemp(prefix="mobman-bench-mem-"))
argv = ["run", sys.argv[1], "--controller", sys.argv[2], "--duration", sys.argv[3], "--out", str(out), "--quiet"]
if sys.argv[4] != "0":
    argv += ["--scene-every", sys.argv[4]]
rc = main(argv)
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
rrd = out / "recording.rrd"
m = json.loads((out / "metrics.json").read_text())
print(json.dumps({"rc": rc, "peak_kib": peak, "rrd_bytes": rrd.stat().st_size, "status": m["status"],
                  "simulated_s": m["run"]["simulated_s"], "figures": len(list((out / "figures").glob("*.png")))}))
"""


def user_memory(duration_s: float, scene_every: int = 0) -> dict:
    """Peak RSS of a fresh process running ``mobman run`` (MEMORY_CONTROLLER, recording and figures on) for
    ``duration_s``, and the recording's size; ``scene_every`` > 0 passes ``--scene-every``."""
    out = subprocess.run(
        [sys.executable, "-P", "-c", _USER_MEMORY_CHILD, SCENARIO, MEMORY_CONTROLLER, repr(duration_s),
         str(scene_every)],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    if out.returncode != 0:
        raise RuntimeError(f"user-path memory run of {duration_s:g} s failed: {out.stderr.strip()[-2000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def _ratio(x: float, ref: float) -> str:
    return f"{x / ref:7.2f}x"


def _verdict(value: float, target: float) -> str:
    return "ok" if value <= target else f"MISSED by {value / target:.2f}x"


SECTIONS = ("loop", "start-up", "user-memory")


def _sections(text: str) -> tuple[str, ...]:
    names = tuple(x.strip() for x in text.split(",") if x.strip())
    bad = [x for x in names if x not in SECTIONS]
    if not names or bad:
        raise argparse.ArgumentTypeError(f"must be sections from {', '.join(SECTIONS)}, got {text!r}")
    return names


def main(args: argparse.Namespace) -> int:
    if args.scenario is not None:  # issue 16: a scenario's closed loop against its own robot's mj_step
        from mobman_mj.scenario_bench import print_scenario_loop, scenario_loop

        steps, repeat = (min(args.steps, 300), 1) if args.quick else (args.steps, args.repeat)
        print_scenario_loop(scenario_loop(args.scenario, args.controller, steps=steps, repeat=repeat))
        return 0
    if args.gym:  # issue 24: the Gymnasium environment's cost per plant step against the closed loop's
        from mobman_mj.gym import bench as gym_bench

        return gym_bench.main(quick=args.quick)
    if args.sweep:  # issue 14: Dask's speed-up and overhead per run (mobman_mj/sweep/bench.py)
        from mobman_mj.sweep import bench as sweep_bench

        return sweep_bench.main(quick=args.quick)
    steps, repeat, long_s, short_s = args.steps, args.repeat, args.long_s, SHORT_S
    start_repeat, user_long_s, user_short_s = args.start_repeat, args.user_long_s, USER_SHORT_S
    if args.quick:
        steps, repeat = min(steps, 300), 1
        long_s = min(long_s, 2.0)
        short_s = 0.5
        start_repeat, user_long_s, user_short_s = 1, min(user_long_s, 2.0), 0.5
    print(f"mobman bench: scenario {SCENARIO}, {repeat} batch(es) of {steps} steps, median per step")
    print(f"machine: {platform.machine()} {platform.processor() or ''} ({os.cpu_count()} CPUs), "
          f"python {platform.python_version()}, mujoco {mujoco.__version__}; {_load()}")  # fmt: skip
    targets = []
    if "loop" in args.only:
        targets += ["targets (issues 6 and 23; not assertions):", *_loop_sections(steps, repeat, short_s, long_s)]
    late = []
    if "start-up" in args.only:
        start = startup(start_repeat, cold_commands=not args.quick)
        ws = start["no_figures_warm"]
        late.append(f"  warm start without figures ({start['no_figures_cmd']}) = {ws:.2f} s, CPU "
                    f"{start['no_figures_warm_cpu']:.2f} s  "
                    f"(target <= {TARGET_START_S:g} s): {_verdict(ws, TARGET_START_S)}")  # fmt: skip
        fw, fc = start["warm"]["figures"], start["warm"]["figures cpu"]
        late.append(f"  the six figures, first in a process (matplotlib's import included) = {fw:.2f} s, CPU "
                    f"{fc:.2f} s  (target <= {TARGET_FIGURES_S:g} s): {_verdict(fw, TARGET_FIGURES_S)}")  # fmt: skip
        fr = start["first_run"]
        if fr is None:
            late.append("  the first run's real-time factor without its compile: not measured (--quick)")
        else:
            late.append(f"  the first run after an install (an empty numba cache): compiled kernels in "
                        f"{fr.get('compile_s', 0.0):.1f} s, printed apart; its real-time factor without them "
                        f"{fr['real_time_factor']:.2f} (target: the compile not counted): "
                        f"{'ok' if fr.get('compile_s', 0.0) > 0 else 'MISSED (no compile measured)'}")  # fmt: skip
    if "user-memory" in args.only:
        user = user_path_memory(user_short_s, user_long_s)
        late.append(f"  memory on the user's path {user_long_s:g} s / {user_short_s:g} s = {user['ratio']:.3f}  "
                    f"(target <= {TARGET_MEMORY:g}): {_verdict(user['ratio'], TARGET_MEMORY)}")  # fmt: skip
    if late:
        targets += ["targets (issues 10, 12 and 23; not assertions):", *late]
    print("\n".join(targets))
    print(f"({_load()}: wall times carry the machine's other work; compare ratios and CPU times within one run)")
    return 0


def _load() -> str:
    try:
        one, five, _ = os.getloadavg()
    except OSError:
        return "load average unknown"
    return f"load average {one:.2f} (1 min), {five:.2f} (5 min) on {os.cpu_count()} CPUs"


def _loop_sections(steps: int, repeat: int, short_s: float, long_s: float) -> list[str]:
    """Print the pieces, the closed loops, the recording and the loop's memory; returns the target lines."""
    from mobman_mj import controllers

    names = list(controllers.CONTROLLERS)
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
    from mobman_mj.scenario_bench import print_scenario_loop, scenario_loop

    tiago = scenario_loop(TIAGO_SCENARIO, TIAGO_CONTROLLER, steps=steps, repeat=repeat)
    print_scenario_loop(tiago)
    two_rest = loop[TIAGO_CONTROLLER][0] - loop[TIAGO_CONTROLLER][4] - base - by[f"{TIAGO_CONTROLLER}.compute"]
    ideal_us = ideal_step(steps, repeat)
    print(f"ideal plant (mobman_mj/ideal.py, RK4 of the reduced dynamics, zero torque): {ideal_us:.2f} us/step "
          f"= {_ratio(ideal_us, step_us).strip()} mj_step")  # fmt: skip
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
    out = []
    for n, (*_, paired, _raw) in loop.items():
        out.append(f"  closed loop {n} / mj_step (paired) = {paired:.2f}  (target <= {TARGET_LOOP:g}, ceiling "
                   f"{CEILING_LOOP:g}): {_verdict(paired, TARGET_LOOP)}")  # fmt: skip
    ratio = tiago["ratio"]
    out.append(f"  TIAGo ({TIAGO_SCENARIO}, {TIAGO_CONTROLLER}) closed loop / its mj_step (paired) = {ratio:.2f}  "
               f"(target <= {TARGET_TIAGO:g}): {_verdict(ratio, TARGET_TIAGO)}")  # fmt: skip
    rest_verdict = "ok" if tiago["rest_us"] <= two_rest else f"MISSED by {tiago['rest_us'] - two_rest:.2f} us"
    out.append(f"  TIAGo's rest = {tiago['rest_us']:.2f} us, the 2-link robot's ({TIAGO_CONTROLLER}) "
               f"{two_rest:.2f} us  (target: no larger): {rest_verdict}")  # fmt: skip
    if rec_ratio is None:
        out.append(f"  recording on / off: not measured  (target <= {TARGET_RECORDING:g})")
    else:
        out.append(f"  recording on / off = {rec_ratio:.2f}  (target <= {TARGET_RECORDING:g}): "
                   f"{_verdict(rec_ratio, TARGET_RECORDING)}")  # fmt: skip
    out.append(f"  memory {long_s:g} s / {short_s:g} s = {mem_ratio:.3f}  (target <= {TARGET_MEMORY:g}): "
               f"{_verdict(mem_ratio, TARGET_MEMORY)}")  # fmt: skip
    return out


_PART_LABELS = {
    "python": "python start and exit",
    "imports": "imports (mobman_mj.cli, runner)",
    "numba import": "  of which numba's",
    "scenario": "scenario file",
    "build": "build: plant, nominal, reduction, law",
    "kernels": "kernels: numba load (warm) / compile (cold)",
    "loop": "the loop",
    "metrics": "metrics: sink, schema check, file",
    "recording": "recording: rerun import, file",
    "figures": "figures: matplotlib import, six PNGs",
    "rest": "rest of run_scenario",
    "total": "total (the process less its second run)",
}


def startup(repeat: int, cold_commands: bool = True) -> dict:
    """Print the start-up section: the target command warm and cold (cold only with ``cold_commands``), and the
    parts of the run path warm and cold; returns the figures the targets use."""
    nofig = ("--no-figures",)
    cmd = "mobman " + " ".join((*START_ARGS, *nofig))
    print(f"start-up, each in a fresh process (warm: numba's cache filled; cold: an empty NUMBA_CACHE_DIR, every "
          f"kernel compiled; warm figures are medians of {repeat}, cold of 1):")  # fmt: skip
    start_command((), cold=False)  # fills the cache (a no-op when it is full)
    rows = {}
    first_run = None  # the timing of a run in an empty cache: its compile apart from its real-time factor
    for label, extra in ((cmd, nofig), ("mobman " + " ".join(START_ARGS), ())):
        warm = np.median([start_command(extra, cold=False)[:2] for _ in range(repeat)], axis=0)
        cold = (math.nan, math.nan)
        if cold_commands:
            *cold, timing = start_command(extra, cold=True)
            first_run = first_run or timing
        rows[label] = (*warm, *cold)
    print(f"  {'command':<66} {'warm':>6} {'(CPU)':>7} {'cold':>6} {'(CPU)':>7}")
    for label, (warm, warm_cpu, cold, cold_cpu) in rows.items():
        print(f"  {label:<66} {warm:6.2f} {warm_cpu:7.2f} {cold:6.2f} {cold_cpu:7.2f}  s")
    if not cold_commands:
        print("  (--quick: the commands not measured cold; the parts below are)")
    print("  (CPU: user + system of all the process's threads; on a shared machine wall times carry its load)")
    warm_parts = [startup_parts(cold=False) for _ in range(repeat)]
    warm = {k: float(np.median([p[k] for p in warm_parts])) for k in warm_parts[0]}
    cold = startup_parts(cold=True)
    print(f"  parts of `mobman run` with recording and figures ({STARTUP_CONTROLLER}, 0.1 s = 100 steps), s:")
    print(f"    {'part':<46} {'warm':>7} {'cold':>7}")
    for k, label in _PART_LABELS.items():
        print(f"    {label:<46} {warm[k]:7.3f} {cold[k]:7.3f}")
    again, fig_again = warm["second run"], warm["figures again"]
    print(f"    (a second run in the same process: {again:.3f} s, its figures {fig_again:.3f} s, without its "
          f"recording and figures {warm['second run bare']:.3f} s; kernels = the first run's loop minus the "
          f"second's)")  # fmt: skip
    print(f"    the six PNGs' CPU time (write_figures): {warm['figures cpu']:.3f} s first in the process, "
          f"{warm['figures again cpu']:.3f} s in the second run")  # fmt: skip
    compile_s = cold["kernels"] - warm["kernels"]
    print(f"  a cold start costs {cold['total'] - warm['total']:.1f} s more than a warm one, {compile_s:.1f} s of it "
          f"compiling this law's kernels and the loop's into numba's cache, once per install (`mobman warmup` "
          f"compiles every law's); numba's part of a warm start: its import {warm['numba import']:.2f} s and "
          f"loading the kernels {warm['kernels']:.2f} s (numba {_numba_version()})")  # fmt: skip
    return {"no_figures_cmd": cmd, "no_figures_warm": rows[cmd][0], "no_figures_warm_cpu": rows[cmd][1], "warm": warm,
            "cold": cold, "first_run": first_run}  # fmt: skip


def _numba_version() -> str:
    import numba

    return numba.__version__


def user_path_memory(short_s: float, long_s: float) -> dict:
    """Print the user's-path memory section (``mobman run``, recording and figures on); returns the ratio."""
    a, b = user_memory(short_s), user_memory(long_s)
    ratio = b["peak_kib"] / a["peak_kib"]
    print(f"memory on the user's path (`mobman run {SCENARIO} --controller {MEMORY_CONTROLLER}`, recording and figures "
          f"on; peak RSS of a fresh process):")  # fmt: skip
    for dur, m in ((short_s, a), (long_s, b)):
        print(f"  {dur:g} s: peak {m['peak_kib'] / 1024:.1f} MiB, recording {m['rrd_bytes'] / 1e6:.1f} MB, "
              f"{m['figures']} figures, {m['status']} ({m['simulated_s']:g} s simulated)")  # fmt: skip
    span = long_s - short_s
    per_s = (b["peak_kib"] - a["peak_kib"]) / 1024 / span
    rec_s = (b["rrd_bytes"] - a["rrd_bytes"]) / 1e6 / span
    print(f"  {long_s:g} s / {short_s:g} s = {ratio:.3f}; peak memory {per_s:+.3f} MiB per simulated s; the recording "
          f"{rec_s:.3f} MB per simulated s")  # fmt: skip
    sparse = user_memory(short_s, scene_every=SPARSE_SCENE_EVERY)
    print(f"  with --scene-every {SPARSE_SCENE_EVERY} (the 3D scene every {SPARSE_SCENE_EVERY} steps, not every "
          f"{POSE_EVERY}): the {short_s:g} s recording {sparse['rrd_bytes'] / 1e6:.3f} MB against "
          f"{a['rrd_bytes'] / 1e6:.3f} MB, peak {sparse['peak_kib'] / 1024:.1f} MiB")  # fmt: skip
    return {"ratio": ratio}


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("--steps", type=argtypes.whole(1), default=3000,
                   help="calls per batch of each piece, and steps of each closed-loop run (default 3000)")  # fmt: skip
    p.add_argument("--repeat", type=argtypes.whole(1), default=5, help="batches; the median is printed (default 5)")
    p.add_argument("--long-s", type=argtypes.seconds, default=600.0, dest="long_s",
                   help=f"simulated seconds of the long memory run, against {SHORT_S:g} s (default 600)")  # fmt: skip
    p.add_argument("--sweep", action="store_true",
                   help="instead: a sweep on a local Dask cluster, the speed-up of 2 workers over 1 and the overhead "
                        "per run (mobman_mj/sweep/bench.py)")  # fmt: skip
    p.add_argument("--gym", action="store_true",
                   help="instead: the Gymnasium environment's cost per plant step against the closed loop's own "
                        "(mobman_mj/gym/bench.py; needs the gym extra)")  # fmt: skip
    p.add_argument("--scenario", default=None,
                   help="instead: that scenario's closed loop against its robot's raw mj_step "
                        "(mobman_mj/scenario_bench.py), e.g. tiago_table")  # fmt: skip
    p.add_argument(
        "--controller",
        default="adaptive_robust_plus",
        help="the law of --scenario's closed loop (default adaptive_robust_plus)",
    )
    p.add_argument("--start-repeat", type=argtypes.whole(1), default=5, dest="start_repeat",
                   help="fresh processes per warm start-up figure; the median is printed (default 5)")  # fmt: skip
    p.add_argument("--user-long-s", type=argtypes.seconds, default=300.0, dest="user_long_s",
                   help=f"simulated seconds of the long `mobman run` memory run, against {USER_SHORT_S:g} s "
                   "(default 300)")  # fmt: skip
    p.add_argument("--only", type=_sections, default=SECTIONS, metavar="A,B",
                   help=f"the sections to run, of {', '.join(SECTIONS)} (default all): loop = the pieces, the closed "
                   "loops, the recording and the loop's memory")  # fmt: skip
    p.add_argument("--quick", action="store_true",
                   help="a short smoke run: 300 steps, one batch, memory of 2 s against 0.5 s, "
                   "one start-up each")  # fmt: skip


WARMUP_STEPS = 10


def warmup(args: argparse.Namespace) -> int:
    """Compile every kernel a run uses into numba's cache: each shipped scenario with each law for WARMUP_STEPS
    steps, no outputs. A fresh install's first run otherwise compiles its kernels itself (`mobman bench`: cold
    start); afterwards each start only loads them."""
    from numba.core import config

    from mobman_mj import controllers
    from mobman_mj import scenario as scn
    from mobman_mj.runner import run_scenario

    t0 = time.perf_counter()
    n = 0
    for name, path in scn.shipped().items():
        sc = scn.load(path)
        for law in controllers.CONTROLLERS:
            run_scenario(sc, law, duration_s=WARMUP_STEPS * (sc.timestep_s or 1e-3), record=False, figures=False,
                         keep_rows=False)  # fmt: skip
            n += 1
            if not args.quiet:
                print(f"  {name} / {law}: {time.perf_counter() - t0:.1f} s", flush=True)
    where = config.CACHE_DIR or "beside the installed modules (__pycache__), else numba's user cache folder"
    if not args.quiet:
        print(f"kernels of {n} runs compiled or loaded in {time.perf_counter() - t0:.1f} s; numba's cache: {where}")
    return 0


def add_parser(sub) -> None:
    p = sub.add_parser(
        "bench",
        help="cost per step of each piece of the closed loop against a raw mj_step; recording; memory; start-up",
        description=__doc__.split("\n\n")[0],
    )
    configure(p)
    p.set_defaults(func=main)
    p = sub.add_parser(
        "warmup",
        help="compile every kernel into numba's cache now (else a fresh install's first run does, once)",
        description=warmup.__doc__,
    )
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    p.set_defaults(func=warmup)
