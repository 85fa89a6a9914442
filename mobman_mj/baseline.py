"""Baselines of the metrics that matter, and the regression check against them.

A baseline file (``<dir>/<scenario>.json``) holds, for each controller, the
run's status and the metrics in ``KEYS``, with the settings that produced
them (scenario file, duration, seed) and what determinism depends on
(``runner.determinism_info``: MuJoCo's version, the CPU). ``check`` reruns
every scenario and controller and compares: a metric that got *worse* than
its tolerance allows is a regression; one that got *better* beyond it is
also reported, so that baselines stay true (update them on purpose with
``mobman baseline --update``, which prints what changed). All metrics here are
"lower is better". Regenerating without a change to the code gives identical
files (no timing is stored, floats are written exactly).

Tolerance of a metric: ``|new - old| <= max(rel * |old|, abs, 3 * spread)`` with
(rel, abs) from ``TOLERANCES`` by the metric's section, and ``spread`` how far
the metric moved when ``--update`` reran the case from initial states 1 nm (or
1 nrad) away, in four directions (``PERTURBATIONS``; the largest move, stored per
run). The runs are bit-for-bit deterministic for one engine, so any difference
comes from the code; the tolerances let a change of the code that moves the last
bits pass, and the spread covers the runs that chatter, where a last-bit
difference grows like a nudge. One nudge is not enough there: the
printed adaptive robust law's run of ``fault_arm_stuck`` has two outcomes (a
maximum slip of 0.28 or of 0.09-0.12 m/s) and lands in either with a 1e-12 m
change of the start. A run's status may be any that the base run and its nudged reruns had.

The runs give the same bits on every x86-64 CPU (``mobman_mj.fixed_order``; tests/test_portable_bits.py), but
not under another MuJoCo or Pinocchio: a baseline records the versions it was written under (``ENGINE``), and
a check under other versions is refused (``EngineMismatchError``, exit 2) rather than reported as regressions.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mobman_mj import argtypes, controllers, resources
from mobman_mj import scenario as scn
from mobman_mj.errors import EngineMismatchError, InvalidParameterError

#: the project's baselines, in a source checkout (relative to the current folder: run from the checkout's top)
DEFAULT_DIR = Path("tests") / "baselines"

#: the metrics stored in a baseline, as paths into metrics.json (a trailing ".*" takes every entry of a map)
KEYS = (
    "tracking.tail_rms.*",
    "tracking.tail_max.*",
    "force.tail_rms_error",
    "slip.max_lateral_speed",
    "contact.losses",
    "effort.max_abs_tau.*",
)
#: (relative, absolute) tolerance by section; units of the absolute part: m or rad, N, m/s, count, N m
TOLERANCES: dict[str, tuple[float, float]] = {
    "tracking": (0.02, 1e-5),
    "force": (0.02, 1e-3),
    "slip": (0.05, 1e-5),
    "contact": (0.0, 2.0),
    "effort": (0.02, 0.05),
}


def extract(metrics: Mapping[str, Any]) -> dict[str, float | None]:
    """The baseline's metrics of one run, as a flat map from dotted path to number (None where undefined)."""
    out: dict[str, float | None] = {}
    for key in KEYS:
        parts = key.split(".")
        node: Any = metrics
        for p in parts[:-1] if parts[-1] == "*" else parts:
            node = node[p]
        if parts[-1] == "*":
            for k, v in node.items():
                out[f"{'.'.join(parts[:-1])}.{k}"] = v
        else:
            out[key] = node
    return out


@dataclass(frozen=True)
class Finding:
    """One difference from the baseline: ``kind`` is "worse", "better", "status" or "missing"."""

    scenario: str
    controller: str
    metric: str
    old: Any
    new: Any
    kind: str

    def __str__(self) -> str:
        run = f"{self.scenario}/{self.controller}"
        if self.kind == "missing":
            return f"{run}: no baseline for this run; create it with `mobman baseline --update`"
        if self.kind == "status":
            return f"{run}: status changed from {self.old!r} to {self.new!r}"
        rel = ""
        if isinstance(self.old, (int, float)) and isinstance(self.new, (int, float)) and self.old:
            rel = f" ({(self.new - self.old) / abs(self.old):+.1%})"
        if self.kind == "worse":
            return f"{run}: {self.metric} regressed from {self.old!r} to {self.new!r}{rel}"
        return (
            f"{run}: {self.metric} improved from {self.old!r} to {self.new!r}{rel}, beyond the tolerance: "
            "update the baseline on purpose with `mobman baseline --update`"
        )


