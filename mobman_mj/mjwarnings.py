"""MuJoCo's warnings (``mju_warning``) into the run's events and Python's log, never into a file.

By default MuJoCo prints a warning and appends it to ``MUJOCO_LOG.TXT`` in the current folder. Importing
this module installs a handler that sends every warning to the ``mobman_mj.mujoco`` logger instead.
``Capture`` collects the warnings raised while it is active (the loop turns each into a
``mujoco_warning`` event); they still reach the logger.
"""

from __future__ import annotations

import logging

import mujoco

LOG = logging.getLogger("mobman_mj.mujoco")


def _log(message: str) -> None:
    LOG.warning("MuJoCo: %s", message)


class Capture:
    """While active (``with Capture() as cap:``), MuJoCo's warnings collect in ``cap.messages`` (and are logged)."""

    def __init__(self) -> None:
        self.messages: list[str] = []
        self._previous = None

    def _handle(self, message: str) -> None:
        self.messages.append(message)
        _log(message)

    def drain(self) -> list[str]:
        """The warnings collected since the last call, oldest first."""
        out, self.messages = self.messages, []
        return out

    def __enter__(self) -> Capture:
        self._previous = mujoco.get_mju_user_warning()
        mujoco.set_mju_user_warning(self._handle)
        return self

    def __exit__(self, *exc) -> None:
        mujoco.set_mju_user_warning(self._previous or _log)


mujoco.set_mju_user_warning(_log)
