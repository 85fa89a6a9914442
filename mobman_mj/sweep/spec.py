"""A sweep file: its schema, validation, the points it spans and the fully resolved runs.

A sweep file is TOML (``scenarios/sweeps/*.toml`` are shipped)::

    name = "robustness"                 # required; a word
    description = "..."
    scenario = "paper"                  # required: a shipped scenario name, or a path relative to this file
    controllers = ["adaptive_robust", "my_law.py:MyLaw"]   # names, module:Name or file.py:Name (relative to
                                        # this file); default: the scenario's
    seeds = [0, 1]                      # a list, or a count n meaning 0..n-1 (default: the scenario's seed)
    plants = ["mujoco", "ideal"]        # the engines (PLANTS); default: the scenario's [plant] engine
    [set]                               # fixed overrides of the scenario, by dotted key (mobman_mj.overrides)
    duration_s = 20.0
    [grid]                              # every combination of these (the first key varies slowest)
    "nominal.scale" = [0.4, 0.7, 1.0]
    "disturbance.sin_amp[0]" = [0.0, 2.0]
    [random]                            # optional: `samples` points drawn with numpy's default_rng(seed)
    samples = 50
    seed = 1
    "plant.payload_kg" = { uniform = [0.0, 1.0] }          # [low, high)
    "gains.adaptive_robust.gamma" = { loguniform = [1.0, 100.0] }   # [low, high), 0 < low
    "sensors.delay_steps" = { choice = [0, 1, 3] }           # equally likely
    "initial.theta" = { normal = [0.785, 0.05] }             # [mean, standard deviation]

Keys may be quoted dotted keys (``"nominal.scale"``) or TOML's own nested tables (``nominal.scale = ...``
unquoted); both mean the same entry. With both [grid] and [random], every grid point is run with every random
sample (the same samples at each grid point). Each key is drawn in file order from one generator, so a sweep
file gives the same points on every machine.

Before anything is expanded, the runs are counted from the file (grid points x random samples x controllers x
plants x seeds, ``count_runs``): a sweep above ``limits.MAX_SWEEP_RUNS`` runs (or the ``max_runs`` given,
``mobman sweep --max-runs``) is a ``SweepSizeError`` at once, whatever its size. Then the points are validated
before anything runs (``scenario.from_dict``); a bad key or value is a ``ScenarioError`` naming the dotted field
and the point. A sweep of at most ``FULL_CHECK_POINTS`` points has every point's scenario built and validated;
a larger one has its parameter space validated once instead: each value of each grid key, and each random sample,
applied alone to the base (``_Axes``), then each point's resolved scenario made by combining their changes, with
``SPOT_CHECKS`` points spread over the sweep validated whole and compared with the combination (keys whose
changes touch the same entry, or a combination that differs, fall back to validating every point). A check
between two swept keys that each pass alone (``tail_start_s`` before a swept ``duration_s``) is then made by the
worker, before its run: such a run is an ``error`` row naming the field (docs/sweep-limits.md).

A run is one (point, controller, plant, seed): its fully resolved specification is plain data (the scenario as
``scenario.to_dict`` gives it, with ``controllers = [controller]``, ``plant.engine`` and ``seed`` set to the run's,
an MJCF scene and a law's file as absolute paths), and ``run_id`` is the first 16 hex digits of the SHA-256 of
its canonical JSON (sorted keys, shortest round-trip floats): the same run has the same id on every machine and in
every sweep file that reaches it, which is what ``--resume`` matches on.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from collections.abc import Collection, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mobman_mj import limits, overrides, resources
from mobman_mj import scenario as scn
from mobman_mj.errors import MobmanError, UnknownNameError, short_repr
from mobman_mj.plant_interface import ENGINES
from mobman_mj.scenario import Scenario, ScenarioError

#: The plants (engines) a run can close the loop on: the scenario schema's own list (``[plant] engine``).
PLANTS: tuple[str, ...] = ENGINES
DISTRIBUTIONS = ("uniform", "normal", "loguniform", "choice")
#: scenario keys a sweep decides itself, so that they cannot be set or swept
RESERVED = {
    "controllers": "the sweep's `controllers`",
    "seed": "the sweep's `seeds`",
    "name": "the sweep's `name`",
    "plant.engine": "the sweep's `plants`",
}
_TOP_KEYS = ("name", "description", "scenario", "controllers", "seeds", "plants", "set", "grid", "random")
#: sweeps of at most this many points have every point validated whole; larger ones their parameter space
FULL_CHECK_POINTS = 256
#: points of a larger sweep validated whole too, spread over it, and compared with their combined scenario
SPOT_CHECKS = 16


class SweepSizeError(MobmanError):
    """A sweep with more runs than its limit (``limits.MAX_SWEEP_RUNS`` or ``--max-runs``), refused before any of
    them is expanded."""

    def __init__(self, count: int, limit: int, breakdown: str, source: str = ""):
        self.count, self.limit = count, limit
        where = f"{source}: " if source else ""
        raise_to = (f"pass --max-runs N to raise it (up to {limits.MAX_SWEEP_RUNS_CEILING:,})"
                    if count <= limits.MAX_SWEEP_RUNS_CEILING else
                    f"that is above the ceiling of --max-runs ({limits.MAX_SWEEP_RUNS_CEILING:,}) too: split the "
                    "sweep into several files")  # fmt: skip
        super().__init__(f"{where}the sweep has {_count_text(count)} runs ({breakdown}), above the limit of "
                         f"{limit:,} runs; {raise_to}")  # fmt: skip


def _count_text(n: int) -> str:
    return f"{n:,}" if n < 10**15 else f"about {float(n):.3g}"


def sweeps_dir() -> Path:
    """The folder of the shipped sweep files."""
    return resources.scenarios_dir() / "sweeps"


def shipped() -> dict[str, Path]:
    """The shipped sweep files (``scenarios/sweeps/*.toml``), by name."""
    return {p.stem: p for p in sorted(sweeps_dir().glob("*.toml"))}


@dataclass(frozen=True)
class Distribution:
    """One [random] entry: ``kind`` in DISTRIBUTIONS and its arguments."""

    kind: str
    args: tuple[Any, ...]

    def draw(self, rng: np.random.Generator, n: int) -> list[Any]:
        """``n`` values (plain Python numbers, or the choice's own values)."""
        if self.kind == "uniform":
            return [float(x) for x in rng.uniform(self.args[0], self.args[1], n)]
        if self.kind == "normal":
            return [float(x) for x in rng.normal(self.args[0], self.args[1], n)]
        if self.kind == "loguniform":
            lo, hi = math.log(self.args[0]), math.log(self.args[1])
            return [float(math.exp(x)) for x in rng.uniform(lo, hi, n)]
        return [self.args[int(i)] for i in rng.integers(0, len(self.args), n)]


@dataclass(frozen=True)
class Run:
    """One run of a sweep: the point's swept values and the fully resolved specification (plain data)."""

    run_id: str
    controller: str  # the law's name
    law: str  # the spec that names it (a registered name, module:Name, /abs/path/file.py:Name)
    plant: str
    seed: int
    swept: dict[str, Any]
    scenario: dict[str, Any]

    def task(self) -> dict[str, Any]:
        """What a worker receives: plain data only (no arrays, no objects)."""
        return {"run_id": self.run_id, "controller": self.law, "plant": self.plant, "seed": self.seed,
                "scenario": self.scenario}  # fmt: skip


@dataclass(frozen=True)
class Sweep:
    """A validated sweep file. ``runs`` are in point order, then controller, plant, seed."""

    name: str
    description: str
    source: str
    scenario: Scenario  # the base, with [set] applied
    controllers: tuple[str, ...]  # the laws' names (their specs: Run.law)
    seeds: tuple[int, ...]
    plants: tuple[str, ...]
    fixed: dict[str, Any]
    grid: dict[str, tuple[Any, ...]]
    random: dict[str, Distribution]
    samples: int
    random_seed: int
    runs: tuple[Run, ...] = field(repr=False)

    @property
    def swept_keys(self) -> tuple[str, ...]:
        """The columns of the swept keys: the grid's, then the random ones, in file order."""
        return (*self.grid, *self.random)

    def values(self, key: str) -> tuple[Any, ...]:
        """The distinct resolved values of swept ``key`` over the runs, in run order (a grid axis's ticks)."""
        seen: dict[str, Any] = {}
        for r in self.runs:
            seen.setdefault(canonical_json(r.swept[key]), r.swept[key])
        return tuple(seen.values())

    @property
    def axes(self) -> tuple[str, ...]:
        """The grid keys with more than one value (the axes of heatmaps and survival maps)."""
        return tuple(k for k, v in self.grid.items() if len(v) > 1)


def canonical_json(data: Any) -> str:
    """Sorted keys, no spaces, tuples as lists, floats in shortest round-trip form (``inf`` as ``Infinity``)."""
    return json.dumps(data, sort_keys=True, separators=(",", ":"), allow_nan=True)


def run_id(scenario: Mapping[str, Any], controller: str, plant: str, seed: int) -> str:
    """Stable id of a fully resolved run: 16 hex digits of the SHA-256 of its canonical JSON."""
    blob = canonical_json({"scenario": scenario, "controller": controller, "plant": plant, "seed": seed})
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def _flat(table: Mapping[str, Any], prefix: str, leaf) -> dict[str, Any]:
    """TOML's nested tables (unquoted dotted keys) -> {dotted key: value}; ``leaf(value)`` stops the descent."""
    out: dict[str, Any] = {}
    for k, v in table.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping) and not leaf(v):
            out.update(_flat(v, f"{key}.", leaf))
        else:
            out[key] = v
    return out


def _is_distribution(v: Mapping) -> bool:
    return len(v) == 1 and next(iter(v)) in DISTRIBUTIONS


def _whole(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _distribution(key: str, v: Any, src: str) -> Distribution:
    fld = f"random.{key}"
    if not (isinstance(v, Mapping) and _is_distribution(v)):
        raise ScenarioError(fld, f"must be a table with one of {', '.join(DISTRIBUTIONS)}, e.g. "
                                 f"{{ uniform = [0.0, 1.0] }}; got {v!r}", src)  # fmt: skip
    kind, args = next(iter(v.items()))
    fld = f"{fld}.{kind}"
    if not isinstance(args, list) or not args:
        raise ScenarioError(fld, f"must be a non-empty list, got {args!r}", src)
    if kind == "choice":
        return Distribution(kind, tuple(args))
    if len(args) != 2 or not all(_number(a) for a in args):
        raise ScenarioError(fld, f"must be two finite numbers, got {args!r}", src)
    a, b = float(args[0]), float(args[1])
    if kind == "normal" and not b > 0:
        raise ScenarioError(fld, f"[mean, std]: the standard deviation must be > 0, got {b}", src)
    if kind in ("uniform", "loguniform") and not a < b:
        raise ScenarioError(fld, f"[low, high]: low must be below high, got {args!r}", src)
    if kind == "loguniform" and not a > 0:
        raise ScenarioError(fld, f"[low, high]: low must be > 0, got {a}", src)
    return Distribution(kind, (a, b))


def distribution(key: str, value: Any, source: str = "") -> Distribution:
    """One ``[random]`` entry as a sweep file writes it (``{ uniform = [0.0, 1.0] }``, ...), validated: else a
    ``ScenarioError`` naming ``random.<key>`` (for draws outside a sweep: ``mobman_mj.gym``'s ``randomize``)."""
    return _distribution(key, value, source)


def _check_key(table: str, key: str, src: str) -> None:
    try:
        overrides.parse_key(key)
    except ScenarioError as exc:
        raise ScenarioError(f"{table}.{key}", str(exc).split(": ", 1)[-1], src) from None
    for r, use in RESERVED.items():
        if key == r or key.startswith((f"{r}.", f"{r}[")):
            raise ScenarioError(f"{table}.{key}", f"cannot be set here: use {use}", src)


def _names(value: Any, fld: str, valid: Collection[str], kind: str, src: str) -> tuple[str, ...]:
    if not isinstance(value, list) or not value:
        raise ScenarioError(fld, f"must be a non-empty list of {kind} names", src)
    for i, n in enumerate(value):
        if n not in valid:
            raise ScenarioError(f"{fld}[{i}]", f"unknown {kind} {n!r}; valid: {', '.join(valid)}", src)
    if len(set(value)) != len(value):
        raise ScenarioError(fld, f"names a {kind} twice: {value!r}", src)
    return tuple(value)


def _laws(data: Mapping[str, Any], base: Scenario, src: str) -> dict[str, str]:
    """{law name: its spec} of the sweep's controllers (default: the scenario's), a relative ``file.py:Name``
    made absolute against the file that names it (so that a worker elsewhere finds it)."""
    given = "controllers" in data
    specs = data["controllers"] if given else list(base.controllers)
    where = src if given else base.source
    folder = Path(where).parent if where else Path.cwd()
    if not isinstance(specs, list) or not specs or not all(isinstance(c, str) for c in specs):
        raise ScenarioError("controllers", "must be a non-empty list of controllers (names, module:Name or "
                            "file.py:Name)", src)  # fmt: skip
    out: dict[str, str] = {}
    for i, spec in enumerate(specs):
        target, sep, attr = spec.rpartition(":")
        if sep and target.endswith(".py") and not Path(target).is_absolute():
            spec = f"{(folder / target).resolve()}:{attr}"
        try:
            name = scn.law_of(base, spec).name
        except MobmanError as exc:
            raise ScenarioError(f"controllers[{i}]", str(exc), src) from None
        if name in out:
            raise ScenarioError(f"controllers[{i}]", f"names the law {name!r} twice", src)
        out[name] = spec
    return out


def _base(value: Any, src: str) -> Scenario:
    if not isinstance(value, str) or not value:
        raise ScenarioError("scenario", "required: a shipped scenario name or a path to a scenario file", src)
    files = scn.shipped()
    if value in files:
        return scn.load(files[value])
    p = Path(value)
    if not p.is_absolute() and src:
        p = Path(src).parent / p
    if p.is_file():
        return scn.load(p)
    raise ScenarioError("scenario", f"no shipped scenario {value!r} (valid: {', '.join(files)}) and no file {str(p)!r}",
                        src)  # fmt: skip


def _resolved(sc: Scenario) -> dict[str, Any]:
    """The scenario as plain data with an MJCF scene as an absolute path (what a worker elsewhere can open)."""
    d = scn.to_dict(sc)
    if sc.scene not in scn.SCENES:
        d["scene"] = str(sc.scene_path.resolve())
    return d


def _point_text(point: Mapping[str, Any]) -> str:
    return ", ".join(f"{k} = {v!r}" for k, v in point.items()) or "(the base scenario)"


_SEED_RANGE = "0 .. 2^63 - 1"


def _seeds(value: Any, src: str) -> tuple[int, ...]:
    if _whole(value):
        if not 1 <= value <= limits.MAX_SEED + 1:
            raise ScenarioError("seeds", f"a count must be >= 1 and at most 2^63 (the seeds 0 .. n-1, each in "
                                f"{_SEED_RANGE}), got {short_repr(value)}", src)  # fmt: skip
        return tuple(range(value))
    if isinstance(value, list) and value and all(_whole(s) for s in value):
        for i, s in enumerate(value):
            if not 0 <= s <= limits.MAX_SEED:
                raise ScenarioError(f"seeds[{i}]", f"a seed must be in {_SEED_RANGE} ({limits.MAX_SEED}), got "
                                    f"{short_repr(s)}", src)  # fmt: skip
        if len(set(value)) != len(value):
            raise ScenarioError("seeds", f"names a seed twice: {short_repr(value)}", src)
        return tuple(value)
    raise ScenarioError("seeds", f"must be a count n >= 1 or a non-empty list of whole numbers in {_SEED_RANGE}, "
                        f"got {short_repr(value)}", src)  # fmt: skip


def count_runs(data: Mapping[str, Any], n_laws: int) -> tuple[int, str]:
    """The number of runs a sweep table spans and how (``"4 grid points x 2 controllers x ..."``), from the table
    alone: nothing is expanded, so that a sweep of 10^12 runs is counted as fast as one of 4. ``n_laws``: the
    controllers when the table names none (the scenario's). Entries of the wrong type count 1 (their validation
    refuses them). An upper bound: runs that coincide (two random draws alike) are run once."""
    grid = data.get("grid", {})
    grid = _flat(grid, "", lambda v: False) if isinstance(grid, Mapping) else {}
    points = 1
    for v in grid.values():
        points *= len(v) if isinstance(v, list) and v else 1
    rnd = data.get("random", {})
    samples = rnd.get("samples") if isinstance(rnd, Mapping) else None
    samples = samples if _whole(samples) and samples >= 1 else 1
    laws = data.get("controllers")
    laws = len(laws) if isinstance(laws, list) and laws else n_laws
    plants = data.get("plants")
    plants = len(plants) if isinstance(plants, list) and plants else 1
    seeds = data.get("seeds")
    seeds = seeds if _whole(seeds) and seeds >= 1 else len(seeds) if isinstance(seeds, list) and seeds else 1
    parts = [(points, "grid points"), (samples, "random samples"), (laws, "controllers"), (plants, "plants"),
             (seeds, "seeds")]  # fmt: skip
    total = math.prod(n for n, _ in parts)
    return total, " x ".join(f"{_count_text(n)} {what}" for n, what in parts if n > 1 or what == "controllers")


def _tables(data: Mapping[str, Any], extra: Mapping[str, Any], src: str):
    """[set], [grid] and [random] as {dotted key: value}, {dotted key: values}, {dotted key: Distribution}, with
    the random table's samples and seed; each key checked, and in one table only."""
    tables = {}
    for t in ("set", "grid", "random"):
        v = data.get(t, {})
        if not isinstance(v, Mapping):
            raise ScenarioError(t, "must be a table", src)
        tables[t] = v
    fixed = {**_flat(tables["set"], "", lambda v: False), **extra}
    grid_in = _flat(tables["grid"], "", lambda v: False)
    rnd = dict(tables["random"])
    samples, rseed = rnd.pop("samples", None), rnd.pop("seed", None)
    # in [random] every entry is a table (a distribution), so a table holding no table is a leaf
    random_in = _flat(rnd, "", lambda v: not any(isinstance(x, Mapping) for x in v.values()))
    for t, keys in (("set", fixed), ("grid", grid_in), ("random", random_in)):
        for k in keys:
            _check_key(t, k, src)
    grid: dict[str, tuple[Any, ...]] = {}
    for k, values in grid_in.items():
        if not isinstance(values, list) or not values:
            raise ScenarioError(f"grid.{k}", f"must be a non-empty list of values, got {values!r}", src)
        if len({canonical_json(v) for v in values}) != len(values):
            raise ScenarioError(f"grid.{k}", f"lists a value twice: {values!r}", src)
        grid[k] = tuple(values)
    random = {k: _distribution(k, v, src) for k, v in random_in.items()}
    if random:
        if not (_whole(samples) and samples >= 1):
            raise ScenarioError("random.samples", f"required with random keys: a whole number >= 1, got {samples!r}",
                                src)  # fmt: skip
        rseed = 0 if rseed is None else rseed
        if not (_whole(rseed) and 0 <= rseed <= limits.MAX_SEED):
            raise ScenarioError("random.seed", f"must be a whole number in {_SEED_RANGE} ({limits.MAX_SEED}), got "
                                f"{short_repr(rseed)}", src)  # fmt: skip
    elif samples is not None:
        raise ScenarioError("random.samples", "given without any key to draw", src)
    elif rseed is not None:
        raise ScenarioError("random.seed", "given without any key to draw", src)
    named = {"set": fixed, "grid": grid, "random": random}
    for a, b in (("set", "grid"), ("set", "random"), ("grid", "random")):
        both = sorted(set(named[a]) & set(named[b]))
        if both:
            raise ScenarioError(f"{b}.{both[0]}", f"also in [{a}]: a key may appear in one table only", src)
    return fixed, grid, random, samples or 0, rseed or 0


def _check_gains_run(*tables: tuple[str, Mapping[str, Any]], laws: Mapping[str, str], src: str) -> None:
    """A ``gains.<law>.<key>`` set, gridded or drawn for a law the sweep does not run would change nothing: refused,
    naming the key and the sweep's laws."""
    for table, keys in tables:
        for k in keys:
            parts = k.split(".")
            if parts[0] == "gains" and len(parts) > 1 and parts[1] not in laws:
                raise ScenarioError(
                    f"{table}.{k}", f"gains of a law this sweep does not run; its controllers: {', '.join(laws)}",
                    src,
                )  # fmt: skip


def _runs(base: Mapping[str, Any], points, laws: Mapping[str, str], plants, seeds, source: str, src: str) -> list[Run]:
    """Every (point, law, plant, seed) fully resolved; each point's scenario validated first (a ScenarioError
    naming the field and the point)."""
    runs: list[Run] = []
    seen: set[str] = set()
    for point in points:
        resolved = _resolved(_apply(base, point, source, src))
        swept = {k: overrides.get(resolved, k) for k in point}
        swept = {k: list(v) if isinstance(v, tuple) else v for k, v in swept.items()}
        for c, law in laws.items():
            for p in plants:
                for s in seeds:
                    spec = {**resolved, "controllers": [law], "seed": s, "plant": {**resolved["plant"], "engine": p}}
                    spec = json.loads(canonical_json(spec))  # plain JSON data: lists, not tuples
                    rid = run_id(spec, law, p, s)
                    if rid in seen:  # two random draws (or a draw and a grid point) that coincide
                        continue
                    seen.add(rid)
                    runs.append(Run(rid, c, law, p, s, swept, spec))
    return runs


def from_dict(
    data: Mapping[str, Any],
    *,
    source: str = "",
    extra: Mapping[str, Any] | None = None,
    max_runs: int = limits.MAX_SWEEP_RUNS,
) -> Sweep:
    """Validate a sweep table (as parsed from TOML) and resolve every run. ``extra``: overrides applied after the
    file's [set] (``mobman sweep --set``). ``max_runs``: the most runs it may span (``count_runs``, checked before
    anything is expanded: a ``SweepSizeError``)."""
    src = source
    if not isinstance(data, Mapping):
        raise ScenarioError("(top level)", "must be a table", src)
    for k in data:
        if k not in _TOP_KEYS:
            raise ScenarioError(k, f"unknown key; valid keys: {', '.join(_TOP_KEYS)}", src)
    name = data.get("name")
    if not isinstance(name, str) or not name.replace("_", "").replace("-", "").isalnum():
        raise ScenarioError("name", f"required: a word (letters, digits, _ -), got {name!r}", src)
    description = data.get("description", "")
    if not isinstance(description, str):
        raise ScenarioError("description", "must be a string", src)
    base = _base(data.get("scenario"), src)
    count, breakdown = count_runs(data, len(base.controllers))
    if count > max_runs:
        raise SweepSizeError(count, max_runs, breakdown, src)
    laws = _laws(data, base, src)
    plants = _names(data.get("plants", [base.plant.engine]), "plants", PLANTS, "plant", src)
    seeds = _seeds(data.get("seeds", [base.seed]), src)
    fixed, grid, random, samples, rseed = _tables(data, extra or {}, src)
    _check_gains_run(("set", fixed), ("grid", grid), ("random", random), laws=laws, src=src)
    try:
        based = overrides.apply(scn.to_dict(base), {**fixed, "controllers": list(laws.values())}, source=base.source)
    except ScenarioError as exc:
        raise ScenarioError(f"set.{exc.field}", overrides.reason(exc), src) from None
    axes = _axes(grid, random, samples, rseed)
    if math.prod(len(a) for a in axes) <= FULL_CHECK_POINTS:
        runs = _runs(scn.to_dict(based), _points(axes), laws, plants, seeds, base.source, src)
    else:
        runs = _runs_of_space(based, axes, laws, plants, seeds, base.source, src)
    return Sweep(name, description, src, based, tuple(laws), seeds, plants, fixed, grid, random, samples, rseed,
                 tuple(runs))  # fmt: skip


def _axes(grid: Mapping[str, tuple], random: Mapping[str, Distribution], samples: int, seed: int) -> list[list[dict]]:
    """The sweep's axes, each a list of partial points: one per grid key (its values, first key slowest), then
    the random samples (every random key of one sample together), drawn in file order from one generator."""
    axes = [[{k: v} for v in values] for k, values in grid.items()]
    if random:
        rng = np.random.default_rng(seed)
        drawn = {k: d.draw(rng, samples) for k, d in random.items()}
        axes.append([{k: drawn[k][i] for k in random} for i in range(samples)])
    return axes


def _points(axes: list[list[dict]]):
    """Every combination of the axes' partial points (the first axis slowest): every grid combination, each
    with every random sample."""
    for combo in itertools.product(*axes):
        point: dict[str, Any] = {}
        for part in combo:
            point.update(part)
        yield point


def _plain(sc: Scenario) -> dict[str, Any]:
    """``_resolved(sc)`` as plain JSON data (lists, not tuples; what a run's ``scenario`` holds)."""
    return json.loads(canonical_json(_resolved(sc)))


_Path = tuple[str | int, ...]


def _changes(base: Any, new: Any, path: _Path = ()) -> dict[_Path, Any]:
    """The leaves of plain data ``new`` that differ from ``base``, by path (a table or a list of another shape:
    the node whole)."""
    if isinstance(base, dict) and isinstance(new, dict) and base.keys() == new.keys():
        out: dict[_Path, Any] = {}
        for k in new:
            out.update(_changes(base[k], new[k], (*path, k)))
        return out
    if isinstance(base, list) and isinstance(new, list) and len(base) == len(new):
        out = {}
        for i, (a, b) in enumerate(zip(base, new, strict=True)):
            out.update(_changes(a, b, (*path, i)))
        return out
    same = type(base) is type(new) and (base == new or (base != base and new != new))  # (nan is nan here)
    return {} if same else {path: new}


def _overlay(base: dict[str, Any], changes: Mapping[_Path, Any]) -> dict[str, Any]:
    """``base`` with ``changes`` set, copying only the tables and lists on their paths (the rest is shared)."""
    out = dict(base)
    copied: set[_Path] = {()}
    for path, value in changes.items():
        node: Any = out
        for i, k in enumerate(path[:-1]):
            here = path[: i + 1]
            if here not in copied:
                node[k] = dict(node[k]) if isinstance(node[k], dict) else list(node[k])
                copied.add(here)
            node = node[k]
        node[path[-1]] = value
    return out


def _overlap(a: _Path, b: _Path) -> bool:
    return a[: len(b)] == b or b[: len(a)] == a


def _run_of(resolved: Mapping[str, Any], c: str, law: str, p: str, s: int, swept: dict[str, Any]) -> Run:
    spec = {**resolved, "controllers": [law], "seed": s, "plant": {**resolved["plant"], "engine": p}}
    return Run(run_id(spec, law, p, s), c, law, p, s, swept, spec)


def _runs_of_space(based: Scenario, axes: list[list[dict]], laws: Mapping[str, str], plants, seeds, source: str,
                   src: str) -> list[Run]:  # fmt: skip
    """The runs of a large sweep, its parameter space validated once (see the module docstring): each axis's
    partial points applied alone to the base and validated, each point's scenario their changes combined;
    ``SPOT_CHECKS`` points spread over the sweep validated whole and compared. Falls back to ``_runs`` (every
    point validated) where two axes change the same entry, or a spot check differs."""
    base_data = scn.to_dict(based)
    base = _plain(based)
    changes: list[list[dict[_Path, Any]]] = []
    for axis in axes:
        row = []
        for part in axis:
            row.append(_changes(base, _plain(_apply(base_data, part, source, src))))
        changes.append(row)
    touched = [{p for ch in row for p in ch} for row in changes]
    separable = all(
        not _overlap(a, b) for i, ti in enumerate(touched) for tj in touched[i + 1 :] for a in ti for b in tj
    )
    sizes = [len(a) for a in axes]
    total = math.prod(sizes)
    if separable:
        for n in sorted({round(j * (total - 1) / max(SPOT_CHECKS - 1, 1)) for j in range(SPOT_CHECKS)}):
            idx = _index(n, sizes)
            point = {k: v for a, i in zip(axes, idx, strict=True) for k, v in a[i].items()}
            whole = _plain(_apply(base_data, point, source, src))
            combined = _overlay(base, {p: v for row, i in zip(changes, idx, strict=True) for p, v in row[i].items()})
            if canonical_json(whole) != canonical_json(combined):
                separable = False
                break
    if not separable:
        return _runs(base_data, _points(axes), laws, plants, seeds, source, src)
    runs: list[Run] = []
    seen: set[str] = set()
    for idx in itertools.product(*(range(n) for n in sizes)):
        point: dict[str, Any] = {}
        ch: dict[_Path, Any] = {}
        for a, row, i in zip(axes, changes, idx, strict=True):
            point.update(a[i])
            ch.update(row[i])
        resolved = _overlay(base, ch)
        swept = {k: overrides.get(resolved, k) for k in point}
        for c, law in laws.items():
            for p in plants:
                for s in seeds:
                    run = _run_of(resolved, c, law, p, s, swept)
                    if run.run_id not in seen:
                        seen.add(run.run_id)
                        runs.append(run)
    return runs


def _index(n: int, sizes: list[int]) -> tuple[int, ...]:
    """The axes' indices of the ``n``-th point (the first axis slowest)."""
    out = []
    for size in reversed(sizes):
        n, i = divmod(n, size)
        out.append(i)
    return tuple(reversed(out))


def _apply(base: Mapping[str, Any], point: Mapping[str, Any], source: str, src: str) -> Scenario:
    """``overrides.apply`` of a point; its error names the field and the point."""
    try:
        return overrides.apply(base, point, source=source)
    except ScenarioError as exc:
        where = f"(at the point {_point_text(point)})"
        raise ScenarioError(exc.field, f"{overrides.reason(exc)} {where}", src) from None


def load(path: str | Path, *, extra: Mapping[str, Any] | None = None, max_runs: int = limits.MAX_SWEEP_RUNS) -> Sweep:
    """Load and validate a sweep file (UTF-8 TOML, at most ``limits.MAX_SWEEP_BYTES``; ``extra``: overrides after
    its [set]; ``max_runs``: see ``from_dict``)."""
    data = scn.read_toml(path, "sweep", limits.MAX_SWEEP_BYTES)
    return from_dict(data, source=str(Path(path)), extra=extra, max_runs=max_runs)


def resolve(
    name_or_path: str | Path, *, extra: Mapping[str, Any] | None = None, max_runs: int = limits.MAX_SWEEP_RUNS
) -> Sweep:
    """A shipped sweep by name, or a sweep file by path."""
    s = str(name_or_path)
    files = shipped()
    if s in files:
        return load(files[s], extra=extra, max_runs=max_runs)
    if s.endswith(".toml") or Path(s).exists():
        return load(s, extra=extra, max_runs=max_runs)
    raise UnknownNameError("sweep", s, files)
