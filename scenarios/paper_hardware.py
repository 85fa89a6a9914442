"""Scenario `paper_hardware`: paper scenario with geared DC motors, motor encoders and a filtered, delayed, noisy
F/T sensor.

Runs every controller the scenario file lists, headless, and writes each run's
metrics.json, recording.rrd and figures, the overlay figures and comparison.md
(default folder: out/paper_hardware). Options are those of `mobman compare`:

    python scenarios/paper.py [--out DIR] [--duration S] [--seed N] [--no-record] [--controllers a,b]
"""

import sys
from pathlib import Path

from mobman_mj.cli import main

if __name__ == "__main__":
    sys.exit(main(["compare", str(Path(__file__).with_suffix(".toml")), *sys.argv[1:]]))
