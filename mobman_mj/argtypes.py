"""argparse types shared by the ``mobman`` subcommands; each rejects bad text with a message saying what it must be."""

from __future__ import annotations

import argparse
import math
import re
from collections.abc import Callable
from pathlib import Path


def seconds(text: str) -> float:
    """A positive, finite number of seconds."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number of seconds, got {text!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"must be > 0 s, got {text!r}")
    return v


def whole(minimum: int, maximum: int | None = None) -> Callable[[str], int]:
    """A whole number >= ``minimum`` (and <= ``maximum``, if given)."""
    span = f">= {minimum}" if maximum is None else f"from {minimum} to {maximum}"

    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be a whole number {span}, got {text!r}") from None
        if v < minimum or (maximum is not None and v > maximum):
            raise argparse.ArgumentTypeError(f"must be {span}, got {text!r}")
        return v

    parse.__name__ = f"whole number {span}"
    return parse


def name(text: str) -> str:
    """A non-empty name (a controller's, a scenario's)."""
    if not text.strip():
        raise argparse.ArgumentTypeError("must be a name, got an empty string")
    return text.strip()


def names(kind: str) -> Callable[[str], list[str]]:
    """Comma-separated names of ``kind``s, at least one, none empty, none twice (``a,b,c``)."""

    def parse(text: str) -> list[str]:
        out = [n.strip() for n in text.split(",")]
        if not any(out):
            raise argparse.ArgumentTypeError(f"must name at least one {kind}, got {text!r}")
        if not all(out):
            raise argparse.ArgumentTypeError(f"has an empty {kind} name: {text!r}")
        twice = sorted({n for n in out if out.count(n) > 1})
        if twice:
            raise argparse.ArgumentTypeError(f"names the {kind} {', '.join(twice)} twice: {text!r}")
        return out

    parse.__name__ = f"comma-separated {kind} names"
    return parse


def folder(text: str) -> Path:
    """A folder path; the empty string (which would mean the current folder) is refused."""
    if not text.strip():
        raise argparse.ArgumentTypeError("must be a folder path, got an empty string")
    return Path(text)


def seed(text: str) -> int:
    """A seed: a whole number in 0 .. 2^63 - 1 (what NumPy's generator and the sweep table's int64 column take)."""
    from mobman_mj.limits import MAX_SEED

    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a whole number in 0 .. 2^63 - 1, got {text!r}") from None
    if not 0 <= v <= MAX_SEED:
        raise argparse.ArgumentTypeError(f"must be in 0 .. 2^63 - 1 ({MAX_SEED}), got {text!r}")
    return v


seed.__name__ = "seed"

_SCHEMES = ("tcp", "tls", "ucx", "inproc", "ws", "wss")
_ADDRESS = re.compile(rf"^(?:(?:{'|'.join(_SCHEMES)})://)?(?:\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.\-]+)(?::(\d{{1,5}}))?$")


def scheduler_address(text: str) -> str:
    """A Dask scheduler's address: ``[tcp|tls|ucx|inproc|ws|wss://]host[:port]`` (e.g. ``tcp://10.0.0.5:8786``)."""
    m = _ADDRESS.match(text.strip())
    if not m or (m.group(1) is not None and not 0 < int(m.group(1)) < 65536):
        raise argparse.ArgumentTypeError(
            f"must be a scheduler address such as tcp://10.0.0.5:8786 ({'|'.join(_SCHEMES)}://host:port), got {text!r}"
        )
    return text.strip()


scheduler_address.__name__ = "scheduler address"
