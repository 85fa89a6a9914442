"""The ``mobman`` command line: one subcommand per module, each adding its own parser.

Each entry of ``SUBCOMMANDS`` is a function ``add(subparsers)`` that creates
subparsers and sets ``func`` on each (called with the parsed arguments,
returning the exit status). Add a new one there.

Exit status, the same for every subcommand (``EXIT``):

- 0: completed;
- 1: a run aborted on a guard, or on a user's law failing (``errors.UserLawError``: it raised, returned the wrong
  thing or called sys.exit; the message names its file and line) (``mobman check``, ``mobman baseline``: a check
  failed, a metric moved; ``mobman diff``, ``mobman replay``: the runs differ);
- 2: bad input of any kind: the command line, a scenario, a model, an output folder (a message naming it);
- 130, 143: interrupted by SIGINT (Ctrl-C) or SIGTERM; the run going on ends at its next step and writes
  its outputs (status "interrupted");
- 3: an internal error of the project's own (a bug: please report it with the traceback that ``--debug``
  prints); never a user's law's.

Nothing a user can cause prints a traceback; ``--debug`` (before or after the subcommand) shows it.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import traceback
from collections.abc import Sequence

from mobman_mj import __version__, baseline, bench, check_command, commands, provenance, replay_command, rows_commands
from mobman_mj.errors import MobmanError, UserLawError
from mobman_mj.stop import StopRequest, stop_on_signals
from mobman_mj.sweep import command as sweep_command

SUBCOMMANDS = (
    check_command.add_parser, commands.add_parsers, baseline.add_parser, bench.add_parser, sweep_command.add_parser,
    rows_commands.add_parsers, replay_command.add_parser,
)  # fmt: skip

#: exit statuses by meaning (130 and 143 are 128 + SIGINT, SIGTERM: ``stop.StopRequest.exit_status``)
EXIT = {"completed": 0, "aborted": 1, "bad_input": 2, "internal_error": 3, "sigint": 130, "sigterm": 143}

_DEBUG_HELP = "show the traceback of an error"


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="mobman",
        description="MuJoCo/Pinocchio testbed for motion/force control of wheeled mobile manipulators. "
        "Exit status: 0 completed, 1 a run aborted (or a check failed), 2 bad input, 130/143 interrupted.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    parser.add_argument("--debug", action="store_true", help=_DEBUG_HELP)
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for add in SUBCOMMANDS:
        add(subparsers)
    for sub in subparsers.choices.values():  # also after the subcommand; SUPPRESS keeps the top level's value
        sub.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help=_DEBUG_HELP)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``mobman`` console script; returns the exit status (see ``EXIT``)."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # a bad command line (2, after argparse's usage message), --help, --version (0)
        return exc.code if isinstance(exc.code, int) else EXIT["bad_input"]
    stop = StopRequest()
    args.stop = stop
    prog = f"mobman {args.command}"
    # a command that passes ``args.stop`` to its runs sets ``stoppable``: SIGINT and SIGTERM end its run at the next
    # step; elsewhere Ctrl-C raises KeyboardInterrupt at once (and SIGTERM keeps its default action)
    handlers = stop_on_signals(stop) if getattr(args, "stoppable", False) else contextlib.nullcontext()
    # the command line a run records in its provenance: as run, or as given to main() ("mobman" before it)
    command_line = sys.argv if argv is None else ["mobman", *argv]
    try:
        with handlers, provenance.cli_command(command_line):
            code = int(args.func(args))
    except KeyboardInterrupt:  # a second signal, or one where no handler is installed
        if args.debug:
            traceback.print_exc()
        print(f"{prog}: interrupted", file=sys.stderr)
        return stop.exit_status
    except UserLawError as exc:  # a user's law failed outside a run (a run ends as aborted on it instead)
        if args.debug:
            traceback.print_exception(exc.__cause__ or exc)
        print(f"{prog}: the law failed: {exc}", file=sys.stderr)
        return EXIT["aborted"]
    except (MobmanError, OSError) as exc:  # bad input; OSError: a file or folder that cannot be read or written
        if args.debug:
            traceback.print_exc()
        print(f"{prog}: error: {_describe(exc)}", file=sys.stderr)
        return EXIT["bad_input"]
    except Exception as exc:
        if args.debug:
            traceback.print_exc()
        print(
            f"{prog}: internal error: {type(exc).__name__}: {exc}\n"
            "(a bug: please report it with the traceback that `--debug` prints)",
            file=sys.stderr,
        )
        return EXIT["internal_error"]
    if stop.requested:
        print(f"{prog}: {stop.reason}; the outputs of what ran are written", file=sys.stderr)
        return stop.exit_status
    return code


def _describe(exc: BaseException) -> str:
    if isinstance(exc, OSError) and not isinstance(exc, MobmanError) and exc.filename is not None:
        return f"{exc.filename}: {exc.strerror or exc}"
    return str(exc)


if __name__ == "__main__":
    sys.exit(main())
