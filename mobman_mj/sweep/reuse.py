"""A worker's compiled plants and models, kept between its runs (issue 14): ``BuildCache``.

What building a run costs is compiling (``runner.compile_models``): the MuJoCo plant (MjSpec compile, about 3 ms)
and a Pinocchio model per ``NominalModel`` (about 6 ms each: the nominal model, and for the ideal engine the
true one). A worker keeps them in a ``BuildCache``, in two pools of a few entries each, least recently used out
first:

* plants, keyed by ``plant_key``: the robot (``robot_fingerprint``: a scene, the file and the files it includes,
  by content: SHA-256; a robot read from a URDF, its description and its URDF file), the timestep, the
  ``[plant]`` variation (scale, body scales, payload), and for a scene the tip friction and the plant faults that
  add scene geometry (their index and table: ``surface_step``, ``surface_gap``, ``friction_patch``), for a URDF
  robot its force sensor and the payload body at its tip (``runner.urdf_payload_kg``);
* Pinocchio models, keyed by ``model_key``: the robot and a variation, as the nominal model (``[nominal]``) or as
  the ideal engine's true robot (``[plant]``): one pool, so that a model compiled as a run's nominal model
  serves as another's true robot where their variations match.

Everything else is built for every run: the controller, the reductions, the ideal plant (its integrator state),
the initial state and the payload steps' schedule (``runner.build``). What a run changes in what it reuses is
restored before the next (``runner.Models.rewind``): the plant's MjData (``mj_resetData``: time, state,
controls, the applied forces of a push, warm start, warning counters), the applied torques, and what the
plant's methods change in its model (the payload a step or a drop set, with the model's derived constants; the
wheels' friction a patch set; the surface tiles in use); each Pinocchio model gets a fresh data. The tests compare
every array of a plant's model and data, rewound after every one of its methods that changes it, with a fresh
build's, and a mixed sequence of runs (scenarios interleaved, seeds, payload steps, faults, an abort, the ideal
engine) with fresh runs, metric for metric and row for row.

Where a run does not reuse (the rule): a run whose scenario's keys have no free entry compiles its own (the first
run of a key, or a key evicted since; a second run of the same key at the same time, on another thread of the
worker); and a run that raises gives nothing back (its plant may be half-way through a change). Every other run
reuses. Not in the keys: asset files a scene or a URDF loads besides its includes (meshes, textures): a worker
does not see such a file change while it runs.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import hashlib
import threading
import xml.etree.ElementTree as ET
from collections import OrderedDict
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from mobman_mj.errors import InvalidParameterError, MobmanError
from mobman_mj.faults import PlantFault
from mobman_mj.runner import Models, compile_model, compile_plant, urdf_model_inputs, urdf_payload_kg
from mobman_mj.scenario import Scenario, scenario_robot, written_in_mjcf
from mobman_mj.sweep.spec import canonical_json

#: entries each pool holds (plants; Pinocchio models)
DEFAULT_SIZE = 4


# --- the keys ---------------------------------------------------------------------------------------------------
#: a scene's files and their contents' SHA-256 (``scene_fingerprint``)
Fingerprint = tuple[tuple[str, str | None], ...]
#: the includes of the MJCF texts seen, by their SHA-256 (``_includes``)
_INCLUDES: dict[str, tuple[str, ...]] = {}


def _includes(digest: str, text: bytes) -> tuple[str, ...]:
    """The ``file`` of every ``<include>`` of the MJCF ``text`` (whose SHA-256 is ``digest``), parsed once per
    content; none if it does not parse (the compile then says why)."""
    if digest not in _INCLUDES:
        try:
            files = tuple(e.get("file", "") for e in ET.fromstring(text).iter("include"))
        except ET.ParseError:
            files = ()
        if len(_INCLUDES) >= 64:
            _INCLUDES.clear()
        _INCLUDES[digest] = files
    return _INCLUDES[digest]


def scene_fingerprint(path: str | Path) -> Fingerprint:
    """``(file, SHA-256 of its bytes)`` of the scene file and of every file it includes, recursively (resolved
    against the scene's folder, as ``mjcf`` and MuJoCo do); None for a file that cannot be read."""
    path = Path(path)
    out: list[tuple[str, str | None]] = []
    todo, seen = [path], set()
    while todo:
        p = todo.pop(0)
        if p in seen:
            continue
        seen.add(p)
        try:
            data = p.read_bytes()
        except OSError:
            out.append((str(p), None))
            continue
        digest = hashlib.sha256(data).hexdigest()
        out.append((str(p), digest))
        todo += [path.parent / f for f in _includes(digest, data)]
    return tuple(out)


def robot_fingerprint(scenario: Scenario) -> Fingerprint:
    """What a scenario's robot is compiled from, by content: a robot written in MJCF, its scene's files
    (``scene_fingerprint``); a robot read from a URDF, its description (its fields' ``repr``) and its URDF file, by
    their SHA-256 (None for a file that cannot be read)."""
    if written_in_mjcf(scenario):
        return scene_fingerprint(scenario.scene_path)
    desc = scenario_robot(scenario)
    described = ("description", hashlib.sha256(repr(desc).encode()).hexdigest())
    try:
        path = _urdf_file(desc)
    except MobmanError:  # (no URDF to be found: the compile says why, naming the scenario's robot)
        return (described, ("urdf", None))
    try:
        digest: str | None = hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError:
        digest = None
    return (described, (str(path), digest))


@functools.lru_cache(maxsize=32)
def _urdf_file(desc: Any) -> Path:
    """The URDF file of the description ``desc`` (``robots.urdf.urdf_path``), located once per worker process:
    finding an installed distribution's file walks its record of files (about 10 ms for TIAGo's); a worker does
    not see a distribution reinstalled while it runs."""
    from mobman_mj.robots.urdf import urdf_path

    return urdf_path(desc)[0]


def _variation(spec: Any) -> dict[str, Any]:
    """An inertial variation (``scenario.ModelError`` or ``PlantSpec``, built) as plain data."""
    v = spec.build()
    return {"scale": v.scale, "body_scales": dict(v.body_scales), "payload": dataclasses.asdict(v.payload)}


def _edits_geometry(fault: Any) -> bool:
    """Whether a fault adds scene geometry (its kind overrides ``PlantFault.edit_spec``)."""
    return isinstance(fault, PlantFault) and type(fault).edit_spec is not PlantFault.edit_spec


def plant_key(scenario: Scenario, *, scene: Fingerprint | None = None) -> str:
    """What ``runner.compile_plant`` compiles from (canonical JSON): the robot (``robot_fingerprint``), the
    timestep, the variation, and for a robot written in MJCF the tip friction and the scene geometry of the plant
    faults (each fault's index names its geometry), for a robot read from a URDF the force sensor and the payload
    at the tip (``runner.urdf_payload_kg``). ``scene``: the robot's ``robot_fingerprint`` if known."""
    key: dict[str, Any] = {
        "scene": robot_fingerprint(scenario) if scene is None else scene,
        "timestep_s": scenario.timestep_s,
        "variation": _variation(scenario.plant),
    }
    if written_in_mjcf(scenario):
        key["tip_friction"] = scenario.plant.tip_friction
        key["scene_edits"] = [(i, f.to_table()) for i, f in enumerate(scenario.faults) if _edits_geometry(f)]
    else:
        key["force_sensor"] = scenario.plant.force_sensor
        key["payload_kg"] = urdf_payload_kg(scenario)
    return canonical_json(key)


def model_key(scenario: Scenario, part: str, *, scene: Fingerprint | None = None) -> str:
    """What ``runner.compile_model(scenario, part)`` compiles from (canonical JSON): the robot and the variation
    of ``part`` ("nominal" or "plant"); for a robot read from a URDF, its scale and payload
    (``runner.urdf_model_inputs``). ``scene``: as in ``plant_key``."""
    if part not in ("nominal", "plant"):
        raise InvalidParameterError("part", part, "must be 'nominal' or 'plant'")
    scene = robot_fingerprint(scenario) if scene is None else scene
    if not written_in_mjcf(scenario):
        scale, payload_kg = urdf_model_inputs(scenario, part)
        return canonical_json({"scene": scene, "scale": scale, "payload_kg": payload_kg})
    spec = scenario.nominal if part == "nominal" else scenario.plant
    return canonical_json({"scene": scene, "variation": _variation(spec)})


# --- the cache --------------------------------------------------------------------------------------------------
class _Pool:
    """Free compiled objects by key, at most ``size`` of them, the least recently used given up first."""

    def __init__(self, size: int):
        self.size = size
        self._free: OrderedDict[str, list[Any]] = OrderedDict()
        self._lock = threading.Lock()
        self.hits = self.misses = 0

    def take(self, key: str, make: Callable[[], Any]) -> Any:
        """A free object of ``key`` (taken out: no other run gets it until ``give``), else ``make()``."""
        with self._lock:
            free = self._free.get(key)
            if free:
                obj = free.pop()
                if not free:
                    del self._free[key]
                self.hits += 1
                return obj
            self.misses += 1
        return make()  # (outside the lock: another thread may take or give meanwhile)

    def give(self, key: str, obj: Any) -> None:
        """``obj`` free again under ``key`` (the most recently used); the oldest beyond ``size`` given up."""
        with self._lock:
            self._free.setdefault(key, []).append(obj)
            self._free.move_to_end(key)
            while len(self) > self.size:
                oldest = next(iter(self._free))
                self._free[oldest].pop(0)
                if not self._free[oldest]:
                    del self._free[oldest]

    def __len__(self) -> int:
        return sum(len(v) for v in self._free.values())


class BuildCache:
    """A worker's compiled plants and Pinocchio models (see the module docstring); ``size``: entries per pool.
    Safe to share between threads: an entry serves one run at a time."""

    def __init__(self, size: int = DEFAULT_SIZE):
        if not (isinstance(size, int) and size >= 1):
            raise InvalidParameterError("size", size, "must be a whole number >= 1")
        self.plants, self.models = _Pool(size), _Pool(size)

    @contextlib.contextmanager
    def checkout(self, scenario: Scenario, engine: str | None = None) -> Iterator[Models]:
        """The ``runner.Models`` of a run of ``scenario`` in ``engine`` (default: its ``[plant] engine``), from
        the cache where it has them free (else compiled), for ``runner.run_scenario(models=...)`` (which rewinds
        them), for every robot. Given back when the block ends; dropped if it raises."""
        engine = scenario.plant.engine if engine is None else engine
        scene = robot_fingerprint(scenario)
        pk, nk = plant_key(scenario, scene=scene), model_key(scenario, "nominal", scene=scene)
        plant = self.plants.take(pk, lambda: compile_plant(scenario))
        taken: list[tuple[_Pool, str, Any]] = [(self.plants, pk, plant)]
        nominal = self.models.take(nk, lambda: compile_model(scenario, "nominal"))
        taken.append((self.models, nk, nominal))
        true_model = None
        if engine == "ideal":
            tk = model_key(scenario, "plant", scene=scene)
            true_model = self.models.take(tk, lambda: compile_model(scenario, "plant"))
            taken.append((self.models, tk, true_model))
        yield Models(*plant, nominal, true_model)
        for pool, key, obj in taken:  # (not reached when the block raised)
            pool.give(key, obj)

    @property
    def stats(self) -> dict[str, int]:
        """Hits and misses of each pool, and the entries free now."""
        return {
            "plant_hits": self.plants.hits, "plant_misses": self.plants.misses, "plants": len(self.plants),
            "model_hits": self.models.hits, "model_misses": self.models.misses, "models": len(self.models),
        }  # fmt: skip
