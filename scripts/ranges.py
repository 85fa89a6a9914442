"""pyproject.toml's ranges with their upper bounds lifted, and what the registry has beyond them.

    python scripts/ranges.py lifted [PYPROJECT]       the requirements (dependencies and the dev, robots and gym
                                                      extras) with every upper bound (<, <=, ~=, ==X.*) removed,
                                                      one a line: what `make test-next` installs
    python scripts/ranges.py beyond LOCK LIFTED_LOCK [PYPROJECT]
                                                      the packages whose newest release (LIFTED_LOCK, compiled
                                                      from `lifted`) lies outside the range the lock (LOCK) was
                                                      compiled from: what `make lock` prints

Needs ``packaging`` (the tools venv of the Makefile has it).
"""

from __future__ import annotations

import re
import sys
import tomllib
from pathlib import Path

from packaging.requirements import Requirement
from packaging.specifiers import SpecifierSet
from packaging.utils import canonicalize_name

EXTRAS = ("dev", "robots", "gym")


def requirements(pyproject: Path) -> list[Requirement]:
    project = tomllib.loads(pyproject.read_text())["project"]
    reqs = list(project["dependencies"])
    for extra in EXTRAS:
        reqs += project.get("optional-dependencies", {}).get(extra, [])
    return [Requirement(r) for r in reqs]


def _is_upper(spec) -> bool:
    return spec.operator in ("<", "<=", "~=") or (spec.operator == "==" and spec.version.endswith(".*"))


def lifted(req: Requirement) -> Requirement:
    """``req`` without its upper bounds (a ``~=X.Y`` keeps its lower bound ``>=X.Y``)."""
    kept = [s for s in req.specifier if not _is_upper(s)]
    kept += [f">={s.version}" for s in req.specifier if s.operator == "~="]
    out = Requirement(str(req))
    out.specifier = SpecifierSet(",".join(str(s) for s in kept))
    return out


def pins(lock: Path) -> dict[str, str]:
    """name -> version of every ``name==version`` line of a compiled requirements file (all markers' pins joined)."""
    found: dict[str, set[str]] = {}
    for line in lock.read_text().splitlines():
        m = re.match(r"^([A-Za-z0-9_.\-]+)==([^\s;\\]+)", line)
        if m:
            found.setdefault(canonicalize_name(m[1]), set()).add(m[2])
    return {k: ", ".join(sorted(v)) for k, v in found.items()}


def beyond(lock: Path, lifted_lock: Path, pyproject: Path) -> list[str]:
    """Lines naming each direct requirement whose newest release is outside its range, then the other packages
    that would move with them."""
    locked, newest = pins(lock), pins(lifted_lock)
    direct = {canonicalize_name(r.name): r for r in requirements(pyproject)}
    lines = []
    for name, req in sorted(direct.items()):
        new = newest.get(name)
        if new and new != locked.get(name) and any(v not in req.specifier for v in new.split(", ")):
            lines.append(f"  {name}: {new} is out, outside the range {req.specifier} (locked {locked.get(name)})")
    moved = [n for n in sorted(set(locked) & set(newest)) if n not in direct and locked[n] != newest[n]]
    if lines and moved:
        lines.append(f"  the lifted lock also moves: {', '.join(f'{n} {locked[n]} -> {newest[n]}' for n in moved)}")
    return lines


def main(argv: list[str]) -> int:
    if argv[:1] == ["lifted"] and len(argv) <= 2:
        for req in requirements(Path(argv[1] if len(argv) > 1 else "pyproject.toml")):
            print(lifted(req))
        return 0
    if argv[:1] == ["beyond"] and len(argv) in (3, 4):
        lines = beyond(Path(argv[1]), Path(argv[2]), Path(argv[3] if len(argv) > 3 else "pyproject.toml"))
        print("newer releases outside pyproject.toml's ranges (try them with `make test-next`):" if lines else
              "no release outside pyproject.toml's ranges")  # fmt: skip
        print("\n".join(lines))
        return 0
    print(__doc__, file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