#: the perturbed reruns behind each run's measured spread: (``[initial]`` key, change in m or rad)
PERTURBATIONS = (("y", 1e-9), ("y", -1e-9), ("x", 1e-9), ("theta", 1e-9))
#: a metric's tolerance is at least this many times its spread under that perturbation
SPREAD_FACTOR = 3.0


def tolerance(metric: str, old: float, spread: float = 0.0) -> float:
    """max(rel |old|, abs, SPREAD_FACTOR spread): the section's tolerance, widened where the run is chaotic.

    ``spread`` is how much the metric moved when the run was repeated from the initial states of PERTURBATIONS
    (the largest move; stored in the baseline). For a smooth run it is about 1e-9 and changes nothing; where a law
    chatters, a last-bit difference (another CPU's kernels) grows like that perturbation, and the spread
    says how far such a metric can move without any change to the code.
    """
    rel, ab = TOLERANCES[metric.split(".")[0]]
    return max(rel * abs(old), ab, SPREAD_FACTOR * spread)


def compare_run(scenario: str, controller: str, old: Mapping[str, Any], new: Mapping[str, Any]) -> list[Finding]:
    """Findings for one run; ``old``/``new`` are {"status": ..., "metrics": extract(...)}."""
    found: list[Finding] = []
    if new["status"] != old["status"] and new["status"] not in old.get("perturbed_statuses", ()):
        found.append(Finding(scenario, controller, "status", old["status"], new["status"], "status"))
    for metric, o in old["metrics"].items():
        n = new["metrics"].get(metric)
        if o is None or n is None:
            if (o is None) != (n is None):
                found.append(Finding(scenario, controller, metric, o, n, "worse" if n is None else "better"))
            continue
        if abs(n - o) > tolerance(metric, o, old.get("spread", {}).get(metric) or 0.0):
            found.append(Finding(scenario, controller, metric, o, n, "worse" if n > o else "better"))
    return found


def _settings(sc: scn.Scenario, duration_s: float | None) -> dict[str, Any]:
    src = Path(sc.source).resolve()
    # a shipped scenario by its place in the repository, whatever folder the package is installed in
    rel = f"scenarios/{src.name}" if src.parent == resources.scenarios_dir().resolve() else src.name
    return {"scenario_file": rel, "duration_s": duration_s or sc.duration_s, "seed": sc.seed}


def _largest_move(value: float | None, others: Sequence[float | None]) -> float | None:
    """max |value - other| over the others defined where ``value`` is; None if there are none."""
    moves = [abs(value - o) for o in others if value is not None and o is not None]
    return max(moves) if moves else None


def measure(
    sc: scn.Scenario, names: Sequence[str] | None = None, *, duration_s: float | None = None, spread: bool = True
) -> dict[str, Any]:
    """Run every controller (default: all of ``controllers.CONTROLLERS``) on ``sc``; the baseline document.

    spread: also rerun each from the initial states of PERTURBATIONS and store how far each metric moved (the
    largest move over the reruns where both are defined) and the statuses the reruns ended with.
    """
    from mobman_mj.runner import determinism_info, run_scenario, versions

    nudged = []
    for key, change in PERTURBATIONS:
        data = scn.to_dict(sc)
        data["initial"][key] += change
        nudged.append(scn.from_dict(data, source=sc.source))
    runs = {}
    for name in names or controllers.CONTROLLERS:
        res = run_scenario(sc, name, duration_s=duration_s, record=False, figures=False, keep_rows=False)
        runs[name] = {"status": res.metrics["status"], "metrics": extract(res.metrics)}
        if spread:
            alts, statuses = [], []
            for other_sc in nudged:
                other = run_scenario(other_sc, name, duration_s=duration_s, record=False, figures=False,
                                     keep_rows=False)  # fmt: skip
                alts.append(extract(other.metrics))
                statuses.append(other.metrics["status"])
            runs[name]["perturbed_statuses"] = sorted(set(statuses))
            runs[name]["spread"] = {k: _largest_move(v, [a[k] for a in alts]) for k, v in runs[name]["metrics"].items()}
    v = versions()
    return {
        "scenario": sc.name,
        "settings": _settings(sc, duration_s),
        "engine": engine(),
        "versions": {k: v[k] for k in ("mujoco", "pin", "numpy")},
        "determinism": determinism_info(),
        "tolerances": {k: list(t) for k, t in TOLERANCES.items()},
        "spread": {"perturbations": [list(p) for p in PERTURBATIONS], "factor": SPREAD_FACTOR},
        "runs": runs,
    }


