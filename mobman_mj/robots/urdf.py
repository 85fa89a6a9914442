"""A robot's URDF, found in its installed package (or given as a file) and read once for both engines.

A description's ``urdf_path`` is read as it is. Otherwise the file is located through the installed
distribution's own record of its files (``importlib.metadata``): ``example-robot-data`` 4.4 and newer
ships only the models, no Python module (its loaders moved to another package), so its metadata is the
API it offers. Nothing is
copied into this repository; a missing package is a :class:`~mobman_mj.errors.RobotDataMissingError`.

The text both engines parse is the installed file with these changes, made in memory and listed in
:attr:`RobotURDF.repairs`:

* ``package://NAME/...`` mesh paths become absolute paths (``NAME`` is the ancestor folder of the
  URDF that holds a ROS ``package.xml``; for a URDF outside any such folder, the folder ``NAME`` with a
  ``package.xml`` that an installed distribution ships, e.g. ``example-robot-data``'s meshes for a
  user's own URDF), so MuJoCo finds the meshes; a relative mesh path is taken from the URDF's folder;
* an inertia matrix that is not positive definite (TIAGo's antennas: products of inertia larger
  than the moments, 1e-6 kg) keeps its diagonal, which MuJoCo accepts and Pinocchio reads the same;
* a link with a mass but a zero inertia matrix (TIAGo's tool flange, F/T sensor and its tool disc:
  0.1 kg each, point masses) gets the rotational inertia of its own collision shape (solid cylinder,
  box or sphere of that mass, axes as the collision's), its centre of mass unchanged. MuJoCo cannot
  keep two point masses as one body (the sensor's subtree must stay a body of its own).
"""

from __future__ import annotations

import contextlib
import functools
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

import numpy as np

from mobman_mj.errors import ModelFileError, RobotDataMissingError
from mobman_mj.robots.description import RobotDescription

_PRODUCTS = ("ixy", "ixz", "iyz")
_MOMENTS = ("ixx", "iyy", "izz")


@dataclass(frozen=True)
class RobotURDF:
    """The URDF of a robot as both engines read it.

    path: the installed file. version: the distribution's version. text: the URDF both engines
    parse (see the module docstring). efforts: each non-fixed joint's ``<limit effort>`` (N m or N).
    visual_meshes: each link's first visual mesh file (absolute). repairs: what was changed, and why.
    """

    path: Path
    version: str
    text: str
    efforts: dict[str, float]
    visual_meshes: dict[str, Path]
    repairs: tuple[str, ...]


def urdf_path(desc: RobotDescription) -> tuple[Path, str]:
    """The URDF file of ``desc`` and its distribution's version ("file" for a ``urdf_path``); a clean error if
    missing."""
    return locate(desc.name, path=desc.urdf_path, package=desc.package, urdf_file=desc.urdf_file)


def locate(robot: str, *, path: str = "", package: str = "", urdf_file: str = "") -> tuple[Path, str]:
    """The URDF of robot ``robot``: the file ``path`` as it is, or the file named ``urdf_file`` that the installed
    distribution ``package`` lists; with the distribution's version ("file" for a path)."""
    if path:
        p = Path(path)
        if not p.is_file():
            raise ModelFileError(f"robot {robot!r}: no URDF file {str(p)!r}")
        return p, "file"
    try:
        dist = metadata.distribution(package)
    except metadata.PackageNotFoundError:
        raise RobotDataMissingError(robot, package, "is not installed") from None
    matches = sorted(str(f) for f in (dist.files or []) if Path(str(f)).name == urdf_file)
    if not matches:
        raise RobotDataMissingError(robot, package, f"(version {dist.version}) has no file {urdf_file!r}")
    found = Path(str(dist.locate_file(matches[0])))
    if not found.is_file():
        raise RobotDataMissingError(robot, package, f"lists {matches[0]} but it is not on disk at {found}")
    return found, dist.version


def load_urdf(desc: RobotDescription) -> RobotURDF:
    """Find, read and repair the URDF of ``desc`` (see the module docstring)."""
    path, version = urdf_path(desc)
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise ModelFileError(f"cannot read URDF file {path}: {exc}") from exc
    repairs = [*_resolve_package_paths(root, path), *_repair_inertias(root)]
    efforts = {}
    for joint in root.findall("joint"):
        limit = joint.find("limit")
        if joint.get("type") != "fixed" and limit is not None and limit.get("effort") is not None:
            efforts[joint.get("name")] = float(limit.get("effort"))
    visual_meshes = {}
    for link in root.findall("link"):
        mesh = link.find("visual/geometry/mesh")
        if mesh is not None:
            visual_meshes[link.get("name")] = Path(mesh.get("filename"))
    text = ET.tostring(root, encoding="unicode")
    return RobotURDF(path, version, text, efforts, visual_meshes, tuple(repairs))


