"""Closed loops against their robot's raw ``mj_step``, one JSON line, for comparing two installs (another engine
version, another commit) by running this script with each one's Python, alternated.

    python -P scripts/bench_pair.py [SCENARIO:LAW ...] [--steps N] [--repeat K]

Each pair is ``scenario_bench.scenario_loop`` (what ``mobman bench --scenario`` prints): the loop's wall time per
step (us, recording off), the raw ``mj_step`` (us, from a settled state) and their paired ratio. Default pairs:
paper with adaptive_robust and adaptive_robust_plus, tiago_table with adaptive_robust_plus.
"""

from __future__ import annotations

import argparse
import json

import mujoco

from mobman_mj.scenario_bench import scenario_loop

DEFAULT = ("paper:adaptive_robust", "paper:adaptive_robust_plus", "tiago_table:adaptive_robust_plus")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("pairs", nargs="*", default=list(DEFAULT), metavar="SCENARIO:LAW")
    p.add_argument("--steps", type=int, default=2000)
    p.add_argument("--repeat", type=int, default=5)
    args = p.parse_args()
    out: dict[str, object] = {"mujoco": mujoco.__version__}
    for pair in args.pairs:
        name, law = pair.split(":")
        r = scenario_loop(name, law, steps=args.steps, repeat=args.repeat)
        out[pair] = {"loop_us": round(r["loop_us"], 1), "raw_us": round(r["raw_us"], 2), "ratio": round(r["ratio"], 2)}
    print(json.dumps(out))


if __name__ == "__main__":
    main()
