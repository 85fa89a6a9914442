"""The test sessions' kernel warm-ups kept for reuse, each under a key that changes with anything its machine code
or its scan could depend on (tests/conftest.py).

numba's own cache is unsafe across edits (it keys a kernel on its own file, not on the helpers it inlines from
other files), so a session never trusts it. A warm-up stored here is instead keyed on the content of every file
under the package's source roots (``SOURCE_ROOTS``: the package, the built-in laws, the shipped models and
scenarios the warm-up runs, and tests/warm_kernels.py itself), the Python, numba, llvmlite and NumPy versions,
the host CPU's model and feature flags, where the package is imported from, and every ``NUMBA_*`` setting but the
cache folder: an edit anywhere in
those files, another interpreter or another CPU is another key, so a stored warm-up is reused only for the very
sources (and machine) that compiled it. A session whose key is stored skips the warm-up (about 50 s on two
cores); the others run it and store it. The newest ``KEEP`` are kept.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import platform
import shutil
import sys
import time
from importlib import metadata
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
#: the folders whose files the warm-up compiles from or runs (relative to the repository)
SOURCE_ROOTS = ("mobman_mj", "controllers", "models", "scenarios")
#: where the stored warm-ups live (``make clean`` removes build/)
STORE = REPO / "build" / "test-kernels"
KEEP = 3
_SUFFIXES = {".py", ".xml", ".toml", ".urdf", ".json", ".yaml", ".stl", ".obj"}


def _cpu() -> str:
    """The host CPU's model name and feature flags (Linux: /proc/cpuinfo's first processor), else what platform
    reports."""
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return f"{platform.machine()} {platform.processor()}"
    keep = {}
    for line in text.splitlines():
        name, _, value = line.partition(":")
        name = name.strip()
        if name in ("model name", "flags", "Features", "CPU part") and name not in keep:
            keep[name] = value.strip()
    return f"{platform.machine()} {sorted(keep.items())}"


def _package_origin() -> str:
    """Where the package the tests import lives (the checkout for an editable install, site-packages for a wheel):
    numba's cache files are per source path, so a warm-up of one is no use to the other. Found without importing
    it."""
    try:
        spec = importlib.util.find_spec("mobman_mj")
    except (ImportError, ValueError):
        return "none"
    return str(spec.origin) if spec is not None else "none"


def warm_key(repo: Path = REPO, roots: tuple[str, ...] = SOURCE_ROOTS) -> str:
    """The key of a warm-up of the sources under ``repo``'s ``roots`` on this machine (a hex digest)."""
    h = hashlib.sha256()
    files = [p for root in roots for p in (repo / root).rglob("*") if p.is_file() and p.suffix in _SUFFIXES]
    for p in sorted(files, key=lambda p: p.relative_to(repo).as_posix()):
        if "__pycache__" in p.parts:
            continue
        rel = p.relative_to(repo).as_posix().encode()
        data = p.read_bytes()
        h.update(b"%d:%s%d:" % (len(rel), rel, len(data)))
        h.update(data)
    warm = Path(__file__).with_name("warm_kernels.py")
    h.update(warm.read_bytes() if warm.exists() else b"")
    versions = [sys.version, _cpu(), f"package at {_package_origin()}"]
    for dist in ("numba", "llvmlite", "numpy"):
        try:
            versions.append(f"{dist} {metadata.version(dist)}")
        except metadata.PackageNotFoundError:
            versions.append(f"{dist} none")
    versions += sorted(f"{k}={v}" for k, v in os.environ.items() if k.startswith("NUMBA_") and k != "NUMBA_CACHE_DIR")
    h.update("\n".join(versions).encode())
    return h.hexdigest()[:32]


def stored(key: str, store: Path = STORE) -> Path | None:
    """The stored warm-up of ``key`` if one completed (its ``done`` reads 0), else None."""
    folder = store / key
    done = folder / "done"
    try:
        return folder if done.read_text() == "0" else None
    except OSError:
        return None


def store_warm_up(folder: Path, key: str, store: Path = STORE) -> Path | None:
    """Keep the completed warm-up in ``folder`` (its cache, scan.out, scan.err, done) under ``key``: copied beside
    the store, then renamed into place (a concurrent session's copy of the same key wins; nothing half-written is
    ever found under a key). Prunes the store to the newest ``KEEP``. Returns the stored folder, or None for a
    warm-up that failed or when it could not be written (a read-only checkout: the next session warms up
    again)."""
    try:
        if (folder / "done").read_text() != "0":
            return None
        store.mkdir(parents=True, exist_ok=True)
        tmp = store / f".{key}.{os.getpid()}.tmp"
        shutil.rmtree(tmp, ignore_errors=True)
        shutil.copytree(folder, tmp)
        try:
            tmp.rename(store / key)
        except OSError:  # already stored by another session
            shutil.rmtree(tmp, ignore_errors=True)
        entries = sorted((p for p in store.iterdir() if not p.name.startswith(".")), key=lambda p: p.stat().st_mtime)
        for old in entries[:-KEEP]:
            shutil.rmtree(old, ignore_errors=True)
        for left in store.glob(".*.tmp"):  # a session cut short mid-copy
            if time.time() - left.stat().st_mtime > 3600:
                shutil.rmtree(left, ignore_errors=True)
    except OSError:
        return None
    return stored(key, store)
