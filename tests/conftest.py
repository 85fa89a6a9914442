"""Shared fixtures (the helpers themselves live in helpers.py), and a fresh numba cache for every test session.

numba's on-disk cache (``cache=True``) keys a compiled function on its own source file only: a kernel
that inlines a helper from another file (``controllers/base.py``) is not recompiled when the helper
changes, so a test could run stale machine code. Every test process therefore compiles into a new,
empty cache folder, set before anything imports numba (subprocesses the tests start inherit it).

Under pytest-xdist the kernels are compiled once per session, not once per worker: the controller starts
tests/warm_kernels.py --warmup into a new, empty folder of its own as the session begins (while the workers
start and collect), and each worker, before its first test, copies that folder's kernels into its own fresh
cache folder (a kernel the worker has compiled already stays its own), as soon as the warm-up's runs have
filled it (its scan of the kernels, which follows, goes on beside the tests). The copy is this session's compile of
the sources as they are, so it cannot be stale; and no two processes write one cache folder. The warm-up's
scan of the compiled kernels is tests/test_fixed_order.py's (helpers.session_kernel_scan). A completed warm-up
is stored under a key of the content of every source file it compiles from and of the machine
(tests/warm_store.py); a later session of the very same sources reuses it (its kernels and its scan) instead of
compiling again, and an edit anywhere in those files is another key. A session that runs
tests/test_portable_bits.py also starts its generic-CPU probe (every kernel compiled anew for a generic x86-64,
in an empty cache of its own) beside the warm-up, on the core the warm-up leaves idle; the test reads its runs.

Scheduling (``make test``: ``--dist loadgroup``): the tests of a module that share a module- or class-scoped
fixture go to one worker (the fixture is computed once, not once per worker), unless a test names its own
group (helpers.shipped_group); and the slow tests are handed out first, so that the long ones do not end the
session on one worker while the other idles.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import subprocess
import sys
import tempfile
import threading
from pathlib import Path

_NUMBA_CACHE = tempfile.mkdtemp(prefix="mobman-numba-cache-")
os.environ["NUMBA_CACHE_DIR"] = _NUMBA_CACHE

import pytest  # noqa: E402
from helpers import GENERIC_ENV_VAR, SCENES, WARM_ENV, wait_for_warm_up  # noqa: E402
from portable_probe import GENERIC_ENV, RUNS, probe_env  # noqa: E402
from warm_store import store_warm_up, stored, warm_key  # noqa: E402

_WARM: dict[str, object] = {}  # the controller's warm-up: its folder and process
_GENERIC: dict[str, object] = {}  # the controller's generic-CPU probe: its folder and process


def _is_xdist_controller(config) -> bool:
    return (
        config.pluginmanager.hasplugin("xdist")
        and bool(getattr(config.option, "numprocesses", None))
        and not hasattr(config, "workerinput")
        and not config.option.collectonly
    )


def pytest_configure(config) -> None:
    """In a pytest-xdist controller: the session's kernel warm-up, the stored one of these very sources if there
    is one (tests/warm_store.py), else tests/warm_kernels.py --warmup started into an empty folder of its own and
    stored once it succeeds; the workers, started after this, inherit its folder (helpers.WARM_ENV)."""
    if not _is_xdist_controller(config):
        return
    if _runs_the_portable_bits(config):
        _start_generic_probe()
    key = warm_key()
    reuse = stored(key)
    if reuse is not None:
        os.environ[WARM_ENV] = str(reuse)
        return
    folder = Path(tempfile.mkdtemp(prefix="mobman-numba-warm-"))
    cache = folder / "cache"
    cache.mkdir()
    ready = folder / "ready"
    with open(folder / "scan.out", "w") as out, open(folder / "scan.err", "w") as err:
        proc = subprocess.Popen(
            [sys.executable, "-P", str(Path(__file__).with_name("warm_kernels.py")), "--warmup", "--ready", str(ready)],
            env={**os.environ, "NUMBA_CACHE_DIR": str(cache)},
            stdout=out,
            stderr=err,
        )

    stored_event = _watch(proc, folder, then=lambda rc: rc == 0 and store_warm_up(folder, key))
    _WARM.update(folder=folder, proc=proc, stored=stored_event)
    os.environ[WARM_ENV] = str(folder)


def _watch(proc: subprocess.Popen, folder: Path, then=None) -> threading.Event:
    """Once ``proc`` has ended: its exit status into ``folder/done`` (renamed into place: what waits for it never
    reads half a file), then ``then(rc)``; the returned event is set after both."""
    ended = threading.Event()

    def _mark_done() -> None:
        rc = proc.wait()
        tmp = folder / "done.tmp"
        tmp.write_text(str(rc))
        tmp.replace(folder / "done")
        if then is not None:
            then(rc)
        ended.set()

    threading.Thread(target=_mark_done, daemon=True).start()
    return ended


def _runs_the_portable_bits(config) -> bool:
    """Whether the session selects tests/test_portable_bits.py (slow): no ``-k``, a ``-m`` that keeps the slow
    tests, and every path given the tests folder or that file."""
    marks = (config.option.markexpr or "").strip()
    if config.option.keyword or marks not in ("", "slow"):
        return False
    here = Path(__file__).resolve().parent
    for arg in config.args:
        path = Path(arg.split("::")[0]).resolve()
        if path not in (here, here / "test_portable_bits.py"):
            return False
    return True


def _start_generic_probe() -> None:
    """tests/portable_probe.py for numba's generic CPU into a new folder (helpers.GENERIC_ENV_VAR), in its own
    empty cache, beside the warm-up: every kernel is compiled anew for that CPU, on the core the warm-up leaves
    idle, instead of in tests/test_portable_bits.py's own process later. Its exit status is written to ``done``."""
    folder = Path(tempfile.mkdtemp(prefix="mobman-generic-probe-"))
    (folder / "cache").mkdir()
    env = probe_env({**os.environ, "NUMBA_CACHE_DIR": str(folder / "cache")}, GENERIC_ENV)
    with open(folder / "probe.err", "w") as err:
        proc = subprocess.Popen(
            [sys.executable, "-P", str(Path(__file__).with_name("portable_probe.py")), str(folder), *RUNS],
            env=env, stdout=subprocess.DEVNULL, stderr=err,
        )  # fmt: skip

    _watch(proc, folder)
    _GENERIC.update(folder=folder, proc=proc)
    os.environ[GENERIC_ENV_VAR] = str(folder)


