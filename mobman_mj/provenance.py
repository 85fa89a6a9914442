"""Provenance: what a run ran with, gathered once, so that every output says how to replay it.

One job: gather the facts (``gather`` for a run, ``sweep_provenance`` for a sweep) and compare two sets of them
(``differences``). The same document goes into a run's ``metrics.json`` (its ``provenance`` section, schema in
``metrics.py``), the Rerun recording's properties (``recording_properties``) and a sweep table's Parquet schema
metadata (``parquet_metadata``). A run's document::

    scenario   file: the saved resolved scenario's name ("scenario.toml"; null when the run wrote no folder),
               sha256: of that text's exact bytes (``scenario.dumps``), source: the original file as given ("" if none)
    law        spec: as given (a name, module:Name, file.py:Name), name: the law's ``name``, kind: builtin,
               entry_point, module or file, module: its module (null for a built-in or a file law), file: the file
               hashed (the module's file, or the law file, absolute; null for a built-in), sha256: of that file's
               bytes when the run started (null for a built-in: the package's commit covers it)
    mobman_mj  version, git_commit (40 hex digits) and git_dirty (tracked or untracked changes, ignored files
               aside) of the checkout the package runs from; both null when it is not a git checkout or git is
               missing (git runs once per process)
    versions   mujoco, pin, numpy, numba, rerun (rerun-sdk), python ("unknown" where a package is not installed)
    cpu        model: /proc/cpuinfo's model name (or Hardware / CPU part), platform.processor() elsewhere;
               flags: the CPU's flags (or ARM's Features), space-separated as the system lists them
    seed       the seed the run used
    command    entry: "cli" (a ``mobman`` command) or "library" (a call from Python); argv: the command line
               (``mobman ...`` as run, or the Python process's ``sys.argv``); call: the runner call with its
               arguments

A file law is hashed when the run starts: a process that imported it keeps the code it imported (the registry
caches modules), so edit it between processes, not within one.
"""

from __future__ import annotations

import contextlib
import contextvars
import functools
import hashlib
import json
import os
import platform
import subprocess
import sys
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Any

from mobman_mj import __version__

#: the resolved scenario's file name in a run's output folder
SCENARIO_FILE = "scenario.toml"
#: the Parquet schema metadata keys of a sweep table (JSON text): this session's provenance, and the earlier ones'
#: of the same table (``--resume``), oldest first
PARQUET_KEY = "mobman_mj.provenance"
PARQUET_EARLIER_KEY = "mobman_mj.provenance.earlier"
#: the distributions whose versions are recorded, by the name they have in ``versions``
DISTRIBUTIONS = {"mujoco": "mujoco", "pin": "pin", "numpy": "numpy", "numba": "numba", "rerun": "rerun-sdk"}
LAW_KINDS = ("builtin", "entry_point", "module", "file")
ENTRIES = ("cli", "library")


# --- the environment (the same for every run of a process: gathered once) ------------------------------------------
@functools.cache
def package_versions() -> dict[str, str]:
    """The versions of mujoco, pin, numpy, numba, rerun-sdk (as ``rerun``) and Python, from the installed
    distributions' metadata (nothing is imported); "unknown" for one that is not installed."""

    def v(dist: str) -> str:
        try:
            return metadata.version(dist)
        except metadata.PackageNotFoundError:
            return "unknown"

    return {**{k: v(d) for k, d in DISTRIBUTIONS.items()}, "python": platform.python_version()}


def _git(args: Sequence[str], cwd: Path) -> str | None:
    try:
        out = subprocess.run(["git", *args], cwd=cwd, capture_output=True, text=True, timeout=10, check=False)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout if out.returncode == 0 else None


