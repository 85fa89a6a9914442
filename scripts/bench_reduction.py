"""Cost of one Reduction.evaluate against one raw mj_step of the plant (target: ratio <= 1.5).

    python scripts/bench_reduction.py [--reps 2000] [--batches 9]

The plant is the paper scene (horizontal surface) in a realistic state: the tip on the
surface pressing with about 10 N, the platform driving and turning and the arm turning
(zeta' = (0.3 m/s, 0.2 rad/s, 0.3 rad/s)), settled for 0.2 s. Each mj_step batch starts
from that state again, so every timed step is a step of the same kind (seven contacts:
two wheels, four casters, the tip). Reduction.evaluate is timed at that state's measured
q and zeta'. Both are warmed up first (numba compiles, or loads its cache, on the first
call); the figure is the median over batches of the mean time per call; the batches of the two
alternate.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import mujoco
import numpy as np

from mobman_mj.dims import TWO_LINK
from mobman_mj.plant import Measurement, Plant
from mobman_mj.reduction import Reduction
from mobman_mj.reduction_checks import seed_scene

SCENE = Path(__file__).resolve().parent.parent / "models" / "scene_surface.xml"


def moving_contact_state(plant: Plant, red: Reduction) -> None:
    """Put the plant in contact, moving, with a torque balanced for 10 N at the start; settle 0.2 s."""
    q = np.array([0.0, 0.4, 0.3, 0.0, 0.0, 0.1, -0.5])
    q[6] = red.solve_dependent(q)
    zd = np.array([0.3, 0.2, 0.3])
    o = red.evaluate(q, zd)
    qd = np.empty(7)
    qd[1], qd[2], qd[5], qd[6] = o.xid
    qd[0] = -math.tan(q[2]) * qd[1]
    qd[3], qd[4] = o.v[3], o.v[4]
    o = red.evaluate(q, np.zeros(3))
    tau = o.B1inv @ (o.h1 - o.J1 * 10.0)
    plant.set_state(q, qd)
    plant.apply(tau)
    for _ in range(200):
        plant.step()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=2000, help="calls per batch")
    ap.add_argument("--batches", type=int, default=9, help="batches (the median is reported)")
    args = ap.parse_args()

    plant, red = seed_scene(SCENE)
    m, d = plant.model, plant.data
    moving_contact_state(plant, red)
    meas = Measurement.of(TWO_LINK)
    mujoco.mj_forward(m, d)
    plant.measure(meas)
    q = meas.q.copy()
    zd = meas.qd[[1, 2, 5]].copy()
    snapshot = (d.time, d.qpos.copy(), d.qvel.copy(), d.act.copy(), d.qacc_warmstart.copy(), d.ctrl.copy())

    def restore() -> None:
        d.time = snapshot[0]
        d.qpos[:], d.qvel[:], d.act[:], d.qacc_warmstart[:], d.ctrl[:] = snapshot[1:]

    # warm up both (numba, caches)
    for _ in range(200):
        red.evaluate(q, zd)
    restore()
    for _ in range(200):
        mujoco.mj_step(m, d)

    # interleaved batches, so that a change in the machine's load hits both alike
    step_batches, eval_batches = [], []
    for _ in range(args.batches):
        restore()
        t0 = time.perf_counter_ns()
        for _ in range(args.reps):
            mujoco.mj_step(m, d)
        step_batches.append((time.perf_counter_ns() - t0) / args.reps / 1e3)
        t0 = time.perf_counter_ns()
        for _ in range(args.reps):
            red.evaluate(q, zd)
        eval_batches.append((time.perf_counter_ns() - t0) / args.reps / 1e3)
    ncon_after = d.ncon
    restore()
    mujoco.mj_forward(m, d)
    ncon = d.ncon
    step_us = float(np.median(step_batches))
    eval_us = float(np.median(eval_batches))
    ratios = np.array(eval_batches) / np.array(step_batches)

    print(
        f"scene: {SCENE.name}, timestep {m.opt.timestep} s, contacts at the start of a batch {ncon} (end {ncon_after})"
    )
    print(f"state: tip on the surface, lambda_h {meas.lambda_h:.2f} N, zeta' = {np.array2string(zd, precision=3)}")
    print(f"{args.batches} batches x {args.reps} calls, median of the per-call mean:")
    print(f"  mj_step             {step_us:8.2f} us   (batches {min(step_batches):.2f} .. {max(step_batches):.2f})")
    print(f"  Reduction.evaluate  {eval_us:8.2f} us   (batches {min(eval_batches):.2f} .. {max(eval_batches):.2f})")
    print(f"  ratio evaluate / mj_step = {eval_us / step_us:.2f}   (target <= 1.5)")
    print(f"  ratio per batch: {ratios.min():.2f} .. {ratios.max():.2f}")


if __name__ == "__main__":
    main()