def _copy_warm_kernels(warm_cache: Path, own_cache: Path) -> int:
    """Copy each function's cache files (its index ``*.nbi``, its data ``*.nbc``) from the session's warm-up into
    this worker's cache, except a function this worker has an index of already (compiled here: kept whole).
    Returns the number of functions copied."""
    tag = f".py{sys.version_info.major}{sys.version_info.minor}"
    functions: dict[Path, list[Path]] = {}  # the function's index, relative to a cache folder -> its files
    for src in warm_cache.rglob("*.nb[ic]"):
        rel = src.relative_to(warm_cache)
        functions.setdefault(rel.with_name(rel.name.split(tag)[0] + tag + ".nbi"), []).append(rel)
    copied = 0
    for index, files in functions.items():
        if (own_cache / index).exists():
            continue
        (own_cache / index).parent.mkdir(parents=True, exist_ok=True)
        for rel in sorted(files, key=lambda r: r.suffix == ".nbi"):  # the index last
            shutil.copyfile(warm_cache / rel, own_cache / rel)
        copied += 1
    return copied


@pytest.hookimpl(tryfirst=True)
def pytest_runtestloop(session) -> None:
    """In a pytest-xdist worker, before its first test: wait for the session's warm-up, then start from its
    kernels."""
    if not hasattr(session.config, "workerinput"):
        return
    folder = wait_for_warm_up()
    if folder is not None and (folder / "ready").exists():
        _copy_warm_kernels(folder / "cache", Path(_NUMBA_CACHE))


def pytest_sessionstart(session) -> None:
    import sys

    # the guarantee above holds only if numba was first imported after the variable was set
    if "numba" in sys.modules:
        from numba.core import config

        assert config.CACHE_DIR == _NUMBA_CACHE, f"numba's cache is {config.CACHE_DIR!r}, not this session's"


def _shared_fixture_group(item) -> str | None:
    """The xdist group of a test that uses a module- or class-scoped fixture of the suite's own (the test's
    module), unless it names a group of its own; else None."""
    if item.get_closest_marker("xdist_group") is not None:
        return None
    info = getattr(item, "_fixtureinfo", None)
    for defs in info.name2fixturedefs.values() if info is not None else ():
        if defs and defs[-1].scope in ("module", "class", "package") and defs[-1].baseid:
            return f"fixtures-{item.module.__name__}"
    return None


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config, items) -> None:
    """Tests marked ``fuzz`` (minutes long) run only when selected by name in ``-m``. Under pytest-xdist: the
    tests sharing a module's fixture in one group, and the slow tests first."""
    if "fuzz" not in (config.getoption("markexpr") or ""):
        skip = pytest.mark.skip(reason="a long fuzz run: select it with -m fuzz")
        for item in items:
            if "fuzz" in item.keywords:
                item.add_marker(skip)
    if not hasattr(config, "workerinput"):
        return
    for item in items:
        group = _shared_fixture_group(item)
        if group is not None:
            item.add_marker(pytest.mark.xdist_group(group))
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)  # stable: the slow ones first


def pytest_unconfigure(config) -> None:
    shutil.rmtree(_NUMBA_CACHE, ignore_errors=True)
    if _WARM and (_WARM["folder"] / "ready").exists():  # its kernels all in: let its scan end, so that it is stored
        with contextlib.suppress(subprocess.TimeoutExpired):
            _WARM["proc"].wait(timeout=60)
        _WARM["stored"].wait(timeout=30)
    for started in (_WARM, _GENERIC):  # the controller's: ended (or stopped, the session cut short), folder removed
        if started:
            proc = started["proc"]
            if proc.poll() is None:
                proc.terminate()
                proc.wait()
            shutil.rmtree(started["folder"], ignore_errors=True)


@pytest.fixture(params=sorted(SCENES), ids=sorted(SCENES))
def scene(request) -> Path:
    """Each scene file in turn."""
    return SCENES[request.param]