@functools.cache
def git_state() -> tuple[str | None, bool | None]:
    """(commit, dirty) of the git checkout this package runs from (an editable install of the repository), or
    (None, None): not a checkout of this project (an installed wheel), or no git. Asked once per process."""
    pkg = Path(__file__).resolve().parent
    top = _git(["rev-parse", "--show-toplevel"], pkg)
    if top is None:
        return None, None
    root = Path(top.strip())
    if (root / "mobman_mj").resolve() != pkg or not (root / "pyproject.toml").is_file():
        return None, None  # the package lies in some other repository's tree (a virtual environment inside it)
    status = _git(["status", "--porcelain=v2", "--branch"], root)
    if status is None:
        return None, None
    commit, dirty = None, False
    for line in status.splitlines():
        if line.startswith("# branch.oid "):
            oid = line.split()[-1]
            commit = oid if len(oid) == 40 else None  # "(initial)": no commit yet
        elif line and not line.startswith("#"):
            dirty = True
    return commit, (dirty if commit is not None else None)


def mobman_info() -> dict[str, Any]:
    commit, dirty = git_state()
    return {"version": __version__, "git_commit": commit, "git_dirty": dirty}


def _cpuinfo() -> dict[str, str]:
    """The first processor's entries of /proc/cpuinfo (and the ARM-wide ones); {} where there is none."""
    out: dict[str, str] = {}
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as f:
            for line in f:
                k, sep, v = line.partition(":")
                if sep:
                    out.setdefault(k.strip(), v.strip())
    except OSError:
        pass
    return out


@functools.cache
def cpu() -> dict[str, str]:
    """The CPU's model name and flags (see the module docstring)."""
    info = _cpuinfo()
    model = info.get("model name") or info.get("Hardware") or info.get("CPU part") or platform.processor()
    flags = info.get("flags") or info.get("Features") or ""
    return {"model": model or platform.machine() or "unknown", "flags": " ".join(flags.split())}


def environment() -> dict[str, Any]:
    """What a process runs with, whatever it runs: ``mobman_mj``, ``versions``, ``cpu`` (copies)."""
    return {"mobman_mj": mobman_info(), "versions": dict(package_versions()), "cpu": dict(cpu())}


