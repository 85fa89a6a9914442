"""The ``mobman export`` and ``mobman diff`` subcommands: a run's rows as another file; two runs compared."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from mobman_mj.rows import EXPORT_FORMATS
from mobman_mj.rundiff import IGNORED_METRICS


def _rtol(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number >= 0, got {text!r}") from None
    if not (math.isfinite(v) and v >= 0):
        raise argparse.ArgumentTypeError(f"must be a finite number >= 0, got {text!r}")
    return v


def _export(args: argparse.Namespace) -> int:
    from mobman_mj.rows import export

    path = export(args.run_dir, args.format, args.out)
    if not args.quiet:
        print(f"rows of {args.run_dir} written to {path}")
    return 0


def _diff(args: argparse.Namespace) -> int:
    from mobman_mj.rundiff import compare_runs

    d = compare_runs(args.a, args.b, rtol=args.rtol)
    how = "bit for bit" if args.rtol == 0 else f"within rtol {args.rtol:g}"
    if d is None:
        if not args.quiet:
            print(f"{args.a} and {args.b}: metrics and rows equal {how}")
        return 0
    print(f"{args.a} and {args.b} differ ({how}):\n{d.describe()}")
    return 1


def add_parsers(sub) -> None:
    p = sub.add_parser(
        "export",
        help="convert a run's rows.parquet to CSV (or copy it as Parquet)",
        description="Write the rows of the run in RUN_DIR (its rows.parquet, written by `mobman run --rows`) as "
        "CSV (default RUN_DIR/rows.csv) or Parquet (--out needed). Exit status 0: written; 2: no rows.parquet "
        "there, or another bad input.",
    )
    p.add_argument("run_dir", type=Path, metavar="RUN_DIR", help="a run's output folder holding rows.parquet")
    p.add_argument("--format", required=True, choices=sorted(EXPORT_FORMATS), help="the file format to write")
    p.add_argument("--out", type=Path, metavar="FILE", help="the file to write (default: RUN_DIR/rows.csv for csv)")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    p.set_defaults(func=_export)

    p = sub.add_parser(
        "diff",
        help="compare two runs' metrics.json and rows.parquet; print the first difference",
        description="Compare the runs in folders A and B: their metrics.json (leaving out the machine's and the "
        "clock's keys: " + ", ".join(IGNORED_METRICS) + ") and their rows.parquet, bit for bit unless --rtol. "
        "NaN equals NaN. Exit status 0: equal; 1: different (the first metric and the first row that differ "
        "are printed); 2: a missing folder or file, or runs of different robots.",
    )
    p.add_argument("a", type=Path, metavar="A", help="a run's output folder (metrics.json, rows.parquet)")
    p.add_argument("b", type=Path, metavar="B", help="the other run's output folder")
    p.add_argument(
        "--rtol", type=_rtol, default=0.0, metavar="R",
        help="relative tolerance: |a - b| <= R max(|a|, |b|) is equal (default 0: bit for bit)",
    )  # fmt: skip
    p.add_argument("--quiet", action="store_true", help="print nothing when equal")
    p.set_defaults(func=_diff)
