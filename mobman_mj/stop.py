"""Stopping a run from outside: a flag the loop reads once per step, and the signal handlers that raise it.

``loop.run(..., stop=StopRequest())`` ends the run at the start of the next step once ``stop.requested``
is true, with status "interrupted" and ``stop.reason`` as the reason; every sink then ends as after an
abort (metrics, figures of what ran, the recording's footer). Nothing is thrown from a signal handler, so
no half-finished step or sink write is left behind.

``stop_on_signals(stop)`` installs handlers for SIGINT and SIGTERM that set the flag (the first signal)
and restores the previous handlers on exit. A second signal raises ``KeyboardInterrupt`` (to get out of a
step that does not end). Signal handlers can only be set from the main thread; elsewhere (a worker thread
of a sweep) the context does nothing and the caller's own ``stop`` still works.

Exit status of an interrupted command: 128 + the signal's number (``StopRequest.exit_status``): 130 for
SIGINT (Ctrl-C), 143 for SIGTERM.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator
from dataclasses import dataclass

SIGNALS = (signal.SIGINT, signal.SIGTERM)


@dataclass
class StopRequest:
    """``requested``: whether the run should stop at the next step; ``reason``: why (for metrics.json);
    ``signum``: the signal that asked for it (0 if none)."""

    requested: bool = False
    reason: str = ""
    signum: int = 0

    def request(self, reason: str, signum: int = 0) -> None:
        self.reason, self.signum = reason, signum
        self.requested = True  # last: a reader that sees the flag sees the reason

    @property
    def exit_status(self) -> int:
        """128 + the signal's number (130 for SIGINT, 143 for SIGTERM); 130 if no signal asked."""
        return 128 + (self.signum or int(signal.SIGINT))


@contextlib.contextmanager
def stop_on_signals(stop: StopRequest, signals: tuple[int, ...] = SIGNALS) -> Iterator[StopRequest]:
    """While inside, SIGINT and SIGTERM set ``stop`` (a second one raises KeyboardInterrupt)."""
    if threading.current_thread() is not threading.main_thread():
        yield stop
        return

    def handler(signum: int, frame) -> None:
        if stop.requested:
            raise KeyboardInterrupt(f"second signal {signal.Signals(signum).name}")
        stop.request(f"interrupted by {signal.Signals(signum).name}", signum)

    previous = {s: signal.signal(s, handler) for s in signals}
    try:
        yield stop
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
