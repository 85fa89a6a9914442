"""``mobman bench --scenario NAME``: the closed loop of a scenario against its own robot's raw ``mj_step``.

Both measured in the same run, in alternating batches (a change of the machine's load hits both alike):

* the raw ``mj_step`` of the scenario's plant, ``--steps`` calls from a settled state (the scenario's start after
  ``SETTLE_S`` of ``--controller``'s closed loop: tip on the surface, robot moving), each batch restarting there
  (``mj_setState``);
* the closed loop, ``runner.run_scenario`` of ``--controller`` over ``--steps`` steps from the scenario's start,
  recording and figures off, ``keep_rows=False`` (its ``timing.us_per_step``: the loop with its metrics sink);
* the loop's parts at the settled state, each timed alone: ``measure_flat``, ``Reduction.evaluate``, the law's
  ``compute``.

The ratio printed is the median over batches of each loop run over the raw batch timed just before it. The target
(issue 16: at most 3x) is printed beside it, not asserted.
"""

from __future__ import annotations

import functools
import time

import mujoco
import numpy as np

from mobman_mj.loop import run

SETTLE_S = 0.5
TARGET = 3.0


def _per_call_us(f, n: int) -> float:
    t0 = time.perf_counter_ns()
    for _ in range(n):
        f()
    return (time.perf_counter_ns() - t0) / n / 1e3


def scenario_loop(name: str, controller: str, *, steps: int, repeat: int) -> dict:
    """Measure (see the module docstring); returns the medians (us per step) and the paired ratio's."""
    from mobman_mj import measurement
    from mobman_mj import scenario as scn
    from mobman_mj.controllers.base import ControlInput
    from mobman_mj.runner import build, run_scenario

    sc = scn.resolve(name)
    setup = build(sc)
    plant, red = setup.plant, setup.reduction
    dims = red.dims
    law = scn.make_controller(sc, controller, dims, inertia=functools.partial(red.inertia_diagonal, setup.q0))
    reference = sc.reference.build()
    run(plant=plant, reduction=red, controller=law, reference=reference, q0=setup.q0, duration_s=SETTLE_S,
        disturbance=sc.disturbance.build(), keep_rows=False)  # fmt: skip
    m, d = plant.model, plant.data
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    state = np.empty(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, d, state, spec)
    mo, size = measurement.layout(dims)
    mb = np.zeros(size)
    plant.measure_flat(mb)
    q, qd = mb[mo["q"] : mo["q"] + dims.nq].copy(), mb[mo["qd"] : mo["qd"] + dims.nq].copy()
    inp = ControlInput(zeta=q[dims.zeta_q], zeta_dot=qd[dims.zeta_q], lambda_h=float(mb[mo["lambda_h"]]),
                       zeta_ref=np.zeros(dims.nz), zeta_ref_dot=np.zeros(dims.nz), zeta_ref_ddot=np.zeros(dims.nz),
                       q=q.copy(), q_dot=qd.copy(), t=SETTLE_S, dt=plant.timestep)  # fmt: skip
    inp.lambda_ref = reference.evaluate(SETTLE_S, inp.zeta_ref, inp.zeta_ref_dot, inp.zeta_ref_ddot)
    inp.red = red.evaluate(q, inp.zeta_dot)

    def raw() -> float:
        mujoco.mj_setState(m, d, state, spec)
        return _per_call_us(lambda: mujoco.mj_step(m, d), steps)

    def loop() -> float:
        r = run_scenario(sc, controller, duration_s=steps * plant.timestep, record=False, figures=False,
                         keep_rows=False)  # fmt: skip
        return float(r.metrics["timing"]["us_per_step"])

    parts = {
        "measure_flat": lambda: plant.measure_flat(mb),
        "Reduction.evaluate": lambda: red.evaluate(q, inp.zeta_dot),
        f"{controller}.compute": lambda: law.compute(inp),
    }
    raw()
    loop()  # warm: kernels loaded or compiled
    raws, loops, ratios = [], [], []
    part_us: dict[str, list[float]] = {k: [] for k in parts}
    for _ in range(repeat):
        raws.append(raw())
        loops.append(loop())
        ratios.append(loops[-1] / raws[-1])
        for k, f in parts.items():
            part_us[k].append(_per_call_us(f, steps))
    return {
        "scenario": sc.name, "controller": controller, "robot": sc.robot or "2-link", "nv": int(m.nv),
        "ncon": int(d.ncon), "nz": dims.nz, "raw_us": float(np.median(raws)), "loop_us": float(np.median(loops)),
        "ratio": float(np.median(ratios)), "ratios": ratios,
        "parts_us": {k: float(np.median(v)) for k, v in part_us.items()},
        # the loop less the raw mj_step and its timed parts: the reference, the row, the guards, the Python between
        "rest_us": float(np.median([lo - r - sum(v[i] for v in part_us.values())
                                    for i, (lo, r) in enumerate(zip(loops, raws, strict=True))])),
    }  # fmt: skip


def print_scenario_loop(r: dict) -> None:
    print(f"mobman bench --scenario {r['scenario']}: {r['controller']} on {r['robot']} (nv {r['nv']}, "
          f"{r['ncon']} contacts, zeta of {r['nz']}); median of {len(r['ratios'])} batches")  # fmt: skip
    print(f"  raw mj_step (settled state)       {r['raw_us']:8.2f} us")
    for k, us in r["parts_us"].items():
        print(f"  {k:<33} {us:8.2f} us  {us / r['raw_us']:5.2f}x mj_step")
    lo, hi = min(r["ratios"]), max(r["ratios"])
    print(f"  closed loop (recording off)       {r['loop_us']:8.2f} us  {r['loop_us'] / r['raw_us']:5.2f}x mj_step")
    print(f"  rest (loop - mj_step - the parts) {r['rest_us']:8.2f} us")
    verdict = "met" if r["ratio"] <= TARGET else "MISSED"
    print(f"  closed loop / mj_step, paired = {r['ratio']:.2f} ({lo:.2f}..{hi:.2f})  (target <= {TARGET:g}): {verdict}")
