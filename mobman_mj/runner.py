"""Run a scenario: build plant, nominal model and controller from it, close the loop, write the outputs.

One run's output folder holds ``scenario.toml`` (the resolved scenario the run ran: ``scenario.dumps``),
``metrics.json`` (schema in ``metrics.py``; its ``provenance``, ``provenance.gather``), ``recording.rrd``
(unless recording is off), ``figures/*.png`` and, if asked, ``rows.parquet`` (every row, streamed:
``rows.py``). A comparison
(``compare``) writes one such folder per controller, overlay figures in
``figures/`` and ``comparison.md``. Every run that started writes its
``metrics.json``, with status completed, aborted or interrupted (a ``stop``
request, see ``stop.py``), even when the loop raised; the recording is closed in
every case, so what was sent stays readable. An output folder is held by one run
at a time and cleared of an earlier run's outputs first (``outputs.OutputFolder``).
The figures come from a streaming min/max decimation sink (``figures.FigureSink``),
so a run keeps no rows unless asked (``keep_rows``) and its memory does not grow
with its length.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import json
import math
import platform
import sys
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np

from mobman_mj import __version__, controllers, faults, limits, provenance
from mobman_mj import scenario as scn
from mobman_mj.constraints import DriveGeometry, PlaneSurface
from mobman_mj.errors import InvalidParameterError, MobmanError, UnknownNameError, UserLawError
from mobman_mj.ideal import IdealPlant, mjcf_payload_step
from mobman_mj.loop import Trajectory, initial_state, run
from mobman_mj.metrics import SCHEMA_VERSION, MetricsSink, finalize, units_note, validate, zeta_names_of
from mobman_mj.nominal import NominalModel
from mobman_mj.outputs import OutputFolder
from mobman_mj.plant import Plant
from mobman_mj.plant_interface import ENGINES, PlantInterface
from mobman_mj.reduction import Reduction
from mobman_mj.robots.pinocchio_model import build_nominal
from mobman_mj.robots.setup import build_plant, drive_geometry, robot_model, table_plane
from mobman_mj.robots.urdf import RobotURDF, load_urdf
from mobman_mj.scenario import Scenario, ScenarioError, law_of, make_controller, to_dict
from mobman_mj.stop import StopRequest
from mobman_mj.variation import Payload

#: what a run writes in its folder (an earlier run's copies are deleted first); the figures are added from
#: ``figures.FIGURE_NAMES`` (``run_outputs``)
#: (rows.csv: ``mobman export``'s, of an earlier run's rows)
RUN_FILES = (
    "scenario.toml", "metrics.json", "recording.rrd", ".scenario.toml.tmp", ".metrics.json.tmp", "rows.parquet",
    ".rows.parquet.tmp", "rows.csv",
)  # fmt: skip
COMPARE_FILES = ("comparison.md",)


def run_outputs() -> tuple[str, ...]:
    """The relative paths a run writes in its output folder."""
    from mobman_mj.figures import FIGURE_NAMES

    return (*RUN_FILES, *(f"figures/{n}" for n in FIGURE_NAMES))


@contextlib.contextmanager
def _naming(fld: str, source: str) -> Iterator[None]:
    """Errors from building part ``fld`` of a scenario become a ScenarioError naming it (and its file)."""
    try:
        yield
    except ScenarioError:
        raise
    except (MobmanError, RuntimeError, ValueError, ArithmeticError) as exc:  # RuntimeError: Pinocchio's
        name = getattr(exc, "name", "") if isinstance(exc, InvalidParameterError) else ""
        raise ScenarioError(f"{fld}.{name}" if name else fld, str(exc), source) from None


if TYPE_CHECKING:
    from mobman_mj.figures import FigureSink


@dataclass
class Setup:
    """Everything a run of a scenario needs but the controller."""

    plant: PlantInterface
    reduction: Reduction
    q0: np.ndarray
    events_at: Callable[[float], str | None] | None


@dataclass
class Models:
    """What ``build`` compiles, its costly part (MjSpec compile and Pinocchio, 8-12 ms on the 2-link robot): the
    MuJoCo plant of the robot (a scene, or a URDF robot's model) with its drive geometry and surface, the nominal
    model, and the true model the ideal engine integrates (None for MuJoCo's engine); for every robot.

    A run changes the plant (its MjData; through its methods the payload, the wheels' friction, the surface in
    use) and the models' Pinocchio data, nothing else of these: ``rewind`` restores all of it, so that one Models
    serves any number of runs, one at a time, of scenarios with the same build inputs (``sweep.reuse`` keys them).
    """

    scene: Plant
    geometry: DriveGeometry
    surface: PlaneSurface
    nominal: NominalModel
    true_model: NominalModel | None = None

    @property
    def engine(self) -> str:
        return "mujoco" if self.true_model is None else "ideal"

    def rewind(self) -> None:
        """As compiled: the plant rewound (``Plant.rewind``), every model with a fresh Pinocchio data."""
        self.scene.rewind()
        self.nominal.reset_data()
        if self.true_model is not None:
            self.true_model.reset_data()


def compile_plant(scenario: Scenario, *, urdf: RobotURDF | None = None) -> tuple[Plant, DriveGeometry, PlaneSurface]:
    """The MuJoCo plant of ``scenario``'s robot, its drive geometry (its description's) and the surface its tip
    presses. A robot written in MJCF: its scene with the ``[plant]`` variation, the tip friction, the plant faults'
    scene geometry and the timestep, the surface read from the scene. A robot read from a URDF
    (``robots.setup.build_plant``): its model with every body's inertia times ``[plant] scale``, the force sensor
    ``[plant] force_sensor``, the timestep, a payload body at the tip where the run carries one
    (``urdf_payload_kg``), and its description's table; ``urdf``: its URDF loaded already (``robots.urdf.load_urdf``),
    to reuse."""
    desc = scn.scenario_description(scenario)
    if not desc.is_mjcf:
        return _compile_urdf_plant(scenario, desc, urdf)
    path, src = scenario.scene_path, scenario.source
    with _naming("plant", src):
        scene = Plant.from_mjcf(
            path, variation=scenario.plant.build(), tip_friction=scenario.plant.tip_friction,
            spec_edits=faults.scene_edits(scenario.faults, source=src), description=desc,
        )  # fmt: skip
    if scenario.timestep_s:
        scene.model.opt.timestep = scenario.timestep_s
    with _naming("scene", src):
        surface = PlaneSurface.from_model(scene.model, tip=desc.tip_geom)
    return scene, drive_geometry(desc), surface


def urdf_payload_kg(scenario: Scenario) -> float | None:
    """The payload (kg) at the tip of a robot read from a URDF at the start of a run of ``scenario`` (``[plant]
    payload_kg``), or None where the run never carries one (no payload, payload steps or ``payload_drop``): then
    its plant and its true model have no payload body."""
    carries = scenario.plant.payload_kg > 0 or bool(scenario.plant.payload_steps) or any(
        f.kind == "payload_drop" for f in scenario.faults)  # fmt: skip
    return scenario.plant.payload_kg if carries else None


def _compile_urdf_plant(
    scenario: Scenario, desc: Any, urdf: RobotURDF | None
) -> tuple[Plant, DriveGeometry, PlaneSurface]:
    """``compile_plant`` of a robot read from a URDF (``desc``)."""
    payload_kg = urdf_payload_kg(scenario)
    with _naming("robot", scenario.source):
        scene = build_plant(desc, urdf=urdf, force_sensor=scenario.plant.force_sensor,
                            inertia_scale=scenario.plant.scale, timestep_s=scenario.timestep_s or None,
                            payload=None if payload_kg is None else (payload_kg, Payload().radius_m))  # fmt: skip
    return scene, drive_geometry(desc), table_plane(desc)


def compile_model(scenario: Scenario, part: str, *, urdf: RobotURDF | None = None) -> NominalModel:
    """The Pinocchio model (``robots.pinocchio_model.build_nominal``) of ``scenario``'s robot with the variation of
    ``part``: "nominal" (the controller's model, with its error) or "plant" (the true robot, for the ideal engine).
    A robot written in MJCF: its scene's model with the part's inertial variation. A robot read from a URDF
    (``robots.setup.robot_model``): every inertia times the part's ``scale``, and a payload at the tip: the
    nominal model's ``[nominal] payload_kg`` where it is above 0, the true model's where the run carries one
    (``urdf_payload_kg``); ``urdf``: as in ``compile_plant``."""
    if part not in ("nominal", "plant"):
        raise InvalidParameterError("part", part, "must be 'nominal' or 'plant'")
    spec = scenario.nominal if part == "nominal" else scenario.plant
    desc = scn.scenario_description(scenario)
    if not desc.is_mjcf:
        scale, payload_kg = urdf_model_inputs(scenario, part)
        with _naming("robot", scenario.source):
            return robot_model(desc, urdf=urdf, scale=scale, payload_kg=payload_kg)
    with _naming(part, scenario.source):
        return build_nominal(desc, scene=scenario.scene_path, variation=spec.build())


def urdf_model_inputs(scenario: Scenario, part: str) -> tuple[float, float | None]:
    """What ``compile_model(scenario, part)`` builds a URDF robot's model from: (the inertias' scale, the payload
    at the tip in kg or None for no payload body); "nominal": ``[nominal] scale`` and ``payload_kg`` where above 0;
    "plant": ``[plant] scale`` and ``urdf_payload_kg``."""
    if part == "nominal":
        return scenario.nominal.scale, scenario.nominal.payload_kg if scenario.nominal.payload_kg > 0 else None
    if part == "plant":
        return scenario.plant.scale, urdf_payload_kg(scenario)
    raise InvalidParameterError("part", part, "must be 'nominal' or 'plant'")


def true_payload_step(scenario: Scenario) -> Callable[[NominalModel, float], NominalModel] | None:
    """How the ideal engine's true model of ``scenario``'s robot takes a payload step, ``(true_model, mass_kg) ->
    true_model`` (``ideal.IdealPlant``'s ``payload_step``): a robot written in MJCF rebuilds it from its scene
    with the new payload (``ideal.mjcf_payload_step``); a robot read from a URDF as ``compile_model`` builds it
    with the new mass at the tip, or None where the run carries no payload (``urdf_payload_kg``)."""
    if scn.written_in_mjcf(scenario):
        return mjcf_payload_step
    if urdf_payload_kg(scenario) is None:
        return None
    desc, scale = scn.scenario_robot(scenario), scenario.plant.scale
    loaded: list[RobotURDF] = []  # (its URDF read at the first step, once: a run without steps never reads it)

    def payload_step(_true_model: NominalModel, mass_kg: float) -> NominalModel:
        if not loaded:
            loaded.append(load_urdf(desc))
        return robot_model(desc, urdf=loaded[0], scale=scale, payload_kg=mass_kg)

    return payload_step


def compile_models(scenario: Scenario, *, engine: str | None = None) -> Models:
    """``Models`` of ``scenario`` in ``engine`` (default: the scenario's ``[plant] engine``), for any robot."""
    engine = scenario.plant.engine if engine is None else engine
    if engine not in ENGINES:
        raise UnknownNameError("plant", engine, ENGINES)
    desc = scn.scenario_description(scenario)
    with _naming("robot", scenario.source):
        urdf = None if desc.is_mjcf else load_urdf(desc)  # (read once for every part)
    scene, geometry, surface = compile_plant(scenario, urdf=urdf)
    true_model = compile_model(scenario, "plant", urdf=urdf) if engine == "ideal" else None
    return Models(scene, geometry, surface, compile_model(scenario, "nominal", urdf=urdf), true_model)


def build(scenario: Scenario, *, engine: str | None = None, models: Models | None = None) -> Setup:
    """The plant (true robot) in ``engine`` (default: the scenario's ``[plant] engine``), the nominal reduction
    (with the model error) and the initial state, the same way for every robot: the reduction of the nominal
    model with the scenario's sizes (``scenario.scenario_dims``) and joints, MuJoCo's plant or the ideal world on
    the true model (``ideal.IdealPlant``), the start from ``[initial]`` (``scenario.start_arm``), the payload
    steps on the payload's body (``scenario.payload_body``).

    ``models``: compiled already (``compile_models`` of a scenario with the same build inputs, as
    ``sweep.reuse.BuildCache`` keeps them), rewound here and used instead of compiling anew; their engine must
    be ``engine``. Without, every part is built afresh."""
    engine = scenario.plant.engine if engine is None else engine
    if engine not in ENGINES:
        raise UnknownNameError("plant", engine, ENGINES)
    if models is None:
        models = compile_models(scenario, engine=engine)
    elif models.engine != engine:
        raise InvalidParameterError("models", models.engine, f"were compiled for the {models.engine} engine, "
                                    f"not {engine}")  # fmt: skip
    else:
        models.rewind()
    src = scenario.source
    geometry, surface = models.geometry, models.surface
    plant: PlantInterface = models.scene
    desc = scn.scenario_description(scenario)
    with _naming("scene", src):
        red = Reduction(models.nominal, geometry, surface, dims=scn.scenario_dims(scenario),
                        joints=desc.actuated_joints)  # fmt: skip
    if models.scene.n_floor != red.dims.n_floor:
        raise InvalidParameterError("dims.n_floor", red.dims.n_floor,
                                    f"the robot has {models.scene.n_floor} floor contacts")  # fmt: skip
    if models.true_model is not None:
        with _naming("plant", src):
            plant = IdealPlant(models.scene, models.true_model, geometry=geometry, surface=surface, dims=red.dims,
                               joints=red.joints, payload_step=true_payload_step(scenario))  # fmt: skip
    ini = scenario.initial
    with _naming("initial", src):
        q0 = initial_state(red, x=ini.x, y=ini.y, theta=ini.theta, arm=scn.start_arm(scenario))
    return Setup(plant, red, q0, _payload_events(scenario, plant, scn.payload_body(scenario)))


def _payload_events(scenario: Scenario, plant: PlantInterface, where: str):
    """The run's ``events_at`` for the ``[[plant.payload_steps]]`` of ``scenario`` (the payload on ``where``), or
    None without steps."""
    steps = sorted(scenario.plant.payload_steps, key=lambda s: s.time_s)
    if not steps:
        return None
    pending = list(steps)

    def events_at(t: float) -> str | None:
        if pending and t >= pending[0].time_s:
            s = pending.pop(0)
            plant.set_payload_mass(s.mass_kg)
            return f"payload on {where} set to {s.mass_kg:g} kg (the nominal model does not know)"
        return None

    return events_at


def with_engine(scenario: Scenario, engine: str) -> Scenario:
    """The scenario with its ``[plant] engine`` set to ``engine`` (validated)."""
    return scenario.with_overrides(plant={**to_dict(scenario)["plant"], "engine": engine})


def versions() -> dict[str, str]:
    """metrics.json's ``versions``: this package's and those of ``provenance.package_versions`` that a run's bits
    depend on most (mujoco, pin, numpy, python); ``provenance`` has them all."""
    v = provenance.package_versions()
    return {"mobman_mj": __version__, **{k: v[k] for k in ("mujoco", "pin", "numpy", "python")}}


def determinism_info() -> dict[str, str]:
    """What bit-for-bit reproducibility depends on: MuJoCo's build and the CPU architecture (its SIMD flags are
    recorded; the loop's own arithmetic does not depend on them, see docs/portable.md, "Same numbers on every CPU")."""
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
    blas = "not on the loop's path: its products run in a fixed order (mobman_mj.fixed_order)"
    return {"mujoco": mujoco.__version__, "machine": platform.machine(), "cpu_flags": flags, "blas": blas}


@dataclass
class RunResult:
    scenario: Scenario
    controller: str
    traj: Trajectory
    metrics: dict[str, Any]
    out_dir: Path | None = None
    files: dict[str, Path] = field(default_factory=dict)
    #: the figures' decimated series (``figures.FigureSink``) when the run wrote figures
    figure_data: FigureSink | None = None
    #: the resolved scenario the run ran, as TOML (``scenario.dumps``; the text of ``scenario.toml``)
    scenario_toml: str = ""
    #: what the run accepted but a user should know (also its "warning" events: ``run_warnings``)
    warnings: list[str] = field(default_factory=list)


class _TimedSink:
    """A loop sink passed through, adding the wall time spent in its calls to ``timings[key]`` (s)."""

    def __init__(self, sink: Any, timings: dict[str, float], key: str):
        self.sink, self.timings, self.key = sink, timings, key
        timings.setdefault(key, 0.0)

    def _timed(self, f: Callable[..., None], *args: Any, **kw: Any) -> None:
        t0 = time.perf_counter()
        try:
            f(*args, **kw)
        finally:
            self.timings[self.key] += time.perf_counter() - t0

    def begin(self, **kw: Any) -> None:
        self._timed(self.sink.begin, **kw)

    def write(self, rows: Mapping[str, np.ndarray], start: int) -> None:
        self._timed(self.sink.write, rows, start)

    def event(self, event: Any) -> None:
        self._timed(self.sink.event, event)

    def end(self, **kw: Any) -> None:
        self._timed(self.sink.end, **kw)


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
    plant: str | None = None,
    stop: StopRequest | None = None,
    scene_every: int | None = None,
    timings: dict[str, float] | None = None,
    models: Models | None = None,
    rows: bool = False,
) -> RunResult:
    """Run ``controller`` on ``scenario``; with ``out_dir``, write metrics.json, recording.rrd, figures and, with
    ``rows``, rows.parquet.

    seed, duration_s, plant (the engine: "mujoco" or "ideal"): override the scenario's. keep_rows: keep every row
    in the returned Trajectory (memory grows with the run; the figures do not need it: they come from a streaming
    ``figures.FigureSink``, kept in ``RunResult.figure_data``). record: write the Rerun recording (needs
    ``out_dir``). figures: write figures/*.png (needs ``out_dir``). scene_every: the recording's 3D scene every
    this many steps (default ``recording.POSE_EVERY``; more for long runs: a smaller file). stop: the run ends
    with status "interrupted" at the next step once ``stop.requested`` (``stop.stop_on_signals``).
    timings: if given, filled with wall seconds per part: ``build`` (plant, nominal model, reduction,
    controller), ``loop`` (the closed loop without the sinks below; on a process's first run it includes
    loading or compiling the compiled kernels), ``metrics`` (its sink, the result, the schema check, the
    file), ``recording`` (the recorder's construction and calls), ``figures`` (the sink and the PNGs), ``rows``
    (its sink).
    models: the compiled plant and models to run on, rewound first (``build``; a sweep's worker keeps them
    between runs, ``sweep.reuse``); default: compiled afresh. rows: stream every row to ``out_dir/rows.parquet``
    (``rows.RowsSink``: memory flat; needs ``out_dir``); its time is in ``timings["rows"]``.
    What the run would silently ignore is refused first (``ScenarioError``, exit 2): a fault that starts at or
    after the end of the scenario's run. (A gains table for a law the command does not run is refused by the
    commands, ``mobman run`` and ``compare``, which know every law they run: ``scenario.check_gains_used``; a
    single run of a sweep does not.)
    What it accepts but a user should know becomes a "warning" event at the start and ``RunResult.warnings`` (the
    summary line shows them): a fault that starts after the end of a run shortened by ``duration_s``; two
    actuator faults acting on one motor at once (they compose in the list's order: ``run_warnings``).
    A user's law that fails to build (``UserLawError``) ends the run before its first step: metrics.json with
    status aborted and no rows; one failing in the loop aborts it there (``Trajectory.law_error``).
    """
    if rows and out_dir is None:
        raise InvalidParameterError("rows", rows, "needs an output folder (out_dir) to write rows.parquet in")
    law = law_of(scenario, controller)  # a registered name, module:Name or file.py:Name
    spec, source = controller, scenario.source
    call = provenance.call_text("mobman_mj.runner.run_scenario", scenario.source or scenario.name, controller,
                                seed=seed, duration_s=duration_s, plant=plant)  # fmt: skip
    if plant is not None and plant != scenario.plant.engine:
        scenario = with_engine(scenario, plant)
    if seed is not None and not (isinstance(seed, int) and not isinstance(seed, bool) and 0 <= seed <= limits.MAX_SEED):
        raise InvalidParameterError("seed", seed, f"must be a whole number in 0 .. 2^63 - 1 ({limits.MAX_SEED})")
    if duration_s is not None:
        # a tail window that would start after the shortened end falls back to the last half
        tail = {} if scenario.tail_start_s < duration_s else {"tail_start_s": -1.0}
        scenario = scenario.with_overrides(duration_s=float(duration_s), **tail)
    seed = scenario.seed if seed is None else seed
    warnings = run_warnings(scenario, shortened=duration_s is not None)
    # what ran, replayable: the scenario with every change applied, the seed included, paths absolute
    resolved = scn.with_absolute_paths(scenario if seed == scenario.seed else dataclasses.replace(scenario, seed=seed))
    scenario_toml = scn.dumps(resolved)
    prov = provenance.gather(
        scenario_text=scenario_toml, scenario_file=provenance.SCENARIO_FILE if out_dir is not None else None,
        source=source, spec=spec, law=law, seed=seed, call=call,
    )  # fmt: skip
    tm: dict[str, float] = {} if timings is None else timings
    clock = time.perf_counter()
    setup = build(scenario) if models is None else build(scenario, models=models)  # (the seam tests patch)
    try:
        start_inertia = functools.partial(setup.reduction.inertia_diagonal, setup.q0)  # (scale_by_inertia gains)
        ctrl: Any = make_controller(scenario, controller, setup.reduction.dims, inertia=start_inertia)
        law_error = None
    except UserLawError as exc:  # the user's law cannot be built: the run ends before its first step
        ctrl, law_error = None, exc
    controller = law.name
    tm["build"] = time.perf_counter() - clock
    if stop is not None and stop.requested:  # asked while building: the run does not start
        raise KeyboardInterrupt(stop.reason)
    folder = OutputFolder(out_dir, run_outputs()) if out_dir is not None else contextlib.nullcontext()
    with folder:  # held (and cleared of an earlier run's outputs) until every output is written
        dims = setup.reduction.dims
        sink = MetricsSink(tail_start_s=scenario.tail_start, settle_band=scenario.settle_band, dims=dims)
        fault_sink = faults.FaultMetrics(scenario.faults, settle_band=scenario.settle_band, dims=dims)
        sinks: list = [(sink, "metrics"), (fault_sink, "metrics")]
        files: dict[str, Path] = {}
        fig_sink = None
        if out_dir is not None:
            out_dir = Path(out_dir)
            files["scenario"] = out_dir / provenance.SCENARIO_FILE
            _write_text(files["scenario"], scenario_toml)
        if ctrl is None:
            return _not_started(scenario, controller, seed, setup, sink, fault_sink, law_error, prov, out_dir, files,
                                scenario_toml, warnings)  # fmt: skip
        if out_dir is not None:
            if record:
                from mobman_mj.recording import POSE_EVERY, Recorder

                clock = time.perf_counter()
                files["recording"] = out_dir / "recording.rrd"
                rec = Recorder(
                    files["recording"], plant=setup.plant, title=f"{scenario.name}: {controller}",
                    pose_every=POSE_EVERY if scene_every is None else scene_every, reports=ctrl.reports, dims=dims,
                    properties=provenance.recording_properties(prov),
                )  # fmt: skip
                tm["recording"] = time.perf_counter() - clock
                sinks.append((rec, "recording"))
            if figures:
                from mobman_mj.figures import FigureSink

                fig_sink = FigureSink(dims=dims)
                sinks.append((fig_sink, "figures"))
            if rows:
                from mobman_mj.rows import FILE_NAME, RowsSink

                files["rows"] = out_dir / FILE_NAME
                rows_sink = RowsSink(
                    files["rows"], dims=dims, plant=setup.plant, reports=ctrl.reports, scenario=scenario.name,
                    controller=controller, provenance=prov,
                )  # fmt: skip
                sinks.append((rows_sink, "rows"))
        sinks = [s if timings is None else _TimedSink(s, tm, key) for s, key in sinks]
        bar = _Progress(f"{scenario.name}/{controller}", progress)
        before = {k: tm.get(k, 0.0) for k in ("metrics", "recording", "figures", "rows")}
        clock = time.perf_counter()
        t0, c0 = time.perf_counter(), time.process_time()
        try:
            traj = run(
                plant=setup.plant, reduction=setup.reduction, controller=ctrl, reference=scenario.reference.build(),
                q0=setup.q0, duration_s=scenario.duration_s, disturbance=scenario.disturbance.build(),
                sensors=scenario.sensors.build(), seed=seed, decimation=scenario.decimation,
                lost_contact_timeout_s=scenario.lost_contact_timeout_s, events_at=setup.events_at,
                progress=bar, sinks=sinks, keep_rows=keep_rows, stop=stop, faults=scenario.faults or None,
                warnings=warnings, hardware=scenario.hardware,
            )  # fmt: skip
        except BaseException:
            # the run started if the sinks saw its end: its metrics.json is written (status aborted or interrupted)
            if out_dir is not None and sink.status != "running":
                wall, cpu = time.perf_counter() - t0, time.process_time() - c0
                with contextlib.suppress(Exception):  # the exception on its way out is the one to report
                    dt = sink.dt or setup.plant.timestep
                    doc = metrics_document(scenario, controller, seed, sink, fault_sink, sink.n, dt, wall, cpu, prov)
                    _write_json(out_dir / "metrics.json", doc)
            raise
        finally:
            bar.close()
        in_sinks = sum(tm.get(k, 0.0) - before[k] for k in before)
        tm["loop"] = time.perf_counter() - clock - in_sinks
        clock = time.perf_counter()
        metrics = metrics_document(scenario, controller, seed, sink, fault_sink, traj.steps, traj.dt, traj.wall_s,
                                   traj.cpu_s, prov, compile_s=traj.compile_s)  # fmt: skip
        res = RunResult(scenario, controller, traj, metrics, out_dir, files, fig_sink, scenario_toml, warnings)
        if out_dir is not None:
            files["metrics"] = out_dir / "metrics.json"
            _write_json(files["metrics"], metrics)
        tm["metrics"] = tm.get("metrics", 0.0) + time.perf_counter() - clock
        if fig_sink is not None and fig_sink.steps > 1:
            from mobman_mj.figures import write_figures

            clock = time.perf_counter()
            for p in write_figures([(controller, fig_sink)], out_dir=out_dir / "figures"):
                files[p.stem] = p
            tm["figures"] = tm.get("figures", 0.0) + time.perf_counter() - clock
        return res


def run_warnings(scenario: Scenario, *, shortened: bool = False) -> list[str]:
    """What a run of ``scenario`` accepts but a user should know, one message each; a fault that starts at or
    after the end is refused (``ScenarioError`` naming it and the duration) unless the run was ``shortened``
    (``--duration``: the fault simply does not happen, and a warning says so).

    Two actuator faults on one motor whose windows overlap within the run are accepted with a warning: they
    compose in the list's order (each acts on what the one before left), which can be meant (a bias on a
    weakened motor) but is as often a fault copied twice."""
    out: list[str] = []
    end = scenario.duration_s
    for i, f in enumerate(scenario.faults):
        if f.start_s >= end:
            if not shortened:
                raise ScenarioError(
                    f"faults[{i}].start_s", f"{f.kind} starts at {f.start_s:g} s, at or after the end of the run "
                    f"(duration_s = {end:g} s): it would never act", scenario.source,
                )  # fmt: skip
            out.append(f"faults[{i}] {f.kind} starts at {f.start_s:g} s, after the end of this run shortened to "
                       f"{end:g} s: it does not act")  # fmt: skip
    motors = [(i, f) for i, f in enumerate(scenario.faults) if f.category == faults.ACTUATOR and f.start_s < end]
    for a, (i, f) in enumerate(motors):
        for j, g in motors[a + 1 :]:
            if getattr(f, "actuator", None) != getattr(g, "actuator", None):
                continue
            lo = max(f.window_s()[0], g.window_s()[0])
            hi = min(f.window_s()[1], g.window_s()[1], end)
            if lo < hi or (lo == hi and (f.one_step or g.one_step)):
                out.append(f"faults[{i}] {f.kind} and faults[{j}] {g.kind} act on {f.actuator} together from "
                           f"{lo:g} s to {hi:g} s: they compose in the list's order (faults[{j}] acts on the "
                           f"torque faults[{i}] leaves)")  # fmt: skip
    return out


def _not_started(scenario, controller, seed, setup, sink, fault_sink, law_error, prov, out_dir, files, toml, warnings):
    """The result of a run whose user's law could not be built: aborted before its first step, no rows; its
    metrics.json written (with ``out_dir``)."""
    sink.begin(dt=setup.plant.timestep, total_steps=0)
    fault_sink.begin(dt=setup.plant.timestep, total_steps=0)
    for s in (sink, fault_sink):
        s.end(status="aborted", reason=str(law_error))
    dt, dims = setup.plant.timestep, setup.reduction.dims
    traj = Trajectory(capacity=1, nq=setup.plant.nq, dt=dt, keep_rows=False, dims=dims)
    traj.status, traj.reason, traj.law_error = "aborted", str(law_error), law_error
    metrics = metrics_document(scenario, controller, seed, sink, fault_sink, 0, setup.plant.timestep, 0.0, 0.0, prov)
    if out_dir is not None:
        files["metrics"] = out_dir / "metrics.json"
        _write_json(files["metrics"], metrics)
    return RunResult(scenario, controller, traj, metrics, out_dir, files, None, toml, warnings)


def metrics_document(
    scenario: Scenario,
    controller: str,
    seed: int,
    sink: MetricsSink,
    fault_sink: faults.FaultMetrics,
    steps: int,
    dt: float,
    wall_s: float,
    cpu_s: float,
    prov: Mapping[str, Any],
    *,
    compile_s: float = 0.0,
) -> dict[str, Any]:
    """metrics.json's document of a run that ended as ``sink`` saw it (non-finite numbers as null,
    ``metrics.finalize``; validated), as ``run_scenario`` writes it and ``mobman_mj.gym``'s episodes return it;
    ``prov``: its provenance (``provenance.gather``); ``compile_s``: the part of ``wall_s`` numba spent compiling
    kernels (``Trajectory.compile_s``), left out of the real-time factor and the time per step."""
    simulated = steps * dt
    run_s = wall_s - compile_s
    metrics = finalize({
        "schema_version": SCHEMA_VERSION,
        "status": sink.status,
        "reason": sink.reason,
        "scenario": scenario.name,
        "scenario_file": scenario.source,
        "controller": controller,
        "plant": scenario.plant.engine,
        "seed": seed,
        "versions": versions(),
        "determinism": determinism_info(),
        "provenance": dict(prov),
        "run": {
            "duration_s": scenario.duration_s,
            "simulated_s": simulated,
            "timestep_s": dt,
            "steps": steps,
            "tail_start_s": scenario.tail_start,
        },
        **sink.result(),
        "faults": fault_sink.result(),
        "timing": {
            "wall_s": wall_s,
            "cpu_s": cpu_s,
            "compile_s": compile_s,
            "real_time_factor": simulated / run_s if run_s > 0 else 0.0,
            "us_per_step": run_s / max(steps, 1) * 1e6,
        },
    })  # fmt: skip
    validate(metrics, sink.dims)
    return metrics


def _write_json(path: Path, doc: dict[str, Any]) -> None:
    """Write ``doc`` whole or not at all: into a temporary file beside ``path``, then renamed over it."""
    _write_text(path, json.dumps(doc, indent=2, allow_nan=False) + "\n")


def _write_text(path: Path, text: str) -> None:
    """Write ``text`` (UTF-8, byte for byte) whole or not at all: a temporary file beside ``path``, renamed."""
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_bytes(text.encode("utf-8"))
    tmp.replace(path)


# --- for a loop driven outside run_scenario (mobman_mj.gym's episodes): the same files (and metrics_document) ---
def write_json(path: Path, doc: dict[str, Any]) -> None:
    """Write ``doc`` as ``run_scenario`` writes metrics.json: whole or not at all."""
    _write_json(path, doc)


def write_text(path: Path, text: str) -> None:
    """Write ``text`` as ``run_scenario`` writes scenario.toml: whole or not at all."""
    _write_text(path, text)


def compare(
    scenario: Scenario,
    names: Sequence[str] | None = None,
    *,
    out_dir: Path,
    record: bool = True,
    seed: int | None = None,
    duration_s: float | None = None,
    progress: bool = False,
    stop: StopRequest | None = None,
    figures: bool = True,
    keep_rows: bool = False,
    scene_every: int | None = None,
    rows: bool = False,
) -> list[RunResult]:
    """Run each controller (default: the scenario's), write each run's outputs under ``out_dir/<controller>``,
    the overlay figures under ``out_dir/figures`` (from each run's ``figure_data``; none with ``figures=False``)
    and the table ``out_dir/comparison.md``. keep_rows, scene_every, rows: as in :func:`run_scenario`.

    An earlier comparison's outputs there are removed first, runs of other controllers included. Once
    ``stop.requested``, the run going on ends as interrupted, the others do not start, and the figures and the
    table cover the runs that happened."""
    names = list(names or scenario.controllers)
    laws = [law_of(scenario, n).name for n in names]  # each resolves (a bad name fails before anything runs)
    for i, law in enumerate(laws):
        if law in laws[:i]:
            raise InvalidParameterError("controllers", ",".join(names), f"names {law!r} twice")
    scn.check_gains_used(scenario, names)  # (before anything runs)
    from mobman_mj.figures import FIGURE_NAMES, write_figures

    out_dir = Path(out_dir)
    with OutputFolder(out_dir, (*COMPARE_FILES, *(f"figures/{n}" for n in FIGURE_NAMES))):
        for other in controllers.registered():
            if other not in laws and (out_dir / other).is_dir():
                with OutputFolder(out_dir / other, run_outputs()):
                    pass  # an earlier comparison's run of a controller not in this one: cleared
                with contextlib.suppress(OSError):
                    (out_dir / other).rmdir()  # if nothing else is in it
        results = []
        for n, law in zip(names, laws, strict=True):
            if stop is not None and stop.requested:
                break
            kw = {"record": record, "seed": seed, "duration_s": duration_s, "progress": progress, "stop": stop}
            kw.update(figures=figures, keep_rows=keep_rows, scene_every=scene_every, rows=rows)
            results.append(run_scenario(scenario, n, out_dir=out_dir / law, **kw))
        overlays = [(r.controller, r.figure_data) for r in results if r.figure_data is not None]
        overlays = [(c, d) for c, d in overlays if d.steps > 1]
        if overlays:  # (none when every run is a single step, or none ran)
            write_figures(overlays, out_dir=out_dir / "figures")
        (out_dir / "comparison.md").write_text(comparison_table(results))
    return results


def _fmt(x: float | None, spec: str = ".4f") -> str:
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, spec)


def comparison_table(results: Sequence[RunResult]) -> str:
    """A Markdown table of the key metrics of each run."""
    if not results:
        return ""
    sc = results[0].scenario
    zeta = zeta_names_of(results[0].metrics)  # the robot's coordinates, as the metrics are keyed
    head = (
        ["controller", "status"]
        + [f"tail RMS {z}" for z in zeta]
        + [f"tail max {z}" for z in zeta]
        + ["force tail mean err (N)", "force tail RMS err (N)", "max lateral slip (m/s)", "contact losses"]
        + ["max abs tau (N m)", "tau TV (N m/s)", "saturated (s)", "real-time factor"]
    )
    lines = [
        f"Scenario `{sc.name}`: {sc.description}".rstrip(": "),
        "",
        f"Tail: t >= {sc.tail_start:g} s of {sc.duration_s:g} s. Units: {units_note(zeta)}.",
        "",
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
    ]
    for r in results:
        m = r.metrics
        tr, f, e = m["tracking"], m["force"], m["effort"]
        status = m["status"] if m["status"] == "completed" else f"{m['status']} at {m['run']['simulated_s']:.2f} s"
        cells = [r.controller, status]
        cells += [_fmt(tr["tail_rms"][z]) for z in zeta] + [_fmt(tr["tail_max"][z]) for z in zeta]
        cells += [_fmt(f["tail_mean_error"], ".3f"), _fmt(f["tail_rms_error"], ".3f")]
        cells += [_fmt(m["slip"]["max_lateral_speed"], ".2e"), str(m["contact"]["losses"])]
        cells += [", ".join(_fmt(v, ".1f") for v in e["max_abs_tau"].values())]
        cells += [", ".join(_fmt(v, ".0f") for v in m["chattering"]["tau_total_variation_per_s"].values())]
        cells += [_fmt(e["saturated_time_s"], ".2f"), _fmt(m["timing"]["real_time_factor"], ".2f")]
        lines.append("| " + " | ".join(cells) + " |")
    aborted = [r for r in results if r.metrics["status"] != "completed"]
    if aborted:
        lines.append("")
        lines += [f"- `{r.controller}` {r.metrics['status']}: {r.metrics['reason']}" for r in aborted]
    return "\n".join(lines) + "\n"


def compare_plants(
    scenario: Scenario,
    names: Sequence[str] | None = None,
    *,
    plants: Sequence[str],
    out_dir: Path,
    **kwargs,
) -> dict[str, list[RunResult]]:
    """``compare`` in each engine of ``plants``, under ``out_dir/<plant>/`` (its runs, overlays and table), and
    ``out_dir/comparison.md``: every plant's table, and physics minus ideal where both ran."""
    for p in plants:
        if p not in ENGINES:
            raise UnknownNameError("plant", p, ENGINES)
    out_dir = Path(out_dir)
    by_plant = {p: compare(with_engine(scenario, p), names, out_dir=out_dir / p, **kwargs) for p in plants}
    parts = [f"## plant: {p}\n\n{comparison_table(rs)}" for p, rs in by_plant.items()]
    if "mujoco" in by_plant and "ideal" in by_plant:
        parts.append(difference_table(by_plant["mujoco"], by_plant["ideal"]))
    (out_dir / "comparison.md").write_text("\n".join(parts))
    return by_plant


def difference_table(physics: Sequence[RunResult], ideal: Sequence[RunResult]) -> str:
    """A Markdown table of physics (MuJoCo) minus the ideal world, per controller: the tail RMS per coordinate,
    the force error's tail mean and RMS, and both statuses."""
    zeta = zeta_names_of(physics[0].metrics) if physics else ()  # the robot's coordinates, as the metrics are keyed
    head = ["controller", "status (mujoco / ideal)", *(f"d tail RMS {z}" for z in zeta)]
    head += ["d force tail mean err (N)", "d force tail RMS err (N)"]
    lines = [
        "## physics minus ideal (mujoco - ideal)", "",
        "| " + " | ".join(head) + " |", "|" + "---|" * len(head),
    ]  # fmt: skip

    def diff(a, b, spec):
        return "-" if a is None or b is None else format(a - b, spec)

    ideal_by = {r.controller: r for r in ideal}
    for r in physics:
        o = ideal_by.get(r.controller)
        if o is None:
            continue
        a, b = r.metrics, o.metrics
        cells = [r.controller, f"{a['status']} / {b['status']}"]
        cells += [diff(a["tracking"]["tail_rms"][z], b["tracking"]["tail_rms"][z], "+.4f") for z in zeta]
        cells += [diff(a["force"]["tail_mean_error"], b["force"]["tail_mean_error"], "+.3f")]
        cells += [diff(a["force"]["tail_rms_error"], b["force"]["tail_rms_error"], "+.3f")]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