# --- what a run ran --------------------------------------------------------------------------------------------------
def sha256_bytes(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def sha256_file(path: str | os.PathLike) -> str:
    with open(path, "rb") as f:
        return hashlib.file_digest(f, "sha256").hexdigest()


def law_info(spec: str, law: type) -> dict[str, Any]:
    """The law's source: ``spec`` as given and the class it resolved to (``controllers.resolve``); the file its
    module was loaded from, hashed, for any law but a built-in."""
    from mobman_mj import controllers

    module = sys.modules.get(law.__module__)
    file = getattr(module, "__file__", None)
    if law in controllers.BUILTIN:
        kind, file = "builtin", None
    elif spec in controllers.registered():
        kind = "entry_point"
    else:
        target = spec.rpartition(":")[0]
        kind = "file" if target.endswith(".py") else "module"
    digest = None
    if file is not None:
        file = str(Path(file).resolve())
        try:
            digest = sha256_file(file)
        except OSError:
            digest = None
    return {
        "spec": spec,
        "name": law.name,
        "kind": kind,
        "module": None if kind in ("builtin", "file") else law.__module__,
        "file": file,
        "sha256": digest,
    }


_COMMAND: contextvars.ContextVar[list[str] | None] = contextvars.ContextVar("mobman_command", default=None)


@contextlib.contextmanager
def cli_command(argv: Sequence[str]) -> Iterator[None]:
    """Within this block, runs record ``argv`` as a ``mobman`` command line (``cli.main`` sets it)."""
    token = _COMMAND.set([str(a) for a in argv])
    try:
        yield
    finally:
        _COMMAND.reset(token)


def command(call: str) -> dict[str, Any]:
    """The command that started a run: the ``mobman`` command line if there is one (``cli_command``), else the
    Python process's ``sys.argv``; ``call``: the runner call."""
    argv = _COMMAND.get()
    return {"entry": "library" if argv is None else "cli", "argv": list(sys.argv if argv is None else argv),
            "call": call}  # fmt: skip


def call_text(function: str, *args: Any, **kwargs: Any) -> str:
    """``function(arg, ..., key=value, ...)`` with each value's ``repr``."""
    parts = [repr(a) for a in args] + [f"{k}={v!r}" for k, v in kwargs.items()]
    return f"{function}({', '.join(parts)})"


def gather(
    *, scenario_text: str, scenario_file: str | None, source: str, spec: str, law: type, seed: int, call: str
) -> dict[str, Any]:
    """A run's provenance (see the module docstring). scenario_text: the resolved scenario as written
    (``scenario.dumps``); scenario_file: its name beside the outputs (None: not written); source: the original
    scenario file as given; spec, law: the law as named and as resolved; call: the runner call (``call_text``)."""
    env = environment()
    return {
        "scenario": {"file": scenario_file, "sha256": sha256_bytes(scenario_text.encode("utf-8")), "source": source},
        "law": law_info(spec, law),
        "mobman_mj": env["mobman_mj"],
        "versions": env["versions"],
        "cpu": env["cpu"],
        "seed": int(seed),
        "command": command(call),
    }


def sweep_provenance(sweep: Any, *, call: str = "") -> dict[str, Any]:
    """A sweep's provenance (``sweep.spec.Sweep``), for its table's metadata: the sweep file (its path as given and
    its sha256; null for a sweep not read from a file), each law's source (``law_info``, by name), and the
    environment and command of the process that ran the sweep (its workers' are checked against it:
    ``sweep.execute.check_workers``). Each row carries its own resolved scenario (``scenario_toml``)."""
    from mobman_mj import controllers

    src = sweep.source
    try:
        digest = sha256_file(src) if src and Path(src).is_file() else None
    except OSError:
        digest = None
    specs = {r.controller: r.law for r in sweep.runs}
    env = environment()
    return {
        "sweep": {"file": src or None, "sha256": digest, "name": sweep.name},
        "laws": {name: law_info(spec, controllers.resolve(spec)) for name, spec in specs.items()},
        "mobman_mj": env["mobman_mj"],
        "versions": env["versions"],
        "cpu": env["cpu"],
        "command": command(call),
    }


# --- where it goes ---------------------------------------------------------------------------------------------------
def _text(v: Any) -> str:
    return v if isinstance(v, str) else json.dumps(v)


def recording_properties(prov: Mapping[str, Any]) -> dict[str, dict[str, str]]:
    """The provenance as Rerun recording properties: one property per section, ``provenance_<section>``, its
    fields as text (a string as is, anything else as JSON: null, true, 3, ["mobman", "run"]), and
    ``provenance`` itself with the whole document as JSON (``json``)."""
    out: dict[str, dict[str, str]] = {"provenance": {"json": json.dumps(prov, sort_keys=True)}}
    for section, value in prov.items():
        if isinstance(value, Mapping):
            fields = {str(k): _text(v) for k, v in value.items() if not isinstance(v, Mapping)}
            fields.update({f"{k}_json": json.dumps(v) for k, v in value.items() if isinstance(v, Mapping)})
        else:
            fields = {"value": _text(value)}
        out[f"provenance_{section}"] = fields
    return out


def parquet_metadata(prov: Mapping[str, Any], earlier: Sequence[Mapping[str, Any]] = ()) -> dict[bytes, bytes]:
    """A sweep's provenance as Parquet schema metadata (``PARQUET_KEY``, and ``PARQUET_EARLIER_KEY`` when earlier
    sessions wrote the table), JSON text."""
    out = {PARQUET_KEY.encode(): json.dumps(prov, sort_keys=True).encode()}
    if earlier:
        out[PARQUET_EARLIER_KEY.encode()] = json.dumps(list(earlier), sort_keys=True).encode()
    return out


def from_parquet_metadata(meta: Mapping[bytes, bytes] | None) -> tuple[dict[str, Any] | None, list[dict[str, Any]]]:
    """(the latest session's provenance or None, the earlier ones') from a table's schema metadata."""
    meta = meta or {}
    latest = meta.get(PARQUET_KEY.encode())
    earlier = meta.get(PARQUET_EARLIER_KEY.encode())
    return (json.loads(latest) if latest else None), (json.loads(earlier) if earlier else [])


# --- replaying: what differs -----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Difference:
    """One fact that differs between a recorded provenance and the current one: ``field`` is its dotted path
    (``versions.mujoco``, ``law.sha256``), ``message`` says it in words."""

    field: str
    recorded: Any
    current: Any
    message: str

    def __str__(self) -> str:
        return self.message


#: the facts a replay compares, with how each is named in a message
_COMPARED = (
    ("mobman_mj.version", "mobman_mj"),
    ("mobman_mj.git_commit", "mobman_mj commit"),
    ("mobman_mj.git_dirty", "mobman_mj uncommitted changes"),
    *((f"versions.{k}", k) for k in (*DISTRIBUTIONS, "python")),
    ("cpu.model", "CPU model"),
)


def _get(doc: Mapping[str, Any], path: str) -> Any:
    node: Any = doc
    for part in path.split("."):
        if not isinstance(node, Mapping) or part not in node:
            return None
        node = node[part]
    return node


def _laws(doc: Mapping[str, Any]) -> dict[str, Mapping[str, Any]]:
    """A run's law, or a sweep's laws, by the dotted path of their section."""
    out: dict[str, Mapping[str, Any]] = {}
    if isinstance(doc.get("law"), Mapping):
        out["law"] = doc["law"]
    for name, law in (doc.get("laws") or {}).items():
        if isinstance(law, Mapping):
            out[f"laws.{name}"] = law
    return out


def differences(recorded: Mapping[str, Any], current: Mapping[str, Any]) -> list[Difference]:
    """What differs between a run's (or a sweep's) recorded provenance and ``current`` (the same facts gathered
    now): each version of ``versions`` and of mobman_mj (its version, commit and dirty flag), the CPU model and
    flags, each law's source (kind, file, sha256) and the scenario's sha256. A fact missing from one side counts as
    differing. Empty: the environment is the recorded one, as far as these facts go."""
    out: list[Difference] = []

    def add(fld: str, a: Any, b: Any, message: str) -> None:
        out.append(Difference(fld, a, b, message))

    for fld, label in _COMPARED:
        a, b = _get(recorded, fld), _get(current, fld)
        if a != b:
            add(fld, a, b, f"{label} {_word(a)} recorded, {_word(b)} here")
    fa, fb = _get(recorded, "cpu.flags"), _get(current, "cpu.flags")
    if fa != fb:
        sa, sb = set((fa or "").split()), set((fb or "").split())
        parts = [f"only recorded: {' '.join(sorted(sa - sb))}" if sa - sb else "",
                 f"only here: {' '.join(sorted(sb - sa))}" if sb - sa else ""]  # fmt: skip
        add("cpu.flags", fa, fb, f"CPU flags differ ({'; '.join(p for p in parts if p) or 'order'})")
    la, lb = _laws(recorded), _laws(current)
    for key in sorted(set(la) | set(lb)):
        a, b = la.get(key), lb.get(key)
        if a is None or b is None:
            add(key, a, b, f"{key}: {'recorded only' if b is None else 'not recorded'}")
            continue
        where = a.get("file") or a.get("spec") or key
        for part in ("kind", "file", "sha256"):
            x, y = a.get(part), b.get(part)
            if x != y:
                what = (
                    f"law file {Path(where).name}: sha256" if part == "sha256" and a.get("file") else f"{key}.{part}:"
                )
                add(f"{key}.{part}", x, y, f"{what} {_word(x)} recorded, {_word(y)} now")
    sa, sb = _get(recorded, "scenario.sha256"), _get(current, "scenario.sha256")
    if (sa is not None or sb is not None) and sa != sb:
        add("scenario.sha256", sa, sb, f"scenario: sha256 {_word(sa)} recorded, {_word(sb)} now")
    return out


def _word(v: Any) -> str:
    if v is None:
        return "none"
    if isinstance(v, bool):
        return "yes" if v else "no"
    return str(v)
