"""A user's law fails as the user's: its exceptions, located in its own file, become ``UserLawError``.

A law is the user's unless its class is defined in this package (``is_builtin``): a ``file.py:Name``, a
``module:Name``, an entry point's, or a subclass of a built-in written elsewhere. Every call into a user's law
(``__init__``, ``reset``, ``law`` through ``Controller.compute``, its ``Gains``) goes through ``calling``: any
exception it raises, ``SystemExit`` included (``KeyboardInterrupt`` is the user's Ctrl-C and passes), becomes a
``UserLawError`` naming the innermost frame of the traceback that lies in the law's own file, the hook and the
exception: ``law raises.py:12 (L.law): RuntimeError: boom``. The loop ends the run on it as aborted; the CLI
exits 1 and prints the original traceback only with ``--debug``.

The built-in laws are never wrapped: their step stays the bare compiled ``compute`` (an exception there is the
project's bug). ``guarded_compute`` adds one Python call and a ``try`` per control step to a user's law only.
"""

from __future__ import annotations

import contextlib
import inspect
import os
import re
import traceback
from collections.abc import Callable, Iterator
from pathlib import Path

from mobman_mj.errors import LawOutputError, UserLawError, short_repr

#: the files user laws were loaded from, by class (``registry.resolve`` records them; the class's own module's
#: file otherwise)
_ORIGIN: dict[type, Path] = {}
_PACKAGE = "mobman_mj.controllers."


def is_builtin(cls: type) -> bool:
    """Whether ``cls`` is one of this package's laws (not wrapped: its errors are the project's bugs)."""
    return getattr(cls, "__module__", "").startswith(_PACKAGE) or getattr(cls, "__module__", "") == _PACKAGE[:-1]


def record_origin(cls: type, path: Path) -> None:
    """Remember that ``cls`` was loaded from ``path`` (a ``file.py:Name`` or a module's file)."""
    _ORIGIN[cls] = Path(path).resolve()


def _files(cls: type) -> list[Path]:
    """The law's own files: where it was loaded from, then the files of the user's classes it derives from."""
    out: list[Path] = []
    for c in cls.__mro__:
        if c is object or is_builtin(c) or c.__module__ in ("abc", "builtins"):
            continue
        p = _ORIGIN.get(c)
        if p is None:
            with contextlib.suppress(TypeError, OSError):
                p = Path(inspect.getfile(c)).resolve()
        if p is not None and p not in out:
            out.append(p)
    return out


def _shown(path: str | Path) -> str:
    """A file as a message shows it: relative to the current folder when inside it, else as it is."""
    p = Path(path)
    with contextlib.suppress(ValueError, OSError):
        return str(p.resolve().relative_to(Path(os.getcwd()).resolve()))
    return str(p)


def _definition(cls: type, hook: str, files: list[Path]) -> tuple[str, int]:
    """Where ``hook`` is defined in the law's files (its ``def``, or for ``Gains`` the line assigning it), else the
    class's own line."""
    fn = inspect.getattr_static(cls, hook, None) if hook != "Gains" else None
    code = getattr(fn, "__code__", None)
    if code is not None and Path(code.co_filename).resolve() in files:
        return code.co_filename, code.co_firstlineno
    for c in cls.__mro__:
        if is_builtin(c) or c is object:
            continue
        try:
            lines, first = inspect.getsourcelines(c)
            file = inspect.getsourcefile(c) or inspect.getfile(c)
        except (TypeError, OSError):
            continue
        if hook == "Gains":
            for i, line in enumerate(lines):
                if re.match(r"\s+Gains\s*[:=]", line):
                    return file, first + i
        return file, first
    return (str(files[0]) if files else "?"), 0


def locate(exc: BaseException, cls: type, hook: str) -> UserLawError:
    """The ``UserLawError`` for ``exc``, raised while calling ``cls``'s ``hook``: at the innermost frame of its
    traceback in the law's own files (else where the hook is defined)."""
    files = _files(cls)
    where = None
    for fr in reversed(traceback.extract_tb(exc.__traceback__)):
        with contextlib.suppress(OSError):
            if Path(fr.filename).resolve() in files:
                where = (fr.filename, fr.lineno or 0)
                break
    if where is None:
        where = _definition(cls, hook, files)
    text = str(exc)
    what = f"{type(exc).__name__}: {text}" if text else type(exc).__name__
    if isinstance(exc, LawOutputError):
        what = text
    return UserLawError(f"{_shown(where[0])}:{where[1]}", f"{cls.__qualname__}.{hook}", what)


@contextlib.contextmanager
def calling(cls: type, hook: str) -> Iterator[None]:
    """Call into ``cls``'s ``hook`` inside this: what it raises (``SystemExit`` too) becomes a ``UserLawError``."""
    try:
        yield
    except UserLawError:
        raise
    except (Exception, SystemExit) as exc:
        raise locate(exc, cls, hook) from exc


def guarded_compute(controller) -> Callable:
    """``controller.compute`` for a user's law: a failure of its ``law`` (or of what ``compute`` does with its
    output) raises ``UserLawError``."""
    compute, cls = controller.compute, type(controller)

    def step(inp):
        try:
            return compute(inp)
        except UserLawError:
            raise
        except (Exception, SystemExit) as exc:
            raise locate(exc, cls, "law") from exc

    return step


def guarded_reset(controller) -> None:
    """``controller.reset()``, a user's failure raised as ``UserLawError``."""
    with calling(type(controller), "reset"):
        controller.reset()


def check_gains_class(cls: type) -> None:
    """A user's law's ``Gains`` must be a ``Gains`` dataclass (``Gains = 5`` fails here, as the user's)."""
    from mobman_mj.controllers.gains import Gains

    g = cls.__dict__.get("Gains", getattr(cls, "Gains", None))
    if not (isinstance(g, type) and issubclass(g, Gains)):
        files = _files(cls)
        file, line = _definition(cls, "Gains", files)
        raise UserLawError(
            f"{_shown(file)}:{line}", f"{cls.__qualname__}.Gains",
            f"Gains = {short_repr(g)}: must be a subclass of mobman_mj.Gains (a dataclass of the law's gains)",
        )  # fmt: skip
