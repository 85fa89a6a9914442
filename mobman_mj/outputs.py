"""Output folders: checked before a run, held by one run at a time, cleared of an earlier run's outputs.

``OutputFolder(path, names)`` is a context manager for one run (or one comparison). On entry it

1. refuses an empty path, a path that is a file or lies under one, and a place that cannot be created or
   written (``OutputFolderError``, exit status 2, naming the path);
2. takes the folder's lock ``.mobman.lock`` (``fcntl.flock``, released by the system even if the process
   is killed); a folder another run holds is refused, naming that run's process id and command;
3. deletes the outputs an earlier run left there: exactly the relative paths in ``names`` (files, and
   folders left empty by that), never anything else, so ``--out .`` cannot lose a user's file.

On exit the lock is released and its file removed. Where ``fcntl`` does not exist (Windows), step 2 is
skipped.
"""

from __future__ import annotations

import contextlib
import errno
import os
import sys
import time
from collections.abc import Iterable
from pathlib import Path

from mobman_mj.errors import OutputFolderError

try:
    import fcntl
except ImportError:  # pragma: no cover - not on POSIX
    fcntl = None  # type: ignore[assignment]

LOCK_NAME = ".mobman.lock"


class OutputFolder:
    """See the module docstring. ``names``: the relative paths a run writes there (deleted first if present)."""

    def __init__(self, path: str | os.PathLike, names: Iterable[str] = ()):
        if str(path).strip() == "":
            raise OutputFolderError(path, "an empty path; name a folder")
        self.path = Path(path)
        self.names = tuple(names)
        self._fd: int | None = None

    def __enter__(self) -> Path:
        self._create()
        self._lock()
        try:
            self._clear()
        except BaseException:
            self.release()
            raise
        return self.path

    def __exit__(self, *exc) -> None:
        self.release()

    # --- the steps ------------------------------------------------------------------------
    def _create(self) -> None:
        p = self.path
        for parent in (p, *p.parents):
            if parent.exists() and not parent.is_dir():
                what = "is a file" if parent == p else f"lies under {str(parent)!r}, which is a file"
                raise OutputFolderError(p, f"{what}, not a folder")
        try:
            p.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputFolderError(p, f"cannot be created: {exc.strerror or exc}") from None
        if not os.access(p, os.W_OK | os.X_OK):
            raise OutputFolderError(p, "is not writable")

    def _lock(self) -> None:
        lock = self.path / LOCK_NAME
        while True:
            try:
                fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
            except OSError as exc:
                raise OutputFolderError(self.path, f"cannot be written: {exc.strerror or exc}") from None
            if fcntl is None:
                break
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as exc:
                holder = _read(fd)
                os.close(fd)
                if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                    raise OutputFolderError(
                        self.path, f"in use by another run ({holder or 'unknown process'}); wait for it or choose "
                        "another output folder",
                    ) from None  # fmt: skip
                raise OutputFolderError(self.path, f"cannot be locked: {exc.strerror or exc}") from None
            # the holder removes the file as it lets go: the lock counts only on the file still at that name
            try:
                here, held = os.stat(lock), os.fstat(fd)
                if (here.st_dev, here.st_ino) == (held.st_dev, held.st_ino):
                    break
            except FileNotFoundError:
                pass
            os.close(fd)
        try:
            os.ftruncate(fd, 0)
            os.write(fd, f"pid {os.getpid()}, started {time.strftime('%Y-%m-%d %H:%M:%S')}: {_command()}\n".encode())
        except OSError as exc:
            os.close(fd)
            raise OutputFolderError(self.path, f"cannot be written: {exc.strerror or exc}") from None
        self._fd = fd

    def _clear(self) -> None:
        for name in self.names:  # a folder where an output goes: refused before anything is removed or run
            p = self.path / name
            if p.is_dir() and not p.is_symlink():
                raise OutputFolderError(self.path, f"{name} is a folder, where the run writes its file {name}: "
                                        "move or remove it")  # fmt: skip
        for name in self.names:
            p = self.path / name
            try:
                if p.is_file() or p.is_symlink():
                    p.unlink()
            except OSError as exc:
                raise OutputFolderError(self.path, f"cannot remove the earlier output {name}: {exc.strerror}") from None
        # folders of those outputs, deepest first, if that left them empty
        dirs = {q for name in self.names for q in (self.path / name).parents if self.path in q.parents}
        for d in sorted(dirs, key=lambda q: len(q.parts), reverse=True):
            with contextlib.suppress(OSError):
                d.rmdir()  # only if empty

    def release(self) -> None:
        if self._fd is None:
            return
        fd, self._fd = self._fd, None
        with contextlib.suppress(OSError):
            (self.path / LOCK_NAME).unlink()  # while still held: a waiting run then creates a new file
        os.close(fd)


def _read(fd: int) -> str:
    try:
        os.lseek(fd, 0, os.SEEK_SET)
        return os.read(fd, 500).decode(errors="replace").strip()
    except OSError:
        return ""


def _command() -> str:
    argv = [Path(sys.argv[0]).name, *sys.argv[1:]] if sys.argv and sys.argv[0] else ["python"]
    return " ".join(argv)[:300]
