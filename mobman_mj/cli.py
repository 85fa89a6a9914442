"""The ``mobman`` command line: one subcommand per module, each adding its own parser.

Each entry of ``SUBCOMMANDS`` is a function ``add(subparsers)`` that creates
subparsers and sets ``func`` on each (called with the parsed arguments,
returning the exit status). Add a new one there.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from mobman_mj import __version__, baseline, bench, check, commands
from mobman_mj.errors import MobmanError

SUBCOMMANDS = (check.add_parser, commands.add_parsers, baseline.add_parser, bench.add_parser)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="mobman", description="MuJoCo/Pinocchio testbed for motion/force control of wheeled mobile manipulators"
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for add in SUBCOMMANDS:
        add(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``mobman`` console script; returns the exit status (2 on bad input)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except MobmanError as exc:
        print(f"mobman {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
