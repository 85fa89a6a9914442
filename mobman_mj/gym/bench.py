"""``mobman bench --gym``: the environment's cost per plant step against the closed loop's own, in one process.

Each batch times, one after the other on the same scenario, law and seed:

* the closed loop: an episode's run (``episode.Episode``, built as the environment builds it: the same sinks)
  stepped in one call, ``ClosedLoop.step(total_steps)``, no residual;
* the environment: ``reset`` then ``step`` with a zero action until the episode ends (``control_period_s``
  0.01 s: the residual added at every plant step, the observation, the reward, the info; the last step's
  metrics document included).

Building is outside both timings; the times are the process's CPU time (``time.process_time``: on a loaded
machine the wall time mostly measures the other processes). The ratio is the median over the batches of
(environment / closed loop) per plant step (and, less moved by the machine's other work, the ratio of the fastest
batches); the target (issue 24) is at most ``TARGET_RATIO``, printed beside it, not asserted.
"""

from __future__ import annotations

import statistics
import time

import numpy as np

TARGET_RATIO = 1.3
SCENARIO = "paper"
LAW = "adaptive_robust_plus"
PERIOD_S = 0.01


def overhead(*, duration_s: float = 2.0, repeat: int = 5, scenario: str = SCENARIO, law: str = LAW) -> dict:
    """us per plant step of the closed loop and of the environment (medians), and the median ratio."""
    from mobman_mj.gym import make

    env = make(scenario, law=law, duration_s=duration_s, control_period_s=PERIOD_S).unwrapped
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    loop_us, env_us, ratios = [], [], []
    for b in range(repeat + 1):  # the first batch warms up (kernels loaded, caches filled)
        ep = env.new_episode(env.base, 0, None)
        t0 = time.process_time()
        ep.loop.step(ep.loop.total_steps)
        ep.close()
        t_loop = time.process_time() - t0
        n_loop = ep.metrics()["run"]["steps"]
        env.reset(seed=0)
        t0 = time.process_time()
        while True:
            _, _, term, trunc, info = env.step(zero)
            if term or trunc:
                break
        t_env = time.process_time() - t0
        n_env = info["metrics"]["run"]["steps"]
        if b == 0:
            continue
        loop_us.append(t_loop / n_loop * 1e6)
        env_us.append(t_env / n_env * 1e6)
        ratios.append(env_us[-1] / loop_us[-1])
    env.close()
    return {
        "scenario": scenario, "law": law, "duration_s": duration_s, "steps": n_env, "substeps": env.substeps,
        "loop_us": statistics.median(loop_us), "env_us": statistics.median(env_us),
        "ratio": statistics.median(ratios), "ratio_of_minima": min(env_us) / min(loop_us), "repeat": repeat,
    }  # fmt: skip


def main(quick: bool = False) -> int:
    r = overhead(duration_s=0.5 if quick else 2.0, repeat=1 if quick else 9)
    print(f"mobman bench --gym: scenario {r['scenario']}, law {r['law']}, {r['repeat']} batch(es) of {r['steps']} "
          f"plant steps, environment step {PERIOD_S:g} s = {r['substeps']} plant steps, zero action")  # fmt: skip
    print(f"  closed loop (ClosedLoop.step of the whole run):   {r['loop_us']:8.2f} us CPU per plant step")
    print(f"  environment (step with a zero action to the end): {r['env_us']:8.2f} us CPU per plant step")
    verdict = "ok" if r["ratio"] <= TARGET_RATIO else f"MISSED by {r['ratio'] / TARGET_RATIO:.2f}x"
    print(f"  environment / closed loop = {r['ratio']:.3f}  (target <= {TARGET_RATIO:g}): {verdict}")
    print(
        f"  (the ratio of the fastest batches: {r['ratio_of_minima']:.3f}; CPU times, batches alternated in one "
        "process: on a loaded machine the median moves by about 0.1 between runs)"
    )
    return 0
