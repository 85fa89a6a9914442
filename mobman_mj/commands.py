"""The ``mobman list``, ``mobman run`` and ``mobman compare`` subcommands."""

from __future__ import annotations

import argparse
import gc
import sys
import traceback
from pathlib import Path

from mobman_mj import argtypes, controllers, overrides
from mobman_mj import scenario as scn
from mobman_mj.errors import InvalidParameterError, MobmanError
from mobman_mj.recording import POSE_EVERY

DEFAULT_OUT = Path("out")


def _list(args: argparse.Namespace) -> int:
    print("scenarios (mobman run NAME, or a path to a .toml file):")
    for name, path in scn.shipped().items():
        sc = scn.load(path)
        print(f"  {name:<22} {sc.description}  [{', '.join(sc.controllers)}]")
    print("controllers (--controller NAME, or module:Name, or path/to/file.py:Name):")
    external = controllers.registry.entry_point_laws()
    for name, law in controllers.registered().items():
        origin = f"  (entry point: {law.__module__}.{law.__qualname__})" if name in external else ""
        print(f"  {name:<22} {law.summary}{origin}")
        if args.gains:
            print(f"    [gains.{name}]")
            print(controllers.format_gains(law.Gains, indent="      "))
    if not args.gains:
        print("(mobman list --gains shows each law's gains: key = default [unit, range] meaning)")
    from mobman_mj import faults

    print("fault kinds ([[faults]] kind = NAME in a scenario file):")
    for kind, cls in faults.KINDS.items():
        print(f"  {kind:<22} {cls.category}: {cls.summary}")
        if args.faults:
            for line in cls.describe():
                print(f"      {line}")
    if not args.faults:
        print("(mobman list --faults shows each kind's keys: key [unit, range, default] meaning)")
    _list_robots(args.robots)
    return 0


def _list_robots(details: bool) -> None:
    """The registered robots (``robots.registered``), and with ``details`` each one's description, read."""
    from mobman_mj import robots

    print("robots (robot = NAME or a description file in a scenario; mobman check --robot NAME|FILE):")
    for name, origin in robots.registered().items():
        print(f"  {name:<22} {origin}")
        if not details:
            continue
        try:
            d = robots.get(name)
        except MobmanError as exc:  # a robot whose models are not installed is listed, with why it cannot load
            print(f"      (cannot be read: {exc})")
            continue
        source = f"mjcf {d.mjcf_path}" if d.is_mjcf else (
            f"urdf {d.urdf_file} of {d.package}" if d.package else f"urdf {d.urdf_path}")  # fmt: skip
        print(f"      {source}; platform {d.platform_body}, wheels {', '.join(d.wheel_joints)}")
        print(f"      arm ({len(d.arm_joints)} joints) {', '.join(d.arm_joints)}; tool {d.tool_body}")
        if d.is_mjcf:
            print(f"      scenes {', '.join(n for n, _ in d.scenes)} (a scenario's scene)")
        else:
            held = ", ".join(f"{j} = {v:g}" for j, v in d.held_joints) or "(none)"
            print(f"      held {held}; table top at {d.surface.height_m:g} m")
    if not details:
        print("(mobman list --robots shows each robot's model file, arm, held joints and table or scenes)")


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", metavar="NAME|FILE", help="a shipped scenario name (see `mobman list`) or a .toml file")
    p.add_argument(
        "--duration",
        type=argtypes.seconds,
        metavar="S",
        help="simulated seconds (default: the scenario's; a tail window starting later falls back to the last half)",
    )
    p.add_argument(
        "--out", type=argtypes.folder, metavar="DIR",
        help="output folder (default: out/<scenario>); an earlier run's outputs there are replaced, and a folder "
        "another run is writing is refused",
    )  # fmt: skip
    p.add_argument(
        "--seed", type=argtypes.seed, metavar="N", help="sensor-noise seed, 0 .. 2^63 - 1 (default: the scenario's)"
    )
    p.add_argument("--no-record", action="store_true", help="do not write the Rerun recording (faster)")
    p.add_argument("--no-figures", action="store_true", help="do not write the PNG figures (faster start)")
    p.add_argument(
        "--scene-every",
        type=argtypes.whole(1),
        metavar="N",
        help=f"the recording's 3D scene every N steps (default {POSE_EVERY}); at the default the scene is about a "
        "tenth of the file (about 0.36 MB per simulated second), the plots, at every step, the rest",
    )
    p.add_argument(
        "--rows", action="store_true",
        help="also write every row (one per step) to rows.parquet in the run's folder: columns named as in the "
        "recording, units in the schema (`mobman export`, `mobman diff`)",
    )  # fmt: skip
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    p.add_argument(
        "--set", action="append", type=overrides.assignment, default=[], dest="overrides", metavar="KEY=VALUE",
        help="override a scenario entry by its dotted key (repeatable): --set nominal.scale=0.8 "
        "--set gains.adaptive_robust.gamma=10 --set 'disturbance.sin_amp=[0.5, 0]'; validated as in a file",
    )  # fmt: skip


