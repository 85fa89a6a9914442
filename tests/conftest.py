"""Shared fixtures (the helpers themselves live in helpers.py), and a fresh numba cache for every test session.

numba's on-disk cache (``cache=True``) keys a compiled function on its own source file only: a kernel
that inlines a helper from another file (``controllers/base.py``) is not recompiled when the helper
changes, so a test could run stale machine code. Every test session therefore compiles into a new,
empty cache folder, set before anything imports numba (subprocesses the tests start inherit it).
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

_NUMBA_CACHE = tempfile.mkdtemp(prefix="mobman-numba-cache-")
os.environ["NUMBA_CACHE_DIR"] = _NUMBA_CACHE

import pytest  # noqa: E402
from helpers import SCENES  # noqa: E402


def pytest_sessionstart(session) -> None:
    import sys

    # the guarantee above holds only if numba was first imported after the variable was set
    if "numba" in sys.modules:
        from numba.core import config

        assert config.CACHE_DIR == _NUMBA_CACHE, f"numba's cache is {config.CACHE_DIR!r}, not this session's"


def pytest_collection_modifyitems(config, items) -> None:
    """Tests marked ``fuzz`` (minutes long) run only when selected by name in ``-m``."""
    if "fuzz" in (config.getoption("markexpr") or ""):
        return
    skip = pytest.mark.skip(reason="a long fuzz run: select it with -m fuzz")
    for item in items:
        if "fuzz" in item.keywords:
            item.add_marker(skip)


def pytest_unconfigure(config) -> None:
    shutil.rmtree(_NUMBA_CACHE, ignore_errors=True)


@pytest.fixture(params=sorted(SCENES), ids=sorted(SCENES))
def scene(request) -> Path:
    """Each scene file in turn."""
    return SCENES[request.param]
