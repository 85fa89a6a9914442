"""Real robots, each described once (``description.RobotDescription``) and built in both engines at run time.

Where a robot comes from (``resolve``): a registered name, or a robot description file (TOML,
``description_file``). The registered robots (``registered``) are the description files shipped in this
package's folder (``tiago.toml``) and those installed packages add through the entry-point group
``mobman_mj.robots`` (in their pyproject.toml: ``[project.entry-points."mobman_mj.robots"] rover =
"my_package.robots:ROVER"``, an object that is a ``RobotDescription``, a path to a description file, or a function
of no arguments returning either). A name may be registered once. The models come from installed packages (the
``robots`` extra: ``pip install 'mobman-mj[robots]'``) or from a user's own URDF, never from copies in this
repository.

| module | job |
|---|---|
| ``description.py`` | the record: platform, wheels, casters, arm, held joints, sensor, tool and tip, table |
| ``description_file.py`` | a description file read and validated against its URDF |
| ``press.py`` | a left-out press configuration solved from the table's height |
| ``tiago.toml`` | TIAGo's description |
| ``urdf.py`` | find the URDF (a file, or in its installed package); the text both engines read (with its repairs) |
| ``mujoco_model.py`` | the MuJoCo plant (MjSpec from MuJoCo's URDF import) |
| ``pinocchio_model.py`` | the Pinocchio nominal model (planar root, held joints locked) |
| ``engines.py`` | both engines and the map between their states (``mobman check --robot``) |
| ``wrist_force.py`` | the wrist force/torque sensor against the tip's contact force, pressing on the table |
| ``setup.py`` | the robot as the seed's Section II: its plant, sizes, dependent joint, nominal reduction, q0 |
| ``bench.py`` | one ``mj_step`` of a robot against the testbed's 2-link robot |
"""

from __future__ import annotations

import functools
from importlib import metadata
from pathlib import Path

from mobman_mj.errors import MobmanError, UnknownNameError
from mobman_mj.robots import description_file
from mobman_mj.robots.description import RobotDescription, Surface
from mobman_mj.robots.description_file import RobotFileError

ENTRY_POINT_GROUP = "mobman_mj.robots"
#: the folder of the shipped description files of robots read from URDF (the seed's robot's is in ``models/``)
SHIPPED_DIR = Path(__file__).parent
#: the seed's 2-link robot: the robot of a scenario that names none
SEED_ROBOT = "two_link"

__all__ = [
    "ENTRY_POINT_GROUP", "RobotDescription", "RobotFileError", "RobotLoadError", "Surface", "get", "is_file_spec",
    "registered", "resolve", "written_in_mjcf",
]  # fmt: skip


class RobotLoadError(MobmanError):
    """A robot an installed package registers (entry point ``mobman_mj.robots``) cannot be loaded."""

    def __init__(self, where: str, why: str):
        super().__init__(f"robot {where}: {why}")


@functools.cache
def _entry_points() -> dict[str, metadata.EntryPoint]:
    return {ep.name: ep for ep in metadata.entry_points(group=ENTRY_POINT_GROUP)}


def _shipped() -> dict[str, Path]:
    """The shipped description files by robot name: the seed's robot beside its MJCF (``models/``), then this
    package's folder (TIAGo)."""
    from mobman_mj.resources import models_dir

    return {p.stem: p for folder in (models_dir(), SHIPPED_DIR) for p in sorted(folder.glob("*.toml"))}


def registered() -> dict[str, str]:
    """Every robot known by name, and where its description comes from (a shipped file, an entry point); the
    descriptions are not read (``get`` reads one)."""
    out = {name: f"shipped: {p.name}" for name, p in _shipped().items()}
    for name, ep in _entry_points().items():
        if name in out:
            raise RobotLoadError(f"entry point {name} = {ep.value!r}", "takes the name of a shipped robot")
        out[name] = f"entry point {ep.value} ({ep.dist.name if ep.dist else 'unknown distribution'})"
    return out


def written_in_mjcf(name: str) -> bool:
    """Whether the registered robot ``name`` is written in MJCF (its file has ``mjcf``), without reading its model
    files for a shipped one."""
    shipped = _shipped().get(name)
    if shipped is not None:
        return "mjcf" in description_file.read_table(shipped)
    return get(name).is_mjcf


def _from_entry_point(ep: metadata.EntryPoint) -> RobotDescription:
    where = f"entry point {ep.name} = {ep.value!r}"
    try:
        obj: object = ep.load()
        if callable(obj):
            obj = obj()
    except MobmanError:
        raise
    except Exception as exc:
        raise RobotLoadError(where, f"failed to load: {type(exc).__name__}: {exc}") from None
    if isinstance(obj, (str, Path)):
        obj = description_file.load(obj)
    if not isinstance(obj, RobotDescription):
        raise RobotLoadError(where, f"is {obj!r}: not a RobotDescription nor a description file's path")
    if obj.name != ep.name:
        raise RobotLoadError(where, f"describes a robot named {obj.name!r}; the entry point's name must match")
    return obj


def get(name: str) -> RobotDescription:
    """The description of the registered robot ``name``; an unknown name is an ``UnknownNameError`` listing the
    robots."""
    shipped = _shipped().get(name)
    if shipped is not None:
        return description_file.load(shipped)
    if name in _entry_points():
        return _from_entry_point(_entry_points()[name])
    raise UnknownNameError("robot", name, registered())


def is_file_spec(spec: str) -> bool:
    """Whether a scenario's ``robot`` (or ``--robot``) names a description file rather than a registered robot."""
    return spec.endswith(".toml") or "/" in spec or "\\" in spec


def resolve(spec: str, base_dir: str | Path | None = None) -> RobotDescription:
    """The robot ``spec`` names: a registered name, or a description file (``*.toml``, or any path with a folder
    separator; relative to ``base_dir``, default the current folder)."""
    if is_file_spec(spec):
        p = Path(spec)
        if not p.is_absolute() and base_dir is not None:
            p = Path(base_dir) / p
        return description_file.load(p)
    return get(spec)
