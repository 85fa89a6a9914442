"""Where the shipped data lives: the MJCF models and the scenario files, found as package data.

The repository keeps them in the top-level ``models/`` and ``scenarios/`` folders; the
install maps those folders to the packages ``mobman_mj.models`` and ``mobman_mj.scenarios``
(``pyproject.toml``: ``[tool.setuptools.package-dir]``), so that a plain install, an editable
one and a source checkout all find them through ``importlib.resources`` from any folder.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path


def _folder(package: str) -> Path:
    """The folder of data package ``package`` on the file system (MJCF ``<include>`` needs real files)."""
    root = resources.files(package)
    path = Path(str(root))
    if not path.is_dir():  # pragma: no cover - a zipped install
        raise RuntimeError(f"{package} is not installed as a folder ({root}); install mobman-mj unzipped")
    return path


def models_dir() -> Path:
    """The folder of the shipped MJCF files (``robot.xml``, ``scene_surface.xml``, ``scene_wall.xml``)."""
    return _folder("mobman_mj.models")


def scenarios_dir() -> Path:
    """The folder of the shipped scenario files (``*.toml``) and their scripts."""
    return _folder("mobman_mj.scenarios")


def scene_file(name: str) -> Path:
    """A shipped MJCF file by its file name, e.g. ``scene_surface.xml``."""
    return models_dir() / name


#: the seed's robot on its surface: the MJCF ``mobman check`` compares when given no model
SURFACE_SCENE = scene_file("scene_surface.xml")
