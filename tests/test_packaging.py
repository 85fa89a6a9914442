"""The wheel ships every package of the checkout: pyproject.toml's ``packages`` lists each folder of ``mobman_mj/``
that holds an ``__init__.py`` (a missing one installs in editable mode and breaks only in a wheel's install)."""

from __future__ import annotations

import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _listed() -> set[str]:
    with open(ROOT / "pyproject.toml", "rb") as f:
        return set(tomllib.load(f)["tool"]["setuptools"]["packages"])


def test_every_subpackage_of_mobman_mj_is_in_the_wheel():
    found = {
        ".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "mobman_mj").rglob("__init__.py")
        if "__pycache__" not in p.parts
    }  # fmt: skip
    assert found - _listed() == set(), "packages missing from pyproject.toml [tool.setuptools] packages"
