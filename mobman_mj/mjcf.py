"""Reading MJCF files: validation, include resolution, and the free-joint-less copy Pinocchio parses."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco

from mobman_mj import mjwarnings  # noqa: F401 (installs the handler: MuJoCo warnings to the log, not a file)
from mobman_mj.errors import ModelFileError


def load_spec(path: str | Path) -> mujoco.MjSpec:
    """``MjSpec`` of an MJCF file; a missing or malformed file raises ``ModelFileError``."""
    path = Path(path)
    if not path.is_file():
        raise ModelFileError(f"MJCF file not found: {path}")
    try:
        return mujoco.MjSpec.from_file(str(path))
    except Exception as exc:  # MuJoCo raises ValueError with the parser's message
        raise ModelFileError(f"cannot parse MJCF file {path}: {exc}") from exc


def compile_spec(spec: mujoco.MjSpec, source: str | Path) -> mujoco.MjModel:
    """Compile a spec; MuJoCo's compiler errors become ``ModelFileError`` naming the source."""
    try:
        return spec.compile()
    except Exception as exc:
        raise ModelFileError(f"cannot compile MJCF model {source}: {exc}") from exc


def _inline_includes(root: ET.Element, base: Path, depth: int = 0) -> None:
    if depth > 16:
        raise ModelFileError(f"MJCF includes nested deeper than 16 levels under {base}")
    for parent in list(root.iter()):
        for i, child in enumerate(list(parent)):
            if child.tag != "include":
                continue
            inc = base / child.get("file", "")
            try:
                sub = ET.parse(inc).getroot()
            except (OSError, ET.ParseError) as exc:
                raise ModelFileError(f"cannot read included MJCF file {inc}: {exc}") from exc
            _inline_includes(sub, base, depth + 1)
            parent.remove(child)
            # the included file's <mujoco> children take the place of the <include>
            for j, grandchild in enumerate(list(sub)):
                parent.insert(i + j, grandchild)


def flattened_xml(path: str | Path, *, drop_root_freejoint: bool) -> tuple[str, bool]:
    """The MJCF text of ``path`` with ``<include>`` inlined, and optionally the root body's free joint removed.

    Numbers keep the file's full precision (``MjSpec.to_xml`` rounds to 6 digits).
    Returns ``(xml, had_free_joint)``.
    """
    path = Path(path)
    try:
        tree = ET.parse(path)
    except (OSError, ET.ParseError) as exc:
        raise ModelFileError(f"cannot read MJCF file {path}: {exc}") from exc
    root = tree.getroot()
    _inline_includes(root, path.parent)
    # one <worldbody>: Pinocchio's parser mishandles several (it adds the bodies twice)
    worlds = root.findall("worldbody")
    for extra in worlds[1:]:
        worlds[0].extend(list(extra))
        root.remove(extra)
    had_free = False
    for world in root.iter("worldbody"):
        for body in world.findall("body"):
            for j in list(body):
                if j.tag == "freejoint" or (j.tag == "joint" and j.get("type") == "free"):
                    had_free = True
                    if drop_root_freejoint:
                        body.remove(j)
    return ET.tostring(root, encoding="unicode"), had_free