def _scenario(args: argparse.Namespace) -> scn.Scenario:
    """The scenario named on the command line with its --set overrides applied (and validated)."""
    return overrides.apply_to(scn.resolve(args.scenario), dict(args.overrides))


def _cli_law(spec: str) -> str:
    """A law named on the command line: a relative ``file.py:Name`` is relative to the current folder (a
    scenario file's own entries are relative to its folder)."""
    target, sep, attr = spec.rpartition(":")
    if sep and target.endswith(".py") and not Path(target).is_absolute():
        return f"{Path(target).resolve()}:{attr}"
    return spec


#: a run that compiled kernels for at least this long (s) says so in its summary line
COMPILE_NOTE_S = 0.05


def _summary(res) -> str:
    m = res.metrics
    tr = m["tracking"]["tail_rms"]
    cells = ", ".join(f"{z} {v:.4f}" if v is not None else f"{z} -" for z, v in tr.items())  # the robot's zeta
    status = m["status"]
    if status != "completed":
        status = f"{status.upper()} at {m['run']['simulated_s']:.3f} s: {m['reason']}"
    timing = m["timing"]
    line = f"{res.controller}: {status}; tail RMS {cells}; real-time factor {timing['real_time_factor']:.2f}"
    if timing.get("compile_s", 0.0) >= COMPILE_NOTE_S:  # a fresh install's first run: say so, apart
        line += (f" (compiled kernels in {timing['compile_s']:.1f} s, once per install: not counted; "
                 "`mobman warmup` compiles them all)")  # fmt: skip
    warnings = getattr(res, "warnings", None) or []
    if warnings:
        line += f"; {len(warnings)} warning{'s' if len(warnings) > 1 else ''}: " + "; ".join(warnings)
    return line


def _law_failed(res, args: argparse.Namespace) -> None:
    """If the run's user's law failed (``controllers.user``), say so on stderr (the original traceback with
    ``--debug``): the user's error, not the project's."""
    err = res.traj.law_error
    if err is None:
        return
    if getattr(args, "debug", False):
        traceback.print_exception(err.__cause__ or err, file=sys.stderr)
    hint = "" if getattr(args, "debug", False) else " (`--debug` shows the traceback)"
    print(f"mobman {args.command}: the law failed: {err}{hint}", file=sys.stderr)


def _imported() -> None:
    """Called once the command has imported what it runs: the objects made so far (the modules, numba's among them)
    live to the process's end, so the garbage collector is told to stop walking them (gc.freeze). Measured on a
    warm `mobman run paper --duration 0.1 --no-record --no-figures`: about 0.2 s less CPU of about 1 s, most of
    it in the interpreter's exit, one full collection fewer during the run."""
    gc.freeze()


def _run(args: argparse.Namespace) -> int:
    from mobman_mj.runner import run_scenario

    _imported()

    sc = _scenario(args)
    name = _cli_law(args.controller) if args.controller is not None else sc.controllers[0]
    scn.check_gains_used(sc, [name])  # a [gains.<law>] table for a law that does not run is refused
    out = args.out or DEFAULT_OUT / sc.name / scn.law_of(sc, name).name
    if args.view:
        if args.rows:
            raise InvalidParameterError("--rows", True, "does not apply with --view (the viewer writes no outputs)")
        return _view(sc, name, args)
    res = run_scenario(
        sc, name, out_dir=out, record=not args.no_record, seed=args.seed, duration_s=args.duration,
        progress=not args.quiet, plant=args.plant, stop=getattr(args, "stop", None),
        figures=not args.no_figures, keep_rows=False, scene_every=args.scene_every, rows=args.rows,
    )  # fmt: skip
    _law_failed(res, args)
    if not args.quiet:
        print(_summary(res))
        print(f"outputs in {out}/: " + ", ".join(sorted(p.name for p in res.files.values())))
        if "recording" in res.files:
            print(f"open the recording with: rerun {res.files['recording']}")
    return 0 if res.metrics["status"] == "completed" else 1


