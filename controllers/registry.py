"""Where laws come from: the built-in registry, installed packages' entry points, and a module or file path.

A law is named in a scenario's ``controllers`` list or by ``--controller`` as one of:

- a registered name: a built-in (``BUILTIN``) or one an installed package adds through the entry-point group
  ``mobman_mj.controllers`` (in its pyproject.toml: ``[project.entry-points."mobman_mj.controllers"]
  my_law = "my_package.laws:MyLaw"``);
- ``package.module:Name``: a class in an importable module;
- ``path/to/file.py:Name``: a class in a Python file; a relative path is resolved against ``base_dir`` (the
  scenario file's folder), or the current folder.

Each resolves to a subclass of ``Controller``; its ``name`` is the key of its ``[gains.<name>]`` table.

A user's law may not take a built-in's name: one reached as ``module:Name`` (or an entry point) whose ``name`` is a
built-in's is refused (``ControllerLoadError``); one called by its file path is named by that path instead
(``<file stem>_<Name>``, e.g. ``mine_MyLaw``: its gains table, output folder, tables and metrics), so it never
stands in for the built-in. The file a user's law came from is recorded (``user.record_origin``): its errors are
reported at their line in it (``controllers/user.py``).
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import sys
from functools import cache
from importlib import metadata
from pathlib import Path

from mobman_mj.controllers.adaptive_robust import AdaptiveRobust
from mobman_mj.controllers.adaptive_robust_plus import AdaptiveRobustPlus
from mobman_mj.controllers.adaptive_robust_soft import AdaptiveRobustSoft
from mobman_mj.controllers.base import Controller
from mobman_mj.controllers.model_based import ModelBased
from mobman_mj.controllers.pd import PD
from mobman_mj.controllers.robust import Robust
from mobman_mj.controllers.user import is_builtin, record_origin
from mobman_mj.dims import TWO_LINK, Dims
from mobman_mj.errors import ControllerLoadError, UnknownNameError

#: the built-in laws, in the order `mobman list` shows them (a new built-in law: its file, and one entry here)
BUILTIN: tuple[type[Controller], ...] = (ModelBased, Robust, AdaptiveRobust, AdaptiveRobustPlus, AdaptiveRobustSoft, PD)
ENTRY_POINT_GROUP = "mobman_mj.controllers"


def _check_law(obj: object, where: str) -> type[Controller]:
    if not (isinstance(obj, type) and issubclass(obj, Controller)):
        raise ControllerLoadError(where, f"is {obj!r}, not a subclass of mobman_mj.Controller")
    if getattr(obj, "__abstractmethods__", None):
        missing = ", ".join(sorted(obj.__abstractmethods__))
        raise ControllerLoadError(where, f"does not implement {missing}")
    if not (isinstance(obj.name, str) and obj.name and obj.name.replace("_", "").isalnum()):
        raise ControllerLoadError(
            where, f"needs a class attribute `name`, a word (letters, digits, _); got {obj.name!r}"
        )
    return obj


@cache
def entry_point_laws() -> dict[str, type[Controller]]:
    """The laws installed packages add through the ``mobman_mj.controllers`` entry-point group, by name."""
    out: dict[str, type[Controller]] = {}
    for ep in metadata.entry_points(group=ENTRY_POINT_GROUP):
        where = f"entry point {ep.name} = {ep.value!r}"
        try:
            obj = ep.load()
        except Exception as exc:
            raise ControllerLoadError(where, f"failed to load: {type(exc).__name__}: {exc}") from None
        law = _check_law(obj, where)
        if law.name != ep.name:
            raise ControllerLoadError(where, f"names its law {law.name!r}; the entry point's name must match")
        out[ep.name] = law
    return out


def registered() -> dict[str, type[Controller]]:
    """Every law known by name: the built-ins, then the entry points' (a built-in name cannot be taken)."""
    out = {c.name: c for c in BUILTIN}
    for name, law in entry_point_laws().items():
        if name in out:
            raise ControllerLoadError(f"entry point {name}", "takes the name of a built-in law")
        out[name] = law
    return out


def _load_file(path: Path, where: str):
    if not path.is_file():
        raise ControllerLoadError(where, f"no such file {str(path)!r}")
    key = hashlib.sha1(str(path.resolve()).encode()).hexdigest()[:12]
    mod_name = f"mobman_mj_user_law_{path.stem}_{key}"
    if mod_name in sys.modules:
        return sys.modules[mod_name]
    spec = importlib.util.spec_from_file_location(mod_name, path)
    if spec is None or spec.loader is None:
        raise ControllerLoadError(where, f"cannot be loaded as Python from {str(path)!r}")
    module = importlib.util.module_from_spec(spec)
    sys.modules[mod_name] = module  # before exec: dataclasses and pickling look the module up
    try:
        spec.loader.exec_module(module)
    except Exception as exc:
        del sys.modules[mod_name]
        raise ControllerLoadError(where, f"failed to import: {type(exc).__name__}: {exc}") from None
    return module


#: the renamed stand-ins of file laws that took a built-in's name, by the law class
_RENAMED: dict[type[Controller], type[Controller]] = {}


def _by_path(law: type[Controller], path: Path, attr: str) -> type[Controller]:
    """``law`` (from ``path``), which names itself as a built-in, as a subclass named by its path."""
    if law not in _RENAMED:
        word = "".join(ch if ch.isalnum() else "_" for ch in f"{path.stem}_{attr}")
        _RENAMED[law] = type(law)(law.__name__, (law,), {"name": word, "__module__": law.__module__,
                                                          "__qualname__": law.__qualname__})  # fmt: skip
        record_origin(_RENAMED[law], path)
    return _RENAMED[law]


def resolve(spec: str, *, base_dir: str | Path | None = None) -> type[Controller]:
    """The law class that ``spec`` names (see the module docstring)."""
    if not isinstance(spec, str) or not spec.strip():
        raise ControllerLoadError(repr(spec), "a controller must be a registered name, module:Name or file.py:Name")
    laws = registered()
    if spec in laws:
        return laws[spec]
    if ":" not in spec:
        raise UnknownNameError("controller", spec, laws)
    target, _, attr = spec.rpartition(":")
    if not attr.isidentifier():
        raise ControllerLoadError(spec, f"{attr!r} after ':' must be a class name")
    path = None
    if target.endswith(".py"):
        path = Path(target)
        if not path.is_absolute():
            path = Path(base_dir or ".") / path
        module = _load_file(path, spec)
    else:
        try:
            module = importlib.import_module(target)
        except ImportError as exc:
            raise ControllerLoadError(spec, f"cannot import module {target!r}: {exc}") from None
    if not hasattr(module, attr):
        raise ControllerLoadError(spec, f"module {target!r} has no {attr!r}")
    law = _check_law(getattr(module, attr), spec)
    if is_builtin(law):  # a built-in reached by its module path: itself
        return law
    record_origin(law, path if path is not None else Path(getattr(module, "__file__", None) or target))
    if law.name in {c.name for c in BUILTIN}:
        if path is None:
            raise ControllerLoadError(
                spec, f"names itself {law.name!r}, the name of a built-in law: give it another `name` (a law called "
                "by its file path, file.py:Name, is named by that path instead)",
            )  # fmt: skip
        return _by_path(law, path, attr)
    return law


def make(spec: str, *, base_dir: str | Path | None = None, dims: Dims = TWO_LINK, **overrides) -> Controller:
    """Build the law ``spec`` names for a robot of ``dims`` (default: the seed's 2-link robot), with its default
    gains and ``overrides`` (gains by key) on top."""
    return resolve(spec, base_dir=base_dir)(dims=dims, **overrides)
