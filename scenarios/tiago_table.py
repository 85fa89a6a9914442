"""Scenario `tiago_table`: TIAGo pressing 10 N on a table while driving, 30 % model error, base disturbance.

Runs every controller the scenario file lists, headless, and writes each run's
metrics.json, recording.rrd and figures, the overlay figures and comparison.md
(default folder: out/tiago_table). Needs the robots extra (example-robot-data). Options are those of
`mobman compare`:

    python scenarios/tiago_table.py [--out DIR] [--duration S] [--seed N] [--no-record] [--controllers a,b]
"""

import sys
from pathlib import Path

from mobman_mj.cli import main

if __name__ == "__main__":
    sys.exit(main(["compare", str(Path(__file__).with_suffix(".toml")), *sys.argv[1:]]))