def _view(sc, name: str, args: argparse.Namespace) -> int:
    """Run with MuJoCo's passive viewer (interactive; needs a display)."""
    from functools import partial

    import mujoco.viewer

    from mobman_mj.loop import run
    from mobman_mj.runner import build
    from mobman_mj.scenario import make_controller

    setup = build(sc)
    law = make_controller(sc, name, setup.reduction.dims, inertia=partial(setup.reduction.inertia_diagonal, setup.q0))
    with mujoco.viewer.launch_passive(setup.plant.model, setup.plant.data) as viewer:

        def sync(step: int, total: int) -> None:
            viewer.sync()

        tr = run(
            plant=setup.plant, reduction=setup.reduction, controller=law,
            reference=sc.reference.build(), q0=setup.q0, duration_s=args.duration or sc.duration_s,
            disturbance=sc.disturbance.build(), sensors=sc.sensors.build(), events_at=setup.events_at,
            progress=sync, chunk_rows=20, keep_rows=False, faults=sc.faults or None, hardware=sc.hardware,
        )  # fmt: skip
    print(f"{name}: {tr.status} {tr.reason}")
    return 0


def _compare(args: argparse.Namespace) -> int:
    from mobman_mj.runner import compare

    _imported()

    sc = _scenario(args)
    names = [_cli_law(n) for n in args.controllers] if args.controllers else None
    out = args.out or DEFAULT_OUT / sc.name
    common = {
        "record": not args.no_record, "seed": args.seed, "duration_s": args.duration, "progress": not args.quiet,
        "stop": getattr(args, "stop", None), "figures": not args.no_figures, "scene_every": args.scene_every,
        "rows": args.rows,
    }  # fmt: skip
    if args.plants:
        from mobman_mj.runner import compare_plants

        by_plant = compare_plants(sc, names, plants=args.plants, out_dir=out, **common)
        if not args.quiet:
            for p, results in by_plant.items():
                for r in results:
                    print(f"[{p}] {_summary(r)}")
            print(f"tables: {out / 'comparison.md'} (every plant, and physics minus ideal)")
            print(f"per plant: {out}/<plant>/comparison.md, {out}/<plant>/figures/, {out}/<plant>/<controller>/")
        return 0
    results = compare(sc, names, out_dir=out, **common)
    for r in results:
        _law_failed(r, args)
    if not args.quiet:
        for r in results:
            print(_summary(r))
        print(f"table: {out / 'comparison.md'}" + ("" if args.no_figures else f"; overlay figures: {out / 'figures'}/"))
        print(f"per-run outputs (metrics.json, recording.rrd, figures/{', rows.parquet' if args.rows else ''}): "
              f"{out}/<controller>/")  # fmt: skip
    return 0


def add_parsers(sub) -> None:
    p = sub.add_parser(
        "list", help="list the shipped scenarios, the controllers, fault kinds and robots", description=_list.__doc__
    )
    p.add_argument("--gains", action="store_true", help="also list each law's gains with defaults, units, ranges")
    p.add_argument("--faults", action="store_true", help="also list each fault kind's keys with units, ranges")
    p.add_argument("--robots", action="store_true", help="also read each robot's description: URDF, arm, table")
    p.set_defaults(func=_list)

    p = sub.add_parser(
        "run",
        help="run one controller on a scenario; write metrics.json, recording.rrd and figures",
        description="Run one controller on a scenario headless and write its outputs: metrics.json, "
        "recording.rrd (open with `rerun FILE`) and figures/*.png. Exit status 0: completed; 1: the run aborted; "
        "2: bad input; 130/143: interrupted (SIGINT/SIGTERM; the outputs of what ran are written).",
    )
    _common(p)
    p.add_argument(
        "--controller", type=argtypes.name, metavar="NAME",
        help="controller: a name (see `mobman list`), module:Name, or file.py:Name (default: the scenario's first)",
    )  # fmt: skip
    p.add_argument("--plant", metavar="NAME", help="the engine: mujoco (physics) or ideal (default: the scenario's)")
    p.add_argument("--view", action="store_true", help="watch the run in MuJoCo's passive viewer (needs a display)")
    p.set_defaults(func=_run, stoppable=True)

    p = sub.add_parser(
        "compare",
        help="run several controllers on a scenario; overlay figures and a comparison table",
        description="Run each controller on the scenario, write each run's outputs in DIR/<controller>/, "
        "overlay figures in DIR/figures/ and the table DIR/comparison.md.",
    )
    _common(p)
    p.add_argument(
        "--controllers", type=argtypes.names("controller"), metavar="A,B,...",
        help="comma-separated controllers, each once (default: the scenario's)",
    )  # fmt: skip
    p.add_argument(
        "--plants", type=argtypes.names("plant"), metavar="P,Q",
        help="run in each engine (mujoco, ideal): DIR/<plant>/..., and physics minus ideal",
    )  # fmt: skip
    p.set_defaults(func=_compare, stoppable=True)
