"""The closed loop's cost per piece against a raw mj_step, recording on/off, and memory (same as `mobman bench`).

python scripts/bench.py [--steps 3000] [--repeat 5] [--long-s 600] [--quick]
"""

from __future__ import annotations

import argparse
import sys

from mobman_mj import bench


def main() -> int:
    ap = argparse.ArgumentParser(description=bench.__doc__.split("\n\n")[0])
    bench.configure(ap)
    return bench.main(ap.parse_args())


if __name__ == "__main__":
    sys.exit(main())
