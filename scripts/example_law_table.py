"""The example user law (examples/ndob_law.py) against the seed's adaptive robust law and adaptive_robust_plus on
the paper, payload and noisy scenarios: a Markdown table of tail RMS per coordinate, force error and status.

    python scripts/example_law_table.py
"""

from __future__ import annotations

from pathlib import Path

from mobman_mj import scenario as scn
from mobman_mj.dims import TWO_LINK
from mobman_mj.runner import run_scenario

EXAMPLE = f"{Path(__file__).resolve().parent.parent / 'examples' / 'ndob_law.py'}:NDOBComputedTorque"
LAWS = (EXAMPLE, "adaptive_robust", "adaptive_robust_plus")
SCENARIOS = ("paper", "payload", "noisy")


def main() -> None:
    print("| scenario | law | status | tail RMS y (m) | tail RMS theta (rad) | tail RMS theta1 (rad) "
          "| force tail RMS err (N) | max abs tau (N m) |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|")
    for name in SCENARIOS:
        sc = scn.resolve(name)
        for law in LAWS:
            m = run_scenario(sc, law, record=False, figures=False, keep_rows=False).metrics
            status = m["status"] if m["status"] == "completed" else f"aborted at {m['run']['simulated_s']:.2f} s"
            rms = m["tracking"]["tail_rms"]
            cells = [f"{rms[z]:.4f}" if rms[z] is not None else "-" for z in TWO_LINK.zeta_names]
            f = m["force"]["tail_rms_error"]
            force = f"{f:.3f}" if f is not None else "-"
            tau = ", ".join(f"{v:.1f}" for v in m["effort"]["max_abs_tau"].values())
            print(f"| {name} | {m['controller']} | {status} | {' | '.join(cells)} | {force} | {tau} |")


if __name__ == "__main__":
    main()
