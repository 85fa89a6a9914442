"""Shared fixtures (the helpers themselves live in helpers.py)."""

from __future__ import annotations

from pathlib import Path

import pytest
from helpers import SCENES


@pytest.fixture(params=sorted(SCENES), ids=sorted(SCENES))
def scene(request) -> Path:
    """Each scene file in turn."""
    return SCENES[request.param]
