"""Run a scenario: build plant, nominal model and controller from it, close the loop, write the outputs.

One run's output folder holds ``metrics.json`` (schema in ``metrics.py``),
``recording.rrd`` (unless recording is off) and ``figures/*.png``. A comparison
(``compare``) writes one such folder per controller, overlay figures in
``figures/`` and ``comparison.md``. Outputs are written even when a run aborts;
the recording is closed in every case, so what was sent stays readable.
"""

from __future__ import annotations

import json
import math
import platform
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from mobman_mj import __version__, faults
from mobman_mj.constraints import DriveGeometry, PlaneSurface
from mobman_mj.errors import InvalidParameterError
from mobman_mj.loop import Trajectory, initial_state, run
from mobman_mj.metrics import MetricsSink, validate
from mobman_mj.nominal import NominalModel
from mobman_mj.plant import Plant
from mobman_mj.reduction import ZETA, Reduction
from mobman_mj.scenario import Scenario, law_of, make_controller


@dataclass
class Setup:
    """Everything a run of a scenario needs but the controller."""

    plant: Plant
    reduction: Reduction
    q0: np.ndarray
    events_at: Callable[[float], str | None] | None


def build(scenario: Scenario) -> Setup:
    """The plant (true robot), the nominal reduction (with the model error) and the initial state."""
    path = scenario.scene_path
    plant = Plant.from_mjcf(
        path, variation=scenario.plant.build(), tip_friction=scenario.plant.tip_friction,
        spec_edits=faults.scene_edits(scenario.faults),
    )  # fmt: skip
    if scenario.timestep_s:
        plant.model.opt.timestep = scenario.timestep_s
    nominal = NominalModel.from_mjcf(path, variation=scenario.nominal.build())
    red = Reduction(nominal, DriveGeometry.from_model(plant.model), PlaneSurface.from_model(plant.model))
    ini = scenario.initial
    q0 = initial_state(red, x=ini.x, y=ini.y, theta=ini.theta, theta1=ini.theta1)
    steps = sorted(scenario.plant.payload_steps, key=lambda s: s.time_s)
    events_at = None
    if steps:
        pending = list(steps)

        def events_at(t: float) -> str | None:
            if pending and t >= pending[0].time_s:
                s = pending.pop(0)
                plant.set_payload_mass(s.mass_kg)
                return f"payload on link 2 set to {s.mass_kg:g} kg (the nominal model does not know)"
            return None

    return Setup(plant, red, q0, events_at)


def versions() -> dict[str, str]:
    def v(dist: str) -> str:
        try:
            return metadata.version(dist)
        except metadata.PackageNotFoundError:
            return "unknown"

    return {
        "mobman_mj": __version__,
        "mujoco": mujoco.__version__,
        "pin": v("pin"),
        "numpy": np.__version__,
        "python": platform.python_version(),
    }


def determinism_info() -> dict[str, str]:
    """What bit-for-bit reproducibility depends on: MuJoCo's build, the CPU architecture and its SIMD flags, and
    the BLAS kernel the control laws' products run on."""
    flags = ""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith(("flags", "Features")):
                    have = set(line.split(":", 1)[1].split())
                    flags = " ".join(x for x in ("sse4_2", "avx", "avx2", "fma", "avx512f", "asimd") if x in have)
                    break
    except OSError:
        pass
    from mobman_mj.blas import describe

    return {"mujoco": mujoco.__version__, "machine": platform.machine(), "cpu_flags": flags, "blas": describe()}


@dataclass
class RunResult:
    scenario: Scenario
    controller: str
    traj: Trajectory
    metrics: dict[str, Any]
    out_dir: Path | None = None
    files: dict[str, Path] = field(default_factory=dict)