def _package_root(urdf: Path, name: str) -> Path:
    """The ROS package folder ``name``: the ancestor of ``urdf`` named so that holds a package.xml, else the one an
    installed distribution ships (``installed_package_root``)."""
    for folder in urdf.parents:
        if folder.name == name and (folder / "package.xml").is_file():
            return folder
    root = installed_package_root(name)
    if root is None:
        raise ModelFileError(
            f"{urdf} refers to package://{name}/ but no folder {name!r} with a package.xml is above it, "
            "nor in an installed distribution"
        )
    return root


@functools.lru_cache(maxsize=32)
def installed_package_root(name: str) -> Path | None:
    """The folder ``name`` holding a ROS ``package.xml`` that an installed distribution ships (the distribution
    called ``name`` first, then every other), or None."""

    def root_in(dist: metadata.Distribution) -> Path | None:
        for f in dist.files or ():
            parts = Path(str(f)).parts
            if len(parts) >= 2 and parts[-1] == "package.xml" and parts[-2] == name:
                folder = Path(str(dist.locate_file(f))).parent
                if folder.is_dir():
                    return folder
        return None

    with contextlib.suppress(metadata.PackageNotFoundError):
        if (found := root_in(metadata.distribution(name))) is not None:
            return found
    for dist in metadata.distributions():
        if (found := root_in(dist)) is not None:
            return found
    return None


def _resolve_package_paths(root: ET.Element, urdf: Path) -> list[str]:
    roots: dict[str, Path] = {}
    n = 0
    for mesh in root.iter("mesh"):
        filename = mesh.get("filename", "")
        if filename.startswith("package://"):
            name, _, rest = filename[len("package://") :].partition("/")
            if name not in roots:
                roots[name] = _package_root(urdf, name)
            mesh.set("filename", str(roots[name] / rest))
            n += 1
        elif filename and not Path(filename).is_absolute():
            mesh.set("filename", str(urdf.parent / filename))
            n += 1
    return [f"{n} mesh paths made absolute (package:// resolved to the installed package)"] if n else []


def _inertia_matrix(el: ET.Element) -> np.ndarray:
    a = {k: float(el.get(k, "0")) for k in (*_MOMENTS, *_PRODUCTS)}
    return np.array([[a["ixx"], a["ixy"], a["ixz"]], [a["ixy"], a["iyy"], a["iyz"]], [a["ixz"], a["iyz"], a["izz"]]])


def _shape_moments(geometry: ET.Element, mass: float) -> tuple[float, float, float] | None:
    """Principal moments of a solid primitive of ``mass`` (its own axes), or None for a mesh."""
    if (c := geometry.find("cylinder")) is not None:
        r, length = float(c.get("radius")), float(c.get("length"))
        side = mass * (3.0 * r * r + length * length) / 12.0
        return side, side, 0.5 * mass * r * r
    if (b := geometry.find("box")) is not None:
        x, y, z = (float(v) for v in b.get("size").split())
        return mass * (y * y + z * z) / 12.0, mass * (x * x + z * z) / 12.0, mass * (x * x + y * y) / 12.0
    if (s := geometry.find("sphere")) is not None:
        r = float(s.get("radius"))
        return (0.4 * mass * r * r,) * 3
    return None


def _repair_inertias(root: ET.Element) -> list[str]:
    notes = []
    for link in root.findall("link"):
        inertial = link.find("inertial")
        if inertial is None or inertial.find("inertia") is None or inertial.find("mass") is None:
            continue
        name, el = link.get("name"), inertial.find("inertia")
        mass = float(inertial.find("mass").get("value"))
        matrix = _inertia_matrix(el)
        if mass > 0 and not matrix.any():
            collision = link.find("collision")
            moments = None if collision is None else _shape_moments(collision.find("geometry"), mass)
            if moments is None:
                raise ModelFileError(f"link {name!r} has a mass of {mass} kg, no inertia and no primitive collision")
            for k, v in zip(_MOMENTS, moments, strict=True):
                el.set(k, repr(v))
            for k in _PRODUCTS:
                el.set(k, "0")
            origin = inertial.find("origin")
            if origin is None:
                origin = ET.SubElement(inertial, "origin", xyz="0 0 0")
            c_origin = collision.find("origin")
            origin.set("rpy", c_origin.get("rpy", "0 0 0") if c_origin is not None else "0 0 0")
            notes.append(
                f"{name}: {mass} kg without inertia -> its collision shape's ({', '.join(map(repr, moments))})"
            )
        elif np.linalg.eigvalsh(matrix)[0] <= 0 and matrix.any():
            d = np.diag(matrix)
            if not (d.min() > 0 and 2.0 * d.max() <= d.sum() * (1 + 1e-12)):
                raise ModelFileError(
                    f"link {name!r}: inertia {matrix.tolist()} is not positive definite, nor its diagonal"
                )
            for k in _PRODUCTS:
                el.set(k, "0")
            ev = np.linalg.eigvalsh(matrix)
            notes.append(f"{name}: inertia not positive definite (eigenvalues {ev.tolist()}) -> its diagonal")
    return notes