def dumps(doc: Mapping[str, Any]) -> str:
    """Stable text: sorted keys, floats as Python's shortest exact repr."""
    return json.dumps(doc, indent=2, sort_keys=True) + "\n"


def path_for(directory: Path, scenario: str) -> Path:
    return Path(directory) / f"{scenario}.json"


def load(directory: Path, scenario: str) -> dict[str, Any] | None:
    p = path_for(directory, scenario)
    if not p.is_file():
        return None
    try:
        doc = json.loads(p.read_text())
    except json.JSONDecodeError as exc:
        raise InvalidParameterError(str(p), "(file)", f"is not valid JSON: {exc}") from None
    if not (isinstance(doc, dict) and isinstance(doc.get("runs"), dict) and "settings" in doc):
        raise InvalidParameterError(str(p), "(file)", "is not a baseline file (no 'runs' and 'settings' tables)")
    return doc


#: the compiled libraries a run's bits follow (the plant's engine, the nominal model's): baselines record them
ENGINE = ("mujoco", "pin")


def engine() -> dict[str, str]:
    """The versions of ``ENGINE`` installed here."""
    from mobman_mj.runner import versions

    v = versions()
    return {k: v[k] for k in ENGINE}


def check_engine(doc: Mapping[str, Any], what: str) -> None:
    """Raise ``EngineMismatchError`` (naming both versions) if baseline ``doc`` was written under another engine
    than this machine's; ``what`` names the baseline in the message."""
    recorded = doc.get("engine") or {k: doc.get("versions", {}).get(k) for k in ENGINE}
    here = engine()
    if any(recorded.get(k) != here[k] for k in ENGINE):
        remedy = (
            "rewrite the baselines under this engine with `mobman baseline --update` (after checking that the "
            "change of engine is meant), or install the versions they belong to (the lock: `make`)"
        )
        raise EngineMismatchError(what, recorded, here, remedy)


def platform_note(doc: Mapping[str, Any]) -> str:
    """A line on the CPU the baseline was written on against this one (the engine is checked by ``check_engine``)."""
    from mobman_mj.runner import determinism_info

    here, there = determinism_info(), doc.get("determinism", {})
    if (there.get("machine"), there.get("cpu_flags")) == (here["machine"], here["cpu_flags"]):
        return "written on a CPU of the same kind as this one"
    return (
        f"written on {there.get('machine')} ({there.get('cpu_flags')}), this is {here['machine']} "
        f"({here['cpu_flags']}); the runs' bits do not depend on the CPU's kind (tests/test_portable_bits.py)"
    )


def check(
    scenarios: Iterable[scn.Scenario], directory: Path = DEFAULT_DIR, *, names: Sequence[str] | None = None
) -> tuple[list[Finding], list[str]]:
    """Rerun and compare against the baselines in ``directory``; returns the findings and notes."""
    findings: list[Finding] = []
    notes: list[str] = []
    for sc in scenarios:
        doc = load(directory, sc.name)
        if doc is None:
            findings.append(Finding(sc.name, "*", "", None, None, "missing"))
            continue
        check_engine(doc, f"the baseline {path_for(directory, sc.name)}")
        asked = list(names or doc["runs"])
        missing = [n for n in asked if n not in doc["runs"]]
        findings += [Finding(sc.name, n, "", None, None, "missing") for n in missing]
        present = [n for n in asked if n in doc["runs"]]
        if present:
            new = measure(sc, present, duration_s=doc["settings"]["duration_s"], spread=False)
            for ctrl, run in new["runs"].items():
                findings += compare_run(sc.name, ctrl, doc["runs"][ctrl], run)
        notes.append(f"{sc.name}: {platform_note(doc)}")
    return findings, notes