class _Progress:
    """A tqdm bar that appears after one second and only on a terminal."""

    def __init__(self, desc: str, enabled: bool):
        self.bar = None
        if enabled and sys.stderr.isatty():
            from tqdm import tqdm

            self.bar = tqdm(desc=desc, unit="step", delay=1.0, leave=False, dynamic_ncols=True)

    def __call__(self, step: int, total: int) -> None:
        if self.bar is not None:
            self.bar.total = total
            self.bar.n = step
            self.bar.refresh()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def run_scenario(
    scenario: Scenario,
    controller: str,
    *,
    out_dir: Path | None = None,
    record: bool = True,
    figures: bool = True,
    keep_rows: bool = True,
    seed: int | None = None,
    duration_s: float | None = None,
    progress: bool = False,
) -> RunResult:
    """Run ``controller`` on ``scenario``; with ``out_dir``, write metrics.json, recording.rrd, figures.

    seed, duration_s: override the scenario's. keep_rows: keep every row in the returned Trajectory
    (needed for figures). record: write the Rerun recording (needs ``out_dir``).
    """
    law = law_of(scenario, controller)  # a registered name, module:Name or file.py:Name
    if seed is not None and not (isinstance(seed, int) and seed >= 0):
        raise InvalidParameterError("seed", seed, "must be a whole number >= 0")
    if duration_s is not None:
        # a tail window that would start after the shortened end falls back to the last half
        tail = {} if scenario.tail_start_s < duration_s else {"tail_start_s": -1.0}
        scenario = scenario.with_overrides(duration_s=float(duration_s), **tail)
    seed = scenario.seed if seed is None else seed
    setup = build(scenario)
    ctrl = make_controller(scenario, controller)
    controller = law.name
    sink = MetricsSink(tail_start_s=scenario.tail_start, settle_band=scenario.settle_band)
    fault_sink = faults.FaultMetrics(scenario.faults, settle_band=scenario.settle_band)
    sinks: list = [sink, fault_sink]
    files: dict[str, Path] = {}
    if out_dir is not None:
        out_dir = Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
        if record:
            from mobman_mj.recording import Recorder

            files["recording"] = out_dir / "recording.rrd"
            sinks.append(Recorder(files["recording"], plant=setup.plant, title=f"{scenario.name}: {controller}"))
    bar = _Progress(f"{scenario.name}/{controller}", progress)
    try:
        traj = run(
            plant=setup.plant, reduction=setup.reduction, controller=ctrl, reference=scenario.reference.build(),
            q0=setup.q0, duration_s=scenario.duration_s, disturbance=scenario.disturbance.build(),
            sensors=scenario.sensors.build(), seed=seed, decimation=scenario.decimation,
            lost_contact_timeout_s=scenario.lost_contact_timeout_s, events_at=setup.events_at,
            progress=bar, sinks=sinks, keep_rows=keep_rows or (figures and out_dir is not None),
            faults=scenario.faults or None,
        )  # fmt: skip
    finally:
        bar.close()
    simulated = traj.steps * traj.dt
    metrics: dict[str, Any] = {
        "schema_version": 1,
        "status": traj.status,
        "reason": traj.reason,
        "scenario": scenario.name,
        "scenario_file": scenario.source,
        "controller": controller,
        "seed": seed,
        "versions": versions(),
        "determinism": determinism_info(),
        "run": {
            "duration_s": scenario.duration_s,
            "simulated_s": simulated,
            "timestep_s": traj.dt,
            "steps": traj.steps,
            "tail_start_s": scenario.tail_start,
        },
        **sink.result(),
        "faults": fault_sink.result(),
        "timing": {
            "wall_s": traj.wall_s,
            "cpu_s": traj.cpu_s,
            "real_time_factor": simulated / traj.wall_s if traj.wall_s > 0 else 0.0,
            "us_per_step": traj.wall_s / max(traj.steps, 1) * 1e6,
        },
    }
    validate(metrics)
    res = RunResult(scenario, controller, traj, metrics, out_dir, files)
    if out_dir is not None:
        files["metrics"] = out_dir / "metrics.json"
        files["metrics"].write_text(json.dumps(metrics, indent=2) + "\n")
        if figures and traj.steps > 1:
            from mobman_mj.figures import write_figures

            for p in write_figures([(controller, traj)], out_dir=out_dir / "figures"):
                files[p.stem] = p
    return res


def compare(
    scenario: Scenario,
    names: Sequence[str] | None = None,
    *,
    out_dir: Path,
    record: bool = True,
    seed: int | None = None,
    duration_s: float | None = None,
    progress: bool = False,
) -> list[RunResult]:
    """Run each controller (default: the scenario's), write each run's outputs under ``out_dir/<controller>``,
    the overlay figures under ``out_dir/figures`` and the table ``out_dir/comparison.md``."""
    names = list(names or scenario.controllers)
    laws = [law_of(scenario, n).name for n in names]  # each resolves (a bad name fails before anything runs)
    out_dir = Path(out_dir)
    results = [
        run_scenario(
            scenario, n, out_dir=out_dir / law, record=record, seed=seed, duration_s=duration_s, progress=progress
        )
        for n, law in zip(names, laws, strict=True)
    ]
    from mobman_mj.figures import write_figures

    write_figures([(r.controller, r.traj) for r in results if r.traj.steps > 1], out_dir=out_dir / "figures")
    (out_dir / "comparison.md").write_text(comparison_table(results))
    return results


def _fmt(x: float | None, spec: str = ".4f") -> str:
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, spec)


def comparison_table(results: Sequence[RunResult]) -> str:
    """A Markdown table of the key metrics of each run."""
    if not results:
        return ""
    sc = results[0].scenario
    head = (
        ["controller", "status"]
        + [f"tail RMS {z}" for z in ZETA]
        + [f"tail max {z}" for z in ZETA]
        + ["force tail mean err (N)", "force tail RMS err (N)", "max lateral slip (m/s)", "contact losses"]
        + ["max abs tau (N m)", "tau TV (N m/s)", "saturated (s)", "real-time factor"]
    )
    lines = [
        f"Scenario `{sc.name}`: {sc.description}".rstrip(": "),
        "",
        f"Tail: t >= {sc.tail_start:g} s of {sc.duration_s:g} s. Units: y in m, theta and theta1 in rad.",
        "",
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
    ]
    for r in results:
        m = r.metrics
        tr, f, e = m["tracking"], m["force"], m["effort"]
        status = m["status"] if m["status"] == "completed" else f"aborted at {m['run']['simulated_s']:.2f} s"
        cells = [r.controller, status]
        cells += [_fmt(tr["tail_rms"][z]) for z in ZETA] + [_fmt(tr["tail_max"][z]) for z in ZETA]
        cells += [_fmt(f["tail_mean_error"], ".3f"), _fmt(f["tail_rms_error"], ".3f")]
        cells += [_fmt(m["slip"]["max_lateral_speed"], ".2e"), str(m["contact"]["losses"])]
        cells += [", ".join(_fmt(v, ".1f") for v in e["max_abs_tau"].values())]
        cells += [", ".join(_fmt(v, ".0f") for v in m["chattering"]["tau_total_variation_per_s"].values())]
        cells += [_fmt(e["saturated_time_s"], ".2f"), _fmt(m["timing"]["real_time_factor"], ".2f")]
        lines.append("| " + " | ".join(cells) + " |")
    aborted = [r for r in results if r.metrics["status"] != "completed"]
    if aborted:
        lines.append("")
        lines += [f"- `{r.controller}` aborted: {r.metrics['reason']}" for r in aborted]
    return "\n".join(lines) + "\n"
