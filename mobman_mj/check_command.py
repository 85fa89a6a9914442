"""The ``mobman check`` subcommand's parser: the checks themselves (``mobman_mj.check``, with Pinocchio's and MuJoCo's
comparison code) are imported when the command runs, not by every ``mobman`` start."""

from __future__ import annotations

import argparse
from pathlib import Path

from mobman_mj import argtypes, resources
from mobman_mj.limits import MAX_CHECK_STATES

DEFAULT_MODEL = resources.SURFACE_SCENE  # (check.DEFAULT_MODEL, without importing the checks)


def _main(args: argparse.Namespace) -> int:
    from mobman_mj import check

    return check.main(args)


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``check`` subcommand to ``mobman``'s parser."""
    p = subparsers.add_parser(
        "check",
        help="check that MuJoCo and Pinocchio agree on a model",
        description=(
            "Build both engines from an MJCF file and compare M, bias, gravity, the tip's position and "
            "Jacobian, and Pinocchio's Coriolis matrix at random states. Exit status 0: all checks ok; "
            "1: a check failed; 2: bad input."
        ),
    )
    source = p.add_mutually_exclusive_group()
    source.add_argument("--model", type=Path, default=DEFAULT_MODEL, help=f"MJCF file (default {DEFAULT_MODEL})")
    source.add_argument(
        "--robot",
        default=None,
        help="a robot: a registered name (`mobman list --robots`, e.g. tiago) or a robot description file (TOML); "
        "prints its press configuration (solved from the table's height where the file leaves it out)",
    )
    source.add_argument(
        "--scenario",
        default=None,
        help="a scenario (shipped name or file): its robot's engines, and its reduction at the scenario's start "
        "against MuJoCo",
    )
    p.add_argument(
        "--states", type=argtypes.whole(1, MAX_CHECK_STATES), default=20,
        help=f"number of random states, 1 to {MAX_CHECK_STATES} (default 20; about 0.3 ms each)",
    )  # fmt: skip
    p.add_argument("--seed", type=argtypes.whole(0), default=0, help="random seed, >= 0 (default 0)")
    p.add_argument(
        "--generic",
        action="store_true",
        help="compare through the generic free-flyer/fixed-base map even for the testbed's robot",
    )
    p.add_argument(
        "--nominal-scale",
        type=float,
        default=1.0,
        help="multiply Pinocchio's masses and inertias by this factor (default 1); "
        "another value injects a known model error, so the checks must fail",
    )
    p.set_defaults(func=_main)
    return p
