"""Where the two worlds part: one law on a scenario in MuJoCo and in the seed's ideal world, overlaid.

    python scripts/worlds_figure.py [--scenario wall_friction] [--controller adaptive_robust_plus] [--out docs]

Writes <out>/worlds_<scenario>_<figure>.png for the force and tracking-error figures, and prints the key metrics
of both runs.
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
from pathlib import Path

from mobman_mj import scenario as scn
from mobman_mj.figures import write_figures
from mobman_mj.runner import run_scenario


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", default="wall_friction")
    ap.add_argument("--controller", default="adaptive_robust_plus")
    ap.add_argument("--out", type=Path, default=Path("docs"))
    args = ap.parse_args()
    sc = scn.resolve(args.scenario)
    runs = []
    for plant in ("mujoco", "ideal"):
        res = run_scenario(sc, args.controller, record=False, figures=False, plant=plant)
        m = res.metrics
        rms = ", ".join(f"{z} {v:.4f}" for z, v in m["tracking"]["tail_rms"].items() if v is not None)
        print(f"{plant}: {m['status']}; tail RMS {rms}; force tail RMS err {m['force']['tail_rms_error']}")
        runs.append((f"{args.controller} ({plant})", res.traj))
    args.out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        for p in write_figures(runs, out_dir=Path(tmp)):
            if p.stem in ("force", "tracking_error"):
                dst = args.out / f"worlds_{args.scenario}_{p.name}"
                shutil.copy(p, dst)
                print(f"wrote {dst}")


if __name__ == "__main__":
    main()
