"""The ``mobman replay`` subcommand: rerun a run from its saved scenario and law, and say whether it is identical."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from mobman_mj import argtypes

_WHY_WARN = "the code under test differs: the replay checks it"


def _replay(args: argparse.Namespace) -> int:
    from mobman_mj import replay

    found = replay.targets(args.run_dir, run_id=args.run, out=args.out)
    checks = [replay.check(t) for t in found]  # every target, before anything runs
    refused = [(t, c) for t, c in zip(found, checks, strict=True) if c.refuses]
    if refused and not args.force:
        raise replay.ReplayRefused("\n".join(replay.refusal(t, c) for t, c in refused))
    code = 0
    for t, c in zip(found, checks, strict=True):
        stop = getattr(args, "stop", None)
        if stop is not None and stop.requested:
            break
        for d in c.refuses:
            print(f"mobman replay: --force: {t.label}: replayed although {d.message}", file=sys.stderr)
        for d in c.warns:
            print(f"mobman replay: warning: {t.label}: {d.message} ({_WHY_WARN})", file=sys.stderr)
        for note in t.notes:
            print(f"mobman replay: note: {t.label}: {note}", file=sys.stderr)
        outcome = replay.replay(t, progress=not args.quiet, stop=stop)
        if outcome.identical:
            if not args.quiet:
                what = ", ".join(w for w, _ in outcome.compared)
                print(f"{t.label}: identical ({what}, bit for bit; the replay is in {t.out})")
            continue
        code = 1
        print(f"{t.label}: differs from its replay in {t.out}:")
        for what, d in outcome.compared:
            if d is not None:
                print(f"  against {what}:")
                print("\n".join(f"    {line}" for line in d.describe("recorded", "replay").splitlines()))
    return code


def add_parser(sub) -> None:
    p = sub.add_parser(
        "replay",
        help="rerun a run from its scenario.toml and law; print identical, or the first metric and row that differ",
        description="Rerun the run in RUN_DIR from its saved scenario.toml with the law its provenance names, into "
        "a folder of its own, and compare the rerun with the run: metrics.json, and rows.parquet row by row when "
        "the run wrote it. RUN_DIR may be a run's folder, a comparison's (every run in it is replayed) or, with "
        "--run, a sweep's. Refused (exit 2) when this environment differs from the recorded one in what the "
        "numbers follow: the mujoco, pin, numpy, numba or Python version, the law file's sha256, or the saved "
        "scenario's (an edited scenario.toml); another commit of mobman_mj is a warning. Exit status 0: "
        "identical; 1: different (the first metric and the first row are printed); 2: bad input or refused.",
    )
    p.add_argument("run_dir", type=Path, metavar="RUN_DIR", help="a run's, a comparison's or a sweep's output folder")
    p.add_argument(
        "--run", metavar="RUN_ID",
        help="the run of a sweep to replay (its run_id in RUN_DIR/results.parquet); only with a sweep's folder",
    )  # fmt: skip
    p.add_argument(
        "--out", type=argtypes.folder, metavar="DIR",
        help="the replay's output folder (default RUN_DIR/replay, a sweep's run RUN_DIR/replay/RUN_ID; a "
        "comparison's runs below it by controller); never the recorded run's folder",
    )  # fmt: skip
    p.add_argument("--force", action="store_true", help="replay even when a version, the law or the scenario differs")
    p.add_argument("--quiet", action="store_true", help="print nothing when identical")
    p.set_defaults(func=_replay, stoppable=True)
