"""Scenario `fault_push`: a 10 N s push on the platform along y at t = 12 s.

Runs every controller the scenario file lists, headless, and writes each run's
metrics.json (with its faults list), recording.rrd and figures, the overlay figures and comparison.md
(default folder: out/fault_push). Options are those of `mobman compare`:

    python scenarios/fault_push.py [--out DIR] [--duration S] [--seed N] [--no-record] [--controllers a,b]
"""

import sys
from pathlib import Path

from mobman_mj.cli import main

if __name__ == "__main__":
    sys.exit(main(["compare", str(Path(__file__).with_suffix(".toml")), *sys.argv[1:]]))
