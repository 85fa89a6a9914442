"""Print the paper scenario's figures for every law: tail RMS and max per coordinate, force error,
torque total variation, max torque, final estimates, and the cost per step.

    python scripts/paper_table.py [--duration 20]
"""

from __future__ import annotations

import argparse
import time

import mujoco
import numpy as np

from mobman_mj import controllers
from mobman_mj.dims import TWO_LINK
from mobman_mj.paper import SURFACE_SCENE, run_paper


def raw_step_us(n: int = 5000) -> float:
    m = mujoco.MjModel.from_xml_path(str(SURFACE_SCENE))
    d = mujoco.MjData(m)
    for _ in range(500):
        mujoco.mj_step(m, d)
    t = time.perf_counter()
    for _ in range(n):
        mujoco.mj_step(m, d)
    return (time.perf_counter() - t) / n * 1e6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=20.0, help="simulated seconds (default 20)")
    args = ap.parse_args()
    step_us = raw_step_us()
    print(f"raw mj_step: {step_us:.1f} us")
    hdr = (
        " | ".join(f"tail rms {z}" for z in TWO_LINK.zeta_names)
        + " | "
        + " | ".join(f"tail max {z}" for z in TWO_LINK.zeta_names)
    )
    print(
        f"| law | status | {hdr} | force tail mean (N) | force tail rms (N) | TV tau (N m/s) | max tau (N m) "
        f"| c_hat final | us/step (x mj_step) |"
    )
    print("|" + "---|" * 15)
    for name in controllers.CONTROLLERS:
        tr, _ = run_paper(name, duration_s=args.duration)
        tail = tr.t >= args.duration / 2
        e = tr.zeta - tr.zeta_d
        rms = np.sqrt((e[tail] ** 2).mean(axis=0)) if tail.any() else np.full(3, np.nan)
        mx = np.abs(e[tail]).max(axis=0) if tail.any() else np.full(3, np.nan)
        el = tr.e_lambda[tail]
        span = tr.t[-1] - tr.t[0] if tr.steps > 1 else np.nan
        tv = np.abs(np.diff(tr.tau, axis=0)).sum(axis=0) / span
        status = tr.status if tr.status == "completed" else f"aborted at {tr.t[-1]:.2f} s: {tr.reason}"
        c = "-" if np.isnan(tr.c_hat[-1]).all() else "[" + ", ".join(f"{x:.2f}" for x in tr.c_hat[-1]) + "]"
        us = tr.wall_s / tr.steps * 1e6
        cells = [*(f"{x:.4f}" for x in rms), *(f"{x:.4f}" for x in mx)]
        print(
            f"| {name} | {status} | {' | '.join(cells)} | {el.mean() if el.size else np.nan:.3f} | "
            f"{np.sqrt((el**2).mean()) if el.size else np.nan:.3f} | {', '.join(f'{x:.0f}' for x in tv)} | "
            f"{', '.join(f'{x:.1f}' for x in np.abs(tr.tau).max(axis=0))} | {c} | {us:.0f} ({us / step_us:.1f}x) |"
        )


if __name__ == "__main__":
    main()