def diff(old: Mapping[str, Any] | None, new: Mapping[str, Any]) -> list[str]:
    """Lines describing what changed between two baseline documents."""
    if old is None:
        return [f"{new['scenario']}: new baseline with {', '.join(new['runs'])}"]
    lines = []
    for section in ("settings", "engine", "versions", "determinism"):
        if old.get(section) != new.get(section):
            lines.append(f"{new['scenario']}: {section} {old.get(section)} -> {new.get(section)}")
    for ctrl, run in new["runs"].items():
        o = old["runs"].get(ctrl)
        if o is None:
            lines.append(f"{new['scenario']}/{ctrl}: added")
            continue
        if o["status"] != run["status"]:
            lines.append(f"{new['scenario']}/{ctrl}: status {o['status']} -> {run['status']}")
        for m, v in run["metrics"].items():
            ov = o["metrics"].get(m)
            if ov != v and not (isinstance(ov, float) and isinstance(v, float) and math.isnan(ov) and math.isnan(v)):
                lines.append(f"{new['scenario']}/{ctrl}: {m} {ov!r} -> {v!r}")
    for ctrl in old["runs"]:
        if ctrl not in new["runs"]:
            lines.append(f"{new['scenario']}/{ctrl}: removed")
    return lines


def update(
    scenarios: Iterable[scn.Scenario],
    directory: Path = DEFAULT_DIR,
    *,
    names: Sequence[str] | None = None,
    duration_s: float | None = None,
) -> list[str]:
    """Regenerate the baselines in ``directory``; returns the lines of the diff (empty: nothing changed).

    With ``names`` only those controllers are rerun: their entries are replaced or added, and the other
    controllers' entries of an existing file are kept as they are (a new law gets its baselines without
    rewriting the others'), which needs the file's settings and engine to be the run's; else
    ``InvalidParameterError`` (regenerate every controller then). A file with no other controllers' entries is
    rewritten whatever its settings."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    lines: list[str] = []
    for sc in scenarios:
        old = load(directory, sc.name)
        new = measure(sc, names, duration_s=duration_s)
        others = [c for c in (old or {}).get("runs", {}) if c not in new["runs"]]
        if names and others:
            for section in ("settings", "engine", "versions", "determinism", "tolerances", "spread"):
                if old.get(section) != new.get(section):
                    raise InvalidParameterError(
                        "--controllers", ",".join(names), f"{path_for(directory, sc.name)} was written with other "
                        f"{section} ({old.get(section)} against {new.get(section)}): update every controller",
                    )  # fmt: skip
            new["runs"] = {**old["runs"], **new["runs"]}
        changes = diff(old, new)
        text = dumps(new)
        p = path_for(directory, sc.name)
        if not p.is_file() or p.read_text() != text:
            p.write_text(text)
            if not changes:
                changes = [f"{sc.name}: the measured spreads (or the file's layout) changed, the metrics did not"]
        lines += changes
    return lines


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "baseline",
        help="check the metrics of every scenario and controller against committed baselines, or update them",
        description="Rerun each scenario with each controller and compare the metrics that matter "
        f"({', '.join(KEYS)}) with the baselines in DIR. Exit 1 on any difference beyond the tolerances "
        "(worse or better). With --update, rewrite the baselines and print what changed.",
    )
    p.add_argument("scenarios", nargs="*", metavar="NAME|FILE", help="scenarios (default: every shipped one)")
    p.add_argument("--dir", type=argtypes.folder, default=DEFAULT_DIR, help=f"baseline folder (default: {DEFAULT_DIR})")
    p.add_argument("--update", action="store_true", help="regenerate the baselines and print the diff")
    p.add_argument(
        "--controllers", type=argtypes.names("controller"), metavar="A,B,...",
        help="controllers (default: every controller)",
    )  # fmt: skip
    p.add_argument("--duration", type=argtypes.seconds, metavar="S", help="with --update: a shorter horizon (s)")
    p.set_defaults(func=_main)


def _main(args) -> int:
    folder = Path(args.dir)
    if folder.exists() and not folder.is_dir():
        raise InvalidParameterError("--dir", str(folder), "is a file, not a folder of baselines")
    if not args.update and not folder.is_dir():
        raise InvalidParameterError("--dir", str(folder), "no such folder (write baselines there with --update)")
    scs = [scn.resolve(s) for s in args.scenarios] or [scn.load(p) for p in scn.shipped().values()]
    names = args.controllers
    if args.update:
        lines = update(scs, args.dir, names=names, duration_s=args.duration)
        print("\n".join(lines) if lines else "baselines unchanged")
        return 0
    findings, notes = check(scs, args.dir, names=names)
    for n in notes:
        print(n)
    for f in findings:
        print(f)
    print(f"{len(findings)} difference(s) beyond the tolerances" if findings else "all runs match their baselines")
    return 1 if findings else 0
