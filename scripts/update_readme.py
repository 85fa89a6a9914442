"""Put the paper comparison into the README: the table of out/paper/comparison.md between the README's
markers, and the overlay tracking figure as docs/paper_tracking.png. Run after `mobman compare paper`
(`make readme` does both), so that the README's numbers are produced by a command, never typed in.

    python scripts/update_readme.py [--out out/paper]
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BEGIN, END = "<!-- comparison:begin -->", "<!-- comparison:end -->"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=ROOT / "out" / "paper", help="the comparison's output folder")
    args = ap.parse_args()
    table = args.out / "comparison.md"
    if not table.is_file():
        print(f"update_readme: no {table}; run `mobman compare paper --out {args.out}` first", file=sys.stderr)
        return 2
    readme = ROOT / "README.md"
    text = readme.read_text()
    if BEGIN not in text or END not in text:
        print(f"update_readme: README.md lacks the markers {BEGIN} ... {END}", file=sys.stderr)
        return 2
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    readme.write_text(f"{head}{BEGIN}\n{table.read_text().strip()}\n{END}{tail}")
    shutil.copyfile(args.out / "figures" / "tracking.png", ROOT / "docs" / "paper_tracking.png")
    print(f"README.md table and docs/paper_tracking.png updated from {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
