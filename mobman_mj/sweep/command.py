"""``mobman sweep FILE``: run a sweep file on Dask and write results.parquet, summary.md and figures."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from mobman_mj import argtypes, limits, overrides
from mobman_mj.errors import InvalidParameterError
from mobman_mj.sweep import dry_run, spec

DEFAULT_OUT = Path("out") / "sweeps"


def main(args: argparse.Namespace) -> int:
    """Exit status (``cli.EXIT``): 0 when every run of the sweep has its row and none raised or was lost with its
    workers (an aborted run is a result like any other); 1 if some did (their rows say why) or runs are still
    missing (``--limit``); 2 bad input; 130 or 143 when interrupted by SIGINT or SIGTERM (every finished row
    written)."""
    _check_options(args)
    sweep = spec.resolve(args.sweep, extra=dict(args.overrides), max_runs=args.max_runs or limits.MAX_SWEEP_RUNS)
    if args.dry_run:
        return dry_run.report(sweep, workers=args.workers)
    from mobman_mj.sweep.execute import run_sweep

    out = args.out or DEFAULT_OUT / sweep.name
    if not args.quiet:
        where = args.scheduler or ("this process" if args.workers == 0 else
                                   f"a local cluster of {args.workers or 'one worker per core'}")  # fmt: skip
        print(f"sweep {sweep.name}: {len(sweep.runs)} runs ({len(sweep.controllers)} controllers, "
              f"{len(sweep.seeds)} seeds, {len(sweep.plants)} plants) on {where}; results in {out}/")  # fmt: skip
    outcome = run_sweep(sweep, out, workers=args.workers, scheduler=args.scheduler, resume=args.resume,
                        limit=args.limit, progress=not args.quiet, rows=args.rows,
                        warn=lambda w: print(f"mobman sweep: warning: {w}", file=sys.stderr))  # fmt: skip
    counts = outcome.counts
    missing = len(sweep.runs) - len(outcome.rows)
    if outcome.interrupted:
        print(f"interrupted: {len(outcome.rows)} of {len(sweep.runs)} runs are in {outcome.table}; "
              "rerun with --resume to run the rest", file=sys.stderr)  # fmt: skip
        return 128 + outcome.interrupted
    if not args.quiet:
        print(f"ran {outcome.ran} runs, {outcome.skipped} already in the table; "
              + ", ".join(f"{n} {s}" for s, n in sorted(counts.items()))
              + (f"; {missing} still missing (--resume runs them)" if missing else ""))  # fmt: skip
        print(f"table: {outcome.table}")
        if args.rows:
            from mobman_mj.sweep.execute import RUNS_DIR

            print(f"each run's metrics.json and rows.parquet: {out / RUNS_DIR}/<run_id>/")
        if "summary" in outcome.files:
            print(f"summary: {outcome.files['summary']}; figures: {outcome.files['summary'].parent / 'figures'}/")
    return 1 if missing or counts.get("error") or counts.get("failed") else 0


#: the options that do not apply with --dry-run (it runs nothing and writes nothing)
_NOT_DRY = {"scheduler": "--scheduler", "out": "--out", "resume": "--resume", "limit": "--limit", "rows": "--rows",
            "quiet": "--quiet"}  # fmt: skip


def _check_options(args: argparse.Namespace) -> None:
    """Refuse options that do not apply together (never ignore one)."""
    if args.scheduler and args.workers is not None:
        raise InvalidParameterError("--workers", args.workers, "does not apply with --scheduler (the cluster at "
                                    "that address has its own workers)")  # fmt: skip
    if args.dry_run:
        for attr, opt in _NOT_DRY.items():
            value = getattr(args, attr)
            if value not in (None, False):
                raise InvalidParameterError(opt, value if isinstance(value, (bool, int)) else str(value),
                                            "does not apply with --dry-run (it runs "
                                            "nothing and writes nothing)")  # fmt: skip


def add_parser(sub) -> None:
    names = ", ".join(spec.shipped())
    p = sub.add_parser(
        "sweep",
        help="run a sweep (grid, random samples, seeds) on Dask; write results.parquet, summary.md, figures",
        description="Run every point of a sweep file (TOML: the base scenario, [set], [grid], [random], "
        "controllers, seeds, plants; schema in mobman_mj/sweep/spec.py) on Dask distributed, writing one row per "
        "run to DIR/results.parquet as runs finish, then DIR/summary.md and DIR/figures/*.png. "
        f"Shipped sweeps: {names}.",
    )
    p.add_argument("sweep", metavar="NAME|FILE", help="a shipped sweep name or a sweep .toml file")
    p.add_argument("--workers", type=argtypes.whole(0), metavar="N",
                   help="worker processes of the local cluster, one thread each (default: one per core; 0: run "
                        "in this process without Dask)")  # fmt: skip
    p.add_argument(
        "--scheduler",
        type=argtypes.scheduler_address,
        metavar="ADDRESS",
        help="run on an existing Dask cluster, e.g. tcp://10.0.0.5:8786 (see `dask scheduler`)",
    )
    p.add_argument("--out", type=Path, metavar="DIR", help="output folder (default: out/sweeps/<name>)")
    p.add_argument(
        "--resume",
        action="store_true",
        help="run only the runs not already in DIR/results.parquet; finished rows stay as they are",
    )
    p.add_argument(
        "--limit",
        type=argtypes.whole(1),
        metavar="N",
        help="run at most N of the missing runs, then stop (--resume later runs the rest)",
    )
    p.add_argument("--set", action="append", type=overrides.assignment, default=[], dest="overrides",
                   metavar="KEY=VALUE",
                   help="override the base scenario by dotted key after the file's [set] (repeatable), e.g. "
                        "--set duration_s=5")  # fmt: skip
    p.add_argument("--rows", action="store_true",
                   help="also write each run's metrics.json and rows.parquet (every step) in DIR/runs/<run_id>/ "
                        "(a folder every worker can reach); results.parquet is the same either way")  # fmt: skip
    p.add_argument("--max-runs", type=argtypes.whole(1, limits.MAX_SWEEP_RUNS_CEILING), metavar="N",
                   help=f"refuse a sweep of more than N runs, counted before anything is expanded (default "
                        f"{limits.MAX_SWEEP_RUNS:,}; at most {limits.MAX_SWEEP_RUNS_CEILING:,})")  # fmt: skip
    p.add_argument("--dry-run", action="store_true",
                   help="run nothing: print the number of runs, the first points and an estimated time (from the "
                        "scenario's duration and the real-time factor of a measured 0.2 s run)")  # fmt: skip
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    p.set_defaults(func=main)
